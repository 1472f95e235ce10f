"""Adaptation logic and control laws (controller_fmu) against hand-computed cases and the paper."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller_fmu.adaptation import (
    BRANCH_REST,
    BranchParameters,
    branch_step,
    deflection_branch,
    scaling,
    wheel_load_branch,
)
from controller_fmu.controller import ControllerParameters, SuspensionController
from controller_fmu.gains import PAPER_GAINS
from orchestrator.reference.controllers import IdealEstimatorController
from plant_fmu.damper import DamperTable
from plant_fmu.errors import InputError, ParameterError
from plant_fmu.linear import linear_matrices
from plant_fmu.parameters import QuarterCarParameters

H = 1e-3
F_STAT = QuarterCarParameters().F_stat


def test_time_constants_follow_the_plant():
    w, d = wheel_load_branch(), deflection_branch()
    assert w.tau_fast == pytest.approx(0.5 * math.sqrt(23.92 / (8400 + 152186)))  # ≈ 6.1 ms
    assert w.tau_fast == pytest.approx(6.1e-3, abs=0.05e-3)
    assert w.tau_slow == pytest.approx(53e-3, abs=0.5e-3)
    assert d.tau_fast == pytest.approx(4.1e-3, abs=0.05e-3)
    assert d.tau_slow == pytest.approx(106e-3, abs=0.5e-3)
    assert (w.dead_zone, w.gain_slow, d.dead_zone, d.gain_slow) == (0.8, 1.0, 0.6, 1.5)


def test_scaling_function():
    assert scaling(0.8, 0.8) == 0.0 and scaling(-0.5, 0.8) == 0.0
    assert scaling(0.9, 0.8) == pytest.approx(1 - 0.5**4)  # s = 0.5
    assert scaling(-0.9, 0.8) == pytest.approx(1 - 0.5**4)  # |r|
    assert scaling(1.0, 0.8) == 1.0 and scaling(3.0, 0.8) == 1.0


def _run(branch: BranchParameters, signal: np.ndarray):
    d = branch.discretised(H)
    state, out = BRANCH_REST, []
    for x in signal:
        state, q, e_s = branch_step(state, x, d)
        out.append((*state, q, e_s))
    return np.array(out)  # columns q_f, σ², q_s, q, e_s


def test_below_the_dead_zones_q_stays_zero():
    n = 5000
    for branch, level in ((wheel_load_branch(), 0.3 * F_STAT), (deflection_branch(), 0.3 * 0.05)):
        # |r| = 0.3: inside the fast dead zone, and rms 0.3 < 1/3 keeps the slow integrator at 0
        signal = level * np.where(np.arange(n) % 400 < 200, 1.0, -1.0)
        out = _run(branch, signal)
        assert np.all(out[:, 3] == 0.0)
        assert out[-1, 4] == pytest.approx(0.3 - 1 / 3, rel=1e-9)  # e_s < 0


def test_constant_wheel_load_drives_q_f_to_w_with_the_time_constant():
    branch = wheel_load_branch()
    out = _run(branch, np.full(200, 0.9 * F_STAT))
    target = 1 - 0.5**4  # w(0.9) with Γ = 0.8
    n = np.arange(1, 201)
    np.testing.assert_allclose(out[:, 0], target * (1 - np.exp(-n * H / branch.tau_fast)), rtol=1e-12)
    k = int(round(branch.tau_fast / H))  # after one time constant: 63 %
    assert out[k - 1, 0] == pytest.approx(target * (1 - math.exp(-1)), rel=0.1)


def test_slow_integrator_rises_with_slope_stops_at_one_and_leaves_without_windup():
    b = BranchParameters(scale=1.0, dead_zone=0.99, tau_fast=1e-3, tau_slow=1e-6, gain_slow=1.0)
    # with τ_s → 0 the variance follows r² at once: e_s = |r| - 1/3 exactly
    high, low = np.full(4000, 2.0 / 3.0), np.full(500, 0.0)  # 1 is reached after 3 s
    out = _run(b, np.concatenate([high, low]))
    q_s, e_s = out[:, 2], out[:, 4]
    assert e_s[10] == pytest.approx(1 / 3, rel=1e-9)
    assert np.diff(q_s[:1000]) == pytest.approx(H * 1.0 * (1 / 3), rel=1e-9)  # slope g_s e_s
    assert np.all(q_s[3001:4000] == 1.0) and np.max(q_s) == 1.0  # held at the limit
    assert q_s[4000] == pytest.approx(1.0 - H / 3, rel=1e-9)  # leaves at once: no wind-up
    assert out[-1, 2] == pytest.approx(1.0 - 500 * H / 3, rel=1e-9)


@pytest.mark.parametrize(("q_fdyn", "q_susp", "gain"), [(0, 0, "k_comf"), (1, 0, "k_safe"), (1, 1, "k_susp"),
                                                        (0, 1, "k_susp")])
def test_adaptive_law_at_the_corners_is_the_lqr_exactly(q_fdyn, q_susp, gain):
    c = SuspensionController(ControllerParameters(law="adaptive-lqr"))
    x = (0.012, -0.3, 0.002, 0.5)
    k = PAPER_GAINS[gain]
    expect = -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3])
    assert c._law_force(x, 0.0, float(q_fdyn), float(q_susp)) == expect


def test_adaptive_law_interpolates_bilinearly():
    c = SuspensionController(ControllerParameters(law="adaptive-lqr"))
    x = np.array([0.012, -0.3, 0.002, 0.5])
    kc, ks, kd = (np.asarray(PAPER_GAINS[n]) for n in ("k_comf", "k_safe", "k_susp"))
    k = 0.7 * (0.6 * kc + 0.4 * ks) + 0.3 * kd
    assert c._law_force(tuple(x), 0.0, 0.4, 0.3) == pytest.approx(-float(k @ x), rel=1e-12)


@pytest.mark.parametrize("gain", ["k_comf", "k_safe", "k_susp"])
@pytest.mark.parametrize("d_c", [365.0, 900.0])
def test_closed_loops_on_the_linear_model_are_asymptotically_stable(gain, d_c):
    A, B, _, _ = (np.asarray(m) for m in linear_matrices(QuarterCarParameters(), d_c))
    eig = np.linalg.eigvals(A - np.outer(B[:, 0], PAPER_GAINS[gain]))
    assert eig.real.max() < 0


def test_damper_secant_sector_matches_the_stability_vertices():
    assert DamperTable().secant_range() == pytest.approx((365.0, 900.0))


def test_skyhook_laws():
    p = ControllerParameters(law="skyhook")
    damper = p.plant.damper
    x = (0.0, 0.2, 0.0, -0.1)  # chassis up, wheel down: v_rel = 0.3, v_d = -0.3
    f_total = -500 * 0.3 - 2000 * 0.2
    c = SuspensionController(p)
    assert c._law_force(x, -0.3, 0.0, 0.0) == pytest.approx(f_total - float(damper(-0.3)))
    # semi-active: F̃_d · v_rel = (-550)(0.3) < 0 is dissipative, kept
    sa = SuspensionController(p.replace(law="sa-skyhook"))
    assert sa._law_force(x, -0.3, 0, 0) == pytest.approx(f_total - float(damper(-0.3)))
    # chassis up, wheel faster up (v_rel < 0) while skyhook pushes down: active, clipped to 0
    x2 = (0.0, 0.2, 0.0, 0.5)  # v_rel = -0.3: F̃_d = 150 - 400 = -250, F̃_d v_rel > 0
    assert sa._law_force(x2, 0.3, 0, 0) == pytest.approx(-float(damper(0.3)))
    # adaptive semi-active at q = 1: only the passive setting d_cp remains
    ad = SuspensionController(p.replace(law="sa-adaptive"))
    assert ad._law_force(x, -0.3, 1.0, 0.2) == pytest.approx(-500 * 0.3 - float(damper(-0.3)))


def test_demand_is_saturated_and_converted_to_voltage():
    c = SuspensionController(ControllerParameters(law="lqr", k_lqr=[-1e6, 0, 0, 0]))
    out = c.step((0.01, 0.0, 0.0, 0.0), 0.0, 0.0, 0.01)
    assert out.F_des == 4000.0
    assert out.u_v == pytest.approx(4000.0 / 317.815, rel=1e-5)


def test_friction_compensation_adds_the_estimated_friction():
    base = ControllerParameters(law="lqr", k_lqr=[0, 0, 0, 0])
    c = SuspensionController(base.replace(friction_compensation=True))
    out = c.step((0.0, 0.01, 0.0, -0.01), 0.0, -0.02, 0.0)
    assert out.F_des == pytest.approx(115 * math.tanh(125 * 0.01) + 20 * math.tanh(125 * 0.02))


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"law": "fuzzy"}, "law: 'fuzzy' is not one of passive"),
        ({"k_comf": [1.0, 2.0, 3.0]}, "k_comf: needs 4 gains"),
        ({"k_safe": [1.0, float("nan"), 3.0, 4.0]}, "k_safe: .* not finite"),
        ({"d_sky": -1.0}, "d_sky"),
    ],
)
def test_bad_controller_parameters_are_named(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        ControllerParameters(**kwargs)


def test_nan_estimate_at_run_time_is_refused():
    c = SuspensionController()
    with pytest.raises(InputError, match="F_dyn_hat is not finite"):
        c.step((0.0, 0.0, 0.0, 0.0), float("nan"), 0.0, 0.0)


# --- closed loop with true states (ideal estimator) -----------------------------------

def _run_law(road_name: str, law: str = "adaptive-lqr", **kw):
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import load_road

    ctrl = IdealEstimatorController(ControllerParameters(law=law, **kw), keep_history=True)
    return simulate(load_road(road_name), ctrl).kpis(), ctrl.history


def test_adaptive_controller_on_the_bump_improves_comfort_within_the_bounds():
    passive, _ = _run_law("bump", "passive")
    adaptive, hist = _run_law("bump")
    assert adaptive["xdd_c_comf_rms"] < 0.75 * passive["xdd_c_comf_rms"]  # measured: 39 % better
    assert adaptive["F_dyn_min"] > -F_STAT
    assert adaptive["x_cw_max_abs"] < 0.05
    assert max(h.q_susp for h in hist) > 0.5  # the deflection scheduling reacted to the bump


@pytest.mark.slow
def test_on_p1_plus_25_percent_the_scheduling_works():
    passive, _ = _run_law("P1+25%", "passive")
    comf, _ = _run_law("P1+25%", "lqr", k_lqr=PAPER_GAINS["k_comf"])
    adaptive, hist = _run_law("P1+25%")
    q_fdyn = np.array([h.q_fdyn for h in hist])
    assert q_fdyn.max() > 0.9 and np.mean(q_fdyn > 0) > 0.01  # q_fdyn rises
    assert adaptive["F_dyn_rms"] < passive["F_dyn_rms"]
    assert adaptive["F_dyn_rms"] < comf["F_dyn_rms"]
    assert adaptive["F_dyn_rms"] <= F_STAT / 3  # measured 381.1 N against the 386.8 N bound


def test_the_branch_states_handed_to_a_new_controller_go_on_bit_for_bit():
    params = ControllerParameters.from_gain_set("redesigned")
    rng = np.random.default_rng(9)
    inputs = rng.normal(0.0, (0.01, 0.1, 0.002, 0.3, 300.0, 0.2, 0.01), size=(300, 7))
    ctrl = SuspensionController(params)
    for row in inputs[:150]:
        ctrl.step_values(*row)
    assert ctrl.state != (BRANCH_REST, BRANCH_REST)
    fresh = SuspensionController(params)
    fresh.state = ctrl.state
    assert [fresh.step_values(*row) for row in inputs[150:]] == [ctrl.step_values(*row) for row in inputs[150:]]
    with pytest.raises(InputError, match="controller state"):
        fresh.state = ((0.0, 0.0, 0.0),)
    with pytest.raises(InputError, match="controller state"):
        fresh.state = ((0.0, 0.0), (0.0, 0.0, 0.0))
    assert fresh.state == ctrl.state  # a refused state changes nothing
