"""Estimator: convergence, accuracy against simulated truth, baseline, bad input, FMU."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controller_fmu.estimator import EstimatorParameters, KalmanTuning, SuspensionEstimator, design_filter
from plant_fmu.damper import DamperTable
from plant_fmu.errors import InputError, ParameterError
from plant_fmu.parameters import QuarterCarParameters


def test_estimate_converges_from_a_wrong_initial_state_on_the_linear_noise_free_plant():
    from orchestrator.analysis.estimation import damper_slopes, observer_time_constant
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import RoadSignal

    plant = QuarterCarParameters(damper=DamperTable.linear(850.0), friction_chassis_force=0.0,
                                 friction_relative_force=0.0, tire_lift_off=False)
    truth = simulate(RoadSignal("flat", np.zeros(20001)), None, plant, x0=[0.02, 0, 0, 0, 0, 0]).data
    est = SuspensionEstimator(EstimatorParameters(plant=plant), x0=(-0.01, 0.2, 0.002, -0.3))
    taus = [observer_time_constant(f, 1e-3, damper_slopes(QuarterCarParameters())) for f in est._filters]
    assert max(taus) <= 2.0 * 1.01  # the tuning bounds the slowest error mode over the damper's slopes
    xs = np.array([est.step(truth.xdd_c[n], truth.xdd_w[n], truth.x_cw[n], truth.i_act[n]).x
                   for n in range(len(truth))])
    tr = truth[["x_cw", "xd_c", "x_wg", "xd_w"]].to_numpy()
    err = np.abs(xs - tr) / np.abs(tr).max(axis=0)
    assert err[0].max() > 0.5  # it starts wrong
    assert err[15000:].max() < 0.01  # within 1 % of each state's peak after 15 s (7.5 slowest time constants)


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan")])
def test_covariances_that_are_not_positive_definite_are_refused(bad):
    with pytest.raises(ParameterError, match="positive definite"):
        KalmanTuning(1e-4, (1e-9, bad, 1e-9, 1e-4), (1e-2, 1e-1, 1e-8))


def test_nan_measurement_is_refused_by_name():
    est = SuspensionEstimator()
    with pytest.raises(InputError, match="measurement xdd_w is not finite"):
        est.step(0.0, float("nan"), 0.0, 0.0)


@pytest.mark.parametrize("kind", ["two-filter", "single"])
def test_the_state_handed_to_a_new_estimator_goes_on_bit_for_bit(kind):
    params = EstimatorParameters(kind=kind)
    rng = np.random.default_rng(5)
    samples = rng.normal(0.0, (1.0, 10.0, 0.01, 0.5), size=(200, 4))
    est = SuspensionEstimator(params)
    for row in samples[:100]:
        est.step_values(*row)
    fresh = SuspensionEstimator(params)
    assert fresh.state != est.state
    fresh.state = est.state
    assert len(fresh.state) == (2 if kind == "two-filter" else 1)
    assert [fresh.step_values(*row) for row in samples[100:]] == [est.step_values(*row) for row in samples[100:]]


@pytest.mark.parametrize("bad", [(((0.0,) * 4, (0.0, 0.0)),),  # one pair for two filters
                                 (((0.0,) * 3, (0.0, 0.0)), ((0.0,) * 4, (0.0, 0.0))),  # x_hat of 3
                                 (((0.0,) * 4, "ab"), ((0.0,) * 4, (0.0, 0.0))),  # not numbers
                                 None])
def test_a_state_that_does_not_fit_the_estimator_is_refused_and_changes_nothing(bad):
    est = SuspensionEstimator()
    est.step_values(0.1, 1.0, 0.001, 0.2)
    before = est.state
    with pytest.raises(InputError, match="estimator state"):
        est.state = bad
    assert est.state == before


def test_filter_gain_is_the_steady_state_kalman_gain():
    from scipy.linalg import solve_discrete_are

    from plant_fmu.linear import expm, linear_matrices

    plant = QuarterCarParameters()
    t = EstimatorParameters().chassis
    f = design_filter(plant, t, 1e-3)
    phi, C = np.array(f.phi).reshape(4, 4), np.array(f.C).reshape(3, 4)
    A, B, _, _ = (np.asarray(m) for m in linear_matrices(plant, 0.0))
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4], aug[:4, 5] = A * 1e-3, B[:, 0] * 1e-3, B[:, 1] * 1e-3
    gw = np.asarray(expm(aug))[:4, 5]
    Q = t.road_velocity * np.outer(gw, gw) + np.diag(t.states)
    R = np.diag(t.measurements)
    P = solve_discrete_are(phi.T, C.T, Q, R)
    K = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    np.testing.assert_allclose(np.array(f.K).reshape(4, 3), K, rtol=1e-6, atol=1e-12)


def _validation():
    from orchestrator.design.estimator_tuning import TUNING_FILE

    return json.loads(TUNING_FILE.read_text())["validation"]


def test_tuned_estimator_meets_the_targets_on_p1():
    """Stored by `suspension tune-estimator`; recomputed here from the stored covariances."""
    from orchestrator.analysis.estimation import evaluate, make_data
    from plant_fmu.roads import load_road

    got = evaluate(EstimatorParameters(), make_data(load_road("P1"), seed=6))
    assert got == pytest.approx(_validation()["P1"]["two-filter"], rel=1e-6)  # the stored numbers are real
    assert got["F_dyn"] <= 0.10 and got["xd_c"] <= 0.10 and got["x_cw"] <= 0.05


def test_two_filter_estimator_beats_the_single_filter_on_f_dyn_and_chassis_velocity():
    for road, v in _validation().items():
        assert v["two-filter"]["F_dyn"] < v["single"]["F_dyn"], road
        assert v["two-filter"]["xd_c"] < v["single"]["xd_c"], road


# --- in the loop ------------------------------------------------------------------------

def _closed_loop(road_name: str, estimated: bool):
    from controller_fmu.controller import ControllerParameters
    from orchestrator.reference.controllers import EstimatedController, IdealEstimatorController, SensorNoise
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import load_road

    params = ControllerParameters(law="adaptive-lqr")
    ctrl = (EstimatedController(params, EstimatorParameters(), noise=SensorNoise()) if estimated
            else IdealEstimatorController(params))
    return simulate(load_road(road_name), ctrl).kpis()


@pytest.mark.parametrize("road", ["bump", pytest.param("P1+25%", marks=pytest.mark.slow)])
def test_adaptive_control_with_the_estimator_keeps_the_bounds_of_the_ideal_run(road):
    from orchestrator.analysis.kpis import bounds
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import load_road

    p = simulate(load_road(road)).kpis()
    ideal, est = _closed_loop(road, False), _closed_loop(road, True)
    def within(v: float, rel: str, limit: float) -> bool:
        return v <= limit if rel == "<=" else v > limit

    for kpi, (rel, limit) in bounds().items():
        if within(ideal[kpi], rel, limit):
            assert within(est[kpi], rel, limit), f"{kpi}: ideal {ideal[kpi]:.4g} keeps the bound, estimated not"
    g_ideal = 1 - ideal["xdd_c_comf_rms"] / p["xdd_c_comf_rms"]
    g_est = 1 - est["xdd_c_comf_rms"] / p["xdd_c_comf_rms"]
    assert abs(g_est - g_ideal) < 0.05, (g_ideal, g_est)  # within a few points


@pytest.mark.fmu
def test_estimator_fmu_cosimulation_equals_the_reference():
    from orchestrator.analysis.kpis import KPI_NAMES, result_kpis
    from orchestrator.cosim.scenarios import load_scenario, run_scenario
    from orchestrator.reference.setup import reference_run

    sc = load_scenario("est-bump")
    got = result_kpis(run_scenario(sc).data, 1e-3)
    want = reference_run(sc).kpis()
    for k in KPI_NAMES:
        assert got[k] == pytest.approx(want[k], rel=1e-9), k


@pytest.mark.fmu
def test_estimator_slave_discards_nan_measurements_and_bad_covariances():
    from controller_fmu.slaves.suspension_estimator import SuspensionEstimator as Slave

    s = Slave(instance_name="est")
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    s.x_cw_meas = float("inf")
    assert s.do_step(0.0, 1e-3) is False
    assert "input x_cw_meas = inf is not finite" in " ".join(m.msg for m in s.log_queue)
    bad = Slave(instance_name="est2")
    bad.wheel_r_xdd_w = -1.0
    bad.enter_initialization_mode()
    bad.exit_initialization_mode()
    assert "wheel_r_xdd_w = -1.0 m2/s4: must be > 0" in " ".join(m.msg for m in bad.log_queue)
    assert bad.do_step(0.0, 1e-3) is False
