"""The SSP reader: :func:`load_ssp` reads an ``.ssp`` package, or a bare ``.ssd`` beside its FMUs,
made by us (:mod:`.writer`) or any other tool, into a :class:`~orchestrator.cosim.system.System`
for our master; every problem of the file is reported at once, naming the file and the element.

The archive and its cache are :mod:`.archive`'s, the units and connection transformations
:mod:`.units`', the bound parameter values :mod:`.parameters`'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from orchestrator.cosim.system import Connection, InstanceSpec, System
from plant_fmu.errors import InputError

from .archive import Source, open_ssd, parse_xml, resolve
from .format import (
    DEFAULT_STEP,
    FMU_TYPE,
    KINDS,
    OSP_ANNOTATION,
    SSC,
    SSD,
    VALUE_TYPES,
    children_named,
    float_or_none,
    local,
    q,
)
from .parameters import Value, read_bindings
from .units import Connector, Unit, check_transformation, read_units


@dataclass
class _Component:
    name: str
    fmu: Path | None
    connectors: dict[str, Connector]
    values: list[Value]  # bound on the component (bare names)


def load_ssp(path: str | Path) -> System:
    """The :class:`System` described by an ``.ssp`` (zip), a bare ``.ssd``, or a folder holding one.

    An ``.ssp`` is extracted to a cache folder under :func:`tempfile.gettempdir` named by the
    archive's SHA-256, which outlives the call, so the FMU paths of the system stay valid.
    A bare ``.ssd`` resolves its sources (FMUs, ``.ssv`` files) relative to its own folder.

    Each Component becomes an instance (its FMU, its bound values); values bound on the
    System use the hierarchical names ``instance.variable`` and win over the component's
    own (SSP: the higher level takes precedence). A value bound to a connector of kind
    ``input`` (or, without a connector, to an FMU input) becomes a fixed input. The step is
    the OSP annotation's ``baseStepSize`` (default 1 ms). The algorithm is ``"jacobi"``: SSP
    describes no master algorithm, and libcosim, the reference reader of these files, steps
    every slave on the outputs of the previous step (Jacobi), so that is what the file means
    in practice. The order is the Components' order in the file.

    Raises
    ------
    InputError
        One error listing every problem found, each naming the file and the element.
    """
    path = Path(path)
    src = open_ssd(path)
    root = None if src.problems else parse_xml(src.ssd, src.label, src.problems)
    if root is None:
        raise InputError("\n".join(src.problems))
    system = _read_system(root, src, path)
    if src.problems:
        raise InputError("\n".join(src.problems))
    return system


def ssp_stop_time(path: str | Path) -> float | None:
    """The ``stopTime`` of an SSP file's DefaultExperiment, or None (or a malformed file)."""
    src = open_ssd(Path(path))
    root = None if src.problems else parse_xml(src.ssd, src.label, src.problems)
    exp = None if root is None else root.find(q(SSD, "DefaultExperiment"))
    return None if exp is None else float_or_none(exp.get("stopTime"))


def _read_system(root: ET.Element, src: Source, path: Path) -> System:
    """Everything of the SSD; problems are collected in ``src.problems``."""
    where, problems = src.label, src.problems
    if root.tag != q(SSD, "SystemStructureDescription"):
        problems.append(f"{where}: root element is <{local(root.tag)}>, not ssd:SystemStructureDescription "
                        f"(namespace {SSD})")
        return System(path.stem, {}, [])
    for attr in ("name", "version"):
        if not root.get(attr):
            problems.append(f"{where}: ssd:SystemStructureDescription has no '{attr}' attribute")
    sys_el = root.find(q(SSD, "System"))
    if sys_el is None:
        problems.append(f"{where}: no ssd:System element")
        return System(path.stem, {}, [])
    units = read_units(root.find(q(SSD, "Units")), where, problems)
    components = _read_elements(sys_el, src, units)
    system_values = read_bindings(sys_el, f"{where}: System", src, units)
    connections = _read_connections(sys_el, f"{where}: Connection", components, units, problems)
    step = _read_step(root.find(q(SSD, "DefaultExperiment")), where, problems)
    instances, inputs = _assemble(components, system_values, src)
    name = sys_el.get("name") or root.get("name") or path.stem
    return System(name, instances, connections, inputs, "jacobi", list(instances), step, str(path))


