"""AdaptiveSuspensionController FMU: every control law of controller_fmu.controller.

At each step from ``t_n`` the controller reads its inputs (sampled at ``t_n``), updates
the scheduling and publishes the force demand and voltage for the step ``[t_n, t_{n+1})``;
stepped first in a Gauss-Seidel order, the actuator applies that voltage in the same step.
It is a sampled-data block at the model step ``dt``: a communication step of ``k dt`` runs
``k`` samples on the same (held) inputs and publishes the last.
"""

from __future__ import annotations

from controller_fmu.controller import (
    CONTROLLER_PLANT_FIELDS,
    LAWS,
    ControllerParameters,
    SuspensionController,
    controller_parameters_of,
)
from controller_fmu.gains import GAIN_NAMES, GAIN_SET_NAMES, gain_set
from fmu_glue.declarations import (
    PLAUSIBLE_DAMPING,
    PLAUSIBLE_FEEDBACK,
    PLAUSIBLE_FORCE,
    PLAUSIBLE_LENGTH,
    PLAUSIBLE_RATE,
    Array,
    Var,
)
from fmu_glue.slave import RigSlave
from plant_fmu.errors import InputError
from plant_fmu.parameters import DAMPER_ARRAYS, PLANT_PARAMETERS

_C = ControllerParameters()
_PAPER = gain_set("paper")
_PLANT_FIELDS = CONTROLLER_PLANT_FIELDS  # plant data the controller needs (and the damper table)
_STATE = ("x_cw", "xd_c", "x_wg", "xd_w")


def _gain_vars(name: str, k) -> tuple[Var, ...]:
    units = ("N/m", "N.s/m", "N/m", "N.s/m")
    return tuple(Var(f"{name}_{i + 1}", "parameter", f"{name}: gain on {_STATE[i]}", units[i], float(k[i]),
                     plausible=PLAUSIBLE_FEEDBACK) for i in range(4))


#: The gain vectors as FMI 3 arrays (k_lqr[1] is k_lqr_1 of the FMI 2 model description); their elements' units differ.
_GAIN_ARRAYS = tuple(Array(n, f"{n}: gains on {', '.join(_STATE)} (N/m, N.s/m, N/m, N.s/m)",
                           members=tuple(f"{n}_{i + 1}" for i in range(4))) for n in GAIN_NAMES)

