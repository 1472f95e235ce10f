"""Parameter objects of the rig models, with the SPEC defaults (Table I, (10)–(11)).

These are the only place the default values live: the model functions, the reference
simulator, the design tools and the FMU start values all take them from here. Each object
is validated on construction and raises :class:`~plant_fmu.errors.ParameterError` naming
the field.

The model functions in :mod:`plant_fmu.model` take the parameters as flat float vectors
(``to_vector()``, a tuple) so that the same code runs as plain Python and compiled. The
actuator's matrices are tuples too (``A_lm`` a tuple of rows): standard library only.

:data:`PLANT_PARAMETERS` declares the plant's parameters as FMU variables (plain data,
:class:`fmu_glue.declarations.Var`), their start values from these defaults: the plant FMU
has them all, the estimator and controller FMUs the ones they need.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from fmu_glue.declarations import (
    PLAUSIBLE_DAMPING,
    PLAUSIBLE_FORCE,
    PLAUSIBLE_FRICTION_SCALING,
    PLAUSIBLE_G,
    PLAUSIBLE_MASS,
    PLAUSIBLE_STIFFNESS,
    Array,
    Var,
    parse_floats,
)

from .damper import DamperTable
from .errors import ParameterError

# Layout of the quarter-car parameter vector used by plant_fmu.model.
P_M_C, P_M_W, P_C_C, P_C_W, P_D_W, P_FF1, P_KF1, P_FF2, P_KF2, P_G, P_LIFT_OFF = range(11)
N_PLANT_PARAMS = 11

# Layout of the actuator parameter vector used by plant_fmu.model.
A_A11, A_A12, A_A21, A_A22, A_B1, A_B2, A_C1, A_C2, A_KF, A_FMAX, A_DCGAIN = range(11)
N_ACTUATOR_PARAMS = 11


def _check(owner: str, name: str, value: Any, *, lower: float | None = None,
           strict: bool = True, unit: str = "") -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(owner, name, f"{value!r} is not a number") from None
    if not math.isfinite(x):
        raise ParameterError(owner, name, f"{value!r} is not finite")
    if lower is not None and (x <= lower if strict else x < lower):
        rel = ">" if strict else ">="
        raise ParameterError(owner, name, f"{value!r} {unit}: must be {rel} {lower:g}".replace("  ", " "))
    return x


@dataclass(frozen=True)
class QuarterCarParameters:
    """Nonlinear quarter-car test rig (SPEC "Plant", Table I).

    Attributes
    ----------
    m_c, m_w : float
        Sprung and unsprung mass, kg.
    c_c : float
        Primary spring stiffness in quarter-car coordinates, N/m.
    c_w, d_w : float
        Linearised tire stiffness (N/m) and tire damping (N s/m).
    friction_chassis_force, friction_chassis_scaling : float
        F̂_f1 (N) and k_f1 (s/m) of the friction acting on the chassis velocity ẋ_c.
    friction_relative_force, friction_relative_scaling : float
        F̂_f2 (N) and k_f2 (s/m) of the friction acting on the relative velocity ẋ_c - ẋ_w.
    g : float
        Gravitational acceleration, m/s².
    damper : DamperTable
        Damper characteristic F_d(v_d).
    tire_lift_off : bool
        If true the tire force cannot fall below -F_stat (the wheel leaves the road).
    """

    m_c: float = 94.38
    m_w: float = 23.92
    c_c: float = 8400.0
    c_w: float = 152186.0
    d_w: float = 50.0
    friction_chassis_force: float = 115.0
    friction_chassis_scaling: float = 125.0
    friction_relative_force: float = 20.0
    friction_relative_scaling: float = 125.0
    g: float = 9.81
    damper: DamperTable = field(default_factory=DamperTable)
    tire_lift_off: bool = True

    _POSITIVE = ("m_c", "m_w", "c_c", "c_w", "g")
    _NON_NEGATIVE = ("d_w", "friction_chassis_force", "friction_chassis_scaling",
                     "friction_relative_force", "friction_relative_scaling")
    _UNITS = {"m_c": "kg", "m_w": "kg", "c_c": "N/m", "c_w": "N/m", "d_w": "N s/m",
              "friction_chassis_force": "N", "friction_chassis_scaling": "s/m",
              "friction_relative_force": "N", "friction_relative_scaling": "s/m",
              "g": "m/s²"}

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in self._POSITIVE:
            object.__setattr__(self, name, _check(owner, name, getattr(self, name),
                                                  lower=0.0, unit=self._UNITS[name]))
        for name in self._NON_NEGATIVE:
            object.__setattr__(self, name, _check(owner, name, getattr(self, name),
                                                  lower=0.0, strict=False, unit=self._UNITS[name]))
        if not isinstance(self.damper, DamperTable):
            raise ParameterError(owner, "damper", f"must be a DamperTable, got {type(self.damper).__name__}")
        if not (isinstance(self.tire_lift_off, bool) or type(self.tire_lift_off).__name__ == "bool_"):  # numpy's too
            raise ParameterError(owner, "tire_lift_off", f"must be true or false, got {self.tire_lift_off!r}")
        object.__setattr__(self, "tire_lift_off", bool(self.tire_lift_off))

    @property
    def F_stat(self) -> float:
        """Static wheel load (m_c + m_w) g, N."""
        return (self.m_c + self.m_w) * self.g

    def replace(self, **changes: Any) -> QuarterCarParameters:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def to_vector(self) -> tuple[float, ...]:
        """Flat float vector (a tuple) in the layout ``P_*`` of this module."""
        v = [0.0] * N_PLANT_PARAMS
        v[P_M_C], v[P_M_W], v[P_C_C], v[P_C_W], v[P_D_W] = self.m_c, self.m_w, self.c_c, self.c_w, self.d_w
        v[P_FF1], v[P_KF1] = self.friction_chassis_force, self.friction_chassis_scaling
        v[P_FF2], v[P_KF2] = self.friction_relative_force, self.friction_relative_scaling
        v[P_G] = self.g
        v[P_LIFT_OFF] = 1.0 if self.tire_lift_off else 0.0
        return tuple(float(x) for x in v)


class _Shape(ValueError):
    pass


def _rows(v: Any, shape: tuple[int, ...], depth: int = 0) -> Any:
    """``v`` as nested tuples of floats of ``shape`` from ``depth`` on (a module function, not a closure
    calling itself: that would be a reference cycle per call, freed only by the garbage collector)."""
    nested = isinstance(v, Iterable) and not isinstance(v, (str, bytes))
    if depth == len(shape):
        if nested:
            raise _Shape
        return float(v)
    if not nested:
        raise _Shape if isinstance(v, (int, float)) else TypeError
    items = tuple(_rows(x, shape, depth + 1) for x in v)
    if len(items) != shape[depth]:
        raise _Shape
    return items


def _matrix(owner: str, name: str, value: Any, shape: tuple[int, ...]) -> tuple:
    """``value`` as a tuple (of row tuples for two dimensions) of finite floats of ``shape``."""
    try:
        out = _rows(value, shape)
    except _Shape:
        raise ParameterError(owner, name, f"must have shape {shape}, got {_shape_of(value)}") from None
    except (TypeError, ValueError):
        raise ParameterError(owner, name, f"{value!r} is not numeric") from None
    flat = [x for row in out for x in row] if len(shape) == 2 else list(out)
    if not all(math.isfinite(x) for x in flat):
        raise ParameterError(owner, name, "contains a value that is not finite")
    return out


def _shape_of(value: Any) -> str:
    """The shape of a nested sequence (for messages): ``(3, 2)``, or that its rows differ in length."""
    nested = lambda v: isinstance(v, Iterable) and not isinstance(v, (str, bytes))  # noqa: E731
    if not nested(value):
        return "()"
    items = list(value)
    inner = {len(list(v)) if nested(v) else None for v in items}
    if len(inner) > 1:
        return f"({len(items)},) with rows of unequal length"
    return str((len(items),) if inner in (set(), {None}) else (len(items), inner.pop()))


def eigenvalues_2x2(A: tuple) -> tuple[complex, complex]:
    """The eigenvalues of a 2x2 matrix in closed form: ``tr/2 ± √((tr/2)² - det)``."""
    (a11, a12), (a21, a22) = A
    half = 0.5 * (a11 + a22)
    root = cmath.sqrt(half * half - (a11 * a22 - a12 * a21))
    return half + root, half - root


@dataclass(frozen=True)
class ActuatorParameters:
    """Electric linear motor (10)–(11): current dynamics and force constant.

    Attributes
    ----------
    A_lm : 2 rows of 2 floats (a tuple of row tuples)
        State matrix, 1/s (first-order low pass and first-order Padé delay).
    b_lm : 2 floats
        Input vector for the control voltage u_v, per V.
    c_lm : 2 floats
        Output vector giving the current i_act in A.
    force_per_current : float
        Force constant, N/A (1 A ~ 0.1 kN).
    force_limit : float
        Peak force |F| ≤ force_limit in N; a force demand is saturated there.
    """

    A_lm: tuple = ((-320.4019, 0.0), (250.0, -250.0))
    b_lm: tuple = (1.2131, 0.0)
    c_lm: tuple = (0.0, 839.4076)
    force_per_current: float = 100.0
    force_limit: float = 4000.0

    def __post_init__(self) -> None:
        owner = type(self).__name__
        object.__setattr__(self, "A_lm", _matrix(owner, "A_lm", self.A_lm, (2, 2)))
        object.__setattr__(self, "b_lm", _matrix(owner, "b_lm", self.b_lm, (2,)))
        object.__setattr__(self, "c_lm", _matrix(owner, "c_lm", self.c_lm, (2,)))
        object.__setattr__(self, "force_per_current",
                           _check(owner, "force_per_current", self.force_per_current, lower=0.0, unit="N/A"))
        object.__setattr__(self, "force_limit",
                           _check(owner, "force_limit", self.force_limit, lower=0.0, unit="N"))
        if max(lam.real for lam in eigenvalues_2x2(self.A_lm)) >= 0:
            raise ParameterError(owner, "A_lm", "must be Hurwitz (all eigenvalues in the left half plane)")
        if abs(self.dc_gain) < 1e-12:
            raise ParameterError(owner, "b_lm", "the actuator has zero DC gain: force demand cannot be converted")

    @property
    def dc_gain(self) -> float:
        """Static force per control voltage, N/V (317.815 for the defaults)."""
        (a11, a12), (a21, a22) = self.A_lm
        b1, b2 = self.b_lm
        c1, c2 = self.c_lm
        det = a11 * a22 - a12 * a21  # A⁻¹ b by Cramer's rule
        x1 = (a22 * b1 - a12 * b2) / det
        x2 = (a11 * b2 - a21 * b1) / det
        k = -self.force_per_current
        return (k * c1) * x1 + (k * c2) * x2

    def to_vector(self) -> tuple[float, ...]:
        """Flat float vector (a tuple) in the layout ``A_*`` of this module."""
        v = [0.0] * N_ACTUATOR_PARAMS
        (v[A_A11], v[A_A12]), (v[A_A21], v[A_A22]) = self.A_lm
        v[A_B1], v[A_B2] = self.b_lm
        v[A_C1], v[A_C2] = self.c_lm
        v[A_KF] = self.force_per_current
        v[A_FMAX] = self.force_limit
        v[A_DCGAIN] = self.dc_gain
        return tuple(v)


# --- the plant's parameters as FMU variables -------------------------------------------------

_P = QuarterCarParameters()
#: The QuarterCarPlant FMU's parameters, start values from :class:`QuarterCarParameters` (the estimator and
#: controller FMUs declare the ones they need of these, by name). The first 11 are the parameter object's fields
#: and the damper table; then the plant FMU's own: RK4 sub-steps and measurement noise.
PLANT_PARAMETERS = (
    Var("m_c", "parameter", "sprung mass", "kg", _P.m_c, min=0.0, min_exclusive=True, plausible=PLAUSIBLE_MASS),
    Var("m_w", "parameter", "unsprung mass", "kg", _P.m_w, min=0.0, min_exclusive=True, plausible=PLAUSIBLE_MASS),
    Var("c_c", "parameter", "primary spring stiffness (quarter-car coordinates)", "N/m", _P.c_c, min=0.0,
        plausible=PLAUSIBLE_STIFFNESS),
    Var("c_w", "parameter", "tire stiffness (linearised)", "N/m", _P.c_w, min=0.0, min_exclusive=True,
        plausible=(1.0, PLAUSIBLE_STIFFNESS[1])),
    Var("d_w", "parameter", "tire damping", "N.s/m", _P.d_w, min=0.0, plausible=PLAUSIBLE_DAMPING),
    Var("friction_chassis_force", "parameter", "friction force on the chassis velocity, F_f1", "N",
        _P.friction_chassis_force, min=0.0, plausible=PLAUSIBLE_FORCE),
    Var("friction_chassis_scaling", "parameter", "tanh scaling of the chassis friction, k_f1", "s/m",
        _P.friction_chassis_scaling, min=0.0, plausible=PLAUSIBLE_FRICTION_SCALING),
    Var("friction_relative_force", "parameter", "friction force on the relative velocity, F_f2", "N",
        _P.friction_relative_force, min=0.0, plausible=PLAUSIBLE_FORCE),
    Var("friction_relative_scaling", "parameter", "tanh scaling of the relative friction, k_f2", "s/m",
        _P.friction_relative_scaling, min=0.0, plausible=PLAUSIBLE_FRICTION_SCALING),
    Var("g", "parameter", "gravitational acceleration", "m/s2", _P.g, min=0.0, min_exclusive=True,
        plausible=PLAUSIBLE_G),
    Var("tire_lift_off", "parameter", "tire force limited to -F_stat (wheel leaves the road)", "", True, "boolean"),
    Var("damper_velocity", "parameter", "damper table breakpoints v_d in m/s, space separated", "",
        " ".join(repr(v) for v in _P.damper.velocity), "string"),
    Var("damper_force", "parameter", "damper table forces F_d in N, space separated", "",
        " ".join(repr(f) for f in _P.damper.force), "string"),
    Var("n_sub", "parameter", "RK4 sub-steps per model step dt", "", 3, "integer", min=1, max=1000),
    Var("sensor_noise", "parameter", "add white noise to the measured outputs", "", False, "boolean"),
    Var("noise_seed", "parameter", "seed of the measurement noise", "", 1, "integer", min=0),
    Var("sigma_xdd_c", "parameter", "noise standard deviation of the measured chassis acceleration", "m/s2", 0.02,
        min=0.0, plausible=(0.0, 1e3)),
    Var("sigma_xdd_w", "parameter", "noise standard deviation of the measured wheel acceleration", "m/s2", 0.2,
        min=0.0, plausible=(0.0, 1e3)),
    Var("sigma_x_cw", "parameter", "noise standard deviation of the measured deflection", "m", 5e-5, min=0.0,
        plausible=(0.0, 1.0)),
)
#: The damper table as FMI 3 arrays (the FMI 2 model description has the two space-separated strings).
DAMPER_ARRAYS = (
    Array("damper_velocity", "damper table breakpoints v_d", numbers_of="damper_velocity", unit="m/s"),
    Array("damper_force", "damper table forces F_d", numbers_of="damper_force", unit="N"),
)


def plant_parameters_of(values: Any, names: tuple[str, ...]) -> QuarterCarParameters:
    """The plant parameter object from the parameters ``names`` and the damper table strings of
    ``values``: a mapping by name, or an FMU slave holding :data:`PLANT_PARAMETERS` as variables.

    Raises the model's :class:`~plant_fmu.errors.InputError` naming the field.
    """
    get = values.__getitem__ if isinstance(values, Mapping) else lambda n: getattr(values, n)
    damper = DamperTable(parse_floats(get("damper_velocity"), "damper_velocity"),
                         parse_floats(get("damper_force"), "damper_force"))
    return QuarterCarParameters(**{n: get(n) for n in names}, damper=damper)


#: The LinearMotorActuator FMU's parameters its parameter object is made of.
ACTUATOR_FIELDS = ("a11", "a12", "a21", "a22", "b1", "b2", "c1", "c2", "force_per_current")


def actuator_parameters_of(values: Mapping[str, Any]) -> ActuatorParameters:
    """The actuator parameter object from the actuator FMU's parameters :data:`ACTUATOR_FIELDS`
    (``values`` by name), as the actuator FMU builds it: its slave and the reference simulator
    both call this. Raises the model's :class:`~plant_fmu.errors.InputError` naming the field."""
    p = values
    return ActuatorParameters(A_lm=[[p["a11"], p["a12"]], [p["a21"], p["a22"]]], b_lm=[p["b1"], p["b2"]],
                              c_lm=[p["c1"], p["c2"]], force_per_current=p["force_per_current"])
