"""Model functions against closed forms and the SPEC's checks (plant_fmu)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_fmu import model
from plant_fmu.damper import DamperTable
from plant_fmu.errors import ParameterError
from plant_fmu.linear import natural_frequencies
from plant_fmu.parameters import ActuatorParameters, QuarterCarParameters


def test_natural_frequencies_of_table_one():
    f_c, f_w = natural_frequencies(QuarterCarParameters())
    assert round(f_c, 2) == 1.50  # Table I
    assert round(f_w, 2) == 12.69  # √(c_w/m_w)/2π, Table I rounds to 12.7
    assert f_c == pytest.approx(math.sqrt(8400 / 94.38) / (2 * math.pi), rel=1e-15)


def test_static_wheel_load():
    assert QuarterCarParameters().F_stat == pytest.approx(1160.5, abs=0.05)


def test_actuator_dc_gain_is_spec_value():
    # -k_F c A^-1 b = 100 · 839.4076 · 1.2131 / 320.4019 (the Padé stage has gain 1)
    assert ActuatorParameters().dc_gain == pytest.approx(100 * 839.4076 * 1.2131 / 320.4019, rel=1e-12)
    assert ActuatorParameters().dc_gain == pytest.approx(317.815, abs=5e-4)


def test_demand_to_voltage_saturates_at_force_limit():
    a = ActuatorParameters().to_vector()
    gain = ActuatorParameters().dc_gain
    assert model.demand_to_voltage(1000.0, a) == pytest.approx(1000.0 / gain)
    assert model.demand_to_voltage(9000.0, a) == pytest.approx(4000.0 / gain)
    assert model.demand_to_voltage(-9000.0, a) == pytest.approx(-4000.0 / gain)


def test_damper_table_reproduces_breakpoints_and_extrapolates_linearly():
    d = DamperTable()
    assert np.array_equal(d(d.velocity), d.force)
    # beyond the table: the slope of the last piece, (547.5 - 300) / 0.9
    assert d(2.0) == pytest.approx(547.5 + 0.5 * 247.5 / 0.9)
    assert d(-2.0) == pytest.approx(-720 - 0.5 * 270 / 0.9)
    # the scalar model function agrees with the vectorised table
    v = np.linspace(-2.5, 2.5, 1001)
    scalar = [model.damper_force(x, tuple(d.velocity), tuple(d.force)) for x in v]
    np.testing.assert_allclose(scalar, d(v), rtol=1e-14, atol=1e-12)


def test_damper_secant_lies_in_sector():
    d = DamperTable()
    v = np.concatenate([np.linspace(-1.5, -1e-6, 20001), np.linspace(1e-6, 1.5, 20001)])
    sec = d(v) / v
    assert sec.min() >= 365.0 * (1 - 1e-9)
    assert sec.max() <= 900.0 * (1 + 1e-9)  # F/v at |v| = 1e-6 carries rounding
    assert d.secant_range() == pytest.approx((365.0, 900.0), rel=1e-9)


@pytest.mark.parametrize(
    ("velocity", "force", "words"),
    [
        ([-1, 0, 0.5, 0.4], [-1, 0, 1, 2], "velocity: not strictly increasing"),
        ([-1, 0, 1], [-1, 0, -0.5], "force: not strictly increasing"),
        ([-1, 0, float("nan")], [-1, 0, 1], "not finite"),
        ([[-1, 0, 1]], [[-1, 0, 1]], "one-dimensional"),
        ([-1, 0, 1], [-1, 0], "equal length"),
        ([-1, 0, 1], [-1, 5, 10], "origin"),
        ([0.1, 0.2], [1, 2], "span"),
    ],
)
def test_invalid_damper_table_is_refused_with_the_problem_named(velocity, force, words):
    with pytest.raises(ParameterError, match=words):
        DamperTable(velocity, force)


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("m_c", -94.38, "m_c: -94.38 kg: must be > 0"),
        ("c_w", float("nan"), "c_w: nan is not finite"),
        ("d_w", -1.0, "d_w: -1.0 N s/m: must be >= 0"),
        ("m_w", "heavy", "m_w: 'heavy' is not a number"),
        ("tire_lift_off", "yes", "tire_lift_off"),
    ],
)
def test_invalid_plant_parameter_names_the_field(field, value, words):
    with pytest.raises(ParameterError, match=words):
        QuarterCarParameters(**{field: value})


def test_invalid_actuator_parameters_name_the_field():
    with pytest.raises(ParameterError, match="A_lm: must have shape"):
        ActuatorParameters(A_lm=np.eye(3))
    with pytest.raises(ParameterError, match="A_lm: must be Hurwitz"):
        ActuatorParameters(A_lm=[[1.0, 0.0], [0.0, -1.0]])
    with pytest.raises(ParameterError, match="force_limit"):
        ActuatorParameters(force_limit=float("inf"))


def test_zero_road_and_zero_force_stay_at_rest():
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import RoadSignal

    res = simulate(RoadSignal("flat", np.zeros(2001)))
    assert np.all(res.data.drop(columns="time").to_numpy() == 0.0)


@pytest.mark.parametrize("friction", [True, False])
def test_free_response_with_the_damper_dissipates_energy(friction):
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import RoadSignal

    p = QuarterCarParameters() if friction else QuarterCarParameters(
        friction_chassis_force=0.0, friction_relative_force=0.0)
    res = simulate(RoadSignal("flat", np.zeros(3001)), None, p, x0=[0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    d = res.data
    pv = p.to_vector()
    energy = np.array([model.mechanical_energy(*row, pv) for row in d[["x_cw", "xd_c", "x_wg", "xd_w"]].to_numpy()])
    assert energy[0] == pytest.approx(0.5 * 8400 * 0.02**2)
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])  # never gains energy
    if friction:
        # Coulomb friction (115 N on ẋ_c) holds the chassis within |x_cw| <= 115/8400 of rest
        assert energy[-1] < 0.5 * 8400 * (135 / 8400) ** 2 * 1.05
        assert abs(d["x_cw"].iloc[-1]) < 135 / 8400
    else:
        assert energy[-1] < 1e-3 * energy[0]  # the damper alone takes nearly all of it in 3 s


def test_tire_lift_off_limits_the_wheel_load_from_below():
    p_on, p_off = QuarterCarParameters().to_vector(), QuarterCarParameters(tire_lift_off=False).to_vector()
    x_wg = 0.02  # wheel 2 cm above the road: spring pulls with -3044 N
    assert model.tire_force(x_wg, 0.0, 0.0, p_off) == pytest.approx(-152186 * 0.02)
    assert model.tire_force(x_wg, 0.0, 0.0, p_on) == pytest.approx(-QuarterCarParameters().F_stat)


def test_forces_act_with_the_signs_of_spec():
    p = QuarterCarParameters().to_vector()
    d = DamperTable()
    v, f = tuple(d.velocity), tuple(d.force)
    # actuator force alone: +F on the chassis, -F on the wheel
    xdd_c, xdd_w = model.plant_accelerations(0, 0, 0, 0, 0, 100.0, p, v, f)
    assert xdd_c == pytest.approx(100 / 94.38)
    assert xdd_w == pytest.approx(-100 / 23.92)
    # compression v_d = ẋ_w > 0 pushes the chassis up by F_d(v_d) (friction on ẋ_c - ẋ_w opposes)
    xdd_c, _ = model.plant_accelerations(0, 0, 0, 0.1, 0.1, 0.0, p, v, f)
    assert xdd_c == pytest.approx((75.0 + 20 * math.tanh(125 * 0.1)) / 94.38)


def test_saturating_tanh_is_exact():
    z = np.concatenate([np.linspace(-40, 40, 8001), [19.99, 20.0, 20.01, -20.01]])
    assert all(model.saturating_tanh(x) == math.tanh(x) for x in z)


def test_exact_actuator_step_matches_scipy_and_fine_rk4():
    from scipy.linalg import expm as scipy_expm

    from plant_fmu.linear import actuator_zoh, expm

    act = ActuatorParameters()
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = act.A_lm, act.b_lm
    np.testing.assert_allclose(expm(aug * 1e-3), scipy_expm(aug * 1e-3), rtol=1e-14, atol=1e-16)
    phi = actuator_zoh(act, 1e-3)
    a = act.to_vector()
    p = QuarterCarParameters().to_vector()
    d = DamperTable()
    z = model.actuator_step(0.002, 0.001, 1.5, phi)
    fine = model.rig_step((0, 0, 0, 0, 0.002, 0.001), 0.0, 1.5, 0.0, model.COUPLED, p, a,
                          tuple(d.velocity), tuple(d.force), 1e-3, 200)
    assert z == pytest.approx(fine[4:], rel=1e-12)
    # a held voltage drives the force to the static gain: F = 317.815 N/V · u_v
    z = (0.0, 0.0)
    for _ in range(200):
        z = model.actuator_step(*z, 1.0, phi)
    assert model.actuator_force(*z, a) == pytest.approx(act.dc_gain, rel=1e-9)


def test_plant_only_mode_keeps_the_actuator_states():
    p, a = QuarterCarParameters().to_vector(), ActuatorParameters().to_vector()
    d = DamperTable()
    x = (0.01, 0.2, -0.001, -0.3, 0.002, 0.001)
    s = model.rig_step(x, 0.05, 1.5, 120.0, model.PLANT_ONLY, p, a, tuple(d.velocity), tuple(d.force), 1e-3, 3)
    assert s[4:] == x[4:] and s[:4] != x[:4]
