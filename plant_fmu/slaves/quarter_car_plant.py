"""QuarterCarPlant FMU: the nonlinear quarter car (SPEC "Plant"), a thin adapter.

Inputs are held over each communication step (``k`` model steps of ``dt``, each ``n_sub``
RK4 sub-steps); outputs at a communication point come from the state there and the inputs
of the step just taken, at t = 0 from the initial state and the inputs' start values
(docs/timing.md).
"""

from __future__ import annotations

import math

from pythonfmu.enums import Fmi2Status

from fmu_glue.declarations import Var
from fmu_glue.noise import NoiseStream
from fmu_glue.slave import RigSlave
from plant_fmu import model
from plant_fmu.errors import InputError
from plant_fmu.parameters import PLANT_PARAMETERS, plant_parameters_of

_PARAMS = PLANT_PARAMETERS
_INPUTS = (
    Var("x_g", "input", "road displacement (for the absolute positions x_c, x_w; the dynamics run on xd_g)", "m",
        0.0),
    Var("xd_g", "input", "road velocity, held over the step", "m/s", 0.0),
    Var("F", "input", "actuator force on the chassis (minus on the wheel), held over the step", "N", 0.0),
)
_OUTPUTS = (
    Var("xdd_c_meas", "output", "measured chassis acceleration", "m/s2", 0.0),
    Var("xdd_w_meas", "output", "measured wheel acceleration", "m/s2", 0.0),
    Var("x_cw_meas", "output", "measured suspension deflection x_c - x_w", "m", 0.0),
    Var("x_cw", "output", "state 1: suspension deflection x_c - x_w", "m", 0.0),
    Var("xd_c", "output", "state 2: chassis velocity", "m/s", 0.0),
    Var("x_wg", "output", "state 3: tire deflection x_w - x_g", "m", 0.0),
    Var("xd_w", "output", "state 4: wheel velocity", "m/s", 0.0),
    Var("xdd_c", "output", "chassis acceleration (true)", "m/s2", 0.0),
    Var("xdd_w", "output", "wheel acceleration (true)", "m/s2", 0.0),
    Var("F_dyn", "output", "dynamic wheel load c_w (x_g - x_w) + d_w (xd_g - xd_w)", "N", 0.0),
    Var("v_d", "output", "damper velocity xd_w - xd_c (compression positive)", "m/s", 0.0),
    Var("F_d", "output", "damper force", "N", 0.0),
    Var("v_act", "output", "actuator velocity xd_c - xd_w", "m/s", 0.0),
    Var("x_c", "output", "chassis position from static equilibrium", "m", 0.0),
    Var("x_w", "output", "wheel position from static equilibrium", "m", 0.0),
)
#: Largest RK4 sub-step times the fastest rate: 1 ms / 3 gives 0.05; RK4 is unstable beyond 2.8.
MAX_RK4_STEP = 1.0
_OUTPUT_NAMES = tuple(v.name for v in _OUTPUTS)  # the order of model.PlantStep's outputs


class QuarterCarPlant(RigSlave):
    """Nonlinear quarter car with degressive damper, friction and tire lift-off."""

    description = "Nonlinear quarter-car test rig (Koch & Kloiber, Table I) with tabulated damper"
    variables = _PARAMS + _INPUTS + _OUTPUTS
    _state_names = ("_x",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._x = (0.0,) * 6
        self._p = self._v = self._f = None
        self._noise = None
        self._stepper = None
        self._x_g_first = None  # x_g at the start, watched until xd_g moves (a road fed as x_g alone is warned of)

    def initialize(self):
        try:
            plant = plant_parameters_of(self, tuple(v.name for v in _PARAMS[:11]))
            damper = plant.damper
            if int(self.n_sub) < 1:
                raise InputError(f"n_sub = {self.n_sub}: must be >= 1")
        except InputError as exc:
            self.invalid(f"invalid parameter: {exc}")
            return
        self._plant = plant
        self._p = plant.to_vector()
        self._v, self._f = damper.velocity, damper.force
        omega, dt = self._fastest_rate(), float(self.dt)
        if dt / int(self.n_sub) * omega > MAX_RK4_STEP:  # RK4 loses accuracy, then stability (2.8)
            need = math.ceil(dt * omega / MAX_RK4_STEP)
            self.invalid(f"invalid parameter: model step dt = {dt:g} s with n_sub = {self.n_sub} is too coarse for "
                         f"the wheel mode ({omega:.0f} 1/s): use n_sub >= {need} or a smaller dt")
            return
        self._noise = NoiseStream(int(self.noise_seed), 3) if self.sensor_noise else None
        self._x_g_first = float(self.x_g)
        self._stepper = model.PlantStep(self._x, self._p, self._v, self._f, int(self.n_sub), self._noise,
                                        (self.sigma_xdd_c, self.sigma_xdd_w, self.sigma_x_cw))
        self._stepper.h = dt
        self._port.attach(self._stepper.step, ("x_g", "xd_g", "F"), _OUTPUT_NAMES)
        # the sample at t = 0 is the left limit: the inputs before the start are their start values (the rig at
        # rest), whatever a host set during initialisation, so no host's order of initialisation changes it
        self._port.publish(self._stepper.outputs(*(v.start for v in _INPUTS)))

    def step(self, current_time, step_size):
        if self._x_g_first is not None:  # watched until the road velocity moves or the warning is given
            if self.xd_g != 0.0:
                self._x_g_first = None
            elif self.x_g != self._x_g_first:
                self.log(f"{self.instance_name}: x_g moves ({self._x_g_first!r} m, now {self.x_g!r} m at t = "
                         f"{current_time:.6g} s) but xd_g has stayed 0: the rig is driven by the road velocity xd_g; "
                         "connect xd_g too (x_g only sets the absolute positions x_c and x_w)", Fmi2Status.warning)
                self._x_g_first = None
        self._port.advance()
        return True

    def fast_ok(self):
        return self._x_g_first is None

    def capture(self):
        if self._stepper is not None:
            self._x = self._stepper.x

    def restored(self):
        if self._stepper is not None:
            self._stepper.x = tuple(self._x)

    def _fastest_rate(self) -> float:
        """Upper bound of the plant's fastest rate (1/s): the wheel on tire and spring, plus the
        largest damping rate of the tire and the damper table's steepest segment."""
        p = self._plant
        slopes = [abs((f1 - f0) / (v1 - v0)) for v0, v1, f0, f1 in zip(self._v, self._v[1:], self._f, self._f[1:])]
        return math.sqrt((p.c_c + p.c_w) / p.m_w) + (p.d_w + max(slopes)) / p.m_w
