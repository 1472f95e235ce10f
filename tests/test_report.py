"""The Section V report: runs through the co-simulation, table, paper findings, figures."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from orchestrator.analysis.kpis import F_STAT_DEFAULT, KPI_NAMES, result_kpis
from orchestrator.cli import main
from orchestrator.cosim.scenarios import run_scenario
from orchestrator.report.paper_figures import count_ink
from orchestrator.report.section5 import (
    CONTROLLERS,
    findings,
    kpi_frame,
    parse_names,
    run_all,
    scenario_for,
    write_report,
)
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(InputError, match=r"--roads: unknown 'P3'; known: bump, P1, P2, P1\+25%, all"):
        parse_names("bump,P3", ["bump", "P1", "P2", "P1+25%"], "--roads")
    with pytest.raises(InputError, match="known: passive, act-skyhook"):
        parse_names("fuzzy", list(CONTROLLERS), "--controllers")
    assert parse_names("all", ["a", "b"], "x") == ["a", "b"]
    assert parse_names("b, a,b", ["a", "b"], "x") == ["b", "a"]


def test_report_cli_refuses_an_unknown_controller(capsys):
    assert main(["report", "--controllers", "passive,fuzzy"]) == 2
    err = capsys.readouterr().err
    assert "unknown 'fuzzy'" in err and "adaptive/redesigned" in err
    assert main(["report", "--jobs", "0"]) == 2
    assert "--jobs: 0 must be at least 1" in capsys.readouterr().err


def _table(values: dict[tuple[str, str], dict[str, float]]) -> pd.DataFrame:
    """Synthetic runs: unspecified KPIs take harmless values within every bound."""
    base = {k: 1.0 for k in KPI_NAMES} | {"F_dyn_min": -100.0, "x_cw_min": -0.01, "x_cw_max_abs": 0.02,
                                          "x_cw_std": 0.005}
    results = [{"road": r, "controller": c, "kpis": base | v} for (r, c), v in values.items()]
    return kpi_frame(results)


def test_findings_say_agrees_or_differs_with_the_reason():
    runs = ("passive", "act-skyhook", "sa-skyhook", "sa-adaptive", "lqr")
    vals = {("P1", r): {"xdd_c_comf_rms": 1.0 - 0.1 * i, "F_dyn_rms": 300.0, "P_plus_rms": 10.0 + i}
            for i, r in enumerate(runs)}
    vals[("P1", "act-skyhook")] = {"xdd_c_comf_rms": 0.5, "F_dyn_rms": 400.0, "P_plus_rms": 50.0}
    f = {x.paper: x for x in findings(_table(vals)) if x.topic == "P1"}
    sky = f["Act.-Skyhook: best comfort of the benchmarks, but violates the ‖F_dyn‖_rms bound"]
    assert sky.agrees and "400.0 N" in sky.ours
    assert f["‖P⁺‖_rms: Act.-Skyhook 46.9 W (the most), LQR 17 W, adaptive 24.8 W"].agrees
    # the same with the skyhook keeping the bound: differs, and says why
    vals[("P1", "act-skyhook")]["F_dyn_rms"] = 350.0
    sky = next(x for x in findings(_table(vals)) if x.paper.startswith("Act.-Skyhook"))
    assert not sky.agrees and sky.reason == ("Act.-Skyhook keeps the ‖F_dyn‖_rms bound that the paper has it break "
                                             "(350.0 N ≤ 386.8 N)")


def test_the_stronger_reason_comes_first():
    # as on P1: SA-Skyhook 0.4 % more comfortable, and Act.-Skyhook within the F_dyn bound the paper has it break
    runs = ("passive", "act-skyhook", "sa-skyhook", "sa-adaptive", "lqr")
    vals = {("P1", r): {"xdd_c_comf_rms": c, "F_dyn_rms": 300.0}
            for r, c in zip(runs, (1.0, 0.800, 0.7968, 0.9, 0.95))}
    vals[("P1", "act-skyhook")]["F_dyn_rms"] = 380.0
    sky = next(x for x in findings(_table(vals)) if x.paper.startswith("Act.-Skyhook"))
    first, second = sky.reason.split("; ")
    assert first == "Act.-Skyhook keeps the ‖F_dyn‖_rms bound that the paper has it break (380.0 N ≤ 386.8 N)"
    assert second == "sa-skyhook is 0.4 % more comfortable than Act.-Skyhook (0.797 against 0.800 m/s²)"
    # a benchmark far more comfortable outweighs the bound
    vals[("P1", "sa-skyhook")]["xdd_c_comf_rms"] = 0.6
    sky = next(x for x in findings(_table(vals)) if x.paper.startswith("Act.-Skyhook"))
    assert sky.reason.startswith("sa-skyhook is 25.0 % more comfortable")


def test_the_report_says_only_what_is_true_of_the_checks():
    from orchestrator.report.section5 import agreement_sentence

    assert agreement_sentence(4, 4) == "All 4 checks agree with the paper's trends."
    assert agreement_sentence(3, 4) == "3 of 4 checks agree with the paper's trends; the one that differs says why."
    assert agreement_sentence(1, 4) == "1 of 4 checks agree with the paper's trends; the 3 that differ say why."
    assert "the others" not in agreement_sentence(4, 4)


def test_adaptive_finding_names_the_violated_bound():
    vals = {("P1+25%", "passive"): {"xdd_c_comf_rms": 1.0, "F_dyn_rms": 406.0},
            ("P1+25%", "adaptive/paper"): {"xdd_c_comf_rms": 0.6, "F_dyn_rms": 300.0},
            ("P1+25%", "adaptive/redesigned"): {"xdd_c_comf_rms": 0.9, "F_dyn_rms": 420.0}}
    f = [x for x in findings(_table(vals)) if x.paper.startswith("adaptive: comfort +31.41")]
    assert [x.agrees for x in f] == [True, False]
    assert "‖F_dyn‖_rms = 420" in f[1].reason and "Pareto front" in f[1].reason


def test_on_gaussian_roads_min_F_dyn_reads_no_more_lift_off_than_passive():
    from orchestrator.report.section5 import comparison_markdown

    lifted = {"F_dyn_min": -F_STAT_DEFAULT}
    vals = {("P1", "passive"): {**lifted, "xdd_c_comf_rms": 1.0, "lift_off_share": 0.004},
            ("P1", "adaptive/paper"): {**lifted, "xdd_c_comf_rms": 0.7, "lift_off_share": 0.003},
            ("P1", "adaptive/redesigned"): {**lifted, "xdd_c_comf_rms": 0.8, "lift_off_share": 0.006},
            ("bump", "passive"): {**lifted, "lift_off_share": 0.0},
            ("bump", "adaptive/paper"): {"lift_off_share": 0.0}}
    t = _table(vals)
    within = t[t.kpi == "F_dyn_min"].set_index(["road", "run"])["within"]
    assert within[("P1", "passive")] is True and within[("P1", "adaptive/paper")] is True
    assert within[("P1", "adaptive/redesigned")] is False
    assert within[("bump", "passive")] is False  # the bump keeps the strict bound
    f = [x for x in findings(t) if x.topic == "P1" and x.paper.startswith("adaptive: by far")]
    assert [x.agrees for x in f] == [True, False]
    assert "min F_dyn (lift-off 0.60 % of the time, passive 0.40 %)" in f[1].reason
    md = comparison_markdown(t, "P1")
    row = next(line for line in md.splitlines() if line.startswith("| lift-off [% of time]"))
    assert row == "| lift-off [% of time] | 0.40 | 0.30 | 0.60 ⚠ | ≤ passive |"
    # min F_dyn is −F_stat for all three: its row carries no ⚠ (the lift-off row does), and the legend says why
    row = next(line for line in md.splitlines() if line.startswith("| min F_dyn"))
    assert "⚠" not in row and "read as lift-off ≤ passive (row below)" in row
    assert "min F_dyn > −F_stat is read as no more lift-off than passive" in md
    bump = comparison_markdown(t, "bump")  # the strict bound: the ⚠ on the row itself
    assert "⚠" in next(line for line in bump.splitlines() if line.startswith("| min F_dyn"))


@pytest.mark.slow
def test_bump_report_equals_the_scenarios_run_one_by_one(tmp_path):
    ctrls = ["passive", "act-skyhook", "adaptive/redesigned"]
    results = run_all(["bump"], ctrls, jobs=2)
    files = write_report(results, tmp_path, wall_time=1.0)
    table = pd.read_csv(files["kpis"])
    for c in ctrls:
        sc = scenario_for("bump", c)
        want = result_kpis(run_scenario(sc).data, sc.system.step)
        got = table[table["run"] == c].set_index("kpi")["value"]
        for k in KPI_NAMES:
            assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12), (c, k)
    # the controller parameters did take effect: the adaptive run differs from passive
    assert table.query("run == 'adaptive/redesigned' and kpi == 'xdd_c_comf_rms'")["gain"].iloc[0] > 0.2
    for key in ("bump_figure", "spider_bump", "bode", "conflict", "pareto"):
        assert count_ink(files[key]) > 0.02, key
    text = files["report"].read_text(encoding="utf-8")
    assert "![spider bump](figures/spider_bump.png)" in text and "agrees" in text
    assert "checks agree with the paper's trends" in text and "![Pareto front](figures/pareto.png)" in text
    signals = pd.read_csv(files["bump_signals"])
    assert set(signals["run"]) == set(ctrls)
    assert {"time", "xdd_c", "F_dyn", "x_cw", "F", "q_fdyn", "q_susp"} <= set(signals.columns)
    # the table in the report is the CSV's numbers
    row = table.query("run == 'act-skyhook' and kpi == 'F_dyn_rms'").iloc[0]
    assert f"{row['value']:.4g}" in text
    assert np.isclose(F_STAT_DEFAULT / 3, 386.8, atol=0.05)


def test_own_findings_compare_broken_bounds_by_kpi_not_by_their_text():
    """On a Gaussian road min F_dyn is said with each run's own lift-off share; a bound the paper's
    controller breaks too is no reason against yours, whatever the numbers in the text."""
    from orchestrator.report.findings import own_findings

    def rows(run, lift, comf, f_min_kept):
        base = {"road": "P1", "run": run, "unit": "", "gain": 0.0}
        return [{**base, "kpi": "xdd_c_comf_rms", "symbol": "c", "value": comf, "bound": np.nan, "within": pd.NA,
                 "gain": 1 - comf},
                {**base, "kpi": "F_dyn_min", "symbol": "min F_dyn", "value": -5000.0, "bound": -3000.0,
                 "within": f_min_kept},
                {**base, "kpi": "lift_off_share", "symbol": "l", "value": lift, "bound": 0.001, "within": pd.NA}]

    t = pd.DataFrame(rows("passive", 0.001, 1.0, True) + rows("adaptive/paper", 0.004, 0.9, False)
                     + rows("mine", 0.005, 0.8, False))
    (f,) = own_findings(t, ["mine"])
    assert f.verdict == "beats it" and "violates min F_dyn (lift-off 0.50 %" in f.ours, f
    t.loc[(t["run"] == "adaptive/paper") & (t["kpi"] == "F_dyn_min"), "within"] = True  # now the paper's keeps it
    (f,) = own_findings(t, ["mine"])
    assert f.verdict == "does not beat it" and "which adaptive/paper keeps" in f.reason, f
