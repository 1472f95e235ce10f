"""The nonlinear model reduced to the linear case against python-control's simulation of (3)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controller_fmu.gains import PAPER_GAINS
from orchestrator.reference.simulator import STEP, simulate
from plant_fmu.damper import DamperTable
from plant_fmu.linear import linear_matrices
from plant_fmu.parameters import ActuatorParameters, QuarterCarParameters
from plant_fmu.roads import bump_road

D_C = 850.0  # N s/m, mean slope of the SPEC table at the origin


def _linear_plant(**extra) -> QuarterCarParameters:
    return QuarterCarParameters(damper=DamperTable.linear(D_C, v_max=10.0), friction_chassis_force=0.0,
                                friction_relative_force=0.0, tire_lift_off=False, **extra)


def _rig_system(plant: QuarterCarParameters, act: ActuatorParameters) -> control.StateSpace:
    """Linear six-state rig (3) + (10)–(11), inputs [u_v, ẋ_g], states (12)."""
    A, B, _, _ = (np.asarray(m) for m in linear_matrices(plant, D_C))
    A6 = np.zeros((6, 6))
    A6[:4, :4] = A
    A6[:4, 4:] = np.outer(B[:, 0], act.force_per_current * np.asarray(act.c_lm))
    A6[4:, 4:] = act.A_lm
    B6 = np.zeros((6, 2))
    B6[4:, 0] = act.b_lm
    B6[:4, 1] = B[:, 1]
    return control.ss(A6, B6, np.eye(6), np.zeros((6, 2)))


def test_matches_python_control_simulation_of_the_linear_model():
    plant, act = _linear_plant(), ActuatorParameters()
    road = bump_road()
    n = len(road.x_g)
    t = np.arange(n) * STEP
    # open-loop force demand: a 3 Hz sine of 300 N from t = 1 s
    f_des = np.where(t >= 1.0, 300.0 * np.sin(2 * np.pi * 3.0 * (t - 1.0)), 0.0)

    res = simulate(road, lambda t_, s: f_des[s.tick], plant, act)
    u_v = res.data["u_v"].to_numpy()
    np.testing.assert_allclose(u_v, f_des / act.dc_gain, rtol=1e-15)

    # zero-order hold of both inputs over each 1 ms step is exact in discrete time
    sysd = control.c2d(_rig_system(plant, act), STEP, method="zoh")
    ref = control.forced_response(sysd, T=t, U=np.vstack([u_v, road.xd_g])).states
    names = ["x_cw", "xd_c", "x_wg", "xd_w", "x_lm1", "x_lm2"]
    for i, name in enumerate(names):
        ours = res.data[name].to_numpy()
        err = np.max(np.abs(ours - ref[i])) / np.max(np.abs(ref[i]))
        assert err < 1e-6, f"{name}: relative error {err:.2e}"


def test_outputs_match_the_output_equation_of_the_linear_model():
    from plant_fmu import model

    plant = _linear_plant()
    _, _, C, D = (np.asarray(m) for m in linear_matrices(plant, D_C))
    rng = np.random.default_rng(0)
    d = plant.damper
    for _ in range(20):
        x = rng.normal(size=4) * [0.01, 0.3, 0.002, 0.5]
        u = rng.normal(size=2) * [500.0, 0.3]
        out = model.plant_outputs(*x, 0.0, u[1], u[0], plant.to_vector(), tuple(d.velocity), tuple(d.force))
        expect = C @ x + D @ u  # [ẍ_c, F_dyn, x_cw]
        np.testing.assert_allclose([out[0], out[3], out[2]], expect, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gain", [None, "k_comf", "k_safe"])
def test_invariant_point_at_wheel_frequency(gain):
    """With d_w = 0, at √(c_w/m_w) the chassis acceleration per road displacement is c_w/m_c."""
    plant = QuarterCarParameters(d_w=0.0)
    A, B, C, D = (np.asarray(m) for m in linear_matrices(plant, D_C))
    if gain is not None:
        k = np.asarray(PAPER_GAINS[gain])[None, :]
        A, C = A - B[:, [0]] @ k, C - D[:, [0]] @ k
    sys = control.ss(A, B[:, [1]], C[[0], :], D[[0], [1]].reshape(1, 1))  # ẋ_g → ẍ_c
    w = np.sqrt(plant.c_w / plant.m_w)
    g = abs(complex(sys(1j * w)) * 1j * w)  # x_g → ẍ_c = s · (ẋ_g → ẍ_c)
    assert w / (2 * np.pi) == pytest.approx(12.69, abs=0.005)
    assert g == pytest.approx(plant.c_w / plant.m_c, rel=1e-9)
    assert g == pytest.approx(1612.5, abs=0.05)
