"""SuspensionEstimator FMU: the two parallel Kalman filters (or the single-filter baseline).

At each step from ``t_n`` it reads the measurements sampled at ``t_n`` and publishes the
estimate of ``t_n``; stepped before the controller in a Gauss-Seidel order, the controller
uses it in the same step. The filters run at the model step ``dt``: a communication step
of ``k dt`` runs ``k`` samples on the same (held) measurements and publishes the last.
"""

from __future__ import annotations

from controller_fmu.estimator import (
    DEFAULT_CHASSIS,
    DEFAULT_SINGLE,
    DEFAULT_WHEEL,
    EstimatorParameters,
    FilterDesignError,
    KalmanTuning,
)
from controller_fmu.estimator import SuspensionEstimator as EstimatorCore
from fmu_glue.declarations import PLAUSIBLE_FORCE_PER_CURRENT, Var, plausible_around
from fmu_glue.slave import RigSlave
from plant_fmu.errors import InputError
from plant_fmu.parameters import DAMPER_ARRAYS, PLANT_PARAMETERS, plant_parameters_of

_TUNING_NAMES = ("q_road", "q_x_cw", "q_xd_c", "q_x_wg", "q_xd_w", "r_xdd_c", "r_xdd_w", "r_x_cw")
_TUNING_UNITS = ("m2/s2", "m2", "m2/s2", "m2", "m2/s2", "m2/s4", "m2/s4", "m2")
_TUNING_TEXT = ("variance of the road velocity (process noise)", "process noise on x_cw", "process noise on xd_c",
                "process noise on x_w - x_g", "process noise on xd_w", "measurement noise of xdd_c",
                "measurement noise of xdd_w", "measurement noise of x_cw")


def _tuning_vars(role: str, tuning: KalmanTuning) -> tuple[Var, ...]:
    return tuple(Var(f"{role}_{n}", "parameter", f"{role} filter: {t}", u, float(v), min=0.0, min_exclusive=True)
                 for n, u, t, v in zip(_TUNING_NAMES, _TUNING_UNITS, _TUNING_TEXT, tuning.as_vector()))


_PLANT_FIELDS = ("m_c", "m_w", "c_c", "c_w", "d_w")
_PARAMS = (
    Var("kind", "parameter", "estimator: two-filter (damper force as input) or single (linearised baseline)", "",
        "two-filter", "string"),
    *_tuning_vars("chassis", DEFAULT_CHASSIS),
    *_tuning_vars("wheel", DEFAULT_WHEEL),
    *_tuning_vars("single", DEFAULT_SINGLE),
    Var("force_per_current", "parameter", "actuator force constant: F = force_per_current * i_act", "N/A", 100.0,
        min=0.0, min_exclusive=True, plausible=PLAUSIBLE_FORCE_PER_CURRENT),
    Var("x0_x_cw", "parameter", "initial estimate of x_cw", "m", 0.0, plausible=plausible_around("m")),
    Var("x0_xd_c", "parameter", "initial estimate of xd_c", "m/s", 0.0, plausible=plausible_around("m/s")),
    Var("x0_x_wg", "parameter", "initial estimate of x_w - x_g", "m", 0.0, plausible=plausible_around("m")),
    Var("x0_xd_w", "parameter", "initial estimate of xd_w", "m/s", 0.0, plausible=plausible_around("m/s")),
    *(v for v in PLANT_PARAMETERS if v.name in _PLANT_FIELDS + ("damper_velocity", "damper_force")),
)
_INPUTS = (
    Var("xdd_c_meas", "input", "measured chassis acceleration", "m/s2", 0.0),
    Var("xdd_w_meas", "input", "measured wheel acceleration", "m/s2", 0.0),
    Var("x_cw_meas", "input", "measured suspension deflection", "m", 0.0),
    Var("i_act_meas", "input", "measured actuator current", "A", 0.0),
)
_OUTPUTS = (
    Var("x_cw_hat", "output", "estimated suspension deflection x_c - x_w", "m", 0.0),
    Var("xd_c_hat", "output", "estimated chassis velocity", "m/s", 0.0),
    Var("x_wg_hat", "output", "estimated tire deflection x_w - x_g", "m", 0.0),
    Var("xd_w_hat", "output", "estimated wheel velocity", "m/s", 0.0),
    Var("F_dyn_hat", "output", "estimated dynamic wheel load", "N", 0.0),
    Var("v_d_hat", "output", "estimated damper velocity", "m/s", 0.0),
    Var("innov_xdd_c", "output", "innovation of the chassis acceleration", "m/s2", 0.0),
    Var("innov_xdd_w", "output", "innovation of the wheel acceleration", "m/s2", 0.0),
    Var("innov_x_cw", "output", "innovation of the deflection", "m", 0.0),
)
#: The order of the estimator's ``step_values``.
_STEP_OUTPUTS = ("x_cw_hat", "xd_c_hat", "x_wg_hat", "xd_w_hat", "F_dyn_hat", "v_d_hat", "innov_xdd_c", "innov_xdd_w",
                 "innov_x_cw")


class SuspensionEstimator(RigSlave):
    """State and wheel-load estimator from ẍ_c, ẍ_w, x_cw and the actuator current."""

    description = "Two parallel Kalman filters with the damper force as known input (Koch & Kloiber, [43])"
    variables = _PARAMS + _INPUTS + _OUTPUTS
    arrays = DAMPER_ARRAYS
    _state_names = ("_filters_state",)
    calculated_outputs = ("x_cw_hat", "xd_c_hat", "x_wg_hat", "xd_w_hat")  # the initial estimate

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._est = None
        self._filters_state = None

    def initialize(self):
        try:
            plant = plant_parameters_of(self, _PLANT_FIELDS)
            tunings = {role: KalmanTuning.from_vector([getattr(self, f"{role}_{n}") for n in _TUNING_NAMES])
                       for role in ("chassis", "wheel", "single")}
            self._params = EstimatorParameters(kind=str(self.kind), plant=plant,
                                               force_per_current=self.force_per_current, **tunings)
            self._x0 = (self.x0_x_cw, self.x0_xd_c, self.x0_x_wg, self.x0_xd_w)
        except InputError as exc:
            self.invalid(f"invalid parameter: {exc}")
            return
        self.x_cw_hat, self.xd_c_hat, self.x_wg_hat, self.xd_w_hat = self._x0

    def step(self, current_time, step_size):
        if self._est is None:  # the filters are designed for the model step: one sample per dt
            try:
                self._est = EstimatorCore(self._params, float(self.dt), self._x0)
            except FilterDesignError as exc:  # name the parameter the user set
                name = f"{exc.role}_{_TUNING_NAMES[exc.index]}"
                return self.refuse(f"invalid parameter: {name} = {exc.value!r}: the {exc.role} Kalman filter cannot "
                                   f"be designed with it ({exc.cause}; the tuned value is {exc.tuned:.6g})")
            except InputError as exc:
                return self.refuse(f"filter design failed: {exc}")
            if self._filters_state is not None:
                self._est.state = self._filters_state
            self._port.attach(self._est.step_values, ("xdd_c_meas", "xdd_w_meas", "x_cw_meas", "i_act_meas"),
                              _STEP_OUTPUTS)
        self._port.advance()
        return True

    def capture(self):
        if self._est is not None:
            self._filters_state = self._est.state

    def restored(self):
        if self._est is not None and self._filters_state is not None:
            self._est.state = self._filters_state
