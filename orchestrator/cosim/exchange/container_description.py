"""The container's ``modelDescription.xml`` as the toolbox writes it, completed from the embedded FMUs.

The FMU Manipulation Toolbox 2.0 copies each exposed variable's name, type, causality,
variability, start and description, but no unit, display unit or bounds, and no
``UnitDefinitions``; its ``InitialUnknowns`` list every output, also those with
``initial="exact"``, which FMI 2.0 (2.2.8) and 3.0 leave out (``fmpy validate`` fails on it).
:func:`complete_description` adds to every variable the ``unit``, ``displayUnit``, ``min``,
``max`` and ``nominal`` of the embedded variable it stands for (a container variable
``<instance>.<variable>``, a link ``<embedded fmu>.<output>``), the ``UnitDefinitions`` of the
units used (as the embedded FMUs define them; two FMUs defining one unit differently are
refused), and keeps in ``InitialUnknowns`` the outputs whose ``initial`` is ``approx`` or
``calculated``. Everything else is left as the toolbox wrote it. FMI 2.0 and 3.0.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

from plant_fmu.errors import InputError

#: Attributes copied from the embedded variable, on the type element (FMI 2) or the variable (FMI 3).
COPIED = ("unit", "displayUnit", "min", "max", "nominal")
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def unit_element(unit) -> ET.Element:
    """``<Unit>`` (FMI 2.0 and 3.0 share its form) of one of fmpy's ``Unit`` objects."""
    e = ET.Element("Unit", {"name": unit.name})
    b = unit.baseUnit
    if b is not None:
        attrs = {k: str(getattr(b, k)) for k in _BASE if getattr(b, k, 0)}
        if float(b.factor) != 1.0:
            attrs["factor"] = repr(float(b.factor))
        if float(b.offset) != 0.0:
            attrs["offset"] = repr(float(b.offset))
        ET.SubElement(e, "BaseUnit", attrs)
    for d in getattr(unit, "displayUnits", None) or []:
        ET.SubElement(e, "DisplayUnit", {"name": d.name, "factor": repr(float(d.factor)),
                                         "offset": repr(float(d.offset))})
    return e


def _unit_key(unit) -> tuple:
    b = unit.baseUnit
    base = None if b is None else (tuple(getattr(b, k, 0) for k in _BASE), float(b.factor), float(b.offset))
    return base, tuple((d.name, float(d.factor), float(d.offset)) for d in getattr(unit, "displayUnits", None) or [])


def _value(v: Any) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)


def complete_description(xml: bytes, stands_for: Mapping[str, tuple[Any, Any]]) -> bytes:
    """``xml`` (the toolbox's container model description, FMI 2.0 or 3.0) with what the embedded FMUs declare.

    ``stands_for`` maps each container variable's name to ``(model description, variable)`` of the
    embedded FMU variable it stands for, as fmpy reads them. A variable of the container that is in
    neither ``stands_for`` nor the toolbox's own (``time``, ``container.*``) is an error of the
    caller (AssertionError): every variable must get its declaration."""
    root = ET.fromstring(xml)
    fmi3 = root.get("fmiVersion", "").startswith("3")
    variables = root.find("ModelVariables")
    units: dict[str, Any] = {}
    where: dict[str, str] = {}
    index: dict[str, int] = {}
    for pos, var in enumerate(variables, start=1):
        name = var.get("name")
        index[name] = pos
        if name == "time" or name.startswith("container."):
            continue
        assert name in stands_for, f"container variable {name!r} stands for no embedded variable"
        md, src = stands_for[name]
        typed = var if fmi3 else next(iter(var))
        if src.description and not var.get("description"):
            var.set("description", src.description)
        for attr in COPIED:
            value = getattr(src, attr, None)
            if value is not None and value != "" and (attr not in ("unit", "displayUnit", "nominal")
                                                      or typed.tag in ("Real", "Float64", "Float32")):
                typed.set(attr, _value(value))
        if src.unit:
            unit = next((u for u in getattr(md, "unitDefinitions", None) or [] if u.name == src.unit), None)
            if unit is not None:
                if src.unit in units and _unit_key(units[src.unit]) != _unit_key(unit):
                    raise InputError(f"unit {src.unit!r}: {where[src.unit]} and {md.modelName} define it differently; "
                                     "a container declares each unit once")
                units.setdefault(src.unit, unit)
                where.setdefault(src.unit, md.modelName)
    if units:
        old = root.find("UnitDefinitions")
        if old is not None:
            root.remove(old)
        defs = ET.Element("UnitDefinitions")
        defs.extend(unit_element(units[n]) for n in sorted(units))
        after = [i for i, e in enumerate(root) if e.tag in ("ModelExchange", "CoSimulation", "ScheduledExecution")]
        root.insert(after[-1] + 1 if after else 0, defs)
    _initial_unknowns(root, fmi3, index)
    body = ET.tostring(root, encoding="unicode")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + body + "\n").encode("utf-8")


def _calculated(var: ET.Element) -> bool:
    return var.get("causality") == "output" and var.get("initial", "calculated") in ("approx", "calculated")


def _initial_unknowns(root: ET.Element, fmi3: bool, index: Mapping[str, int]) -> None:
    """Keep in the initial unknowns only the outputs with ``initial`` approx or calculated (FMI 2.0 2.2.8; 3.0
    2.4.8), in their order."""
    structure = root.find("ModelStructure")
    if structure is None:
        return
    variables = list(root.find("ModelVariables"))
    if fmi3:
        by_vr = {v.get("valueReference"): v for v in variables}
        for e in list(structure.findall("InitialUnknown")):
            if not _calculated(by_vr[e.get("valueReference")]):
                structure.remove(e)
        return
    unknowns = structure.find("InitialUnknowns")
    if unknowns is None:
        return
    for e in list(unknowns):
        if not _calculated(variables[int(e.get("index")) - 1]):
            unknowns.remove(e)
    if not len(unknowns):
        structure.remove(unknowns)
