"""Reference simulator: integration accuracy, batch mode, code paths, calibrated roads."""

from __future__ import annotations

import numpy as np
import pytest

from controller_fmu.gains import PAPER_GAINS
from orchestrator.analysis.kpis import KPI_NAMES
from orchestrator.reference.simulator import DEFAULT_SUBSTEPS, SIGNALS, StateFeedback, simulate, simulate_batch
from plant_fmu import model
from plant_fmu.errors import InputError
from plant_fmu.parameters import ActuatorParameters, QuarterCarParameters
from plant_fmu.roads import bump_road, load_road


@pytest.fixture(scope="module")
def bump():
    return bump_road()


def test_time_is_integer_ticks(bump):
    t = simulate(bump).data["time"].to_numpy()
    assert np.array_equal(t, np.arange(3001) * 1e-3)  # n·h, never accumulated


def test_state_feedback_runs_equal_a_python_callback(bump):
    k = PAPER_GAINS["k_comf"]
    compiled = simulate(bump, StateFeedback(k)).data
    called = simulate(bump, lambda t, s: -float(k @ s.states)).data
    np.testing.assert_allclose(called[list(SIGNALS)], compiled[list(SIGNALS)], rtol=1e-9, atol=1e-12)


def test_compiled_simulator_runs_the_plain_model_functions(bump):
    """The numba clones compute what the plain functions (the FMUs' code) compute."""
    p, a = QuarterCarParameters().to_vector(), ActuatorParameters().to_vector()
    d = QuarterCarParameters().damper
    v, f = tuple(d.velocity), tuple(d.force)
    from plant_fmu.linear import actuator_zoh

    k = PAPER_GAINS["k_safe"]
    phi = actuator_zoh(ActuatorParameters(), 1e-3)
    ref = simulate(bump, StateFeedback(k), coupling="held").data
    x = (0.0,) * 6
    states = ["x_cw", "xd_c", "x_wg", "xd_w", "x_lm1", "x_lm2"]
    for n in range(800):  # over the bump (0.5 s to 0.725 s)
        assert x == pytest.approx(tuple(ref.loc[n, states]), rel=1e-12, abs=1e-15)
        u_v = model.demand_to_voltage(-float(k @ np.array(x[:4])), a)
        plant = model.rig_step(x, bump.xd_g[n], u_v, model.actuator_force(x[4], x[5], a), model.PLANT_ONLY,
                               p, a, v, f, 1e-3, DEFAULT_SUBSTEPS)
        x = plant[:4] + model.actuator_step(x[4], x[5], u_v, phi)


def test_batch_equals_one_by_one(bump):
    gains = np.array([np.zeros(4), PAPER_GAINS["k_comf"], PAPER_GAINS["k_safe"], PAPER_GAINS["k_susp"]])
    plants = [QuarterCarParameters(m_c=m) for m in (94.38, 80.0, 110.0, 94.38)]
    batch = simulate_batch(bump, gains, plants, road_scale=[1.0, 1.0, 0.8, 1.2], chunk=3)
    for i in range(4):
        one = simulate(bump.scaled([1.0, 1.0, 0.8, 1.2][i]), StateFeedback(gains[i]), plants[i]).kpis()
        for name in KPI_NAMES:
            assert batch.loc[i, name] == pytest.approx(one[name], rel=1e-12, abs=1e-12), name


def test_held_coupling_differs_from_continuous_by_a_small_coupling_error(bump):
    k = StateFeedback(PAPER_GAINS["k_comf"])
    cont = simulate(bump, k, coupling="continuous").kpis()
    held = simulate(bump, k, coupling="held").kpis()
    for name in ("xdd_c_comf_rms", "F_dyn_rms", "x_cw_std", "F_rms"):
        rel = abs(held[name] / cont[name] - 1)
        assert 0 < rel < 0.1, (name, rel)


def test_rk4_agrees_with_solve_ivp_on_the_bump(bump):
    k = StateFeedback(PAPER_GAINS["k_comf"])
    ref = simulate(bump, k, integrator="solve_ivp", rtol=1e-9).kpis()
    got = simulate(bump, k).kpis()
    for name in KPI_NAMES:
        assert got[name] == pytest.approx(ref[name], rel=1e-4), name


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["passive", "k_safe"])
def test_rk4_agrees_with_solve_ivp_on_every_kpi_of_p1(controller):
    road = load_road("P1")
    ctrl = None if controller == "passive" else StateFeedback(PAPER_GAINS[controller])
    ref = simulate(road, ctrl, integrator="solve_ivp", rtol=1e-9).kpis()
    got = simulate(road, ctrl).kpis()
    for name in KPI_NAMES:
        if ref[name] == 0.0:  # force and power of the passive rig
            assert got[name] == 0.0
        else:
            assert got[name] == pytest.approx(ref[name], rel=1e-4), name


def test_p1_and_p2_surrogates_meet_their_calibration_targets():
    assert simulate(load_road("P1")).kpis()["F_dyn_rms"] == pytest.approx(320.0, rel=0.01)
    assert simulate(load_road("P2")).kpis()["x_cw_std"] == pytest.approx(0.0025, rel=0.01)


def test_passive_rig_exceeds_the_wheel_load_bound_on_p1_plus_25_percent():
    f_stat = QuarterCarParameters().F_stat
    assert simulate(load_road("P1")).kpis()["F_dyn_rms"] < f_stat / 3
    assert simulate(load_road("P1+25%")).kpis()["F_dyn_rms"] > f_stat / 3


def test_calibration_finds_the_stored_value():
    from orchestrator.analysis.calibration import calibrate

    cal = calibrate("P2")
    assert cal.achieved == pytest.approx(0.0025, rel=1e-6)
    assert cal.gd_n0 == pytest.approx(cal.gd_n0_stored, rel=1e-5)


def test_bad_controller_output_and_setup_are_refused(bump):
    with pytest.raises(InputError, match=r"controller returned nan at t = 0.000 s"):
        simulate(bump, lambda t, s: float("nan"))
    with pytest.raises(InputError, match="need 4 gains per set"):
        simulate(bump, StateFeedback([1.0, 2.0, 3.0]))
    with pytest.raises(InputError, match="not finite"):
        simulate_batch(bump, np.array([[0.0, np.nan, 0.0, 0.0]]))
    with pytest.raises(InputError, match="coupling"):
        simulate(bump, coupling="jacobi")
    with pytest.raises(InputError, match="n_sub"):
        simulate(bump, n_sub=0)
    with pytest.raises(InputError, match="equal lengths"):
        simulate_batch(bump, np.zeros((3, 4)), road_scale=[1.0, 2.0])
    with pytest.raises(InputError, match="expected a StateFeedback, a callable or None, got int"):
        simulate(bump, 42)
    with pytest.raises(KeyError, match="unknown signal 'x_q'"):
        simulate(bump, lambda t, s: s["x_q"])


def test_batch_reports_progress(bump):
    seen = []
    simulate_batch(bump, np.zeros((5, 4)), chunk=2, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(2, 5), (4, 5), (5, 5)]