def _read_elements(sys_el: ET.Element, src: Source, units: Mapping[str, Any]) -> dict[str, _Component]:
    components: dict[str, _Component] = {}
    elements = sys_el.find(q(SSD, "Elements"))
    if elements is None or len(elements) == 0:
        src.problems.append(f"{src.label}: System has no ssd:Elements (no components)")
        return components
    for i, el in enumerate(elements, 1):
        if el.tag != q(SSD, "Component"):
            src.problems.append(f"{src.label}: Elements: <{local(el.tag)}> {el.get('name', '')!r} is not supported "
                                "(only ssd:Component, no nested systems)")
            continue
        comp = _read_component(el, i, src, units)
        if comp.name in components:
            src.problems.append(f"{src.label}: Component '{comp.name}': a second component of that name")
        components[comp.name] = comp
    return components


def _read_component(el: ET.Element, index: int, src: Source, units: Mapping[str, Any]) -> _Component:
    name = el.get("name", "")
    label = f"{src.label}: Component '{name}'" if name else f"{src.label}: Component {index}"
    if not name:
        src.problems.append(f"{label}: no 'name' attribute")
    if el.get("type", FMU_TYPE) != FMU_TYPE:
        src.problems.append(f"{label}: type {el.get('type')!r} is not supported (only {FMU_TYPE})")
    if el.get("implementation", "any") not in ("any", "CoSimulation"):
        src.problems.append(f"{label}: implementation {el.get('implementation')!r}: only co-simulation is run")
    source = el.get("source")
    fmu = None
    if not source:
        src.problems.append(f"{label}: no 'source' attribute (the FMU)")
    else:
        fmu = resolve(source, src, label)
    connectors = _read_connectors(el.find(q(SSD, "Connectors")), label, units, src.problems)
    return _Component(name or f"#{index}", fmu, connectors, read_bindings(el, label, src, units))


def _read_connectors(conns: ET.Element | None, label: str, units: Mapping[str, Any],
                     problems: list[str]) -> dict[str, Connector]:
    connectors: dict[str, Connector] = {}
    for i, conn in enumerate(conns if conns is not None else [], 1):
        if conn.tag != q(SSD, "Connector"):
            problems.append(f"{label}: Connectors: unknown element <{local(conn.tag)}>")
            continue
        name, kind = conn.get("name", ""), conn.get("kind", "")
        clabel = f"{label}: Connector '{name}'" if name else f"{label}: Connector {i}"
        if not name:
            problems.append(f"{clabel}: no 'name' attribute")
        if kind not in KINDS:
            problems.append(f"{clabel}: kind {kind!r} is not one of {', '.join(KINDS)}")
        types = [c for c in conn if c.tag.startswith(f"{{{SSC}}}") and c.tag != q(SSC, "Dimension")]
        if not types:
            problems.append(f"{clabel}: no type element (ssc:Real, ssc:Integer, ssc:Boolean or ssc:String)")
        elif types[0].tag not in [q(SSC, t) for t in VALUE_TYPES]:
            problems.append(f"{clabel}: type <{local(types[0].tag)}> is not supported")
        elif types[0].get("unit") is not None and types[0].get("unit") not in units:
            problems.append(f"{clabel}: unit {types[0].get('unit')!r} is not defined in ssd:Units")
        if name in connectors:
            problems.append(f"{clabel}: a second connector of that name")
        connectors[name] = Connector(kind, types[0].get("unit") if types else None)
    return connectors


def _read_connections(sys_el: ET.Element, where: str, components: Mapping[str, _Component],
                      units: Mapping[str, Unit | None], problems: list[str]) -> list[Connection]:
    """Connections, oriented from the output connector to the input one (SSP's start/end do not say)."""
    connections = []
    conns = sys_el.find(q(SSD, "Connections"))
    for i, conn in enumerate(conns if conns is not None else [], 1):
        ends = [(conn.get(f"{e}Element"), conn.get(f"{e}Connector")) for e in ("start", "end")]
        label = f"{where} {i} ({' -> '.join(_dotted(e, c) for e, c in ends)})"
        if conn.tag != q(SSD, "Connection"):
            problems.append(f"{where}s: unknown element <{local(conn.tag)}>")
            continue
        found = [_end(e, c, label, components, problems) for e, c in ends]
        if None in found:
            continue
        kinds = [f.kind for f in found]
        if kinds == ["input", "output"]:
            ends, found = ends[::-1], found[::-1]
        elif kinds != ["output", "input"]:
            problems.append(f"{label}: connects a {kinds[0]} to a {kinds[1]} (needs an output and an input)")
            continue
        transform = check_transformation(conn, found[0], found[1], units, label, problems)
        connections.append(Connection(ends[0], ends[1], transform))
    return connections


