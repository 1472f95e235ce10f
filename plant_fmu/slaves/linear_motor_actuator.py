"""LinearMotorActuator FMU: the electric linear motor (10)–(11), a thin adapter."""

from __future__ import annotations

from fmu_glue.declarations import PLAUSIBLE_FORCE_PER_CURRENT, PLAUSIBLE_GAIN, PLAUSIBLE_RATE, Var
from fmu_glue.noise import NoiseStream
from fmu_glue.slave import RigSlave
from plant_fmu import model
from plant_fmu.errors import InputError
from plant_fmu.linear import actuator_zoh
from plant_fmu.parameters import ACTUATOR_FIELDS, ActuatorParameters, actuator_parameters_of

_A = ActuatorParameters()
_PARAMS = (
    Var("a11", "parameter", "A_lm[0,0]: current low pass", "1/s", _A.A_lm[0][0], plausible=PLAUSIBLE_RATE),
    Var("a12", "parameter", "A_lm[0,1]", "1/s", _A.A_lm[0][1], plausible=PLAUSIBLE_RATE),
    Var("a21", "parameter", "A_lm[1,0]: Padé delay stage input", "1/s", _A.A_lm[1][0], plausible=PLAUSIBLE_RATE),
    Var("a22", "parameter", "A_lm[1,1]: Padé delay stage", "1/s", _A.A_lm[1][1], plausible=PLAUSIBLE_RATE),
    Var("b1", "parameter", "b_lm[0]: voltage input gain", "", _A.b_lm[0], plausible=PLAUSIBLE_GAIN),
    Var("b2", "parameter", "b_lm[1]", "", _A.b_lm[1], plausible=PLAUSIBLE_GAIN),
    Var("c1", "parameter", "c_lm[0]: current output gain", "", _A.c_lm[0], plausible=PLAUSIBLE_GAIN),
    Var("c2", "parameter", "c_lm[1]", "", _A.c_lm[1], plausible=PLAUSIBLE_GAIN),
    Var("force_per_current", "parameter", "force constant (1 A ~ 0.1 kN)", "N/A", _A.force_per_current, min=0.0,
        min_exclusive=True, plausible=PLAUSIBLE_FORCE_PER_CURRENT),
    Var("sensor_noise", "parameter", "add white noise to the measured current", "", False, "boolean"),
    Var("noise_seed", "parameter", "seed of the measurement noise", "", 2, "integer", min=0),
    Var("sigma_i_act", "parameter", "noise standard deviation of the measured current", "A", 0.01, min=0.0,
        plausible=(0.0, 1e3)),
)
_INPUTS = (Var("u_v", "input", "control voltage, held over the step", "V", 0.0),)
_OUTPUTS = (
    Var("F", "output", "actuator force on the chassis (minus on the wheel)", "N", 0.0),
    Var("i_act", "output", "actuator current (true)", "A", 0.0),
    Var("i_act_meas", "output", "measured actuator current", "A", 0.0),
    Var("x_lm1", "output", "actuator state 1", "", 0.0),
    Var("x_lm2", "output", "actuator state 2", "", 0.0),
)
_OUTPUT_NAMES = tuple(v.name for v in _OUTPUTS)  # the order of model.ActuatorStep's outputs


class LinearMotorActuator(RigSlave):
    """Second-order current dynamics with Padé delay, stepped exactly; F = 100 N/A · i_act."""

    description = "Electric linear motor of the active suspension (Koch & Kloiber, (10)-(11))"
    variables = _PARAMS + _INPUTS + _OUTPUTS
    _state_names = ("_z", "_phi")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._z = (0.0, 0.0)
        self._a = self._act = self._phi = None
        self._noise = None
        self._stepper = None

    def initialize(self):
        try:
            act = actuator_parameters_of({n: getattr(self, n) for n in ACTUATOR_FIELDS})
        except InputError as exc:
            self.invalid(f"invalid parameter: {exc}")
            return
        self._act = act
        self._a = act.to_vector()
        self._noise = NoiseStream(int(self.noise_seed), 1) if self.sensor_noise else None
        self._stepper = model.ActuatorStep(self._z, self._a, self._noise, self.sigma_i_act)
        self._stepper.phi = self._phi
        self._port.attach(self._stepper.step, ("u_v",), _OUTPUT_NAMES)
        self._port.publish(self._stepper.outputs())

    def step(self, current_time, step_size):
        if self._stepper.phi is None:  # exact discretisation for the model step
            self._stepper.phi = actuator_zoh(self._act, float(self.dt))
        self._port.advance()
        return True

    def capture(self):
        if self._stepper is not None:
            self._z, self._phi = (self._stepper.z1, self._stepper.z2), self._stepper.phi

    def restored(self):
        if self._stepper is not None:
            self._stepper.z1, self._stepper.z2 = self._z
            self._stepper.phi = self._phi
