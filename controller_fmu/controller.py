"""Control laws of the rig: the adaptive LQR (16)–(17) and the benchmarks of Section V-A.

:class:`SuspensionController` is the one controller implementation: the controller FMU
and the reference simulator's callback both step it. Inputs per sample are the state
estimate x̂ = [x_cw, ẋ_c, x_w - x_g, ẋ_w], F̂_dyn, the damper velocity v̂_d and the measured
deflection x_cw; the output is the force demand, saturated at ±force_limit, and the
actuator voltage ``u_v = F_des / 317.815 N/V``.

Laws (``law``):

* ``passive``: F = 0.
* ``skyhook``: the suspension's total force becomes ``F̃_d = -d_cp (ẋ_c - ẋ_w) - d_sky ẋ_c``; the
  actuator supplies ``F = F̃_d - F_d(v̂_d)``.
* ``sa-skyhook``: the same with ``F̃_d = 0`` wherever ``F̃_d (ẋ_c - ẋ_w) > 0`` (passivity).
* ``sa-adaptive``: sa-skyhook with ``d_sky`` scheduled from 2000 to 0 N s/m by
  ``q = max(q_fdyn, q_susp)``.
* ``lqr``: ``F = -kᵀ x̂`` with any gain vector ``k_lqr``.
* ``adaptive-lqr``: ``F = -k_adpᵀ x̂``,
  ``k_adp = (1 - q_susp)((1 - q_fdyn) k_comf + q_fdyn k_safe) + q_susp k_susp`` (17).

With ``friction_compensation`` the estimated friction forces are added to the demand.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from plant_fmu.errors import InputError, ParameterError
from plant_fmu.model import damper_force, demand_to_voltage, friction_forces
from plant_fmu.parameters import A_FMAX, ActuatorParameters, QuarterCarParameters

from .adaptation import BRANCH_REST, BranchParameters, branch_step, deflection_branch, wheel_load_branch
from .gains import PAPER_GAINS, gain_set

LAWS = ("passive", "skyhook", "sa-skyhook", "sa-adaptive", "lqr", "adaptive-lqr")


def _probe():
    pass


#: Whether this is the compiled module: the controller then hands the FMU's port a C entry of its sample
#: (``c_entry``, typed in ``controller.pxd``).
_COMPILED = type(_probe).__name__ != "function"


def _gain(owner: str, name: str, value: Any) -> tuple[float, ...]:
    """A gain vector as a tuple of four finite floats."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ParameterError(owner, name, f"{value!r} is not a vector of numbers")
    items = list(value)
    if len(items) != 4 or any(isinstance(v, Iterable) for v in items):
        shape = (len(items), *({len(list(v)) for v in items if isinstance(v, Iterable)} or ()))
        raise ParameterError(owner, name, f"needs 4 gains (x_cw, ẋ_c, x_w - x_g, ẋ_w), got shape {shape}")
    try:
        k = tuple(float(v) for v in items)
    except (TypeError, ValueError):
        raise ParameterError(owner, name, f"{value!r} is not a vector of numbers") from None
    if not all(math.isfinite(v) for v in k):
        raise ParameterError(owner, name, f"{list(k)} contains a value that is not finite")
    return k


def adaptive_gain(k_comf, k_safe, k_susp, q_fdyn: float, q_susp: float) -> tuple[float, ...]:
    """The interpolated gain (17): ``(1 - q_susp)((1 - q_fdyn) k_comf + q_fdyn k_safe) + q_susp k_susp``."""
    a, b = 1.0 - q_susp, 1.0 - q_fdyn
    return (a * (b * k_comf[0] + q_fdyn * k_safe[0]) + q_susp * k_susp[0],
            a * (b * k_comf[1] + q_fdyn * k_safe[1]) + q_susp * k_susp[1],
            a * (b * k_comf[2] + q_fdyn * k_safe[2]) + q_susp * k_susp[2],
            a * (b * k_comf[3] + q_fdyn * k_safe[3]) + q_susp * k_susp[3])