def _dotted(element: str | None, connector: str | None) -> str:
    return f"{element or '?'}.{connector or '?'}"


def _end(element: str | None, connector: str | None, label: str, components: Mapping[str, _Component],
         problems: list[str]) -> Connector | None:
    """One end's connector, or None (and a problem) if the end names nothing known."""
    if not element:
        problems.append(f"{label}: connections to the system's own connectors are not supported "
                        "(give startElement and endElement)")
        return None
    if element not in components:
        problems.append(f"{label}: no component {element!r}")
        return None
    if connector not in components[element].connectors:
        problems.append(f"{label}: component {element!r} has no connector {connector!r}")
        return None
    return components[element].connectors[connector]


def _read_step(exp: ET.Element | None, where: str, problems: list[str]) -> float:
    """The OSP fixed step (``baseStepSize``) of the DefaultExperiment; 1 ms without one."""
    if exp is None:
        return DEFAULT_STEP
    label = f"{where}: DefaultExperiment"
    for attr in ("startTime", "stopTime"):
        if exp.get(attr) is not None and float_or_none(exp.get(attr)) is None:
            problems.append(f"{label}: {attr} {exp.get(attr)!r} is not a number")
    if float_or_none(exp.get("startTime")) not in (None, 0.0):
        problems.append(f"{label}: startTime {exp.get('startTime')} is not 0 (the master starts at t = 0)")
    step = DEFAULT_STEP
    for ann in exp.iterfind(f"{q(SSD, 'Annotations')}/{q(SSC, 'Annotation')}"):
        if ann.get("type") != OSP_ANNOTATION:
            continue
        for algorithm in children_named(ann, "Algorithm"):
            for alg in algorithm:
                step = _fixed_step(alg, f"{label}: OSP annotation", problems) or step
    return step


def _fixed_step(alg: ET.Element, label: str, problems: list[str]) -> float | None:
    if alg.tag.rpartition("}")[2] != "FixedStepAlgorithm":
        problems.append(f"{label}: unknown algorithm <{local(alg.tag)}> (only osp:FixedStepAlgorithm)")
        return None
    value = float_or_none(alg.get("baseStepSize"))
    if value is None or not (math.isfinite(value) and value > 0):
        problems.append(f"{label}: osp:FixedStepAlgorithm baseStepSize {alg.get('baseStepSize')!r} must be a "
                        "positive number of seconds")
        return None
    return value


def _assemble(components: Mapping[str, _Component], system_values: list[Value],
              src: Source) -> tuple[dict[str, InstanceSpec], dict[tuple[str, str], Any]]:
    """Instances and fixed inputs; system-level values (``instance.variable``) override the components'."""
    bound: dict[str, dict[str, Any]] = {name: {v.name: v.value for v in c.values} for name, c in components.items()}
    for v in system_values:
        inst, dot, var = v.name.partition(".")
        if not dot or not var:
            src.problems.append(f"{v.where}: a system-level name must be instance.variable")
        elif inst not in components:
            src.problems.append(f"{v.where}: no component {inst!r} ({', '.join(components)})")
        else:
            bound[inst][var] = v.value
    instances, inputs = {}, {}
    for name, comp in components.items():
        kinds = _kinds(comp, bound[name])
        params = {var: value for var, value in bound[name].items() if kinds.get(var) != "input"}
        inputs.update({(name, var): value for var, value in bound[name].items() if kinds.get(var) == "input"})
        instances[name] = InstanceSpec(name, comp.fmu or Path(f"<{name}: no FMU>"), params)
    return instances, inputs


def _kinds(comp: _Component, values: Mapping[str, Any]) -> dict[str, str]:
    """Input or not, for every bound name: the connector's kind, else the FMU variable's causality."""
    kinds = {name: c.kind for name, c in comp.connectors.items()}
    if comp.fmu is not None and any(name not in kinds for name in values):
        from orchestrator.cosim.fmu_lookup import model_description

        try:
            md = model_description(comp.fmu)
        except Exception:  # noqa: BLE001 - an unreadable FMU is reported when the system is checked
            return kinds
        kinds.update({v.name: v.causality for v in md.modelVariables if v.name not in kinds})
    return kinds
