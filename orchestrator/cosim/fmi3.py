"""FMI 3.0 co-simulation FMUs in the master: their model descriptions in the master's terms, and their parameters.

The master reads every FMU's model description through
:func:`~orchestrator.cosim.fmu_lookup.model_description`, which gives it in the master's terms
(:func:`scalar_view`). For an FMI 3 FMU it names the types as FMI 2 does (Float64 is ``Real``, Int32
``Integer``: the master's checks, units and records take both versions alike) and adds, for every
one-dimensional Float64 array parameter, its elements by the FMI 2 names of the bundle (``k_lqr_1``
is ``k_lqr[1]``, as the FMI 2 FMU names that gain): a system, a sweep or ``--set`` written for the
FMI 2 bundle runs on the FMI 3 one unchanged. :func:`array_values` turns a value given for a whole
array (a list, or numbers in a string as the FMI 2 damper table has them) into its elements.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from plant_fmu.errors import InputError

#: FMI 2 names of the FMI 3 types the master couples and sets.
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


def is_fmi3(md) -> bool:
    """Whether ``md`` (fmpy's model description) is of an FMI 3 FMU."""
    return str(md.fmiVersion).startswith("3.")


def _element_class():
    from fmpy.model_description import ModelVariable

    class ArrayElement(ModelVariable):
        """Element ``index`` (from 0) of the FMI 3 array variable ``array``, under its FMI 2 name."""

    return ArrayElement


_ELEMENT: list = []


def array_size(v) -> int | None:
    """The length of a one-dimensional array variable of fixed size, or None (a scalar, or another array)."""
    dims = getattr(v, "dimensions", None) or []
    if len(dims) != 1 or dims[0].start is None:
        return None
    return int(dims[0].start)


def scalar_view(md):
    """``md`` with the FMI 3 types named as in FMI 2 and the elements of the Float64 array parameters
    added (idempotent; an FMI 2 model description is returned as it is)."""
    if not is_fmi3(md):
        return md
    if not _ELEMENT:
        _ELEMENT.append(_element_class())
    names = {v.name for v in md.modelVariables}
    for v in list(md.modelVariables):
        v.type = FMI2_TYPES.get(v.type, v.type)
        n = array_size(v)
        if n is None or v.type != "Real" or v.causality != "parameter" or isinstance(v, _ELEMENT[0]):
            continue
        starts = str(v.start).split() if v.start is not None else []
        for i in range(n):
            name = f"{v.name}_{i + 1}"
            if name in names:
                continue
            e = _ELEMENT[0](name=name, valueReference=v.valueReference, type="Real",
                            description=f"{v.name}[{i + 1}]: {v.description or ''}".rstrip(": "),
                            causality=v.causality, variability=v.variability, initial=v.initial)
            e.unit = v.unit
            e.start = starts[i] if i < len(starts) else None
            e.array, e.index, e.size = v, i, n
            md.modelVariables.append(e)
            names.add(name)
    return md


def is_element(v) -> bool:
    """Whether ``v`` is an array element that :func:`scalar_view` added."""
    return bool(_ELEMENT) and isinstance(v, _ELEMENT[0])


def array_values(value: Any, size: int, where: str) -> list[float]:
    """A whole array's ``size`` values from a list of numbers or a string of them (space or comma separated)."""
    if isinstance(value, str):
        parts = value.replace(",", " ").split()
    elif isinstance(value, Sequence):
        parts = list(value)
    else:
        raise InputError(f"{where} = {value!r}: needs {size} numbers (a list, or a string of numbers)")
    try:
        out = [float(x) for x in parts if not isinstance(x, bool)]
    except (TypeError, ValueError):
        raise InputError(f"{where} = {value!r}: needs {size} numbers") from None
    if len(out) != len(parts) or len(out) != size:
        raise InputError(f"{where}: {len(parts)} values given, the array has {size}")
    bad = [x for x in out if not math.isfinite(x)]
    if bad:
        raise InputError(f"{where}: {bad[0]!r} is not a finite number")
    return out
