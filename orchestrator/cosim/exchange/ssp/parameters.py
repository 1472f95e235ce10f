"""Parameter values bound in an SSD: ``ssd:ParameterBindings`` of the system or a component, their
``ssv:ParameterSet`` from a ``.ssv`` file or inline, each value typed as its ``ssv:`` element says; an
SSP 2.0 array parameter (an ``ssc:Dimension`` beside its ``ssv:Real``) as a list of its values.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any
from xml.etree import ElementTree as ET

from .archive import Source, parse_xml, resolve
from .format import PARAMETER_SET_TYPE, SSC, SSD, SSV, VALUE_TYPES, local, q
from .units import read_units


@dataclass
class Value:
    name: str  # as bound, with the binding's prefix
    value: Any
    where: str  # "file: ... Parameter 'x'" for messages


def read_bindings(el: ET.Element, label: str, src: Source, units: Mapping[str, Any]) -> list[Value]:
    """The values of an element's ``ssd:ParameterBindings``, later bindings after earlier ones."""
    values: list[Value] = []
    bindings = el.find(q(SSD, "ParameterBindings"))
    for i, pb in enumerate(bindings if bindings is not None else [], 1):
        blabel = f"{label}: ParameterBinding {i}"
        if pb.tag != q(SSD, "ParameterBinding"):
            src.problems.append(f"{label}: ParameterBindings: unknown element <{local(pb.tag)}>")
            continue
        if pb.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
            src.problems.append(f"{blabel}: type {pb.get('type')!r} is not supported (only {PARAMETER_SET_TYPE})")
            continue
        if pb.get("sourceBase", "SSD") != "SSD":
            src.problems.append(f"{blabel}: sourceBase {pb.get('sourceBase')!r} is not supported (only SSD)")
            continue
        if pb.find(q(SSD, "ParameterMapping")) is not None:
            src.problems.append(f"{blabel}: ssd:ParameterMapping is not supported")
        pset, where = _binding_parameter_set(pb, blabel, src)
        if pset is not None:
            prefix = pb.get("prefix", "")
            values += [Value(prefix + v.name, v.value, v.where) for v in _read_parameter_set(pset, where, src, units)]
    return values


def _binding_parameter_set(pb: ET.Element, blabel: str, src: Source) -> tuple[ET.Element | None, str]:
    """A binding's ``ssv:ParameterSet`` (from its source file or inline), and how to name it."""
    source = pb.get("source")
    if source:
        file = resolve(source, src, blabel)
        if file is None:
            return None, blabel
        root = parse_xml(file, src.name(file), src.problems)
        return root, src.name(file)
    inline = pb.find(q(SSD, "ParameterValues"))
    pset = inline.find(q(SSV, "ParameterSet")) if inline is not None else None
    if pset is None:
        src.problems.append(f"{blabel}: neither a 'source' nor inline ssd:ParameterValues/ssv:ParameterSet")
    return pset, f"{blabel}: ParameterValues"


def _read_parameter_set(pset: ET.Element, where: str, src: Source, units: Mapping[str, Any]) -> list[Value]:
    if pset.tag != q(SSV, "ParameterSet"):
        src.problems.append(f"{where}: root element is <{local(pset.tag)}>, not ssv:ParameterSet (namespace {SSV})")
        return []
    params = pset.find(q(SSV, "Parameters"))
    if params is None:
        src.problems.append(f"{where}: ssv:ParameterSet has no ssv:Parameters")
        return []
    units = {**units, **read_units(pset.find(q(SSV, "Units")), where, src.problems)}
    values = []
    for i, param in enumerate(params, 1):
        name = param.get("name", "")
        plabel = f"{where}: Parameter '{name}'" if name else f"{where}: Parameter {i}"
        if param.tag != q(SSV, "Parameter"):
            src.problems.append(f"{where}: Parameters: unknown element <{local(param.tag)}>")
            continue
        if not name:
            src.problems.append(f"{plabel}: no 'name' attribute")
        typed = [c for c in param if c.tag.startswith(f"{{{SSV}}}")]
        if len(typed) != 1:
            src.problems.append(f"{plabel}: needs exactly one value element (ssv:Real, ssv:Integer, ssv:Boolean or "
                                f"ssv:String), has {len(typed)}")
            continue
        dims = param.findall(q(SSC, "Dimension"))
        if dims:
            value = _parse_array(typed[0], dims, plabel, src.problems)
        else:
            value = _parse_value(typed[0], plabel, units, src.problems)
        if value is not None and name:
            values.append(Value(name, value, plabel))
    return values


def _parse_array(el: ET.Element, dims: list[ET.Element], plabel: str, problems: list[str]) -> list[float] | None:
    """An SSP 2.0 array parameter: an ``ssv:Real`` (or ``ssv:Float64``) whose ``value`` lists the elements,
    space-separated, with one ``ssc:Dimension`` of fixed ``size``; None (and a problem) otherwise."""
    kind = el.tag.rpartition("}")[2]
    if kind not in ("Real", "Float64"):
        problems.append(f"{plabel}: an array of ssv:{kind} is not supported (only ssv:Real or ssv:Float64 arrays)")
        return None
    if len(dims) != 1 or not (dims[0].get("size") or "").isdigit():
        problems.append(f"{plabel}: an array parameter needs one ssc:Dimension with a fixed 'size' "
                        f"({len(dims)} given)")
        return None
    size, text = int(dims[0].get("size")), el.get("value") or ""
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        problems.append(f"{plabel}: ssv:{kind} value {text!r} is not a list of numbers")
        return None
    if len(values) != size:
        problems.append(f"{plabel}: ssv:{kind} holds {len(values)} values, its ssc:Dimension says {size}")
        return None
    return values


def _parse_value(el: ET.Element, plabel: str, units: Mapping[str, Any], problems: list[str]) -> Any:
    """The Python value of an ``ssv:Real``/``Integer``/``Boolean``/``String``; None (and a problem) if bad."""
    kind = el.tag.rpartition("}")[2]
    text = el.get("value")
    if kind not in VALUE_TYPES:
        problems.append(f"{plabel}: <{local(el.tag)}> values are not supported")
        return None
    if text is None:
        problems.append(f"{plabel}: ssv:{kind} has no 'value' attribute")
        return None
    if el.get("unit") is not None and el.get("unit") not in units:
        problems.append(f"{plabel}: unit {el.get('unit')!r} is not defined in a Units element")
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return {"true": True, "1": True, "false": False, "0": False}[text.strip()]
        return text
    except (ValueError, KeyError):
        what = {"Real": "a number", "Integer": "a whole number", "Boolean": "true, false, 1 or 0"}[kind]
        problems.append(f"{plabel}: ssv:{kind} value {text!r} is not {what}")
        return None
