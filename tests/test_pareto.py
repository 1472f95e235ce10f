"""NSGA-II design (Section IV-C), the shipped redesigned gain set and the interpolation (IV-D)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controller_fmu.controller import ControllerParameters
from controller_fmu.gains import REDESIGN_FILE, gain_set
from orchestrator.analysis.kpis import F_STAT_DEFAULT
from orchestrator.cli import main
from orchestrator.design.interpolation import X_CW_STD_LIMIT, interpolation_study
from orchestrator.design.lqr import lqr_gain
from orchestrator.design.pareto import ParetoSettings, front_on_road, non_dominated, pareto_search
from orchestrator.design.plots import plot_interpolation, plot_pareto
from orchestrator.design.stability import check_lyapunov, circle_criterion, find_cqlf
from orchestrator.reference.controllers import IdealEstimatorController
from orchestrator.reference.simulator import Passive, simulate, simulate_batch
from orchestrator.report.paper_figures import count_ink
from orchestrator.report.section5 import DESIGN_FILE
from plant_fmu.errors import InputError
from plant_fmu.roads import load_road

BOUND = F_STAT_DEFAULT / 3.0


@pytest.fixture(scope="module")
def design():
    return json.loads(DESIGN_FILE.read_text(encoding="utf-8"))


def test_non_dominated_keeps_exactly_the_front():
    F = np.array([[1.0, 5.0], [2.0, 3.0], [3.0, 4.0], [4.0, 1.0], [2.0, 3.0], [5.0, 5.0]])
    # [3,4] is dominated by [2,3]; [5,5] by everything; the duplicate [2,3] is kept once
    assert non_dominated(F).tolist() == [0, 1, 3]


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"pop_size": 2}, "pop_size = 2 must be at least 4"),
        ({"generations": 0}, "generations = 0 must be a positive integer"),
        ({"log10_bounds": ((0, 1), (2, 1), (0, 1))}, "low < high"),
        ({"log10_bounds": ((0, 1), (0, 1))}, "needs 3"),
        ({"resolution": 0.0}, "resolution"),
        ({"x_cw_limit": -1.0}, "x_cw_limit"),
    ],
)
def test_bad_pareto_settings_are_refused(kwargs, words):
    with pytest.raises(InputError, match=words):
        ParetoSettings(**kwargs)


@pytest.mark.slow
def test_a_small_nsga_run_gives_a_feasible_non_dominated_front_of_lqrs():
    seen = []
    s = ParetoSettings(pop_size=12, generations=3, seed=3)
    res = pareto_search(s, progress=seen.append)
    assert [d["generation"] for d in seen] == [1, 2, 3]
    assert res["evaluations"] == len(res["archive"]) <= 36
    front = res["front"]
    assert front
    comfort = [r["xdd_c_comf_rms"] for r in front]
    fdyn = [r["F_dyn_rms"] for r in front]
    assert comfort == sorted(comfort) and fdyn == sorted(fdyn, reverse=True)  # a trade-off curve
    for r in front:
        assert r["x_cw_max_abs"] <= s.x_cw_limit  # (35)
        np.testing.assert_allclose(r["k"], lqr_gain(10.0 ** np.array(r["log10_eta"]))[0], rtol=1e-9)
        # on the logarithmic grid
        steps = (np.array(r["log10_eta"]) - np.array(s.log10_bounds)[:, 0]) / s.resolution
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)


# --- the shipped redesign -------------------------------------------------------------------

def test_the_shipped_design_is_the_full_run_and_its_front_dominates_passive(design):
    assert design["settings"]["pop_size"] == 200 and design["settings"]["generations"] == 35
    assert design["evaluations"] == 200 * 35
    front = np.column_stack([design["front"]["xdd_c_comf_rms"], design["front"]["F_dyn_rms"]])
    # a front: no point is beaten in both objectives by more than the stored rounding (7 digits)
    margin = front * (1 - 1e-6)
    assert not any(np.any(np.all(front < margin[i], axis=1)) for i in range(len(front)))
    p = design["passive"]
    dominating = (front[:, 0] < p["xdd_c_comf_rms"]) & (front[:, 1] < p["F_dyn_rms"])
    assert dominating.any()
    assert np.all(np.array(design["front"]["x_cw_max_abs"]) <= 0.05)


def test_every_chosen_gain_is_the_lqr_of_its_weights_and_passes_both_stability_tests(design):
    gains = design["gains"]
    for name, g in gains.items():
        np.testing.assert_allclose(g["k"], lqr_gain(10.0 ** np.array(g["log10_eta"]))[0], rtol=1e-8)
        assert circle_criterion(g["k"]).passed, name
    trio = {n: gains[n]["k"] for n in ("k_comf", "k_safe", "k_susp")}
    assert check_lyapunov(np.array(design["P"]), trio).passed  # the stored P certifies all six vertices
    assert find_cqlf(trio).feasible
    # k_susp: the safety weights with a larger deflection weight only (Section IV-C)
    ls, ld = np.array(gains["k_safe"]["log10_eta"]), np.array(gains["k_susp"]["log10_eta"])
    assert ld[:2] == pytest.approx(ls[:2]) and ld[2] > ls[2]
    # the classical LQR: ‖F_dyn‖_rms midway between passive and k_comf
    mid = 0.5 * (design["passive"]["F_dyn_rms"] + gains["k_comf"]["kpis"]["F_dyn_rms"])
    assert gains["k_lqr"]["kpis"]["F_dyn_rms"] == pytest.approx(mid, abs=2.0)
    # k_comf is the comfort end within the wheel-load bound, k_safe the other end of that part
    assert gains["k_comf"]["kpis"]["F_dyn_rms"] <= BOUND
    assert gains["k_safe"]["kpis"]["xdd_c_comf_rms"] < design["passive"]["xdd_c_comf_rms"]


def test_stored_kpis_are_reproduced_by_simulation(design):
    names = list(design["gains"])
    K = np.array([design["gains"][n]["k"] for n in names])
    got = simulate_batch(load_road("P1"), K)
    for i, n in enumerate(names):
        for kpi, want in design["gains"][n]["kpis"].items():
            assert got.iloc[i][kpi] == pytest.approx(want, rel=1e-9), (n, kpi)


def test_the_shipped_gain_file_matches_the_design(design):
    shipped = json.loads(REDESIGN_FILE.read_text(encoding="utf-8"))
    assert shipped["P"] == design["P"]
    for n in ("k_comf", "k_safe", "k_susp", "k_lqr"):
        np.testing.assert_array_equal(gain_set("redesigned")[n], design["gains"][n]["k"])
    assert not np.allclose(gain_set("paper")["k_comf"], gain_set("redesigned")["k_comf"])
    with pytest.raises(InputError, match="known: paper, redesigned"):
        gain_set("best")


@pytest.mark.slow
def test_interpolated_gains_keep_the_bounds_on_p1(design, tmp_path):
    study = interpolation_study(gain_set("redesigned"), levels=5)
    assert len(study) == 25
    assert (study["F_dyn_rms"] <= BOUND).all()
    assert (study["x_cw_std"] <= X_CW_STD_LIMIT).all()
    assert (study["x_cw_max_abs"] <= 0.05).all()
    # min F_dyn > -F_stat: the surrogate P1 lifts the tyre even on the passive rig; no gain does worse
    assert (study["F_dyn_min"] >= design["passive"]["F_dyn_min"] - 1e-9).all()
    corners = {(0.0, 0.0): "k_comf", (1.0, 0.0): "k_safe", (0.0, 1.0): "k_susp", (1.0, 1.0): "k_susp"}
    for (qf, qs), name in corners.items():
        row = study[(study["q_fdyn"] == qf) & (study["q_susp"] == qs)].iloc[0]
        assert row["xdd_c_comf_rms"] == pytest.approx(design["gains"][name]["kpis"]["xdd_c_comf_rms"], rel=1e-9)
    # the deflection controller lowers ‖x_cw‖_std (Fig. 11b)
    edge = study[study["edge"] == "comf-susp"].sort_values("q_susp")
    assert edge["x_cw_std"].is_monotonic_decreasing
    png = plot_interpolation(study, design, tmp_path / "fig11.png", F_STAT_DEFAULT)
    assert count_ink(png) > 0.02


def test_pareto_figure_is_drawn(design, tmp_path):
    assert count_ink(plot_pareto(design, tmp_path / "fig10.png")) > 0.02


@pytest.mark.slow
def test_adaptive_redesigned_set_against_passive_on_p1_and_p1_plus_25(design):
    params = ControllerParameters.from_gain_set("redesigned")
    p1 = load_road("P1")
    ad, pas = simulate(p1, IdealEstimatorController(params)).kpis(), simulate(p1, Passive()).kpis()
    assert ad["xdd_c_comf_rms"] < 0.85 * pas["xdd_c_comf_rms"]  # > 15 % comfort gain on P1
    assert ad["F_dyn_rms"] <= BOUND and ad["x_cw_max_abs"] <= 0.05
    heavy = load_road("P1+25%")
    ad, pas = simulate(heavy, IdealEstimatorController(params)).kpis(), simulate(heavy, Passive()).kpis()
    assert pas["F_dyn_rms"] > BOUND  # the passive rig violates the wheel-load bound
    assert ad["xdd_c_comf_rms"] < pas["xdd_c_comf_rms"] and ad["x_cw_max_abs"] <= 0.05
    # ... and so does the adaptive controller; the reason is in the front: no LQR of the front
    # keeps the bound on P1+25 % with better comfort than passive
    chk = front_on_road(design["front"], "P1+25%", max_points=40)
    best = chk["best_within_bound"]
    assert best is not None and best["xdd_c_comf_rms"] > chk["passive"]["xdd_c_comf_rms"]


def test_design_cli_refuses_a_bad_search_file(tmp_path, capsys):
    bad = tmp_path / "search.json"
    bad.write_text(json.dumps({"settings": {}}))
    assert main(["design", "--from-search", str(bad), "--out", str(tmp_path)]) == 2
    assert "not a search result (no 'front')" in capsys.readouterr().err
    assert main(["design", "--from-search", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_stability_cli_certifies_the_paper_gains(tmp_path, capsys):
    assert main(["stability", "--gain-set", "paper", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("passed") == 4 and "CQLF (24)-(27), eps = 1, CLARABEL: found" in out
    assert (tmp_path / "circle_paper.png").stat().st_size > 10_000


def test_interpolation_cli_refuses_bad_levels(tmp_path, capsys):
    assert main(["interpolation", "--levels", "1", "--out", str(tmp_path)]) == 2
    assert "levels: 1 must be an integer >= 2" in capsys.readouterr().err


def test_compare_takes_the_chosen_gain_set():
    from orchestrator.cli.reference import _controllers

    red = gain_set("redesigned")
    c = _controllers("k_comf,adaptive-lqr", gains="redesigned")
    np.testing.assert_array_equal(c["k_comf"].controller.params.k_lqr, red["k_comf"])
    np.testing.assert_array_equal(c["adaptive-lqr"].controller.params.k_safe, red["k_safe"])
    p = _controllers("k_comf")["k_comf"].controller.params
    np.testing.assert_array_equal(p.k_lqr, gain_set("paper")["k_comf"])
