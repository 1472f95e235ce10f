"""The FMI 3 view of a slave's variables, from the same declarations as the FMI 2 one (no FMI library imported).

:func:`layout` turns a slave class's :class:`~fmu_glue.declarations.Var` declarations and its
:class:`~fmu_glue.declarations.Array` groupings into the FMI 3 variables: Float64, Int32, Boolean and
String scalars with the FMI 2 value references, the arrays with the value reference of their first
member, and the independent variable ``time`` after the last one. The FMI 3 model description is
written from it (``orchestrator/fmubuild/fmi3.py``), and the FMI 3 face of the runtime
(``fmu_glue/fmi3_runtime.c``) reads :func:`table` of it at instantiation and calls
:func:`set_array`/:func:`get_array` for the arrays (parameters only; the per-step Float64 scalars go to
the slave's port as in FMI 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .declarations import Array, Var

#: FMI 3 type of each kind of slave variable.
TYPES = {"real": "Float64", "integer": "Int32", "boolean": "Boolean", "string": "String"}
#: The type codes the runtime's FMI 3 face knows (T_FLOAT64 ... in fmi3_runtime.c).
TYPE_CODES = {"Float64": 0, "Int32": 1, "Boolean": 2, "String": 3}
#: How the face reaches a variable: the slave's scalar of the same value reference, an array of the
#: slave's variables, or the independent variable (the time of the last step's end).
SCALAR, ARRAY, TIME = 0, 1, 2
CAUSALITY_CODES = {"parameter": 0, "input": 1, "output": 2, "independent": 3}


@dataclass(frozen=True)
class Variable:
    """One FMI 3 variable: ``size`` 0 for a scalar, else the fixed length of a one-dimensional array
    (``start`` then a tuple); ``slave_vrs`` the slave's value references it is made of."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    initial: str | None
    description: str
    unit: str = ""
    start: Any = None
    min: float | None = None
    max: float | None = None
    size: int = 0
    slave_vrs: tuple[int, ...] = ()
    numbers_of: bool = False  # an array of the numbers of one String parameter
    how: int = SCALAR


def variability(var: Var) -> str:
    """The variability of a slave variable, in FMI 2 and FMI 3 alike (the FMI 2 glue registers the same)."""
    if var.variability is not None:
        return var.variability
    if var.causality == "parameter":
        return "fixed"
    return "continuous" if var.kind == "real" else "discrete"


def initial(cls, var: Var) -> str | None:
    """``initial`` of a slave variable: exact parameters, calculated outputs (the ones the slave computes)."""
    if var.causality == "parameter":
        return "exact"
    if var.causality == "output":
        return "calculated" if cls._is_calculated(var) else "exact"
    return None


def _numbers(text: str, name: str) -> tuple[float, ...]:
    try:
        return tuple(float(t) for t in str(text).replace(",", " ").split())
    except ValueError:
        raise ValueError(f"{name}: start {text!r} is not a list of numbers") from None


def layout(cls) -> list[Variable]:
    """The FMI 3 variables of slave class ``cls``, in the order of its declarations (``time`` last)."""
    variables: tuple[Var, ...] = cls.variables
    vr_of = {v.name: i for i, v in enumerate(variables)}  # pythonfmu registers them in this order
    by_name = {v.name: v for v in variables}
    arrays: tuple[Array, ...] = getattr(cls, "arrays", ())
    first: dict[str, Array] = {}
    grouped: set[str] = set()
    for a in arrays:
        names = a.members or (a.numbers_of,)
        for n in names:
            if n not in by_name:
                raise ValueError(f"{cls.__name__}: array {a.name} names {n!r}, which it does not declare")
            if n in grouped:
                raise ValueError(f"{cls.__name__}: {n!r} is in two arrays")
        kinds = {by_name[n].kind for n in names}
        if (a.members and kinds != {"real"}) or (a.numbers_of and kinds != {"string"}):
            raise ValueError(f"{cls.__name__}: array {a.name}: members must be Reals, numbers_of a String")
        causalities = {by_name[n].causality for n in names}
        if causalities != {"parameter"}:
            raise ValueError(f"{cls.__name__}: array {a.name}: only parameters are grouped ({sorted(causalities)})")
        first[names[0]] = a
        grouped.update(names)
    out = []
    for v in variables:
        if v.name in first:
            a = first[v.name]
            names = a.members or (a.numbers_of,)
            if a.members:
                start = tuple(float(by_name[n].start) for n in names)
            else:
                start = _numbers(v.start, v.name)
            out.append(Variable(a.name, vr_of[v.name], "Float64", v.causality, variability(v), initial(cls, v),
                                a.description, a.unit, start, size=len(start),
                                slave_vrs=tuple(vr_of[n] for n in names), numbers_of=not a.members, how=ARRAY))
        elif v.name not in grouped:
            out.append(Variable(v.name, vr_of[v.name], TYPES[v.kind], v.causality, variability(v), initial(cls, v),
                                v.description, v.unit if v.kind == "real" else "", v.start, v.min, v.max,
                                slave_vrs=(vr_of[v.name],)))
    out.append(Variable("time", len(variables), "Float64", "independent", "continuous", None,
                        "simulation time", "s", how=TIME))
    names = [x.name for x in out]
    if len(set(names)) != len(names):
        raise ValueError(f"{cls.__name__}: FMI 3 names used twice: {sorted({n for n in names if names.count(n) > 1})}")
    return out


def table(cls) -> list[tuple[int, int, int, int, int, str]]:
    """What the runtime's FMI 3 face checks every call against: per variable ``(vr, type code, values,
    how, causality code, name)``, values 1 for a scalar."""
    return [(v.vr, TYPE_CODES[v.type], v.size or 1, v.how, CAUSALITY_CODES[v.causality], v.name)
            for v in layout(cls)]


def _array(slave, vr: int) -> Variable:
    cache = type(slave).__dict__.get("_fmi3_arrays")
    if cache is None:
        cache = {v.vr: v for v in layout(type(slave)) if v.how == ARRAY}
        type.__setattr__(type(slave), "_fmi3_arrays", cache)
    return cache[vr]


def set_array(slave, vr: int, values: list[float]) -> None:
    """fmi3SetFloat64 of the array at ``vr`` (the runtime checked its length): through the slave's
    guarded setters, which refuse what they refuse for the scalars (a fixed parameter after
    initialisation, say) and log it."""
    a = _array(slave, vr)
    if a.numbers_of:
        bad = [x for x in values if not math.isfinite(x)]
        text = " ".join(repr(float(x)) for x in values)  # repr: the shortest text that reads back exactly
        if bad:
            slave.invalid(f"fmi3SetFloat64: {a.name} = [{text}]: {bad[0]!r} is not a finite number")
            return
        slave.set_string([a.slave_vrs[0]], [text])
    else:
        slave.set_real(list(a.slave_vrs), [float(x) for x in values])


def get_array(slave, vr: int) -> list[float]:
    """fmi3GetFloat64 of the array at ``vr``: its elements (the numbers of the String, for a table)."""
    a = _array(slave, vr)
    if a.numbers_of:
        name = slave._by_vr[a.slave_vrs[0]].name
        text = getattr(slave, name)
        try:
            values = [float(t) for t in str(text).replace(",", " ").split()]
        except ValueError:
            values = []
        if len(values) != a.size:
            slave.invalid(f"fmi3GetFloat64: {a.name} holds {text!r}, not {a.size} numbers")
            return [math.nan] * a.size
        return values
    return list(slave.get_real(list(a.slave_vrs)))