_PARAMS = (
    Var("law", "parameter", f"control law: {', '.join(LAWS)}", "", _C.law, "string"),
    Var("gain_set", "parameter", f"gains: a shipped set ({', '.join(GAIN_SET_NAMES)}) or 'custom' for the "
        "k_* parameters", "", "paper", "string"),
    *(v for n in GAIN_NAMES for v in _gain_vars(n, _PAPER[n])),
    Var("d_cp", "parameter", "skyhook laws: passive damping emulated by the actuator", "N.s/m", _C.d_cp, min=0.0,
        plausible=PLAUSIBLE_DAMPING),
    Var("d_sky", "parameter", "skyhook laws: skyhook damping (comfort setting)", "N.s/m", _C.d_sky, min=0.0,
        plausible=PLAUSIBLE_DAMPING),
    Var("friction_compensation", "parameter", "add the estimated friction forces to the demand", "", False,
        "boolean"),
    Var("force_limit", "parameter", "force demand saturation", "N", 4000.0, min=0.0, min_exclusive=True,
        plausible=PLAUSIBLE_FORCE),
    Var("wheel_dead_zone", "parameter", "wheel-load scheduling: dead zone of w", "", 0.8, min=0.0, max=1.0),
    Var("wheel_gain_slow", "parameter", "wheel-load scheduling: slow integrator gain g_s", "1/s", 1.0, min=0.0,
        plausible=PLAUSIBLE_RATE),
    Var("deflection_dead_zone", "parameter", "deflection scheduling: dead zone of g", "", 0.6, min=0.0, max=1.0),
    Var("deflection_gain_slow", "parameter", "deflection scheduling: slow integrator gain g_s", "1/s", 1.5, min=0.0,
        plausible=PLAUSIBLE_RATE),
    Var("x_bar", "parameter", "deflection scheduling: deflection limit x_cw_bar", "m", 0.05, min=0.0,
        min_exclusive=True, plausible=PLAUSIBLE_LENGTH),
    *(v for v in PLANT_PARAMETERS if v.name in _PLANT_FIELDS + ("damper_velocity", "damper_force")),
)
_INPUTS = (
    Var("x_cw_hat", "input", "estimated suspension deflection x_c - x_w", "m", 0.0),
    Var("xd_c_hat", "input", "estimated chassis velocity", "m/s", 0.0),
    Var("x_wg_hat", "input", "estimated tire deflection x_w - x_g", "m", 0.0),
    Var("xd_w_hat", "input", "estimated wheel velocity", "m/s", 0.0),
    Var("F_dyn_hat", "input", "estimated dynamic wheel load", "N", 0.0),
    Var("v_d_hat", "input", "estimated damper velocity", "m/s", 0.0),
    Var("x_cw_meas", "input", "measured suspension deflection", "m", 0.0),
)
_OUTPUTS = (
    Var("u_v", "output", "actuator voltage for the step", "V", 0.0),
    Var("F_des", "output", "force demand, saturated", "N", 0.0),
    Var("q_fdyn", "output", "wheel-load scheduling parameter", "", 0.0),
    Var("q_susp", "output", "deflection scheduling parameter", "", 0.0),
    Var("q_f_fdyn", "output", "wheel load: fast branch q_f", "", 0.0),
    Var("q_s_fdyn", "output", "wheel load: slow branch q_s", "", 0.0),
    Var("e_s_fdyn", "output", "wheel load: slow branch error e_s", "", 0.0),
    Var("q_f_susp", "output", "deflection: fast branch q_f", "", 0.0),
    Var("q_s_susp", "output", "deflection: slow branch q_s", "", 0.0),
    Var("e_s_susp", "output", "deflection: slow branch error e_s", "", 0.0),
)
#: The order of the controller's ``step_values`` inputs and outputs.
_STEP_INPUTS = ("x_cw_hat", "xd_c_hat", "x_wg_hat", "xd_w_hat", "F_dyn_hat", "v_d_hat", "x_cw_meas")
_STEP_OUTPUTS = ("F_des", "u_v", "q_fdyn", "q_susp", "q_f_fdyn", "q_s_fdyn", "e_s_fdyn", "q_f_susp", "q_s_susp",
                 "e_s_susp")


class AdaptiveSuspensionController(RigSlave):
    """Driving-state adaptive LQR and the benchmark controllers, selected by ``law``."""

    description = "Adaptive suspension controller (Koch & Kloiber, (16)-(17), Fig. 7) and benchmark laws"
    variables = _PARAMS + _INPUTS + _OUTPUTS
    arrays = DAMPER_ARRAYS + _GAIN_ARRAYS
    _state_names = ("_branches",)
    calculated_outputs = ()  # the outputs keep their start values until the first step

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._ctrl = None
        self._branches = None

    def initialize(self):
        try:
            params = controller_parameters_of({v.name: getattr(self, v.name) for v in _PARAMS})
        except InputError as exc:
            self.invalid(f"invalid parameter: {exc}")
            return
        self._params = params

    def step(self, current_time, step_size):
        if self._ctrl is None:  # one sample per model step dt, the inputs held over the communication step
            self._ctrl = SuspensionController(self._params, float(self.dt))
            if self._branches is not None:  # restored from an FMU state
                self._ctrl.state = self._branches
            self._port.attach(self._ctrl.step_values, _STEP_INPUTS, _STEP_OUTPUTS)
        self._port.advance()
        return True

    def capture(self):
        if self._ctrl is not None:
            self._branches = self._ctrl.state

    def restored(self):
        if self._ctrl is not None and self._branches is not None:
            self._ctrl.state = self._branches
