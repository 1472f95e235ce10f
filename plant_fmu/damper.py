"""Tabulated damper characteristic F_d(v_d) in quarter-car coordinates.

The table replaces Fig. 5(a) of the paper (SPEC: "Damper characteristic"): piecewise
linear in the damper velocity ``v_d = ẋ_w - ẋ_c`` (positive = compression), linearly
extrapolated outside the table. Users bring their own measured curve; the table is
validated on construction. Its columns are tuples of floats (``numpy.asarray`` takes them).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from .errors import ParameterError

#: SPEC default: degressive and asymmetric; secant in [365, 900] N s/m on ±1.5 m/s.
DEFAULT_VELOCITY = (-1.5, -0.6, -0.25, -0.1, -0.05, 0.0, 0.05, 0.1, 0.25, 0.6, 1.5)
DEFAULT_FORCE = (-720.0, -450.0, -225.0, -90.0, -45.0, 0.0, 40.0, 75.0, 160.0, 300.0, 547.5)


def _as_table_column(values, name: str) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise ParameterError("DamperTable", name, f"not a sequence of numbers ({values!r})")
    if getattr(values, "ndim", 1) != 1:
        raise ParameterError("DamperTable", name, f"must be one-dimensional, got shape {values.shape}")
    out = []
    for i, v in enumerate(values):
        if isinstance(v, (str, bytes)) or isinstance(v, Iterable):
            raise ParameterError("DamperTable", name, f"must be one-dimensional: entry {i} is {v!r}")
        try:
            x = float(v)
        except (TypeError, ValueError) as exc:
            raise ParameterError("DamperTable", name, f"not a sequence of numbers ({exc})") from None
        if not math.isfinite(x):
            raise ParameterError("DamperTable", name, f"entry {i} is {x!r} (not finite)")
        out.append(x)
    return tuple(out)


@dataclass(frozen=True)
class DamperTable:
    """Piecewise-linear damper characteristic.

    Parameters
    ----------
    velocity : sequence of float
        Breakpoints of the damper velocity v_d in m/s, strictly increasing, containing 0.
    force : sequence of float
        Damper force F_d in N at the breakpoints, strictly increasing, with F_d(0) = 0.

    Raises
    ------
    ParameterError
        If a column is not finite, not one-dimensional, of different length than the
        other, too short, not strictly increasing, or if the curve does not pass through
        the origin.
    """

    velocity: tuple[float, ...] = field(default_factory=lambda: DEFAULT_VELOCITY)
    force: tuple[float, ...] = field(default_factory=lambda: DEFAULT_FORCE)

    def __post_init__(self) -> None:
        v = _as_table_column(self.velocity, "velocity")
        f = _as_table_column(self.force, "force")
        if len(v) != len(f):
            raise ParameterError(
                "DamperTable", "force",
                f"has {len(f)} entries but velocity has {len(v)}: the columns must be of equal length",
            )
        if len(v) < 2:
            raise ParameterError("DamperTable", "velocity", f"needs at least 2 breakpoints, got {len(v)}")
        for name, col in (("velocity", v), ("force", f)):
            for i in range(len(col) - 1):
                if not col[i + 1] > col[i]:
                    raise ParameterError(
                        "DamperTable", name,
                        f"not strictly increasing (monotonic): entry {i + 1} = {col[i + 1]!r} "
                        f"follows {col[i]!r}",
                    )
        if not (v[0] < 0.0 < v[-1] or 0.0 in v):
            raise ParameterError(
                "DamperTable", "velocity", "must span v_d = 0 (compression and rebound)"
            )
        from .model import damper_force

        f0 = damper_force(0.0, v, f)
        if abs(f0) > 1e-9 * max(1.0, max(abs(x) for x in f)):
            raise ParameterError(
                "DamperTable", "force",
                f"F_d(0) = {f0!r} N: the characteristic must pass through the origin",
            )
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "force", f)

    @classmethod
    def linear(cls, d_c: float, v_max: float = 1.5) -> DamperTable:
        """A linear damper ``F_d = d_c v_d`` (for linear checks)."""
        if not (math.isfinite(d_c) and d_c > 0):
            raise ParameterError("DamperTable", "d_c", f"{d_c!r}: must be finite and > 0 N s/m")
        return cls((-v_max, 0.0, v_max), (-d_c * v_max, 0.0, d_c * v_max))

    def __call__(self, v_d):
        """F_d(v_d) in N, linear extrapolation outside the table: a float for a number, a list for a
        sequence of velocities (m/s). The interpolation is the model's own
        (:func:`plant_fmu.model.damper_force`)."""
        from .model import damper_force

        v, f = self.velocity, self.force
        if isinstance(v_d, Iterable):
            return [damper_force(float(x), v, f) for x in v_d]
        return damper_force(float(v_d), v, f)

    def secant_range(self, v_max: float = 1.5) -> tuple[float, float]:
        """Smallest and largest secant F_d(v)/v on [-v_max, v_max] \\ {0}, in N s/m.

        On each linear piece the secant is monotonic, so its extremes lie at breakpoints,
        at ±v_max, or at v → 0 where it tends to the slope of the piece adjoining 0. This
        is the sector [d_c,min, d_c,max] of the circle criterion (22).
        """
        pts = [-v_max, v_max, *(x for x in self.velocity if abs(x) <= v_max and x != 0.0)]
        secants = [self(x) / x for x in pts]
        eps = 1e-9 * v_max
        secants += [self(eps) / eps, self(-eps) / -eps]
        return min(secants), max(secants)

    @property
    def slope_at_origin(self) -> float:
        """Mean of the two one-sided slopes at v_d = 0 (linearisation at rest), N s/m."""
        eps = 1e-9
        return (self(eps) - self(-eps)) / (2 * eps)