@dataclass(frozen=True)
class ControllerParameters:
    """Everything the controller needs; validated on construction (errors name the field)."""

    law: str = "adaptive-lqr"
    k_comf: tuple[float, ...] = PAPER_GAINS["k_comf"]
    k_safe: tuple[float, ...] = PAPER_GAINS["k_safe"]
    k_susp: tuple[float, ...] = PAPER_GAINS["k_susp"]
    k_lqr: tuple[float, ...] = field(default_factory=lambda: gain_set("paper")["k_lqr"])
    d_cp: float = 500.0
    d_sky: float = 2000.0
    friction_compensation: bool = False
    plant: QuarterCarParameters = field(default_factory=QuarterCarParameters)
    actuator: ActuatorParameters = field(default_factory=ActuatorParameters)
    wheel_load: BranchParameters | None = None
    deflection: BranchParameters | None = None

    def __post_init__(self) -> None:
        owner = type(self).__name__
        if self.law not in LAWS:
            raise ParameterError(owner, "law", f"{self.law!r} is not one of {', '.join(LAWS)}")
        for name in ("k_comf", "k_safe", "k_susp", "k_lqr"):
            object.__setattr__(self, name, _gain(owner, name, getattr(self, name)))
        for name in ("d_cp", "d_sky"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ParameterError(owner, name, f"{v!r}: must be a finite number >= 0 N s/m")
        if self.wheel_load is None:
            object.__setattr__(self, "wheel_load", wheel_load_branch(self.plant))
        if self.deflection is None:
            object.__setattr__(self, "deflection", deflection_branch(self.plant))

    def replace(self, **changes: Any) -> ControllerParameters:
        return replace(self, **changes)

    @classmethod
    def from_gain_set(cls, name: str = "paper", **kwargs: Any) -> ControllerParameters:
        """Parameters with the gains of a shipped set (``paper`` or ``redesigned``)."""
        return cls(**gain_set(name), **kwargs)


#: The plant data among the controller FMU's parameters: time constants and F_stat, friction
#: (compensation); with the damper table strings ``damper_velocity`` and ``damper_force``.
CONTROLLER_PLANT_FIELDS = ("m_c", "m_w", "c_c", "c_w", "g", "friction_chassis_force", "friction_chassis_scaling",
                           "friction_relative_force", "friction_relative_scaling")


def controller_gains_of(values: Any) -> dict[str, list[float]]:
    """The gains of the controller FMU's parameters ``values`` (by name): the ``k_*_1..4`` with
    ``gain_set = 'custom'``, else the named set; k_* values set beside a named set would be
    silently ignored, so they are refused."""
    from .gains import GAIN_NAMES, GAIN_SET_NAMES

    paper = gain_set("paper")  # the FMU's start values of the k_* parameters
    given = {n: [float(values[f"{n}_{i}"]) for i in range(1, 5)] for n in GAIN_NAMES}
    name = str(values["gain_set"])
    if name == "custom":
        return given
    if name not in GAIN_SET_NAMES:
        raise InputError(f"gain_set = {name!r}: known: {', '.join(GAIN_SET_NAMES)}, custom")
    changed = [f"{n}_{i + 1}" for n in GAIN_NAMES for i in range(4) if given[n][i] != float(paper[n][i])]
    if changed:
        raise InputError(f"{', '.join(changed)} set while gain_set = {name!r}; set gain_set = 'custom' "
                         "to use your own gains")
    return {n: list(k) for n, k in gain_set(name).items()}


def controller_parameters_of(values: Any) -> ControllerParameters:
    """The controller parameter object from the AdaptiveSuspensionController FMU's parameters
    (``values`` by name: ``law``, ``gain_set`` and the gains, the skyhook dampings, the friction
    compensation, ``force_limit``, the scheduling's dead zones and slow gains, ``x_bar``, the plant
    data of :data:`CONTROLLER_PLANT_FIELDS` and the damper table), as the controller FMU builds it:
    its slave and the reference simulator both call this.

    Raises the model's :class:`~plant_fmu.errors.InputError` naming the field."""
    from plant_fmu.parameters import plant_parameters_of

    p = values
    plant = plant_parameters_of(p, CONTROLLER_PLANT_FIELDS)
    wheel = replace(wheel_load_branch(plant), dead_zone=p["wheel_dead_zone"], gain_slow=p["wheel_gain_slow"])
    defl = replace(deflection_branch(plant, p["x_bar"]), dead_zone=p["deflection_dead_zone"],
                   gain_slow=p["deflection_gain_slow"])
    return ControllerParameters(law=str(p["law"]), d_cp=p["d_cp"], d_sky=p["d_sky"],
                                friction_compensation=bool(p["friction_compensation"]), plant=plant,
                                actuator=ActuatorParameters(force_limit=p["force_limit"]), wheel_load=wheel,
                                deflection=defl, **controller_gains_of(p))


@dataclass
class ControllerOutput:
    F_des: float
    u_v: float
    q_fdyn: float
    q_susp: float
    q_f_fdyn: float
    q_s_fdyn: float
    e_s_fdyn: float
    q_f_susp: float
    q_s_susp: float
    e_s_susp: float


class SuspensionController:
    """Stateful controller sampled every ``h`` seconds; ``step`` once per sample."""

    def __init__(self, params: ControllerParameters | None = None, h: float = 1e-3):
        self.params = params or ControllerParameters()
        if not (math.isfinite(h) and h > 0):
            raise InputError(f"SuspensionController: sample time {h!r} s must be > 0")
        self.h = h
        p = self.params
        self._law = LAWS.index(p.law)
        self._kc, self._ks, self._kd, self._kl = p.k_comf, p.k_safe, p.k_susp, p.k_lqr
        self._pv = p.plant.to_vector()
        self._av = p.actuator.to_vector()
        self._vt, self._ft = p.plant.damper.velocity, p.plant.damper.force
        self._dw = p.wheel_load.discretised(h)
        self._dd = p.deflection.discretised(h)
        self._d_cp, self._d_sky = float(p.d_cp), float(p.d_sky)
        self._fc = bool(p.friction_compensation)
        self.reset()

    def reset(self) -> None:
        self._wl = BRANCH_REST
        self._df = BRANCH_REST

    # The two branches' states are fields of their own (compiled: C fields, no Python object per sample); this
    # is them as one value, for the FMU state and for callers.
    @property
    def state(self) -> tuple:
        """``(wheel-load branch, deflection branch)``, each ``(q_f, σ², q_s)``."""
        return (self._wl, self._df)

    @state.setter
    def state(self, value) -> None:
        try:
            wl, df = (tuple(float(v) for v in branch) for branch in value)
        except (TypeError, ValueError) as exc:
            raise InputError(f"controller state {value!r} is not two branch states ({exc})") from None
        if len(wl) != 3 or len(df) != 3:
            raise InputError(f"controller state {value!r} is not two branch states of 3 values each")
        self._wl = wl
        self._df = df

    def step(self, x_hat, F_dyn_hat: float, v_d_hat: float, x_cw_meas: float) -> ControllerOutput:
        """One sample: update the scheduling, apply the law, saturate, convert to voltage."""
        return ControllerOutput(*self.step_values(x_hat[0], x_hat[1], x_hat[2], x_hat[3], F_dyn_hat, v_d_hat,
                                                  x_cw_meas))

    def step_values(self, x_cw: float, xd_c: float, x_wg: float, xd_w: float, F_dyn_hat: float, v_d_hat: float,
                    x_cw_meas: float) -> tuple[float, ...]:
        """:meth:`step` over the estimate's four components, as a plain tuple in the order of
        :class:`ControllerOutput`'s fields."""
        x_hat = (x_cw, xd_c, x_wg, xd_w)
        x_sum = x_hat[0] + x_hat[1] + x_hat[2] + x_hat[3]
        if not (math.isfinite(x_sum) and math.isfinite(F_dyn_hat) and math.isfinite(v_d_hat)
                and math.isfinite(x_cw_meas)):
            for name, v in (("x_hat", x_sum), ("F_dyn_hat", F_dyn_hat), ("v_d_hat", v_d_hat),
                            ("x_cw_meas", x_cw_meas)):
                if not math.isfinite(v):
                    raise InputError(f"controller input {name} is not finite ({v!r})")
        wl, q_fdyn, e_s_f = branch_step(self._wl, F_dyn_hat, self._dw)
        df, q_susp, e_s_d = branch_step(self._df, x_cw_meas, self._dd)
        self._wl = wl
        self._df = df
        f = self._law_force(x_hat, v_d_hat, q_fdyn, q_susp)
        if self._fc and self._law != 0:
            f1, f2 = friction_forces(x_hat[1], x_hat[3], self._pv)
            f += f1 + f2
        f_max = self._av[A_FMAX]
        f_sat = f_max if f > f_max else (-f_max if f < -f_max else f)
        return (f_sat, demand_to_voltage(f_sat, self._av), q_fdyn, q_susp, wl[0], wl[2], e_s_f, df[0], df[2],
                e_s_d)

    def c_entry(self, name):
        """:meth:`step_values` as a C entry for the FMU's port, ``(capsule, 7 inputs, 10 outputs)``
        (``fmu_glue.port``), or None (the plain module)."""
        return _controller_entry() if _COMPILED and name == "step_values" else None  # noqa: F821 - in the .pxd

    def _law_force(self, x, v_d, q_fdyn, q_susp) -> float:
        law = self._law
        if law == 0:
            return 0.0
        if law in (1, 2, 3):
            d_sky = self._d_sky
            if law == 3:
                d_sky *= 1.0 - max(q_fdyn, q_susp)
            v_rel = x[1] - x[3]
            f_total = -self._d_cp * v_rel - d_sky * x[1]
            if law >= 2 and f_total * v_rel > 0.0:
                f_total = 0.0
            return f_total - damper_force(v_d, self._vt, self._ft)
        if law == 4:
            k = self._kl
        else:
            k = adaptive_gain(self._kc, self._ks, self._kd, q_fdyn, q_susp)
        return -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3])
