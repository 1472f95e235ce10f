"""Units in an SSD: ``ssd:Units``/``ssv:Units`` definitions, and the transformation a connection
states checked against the conversion its connectors' units give (as the master converts).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from xml.etree import ElementTree as ET

from .format import BASE_UNITS, SSC, float_or_none, local, q


@dataclass
class Connector:
    """A component's connector as the SSD declares it: its kind and the unit of its type element."""

    kind: str
    unit: str | None


#: A unit of ``ssd:Units``: base-unit exponents (kg, m, s, A, K, mol, cd, rad), factor, offset.
Unit = tuple[tuple[int, ...], float, float]


def read_units(units_el: ET.Element | None, where: str, problems: list[str]) -> dict[str, Unit | None]:
    """The units defined in an ``ssd:Units``/``ssv:Units`` (None where the definition is broken)."""
    units: dict[str, Unit | None] = {}
    for i, unit in enumerate(units_el if units_el is not None else [], 1):
        if unit.tag != q(SSC, "Unit"):
            problems.append(f"{where}: Units: unknown element <{local(unit.tag)}> (expected ssc:Unit)")
            continue
        name = unit.get("name")
        label = f"{where}: Unit '{name}'" if name else f"{where}: Unit {i}"
        if not name:
            problems.append(f"{label}: no 'name' attribute")
        for child in unit:
            if child.tag not in (q(SSC, "BaseUnit"), q(SSC, "Annotations")):
                problems.append(f"{label}: unknown element <{local(child.tag)}> (expected ssc:BaseUnit)")
        base = unit.find(q(SSC, "BaseUnit"))
        if base is None:
            problems.append(f"{label}: no ssc:BaseUnit")
        units[name or ""] = None if base is None else _base_unit(base, label, problems)
    return units


def _base_unit(base: ET.Element, label: str, problems: list[str]) -> Unit | None:
    """An ``ssc:BaseUnit`` as (exponents, factor, offset); None (and problems) if broken."""
    n = len(problems)
    for attr in base.attrib:
        if attr not in (*BASE_UNITS, "factor", "offset"):
            problems.append(f"{label}: ssc:BaseUnit has an unknown attribute {attr!r} "
                            f"(known: {', '.join(BASE_UNITS)}, factor, offset)")
    exponents = []
    for attr in BASE_UNITS:
        try:
            exponents.append(int(base.get(attr, "0")))
        except ValueError:
            problems.append(f"{label}: ssc:BaseUnit {attr}={base.get(attr)!r} is not a whole number")
    scale = [float_or_none(base.get(attr, default)) for attr, default in (("factor", "1"), ("offset", "0"))]
    for attr, value in zip(("factor", "offset"), scale):
        if value is None:
            problems.append(f"{label}: ssc:BaseUnit {attr}={base.get(attr)!r} is not a number")
    if len(problems) > n:
        return None
    return tuple(exponents), scale[0], scale[1]


def check_transformation(conn: ET.Element, out: Connector, into: Connector, units: Mapping[str, Unit | None],
                          label: str, problems: list[str]) -> tuple[float, float] | None:
    """The connection's stated transformation ``(a, b)``, or None where the master converts by units.

    The master converts ``v_in = a v_out + b`` by the FMUs' units (identity where a side has
    none), or applies a connection's own transformation instead
    (:class:`~orchestrator.cosim.system.Connection`). The SSD may therefore give no
    transformation (automatic conversion), one equal to that conversion (with
    ``suppressUnitConversion="true"``, or between equal units), or, with
    ``suppressUnitConversion="true"``, any ``ssc:LinearTransformation`` as the whole conversion
    (a force in N into a voltage in V, say).
    """
    others = [c for c in conn if c.tag.endswith("Transformation") and c.tag != q(SSC, "LinearTransformation")]
    if others:
        problems.append(f"{label}: <{local(others[0].tag)}> is not supported (only ssc:LinearTransformation)")
        return None
    linear = conn.find(q(SSC, "LinearTransformation"))
    suppress = conn.get("suppressUnitConversion", "false").strip() in ("true", "1")
    given = None
    if linear is not None:
        given = tuple(float_or_none(linear.get(attr, default)) for attr, default in (("factor", "1"),
                                                                                     ("offset", "0")))
        if None in given or not all(math.isfinite(g) for g in given):
            problems.append(f"{label}: ssc:LinearTransformation factor/offset "
                            f"{linear.get('factor')!r}/{linear.get('offset')!r} are not finite numbers")
            return None
    expected = _conversion(out.unit, into.unit, units)
    if expected is None:
        if given is not None and suppress:
            return given  # the whole conversion, stated
        if units.get(out.unit) is not None and units.get(into.unit) is not None:  # both defined and sound
            problems.append(f"{label}: units {out.unit} -> {into.unit} are incompatible (different base units)")
        return None  # an undefined or broken unit is reported with its connector or its definition
    if given is None:
        given = (1.0, 0.0) if suppress else expected
    elif not suppress and expected != (1.0, 0.0):
        problems.append(f"{label}: an ssc:LinearTransformation on top of the automatic conversion "
                        f"{out.unit} -> {into.unit}: give suppressUnitConversion=\"true\" and the whole "
                        "conversion as the transformation")
        return None
    if all(math.isclose(g, e, rel_tol=1e-12, abs_tol=1e-15) for g, e in zip(given, expected)):
        return None
    if linear is not None and suppress:
        return given
    problems.append(f"{label}: transforms x {given[0]:.10g} + {given[1]:.10g}, but the units convert "
                    f"{out.unit or 'none'} -> {into.unit or 'none'} by x {expected[0]:.10g} + "
                    f"{expected[1]:.10g}; to state another transformation give suppressUnitConversion=\"true\" "
                    "and an ssc:LinearTransformation")
    return None


def _conversion(out: str | None, into: str | None, units: Mapping[str, Unit | None]) -> tuple[float, float] | None:
    """``(a, b)`` of ``v_in = a v_out + b`` between two units as the master converts; None if it cannot."""
    if not out or not into or out == into:
        return 1.0, 0.0
    s, t = units.get(out), units.get(into)
    if s is None or t is None or s[0] != t[0]:
        return None
    return s[1] / t[1], (s[2] - t[2]) / t[1]
