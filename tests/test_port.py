"""The port (fmu_glue/port.py): the per-step FMI calls on their fast path answer
exactly as the guarded Python methods would, and hand every other case to them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import started_slave

from controller_fmu.slaves.adaptive_suspension_controller import AdaptiveSuspensionController
from controller_fmu.slaves.suspension_estimator import SuspensionEstimator
from plant_fmu.slaves.linear_motor_actuator import LinearMotorActuator
from plant_fmu.slaves.quarter_car_plant import QuarterCarPlant
from plant_fmu.slaves.road_profile import RoadProfile

pytestmark = pytest.mark.fmu

H = 1e-3


_slave = started_slave


def _vr(slave, name: str) -> int:
    return next(vr for vr, var in slave._by_vr.items() if var.name == name)


def _real(slave, causality: str) -> list[int]:
    return [vr for vr, var in sorted(slave._by_vr.items()) if var.causality == causality and var.kind == "real"]


CASES = [  # slave, parameters, inputs as functions of the step n
    (RoadProfile, {"profile": "bump"}, {}),
    (QuarterCarPlant, {"sensor_noise": True},
     {"x_g": lambda n: 0.01 * math.sin(0.02 * n), "xd_g": lambda n: 0.2 * math.cos(0.02 * n),
      "F": lambda n: 80.0 * math.sin(0.05 * n)}),
    (LinearMotorActuator, {"sensor_noise": True}, {"u_v": lambda n: 0.5 * math.sin(0.03 * n)}),
    (SuspensionEstimator, {},
     {"xdd_c_meas": lambda n: math.sin(0.02 * n), "xdd_w_meas": lambda n: 5 * math.cos(0.03 * n),
      "x_cw_meas": lambda n: 0.01 * math.sin(0.01 * n), "i_act_meas": lambda n: 0.3 * math.sin(0.04 * n)}),
    (AdaptiveSuspensionController, {},
     {"x_cw_hat": lambda n: 0.01 * math.sin(0.01 * n), "xd_c_hat": lambda n: 0.1 * math.cos(0.02 * n),
      "x_wg_hat": lambda n: 1e-3 * math.sin(0.03 * n), "xd_w_hat": lambda n: 0.3 * math.cos(0.05 * n),
      "F_dyn_hat": lambda n: 900 * math.sin(0.01 * n), "v_d_hat": lambda n: 0.2 * math.sin(0.05 * n),
      "x_cw_meas": lambda n: 0.012 * math.sin(0.01 * n)}),
]


def _drive(cls, params, inputs, steps: int, guarded: bool, state_at: int | None = None):
    s = _slave(cls, **params)
    in_vr = [_vr(s, n) for n in inputs]
    out_vr = _real(s, "output")
    rows, saved = [], None
    for n in range(steps):
        if inputs:
            s.set_real(in_vr, [f(n) for f in inputs.values()])
        if guarded:
            s._port.fast = False  # every step the guarded way
        assert s.do_step(n * H, H) is True, [m.msg for m in s.log_queue]
        rows.append(s.get_real(out_vr))
        if state_at == n:
            saved = s._fmu_state_to_bytes(s._get_fmu_state())
    return s, np.array(rows), saved


@pytest.mark.parametrize("cls,params,inputs", CASES, ids=[c[0].__name__ for c in CASES])
def test_the_fast_path_gives_the_guarded_paths_results_bit_for_bit(cls, params, inputs):
    fast, a, state_a = _drive(cls, params, inputs, 600, guarded=False, state_at=400)
    slow, b, state_b = _drive(cls, params, inputs, 600, guarded=True, state_at=400)
    assert fast._port.fast  # the fast path was taken
    assert np.array_equal(a, b)
    assert state_a == state_b  # the internal state the FMU state saves is the same too
    # restoring the state saved at step 400 replays steps 401.. exactly, through the fast path
    fast._set_fmu_state(fast._fmu_state_from_bytes(state_a))
    out_vr, in_vr = _real(fast, "output"), [_vr(fast, n) for n in inputs]
    for n in range(401, 600):
        if inputs:
            fast.set_real(in_vr, [f(n) for f in inputs.values()])
        assert fast.do_step(n * H, H)
        assert fast.get_real(out_vr) == a[n].tolist()


def _stepping_plant():
    s = _slave(QuarterCarPlant)
    s.set_real([_vr(s, "xd_g")], [0.1])
    for n in range(3):
        assert s.do_step(n * H, H)
    assert s._port.fast
    return s


def _messages(slave) -> str:
    return " | ".join(m.msg for m in slave.log_queue)


@pytest.mark.parametrize("value,said", [(math.nan, "input F = nan is not finite"),
                                        (math.inf, "input F = inf is not finite"),
                                        (2e7, "input F = 20000000.0 is beyond the plausible |value| <= 1e+07")])
def test_a_bad_input_on_the_fast_path_is_refused_as_before(value, said):
    s = _stepping_plant()
    s.set_real([_vr(s, "F")], [value])
    assert s.do_step(3 * H, H) is False
    assert said in _messages(s)
    s.set_real([_vr(s, "F")], [0.0])
    assert s.do_step(3 * H, H) is True  # usable again, and fast again
    assert s._port.fast


def test_a_changed_step_on_the_fast_path_is_refused():
    s = _stepping_plant()
    assert s.do_step(3 * H, 2 * H) is False
    assert "communication step changed from 0.001 s to 0.002 s" in _messages(s)
    assert s.do_step(3 * H, H * (1 + 1e-12))  # within the tolerance


def test_setting_an_output_or_an_unknown_reference_goes_the_guarded_way():
    s = _stepping_plant()
    s.set_real([_vr(s, "F"), _vr(s, "x_cw")], [1.0, 5.0])
    assert "x_cw is an output and cannot be set" in _messages(s)
    assert s.x_cw != 5.0
    assert not s._port.fast
    assert s.do_step(3 * H, H) is False  # the refused call answers Discard at the next step
    s.log_queue.clear()
    s2 = _stepping_plant()
    s2.set_real([10_000], [1.0])
    assert "no variable with value reference 10000" in _messages(s2)
    values = s2.get_real([_vr(s2, "x_cw"), 10_000])
    assert math.isnan(values[1]) and "no Real variable with value reference 10000" in _messages(s2)


def test_a_fixed_parameter_set_while_stepping_is_refused_and_kept():
    s = _stepping_plant()
    s.set_real([_vr(s, "m_c")], [1.0])
    assert "m_c is a fixed parameter" in _messages(s)
    assert s.m_c != 1.0
    assert s.do_step(3 * H, H) is False


def test_after_terminate_inputs_are_refused_and_steps_too():
    s = _stepping_plant()
    s.terminate()
    s.set_real([_vr(s, "F")], [3.0])
    assert "F set after fmi2Terminate" in _messages(s)
    assert s.F != 3.0
    assert s.do_step(3 * H, H) is False
    assert "called after fmi2Terminate" in _messages(s)


def test_a_diverging_output_on_the_fast_path_stops_the_run_with_its_time():
    s = _stepping_plant()
    s.set_real([_vr(s, "F")], [9.9e6])  # within the input bound, the chassis accelerates beyond 1e5 m/s2
    assert s.do_step(3 * H, H) is False
    assert "the model diverged" in _messages(s) and "at t = 0.004 s" in _messages(s)


def test_a_failing_step_function_is_reported_not_raised():
    s = _stepping_plant()

    def broken(*args):
        raise ZeroDivisionError("float division by zero")

    s._port.attach(broken, ("x_g", "xd_g", "F"), ())
    assert s.do_step(3 * H, H) is False
    assert "fmi2DoStep at t = 0.003 s failed: ZeroDivisionError: float division by zero" in _messages(s)
