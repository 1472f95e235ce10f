"""The SSP writer: :func:`write_ssp` packs a system into ``DIR/<name>.ssp``, a zip holding
``SystemStructure.ssd`` and ``resources/`` with copies of the FMUs and the parameter set
``resources/<name>.ssv`` (:mod:`.reader` reads it back, or any tool's).

What libcosim (the OSP master behind ``libcosimpy``) needs, from its SSP parser
(``src/cosim/ssp/ssp_parser.cpp``) and confirmed by experiment with libcosimpy 0.0.6:

* the XML prefixes spelled ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:`` (it reads element names
  with boost property_tree, not namespaces), with every namespace declared on the root;
* the step as ``DefaultExperiment/ssd:Annotations/ssc:Annotation[@type="com.opensimulationplatform"]/
  osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize`` in seconds (osp =
  ``http://opensimulationplatform.com/SSP/OSPAnnotations``); without it the execution has no
  algorithm and libcosimpy 0.0.6 crashes (segmentation fault) on the first step; an attribute
  on ``osp:Algorithm`` (even ``xmlns``) makes it refuse the file ("unknown algorithm");
* parameter values bound on each Component, with the bare variable names: a ParameterBinding
  on the System, and the ``prefix`` attribute, are ignored (no error, the values just never
  reach the FMUs); inline ``ssd:ParameterValues`` and ``.ssv`` files both work.

So the package carries each value twice, equal: the System binds ``resources/<name>.ssv``
with the hierarchical names ``instance.variable`` (the form SSP tools read), and every
Component binds its own values inline (the form libcosim reads). Where both give a value,
SSP's precedence rule (the higher level wins) picks the system's; they are the same.
Fixed input values travel as parameter values of those inputs, as SSP allows; time
functions cannot be expressed and are refused. A connection whose units the master converts
(``v_in = a v_out + b``) carries ``suppressUnitConversion="true"`` and an
``ssc:LinearTransformation`` with that factor and offset: libcosim converts no units, but
applies the transformation, and other tools then do not convert twice. A connection with a
transformation of its own (a controller's force turned into the actuator's voltage) is written
the same way, and read back as such.

The components may be FMI 3.0 FMUs (``suspension export SCENARIO --fmi 3``: the FMUs of
``fmus/fmi3/``); their scalars bind as an FMI 2 FMU's do (``ssc:Real``/``ssv:Real`` for Float64,
``Integer`` for Int32). SSP 1.0 cannot bind an element of an FMI 3 array, nor a whole one: a
connector and a parameter name must each match one variable (``<ScalarVariable>``), and
``ssv:Real`` holds one ``xs:double`` (SystemStructureParameterValues.xsd 1.0). SSP 2.0 binds a whole
array: the parameter's values space-separated in row-major order with an ``ssc:Dimension`` of its
size (``ssv:Parameter`` and ``ssd:Connector`` take ``ssc:Dimension`` elements, version ``2.0``, the
same namespaces). So a system that sets an array parameter of an FMI 3 FMU (``controller.k_lqr``,
or one element by its FMI 2 name ``controller.k_lqr_1``) is written as SSP 2.0 with the whole array
(an element set: the FMU's start values with that element replaced); every other package stays SSP 1.0.
"""

from __future__ import annotations

import math
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from urllib.parse import quote
from xml.etree import ElementTree as ET

from orchestrator.cosim.fmi3 import array_size, array_values, is_element
from orchestrator.cosim.fmu_lookup import file_sha256
from orchestrator.cosim.system import InstanceSpec, System
from orchestrator.cosim.system_check import check_system
from orchestrator.cosim.values import coupling, fmi_value
from plant_fmu.errors import InputError

from .format import (
    BASE_UNITS,
    FMU_TYPE,
    OSP,
    OSP_ANNOTATION,
    PREFIXES,
    SAFE_NAME,
    SSC,
    SSD,
    SSD_FILE,
    SSV,
    q,
    xs_double,
)


def write_ssp(system: System, dest_dir: Path, name: str | None = None, stop_time: float | None = None) -> Path:
    """Write ``dest_dir/<name>.ssp`` for ``system``; the path written is returned.

    Parameters
    ----------
    system : System
        Checked with :func:`~orchestrator.cosim.system_check.check_system` first.
    dest_dir : Path
        Created if missing. The archive is written to a temporary file there and moved
        into place, so a reader never sees half a package.
    name : str, optional
        File name without ``.ssp`` and name of the SSD and of the parameter set; letters,
        digits, ``.``, ``_`` and ``-``. Defaults to ``system.name``.
    stop_time : float, optional
        Written as the DefaultExperiment's ``stopTime``.

    Raises
    ------
    InputError
        Listing every problem: those of ``check_system``, inputs given as time functions
        (SSP holds values, not functions of time), values that do not fit their variable's
        type, units without or with conflicting definitions, a bad name or stop time.
    """
    name = system.name if name is None else name
    problems, mds = check_system(system)
    problems += _time_function_problems(system)
    problems += _export_problems(system, mds, name, stop_time) if len(mds) == len(system.instances) else []
    if problems:
        raise InputError("\n".join(problems))
    values = _bound_values(system, mds)
    version = "2.0" if any(isinstance(v, list) for vs in values.values() for v in vs.values()) else "1.0"
    types = {inst: {v.name: v.type for v in md.modelVariables} for inst, md in mds.items()}
    ssd = _ssd(system, mds, name, stop_time, values, version)
    ssv = _parameter_set(name, {f"{i}.{var}": (types[i][var], v) for i, vs in values.items() for var, v in vs.items()},
                         version)
    members: dict[str, bytes | Path] = {SSD_FILE: _xml_bytes(ssd), f"resources/{name}.ssv": _xml_bytes(ssv)}
    members.update({f"resources/{inst.fmu.name}": inst.fmu for inst in system.instances.values()})  # names checked
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    return _write_zip(dest_dir / f"{name}.ssp", members)


def _bound_values(system: System, mds: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """:func:`_values` as the package binds them: an FMI 3 array parameter set whole, or by one element's FMI 2
    name (``k_lqr_1``), becomes the whole array's values (a list, in the order the master would set them: the
    FMU's start values, then what the system gives); every other value as it is."""
    out: dict[str, dict[str, Any]] = {}
    for inst, vs in _values(system).items():
        by_name = {v.name: v for v in mds[inst].modelVariables}
        bound: dict[str, Any] = {}
        for var, value in vs.items():
            v = by_name[var]
            if is_element(v):
                array = bound.get(v.array.name)
                if not isinstance(array, list):
                    array = array_values(v.array.start, v.size, f"{inst}.{v.array.name}")
                array[v.index] = float(value)
                bound[v.array.name] = array
            elif array_size(v) is not None:
                bound[var] = array_values(value, array_size(v), f"{system.source}: {inst}.{var}")
            else:
                bound[var] = value
        out[inst] = bound
    return out


def _export_problems(system: System, mds: Mapping[str, Any], name: str, stop_time: float | None) -> list[str]:
    """Values that do not fit their type, units, clashing FMU names, a bad name or stop time."""
    src = system.source
    problems = []
    if not SAFE_NAME.fullmatch(name):
        problems.append(f"{src}: SSP name {name!r}: use letters, digits, '.', '_' and '-' only (it names files)")
    if stop_time is not None and not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time)
                                      and stop_time > 0):
        problems.append(f"{src}: stop time {stop_time!r} must be a positive number of seconds")
    for inst, vs in _values(system).items():
        by_name = {v.name: v for v in mds[inst].modelVariables}
        for var, value in vs.items():
            if var not in by_name:
                continue  # check_system reported it
            size = None if is_element(by_name[var]) else array_size(by_name[var])
            try:
                if size is not None:  # a whole FMI 3 array
                    array_values(value, size, f"{src}: {inst}.{var}")
                else:
                    _value_text(by_name[var].type, value, f"{src}: {inst}.{var}")
            except InputError as exc:
                problems.append(str(exc))
    problems += _unit_table(system, mds)[1]
    by_name: dict[str, Path] = {}
    for inst in system.instances.values():
        other = by_name.setdefault(inst.fmu.name, inst.fmu)
        if other.resolve() != inst.fmu.resolve() and file_sha256(other) != file_sha256(inst.fmu):
            problems.append(f"{src}: instances.{inst.name}: {inst.fmu} and {other} differ but share the name "
                            f"{inst.fmu.name}; resources/ needs distinct file names")
    return problems


def _time_function_problems(system: System) -> list[str]:
    """Inputs given as time functions: SSP has no way to say them."""
    return [f"{system.source}: inputs.{inst}.{var}: is a time function "
            f"({_describe(value)}); SSP holds no time functions, "
            "only values (give a constant, or drive the input from an FMU)"
            for (inst, var), value in system.inputs.items() if not isinstance(value, (int, float, bool, str))]


def _describe(value: Any) -> str:
    return f"kind {value.get('kind')!r}" if isinstance(value, dict) else repr(value)


def _values(system: System) -> dict[str, dict[str, Any]]:
    """Per instance, the values to bind: its parameters, then its inputs' fixed values."""
    values = {inst: dict(spec.parameters) for inst, spec in system.instances.items()}
    for (inst, var), value in system.inputs.items():
        if isinstance(value, (int, float, bool, str)):
            values[inst][var] = value
    return values


def _value_text(fmi_type: str, value: Any, where: str = "value") -> str:
    """``value`` as the text of an SSV ``value`` attribute (a list: an array's values, space-separated, SSP 2.0);
    InputError where the master would refuse it."""
    if isinstance(value, list):
        return " ".join(xs_double(float(x)) for x in value)
    converted = fmi_value(fmi_type, value, where)
    if fmi_type == "Real":
        return xs_double(converted)
    if fmi_type == "Boolean":
        return "true" if converted else "false"
    return str(converted)


def _unit_table(system: System, mds: Mapping[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """The unit definitions (fmpy BaseUnit) of the connectors' units, and problems with them."""
    table: dict[str, Any] = {}
    owner: dict[str, str] = {}
    problems = []
    for inst, md in mds.items():
        defs = {u.name: u.baseUnit for u in md.unitDefinitions}
        for v in _connector_variables(system.instances[inst], md):
            if not v.unit or v.type != "Real":
                continue
            if v.unit not in defs:
                problems.append(f"{system.source}: {inst}.{v.name}: unit {v.unit!r} has no UnitDefinition in "
                                f"{system.instances[inst].fmu.name} (SSP units need their base units)")
            elif v.unit not in table:
                table[v.unit], owner[v.unit] = defs[v.unit], system.instances[inst].fmu.name
            elif _base_unit_attrs(table[v.unit]) != _base_unit_attrs(defs[v.unit]):
                problems.append(f"{system.source}: unit {v.unit!r} is defined differently in {owner[v.unit]} and "
                                f"{system.instances[inst].fmu.name}")
    return table, sorted(set(problems))


def _base_unit_attrs(base: Any) -> dict[str, str]:
    """The non-default attributes of an ``ssc:BaseUnit`` for an fmpy BaseUnit (None: dimensionless)."""
    if base is None:
        return {}
    attrs = {k: str(int(getattr(base, k))) for k in BASE_UNITS if getattr(base, k)}
    if float(base.factor) != 1.0:
        attrs["factor"] = xs_double(float(base.factor))
    if float(base.offset) != 0.0:
        attrs["offset"] = xs_double(float(base.offset))
    return attrs


def _connector_variables(inst: InstanceSpec, md: Any) -> list[Any]:
    """The variables an instance shows as connectors: inputs, outputs and the parameters set (an FMI 3 array
    whole, also where one of its elements is set)."""
    arrays = {v.array.name for v in md.modelVariables if is_element(v) and v.name in inst.parameters}
    return [v for v in md.modelVariables if not is_element(v) and (
        v.causality in ("input", "output")
        or (v.causality == "parameter" and (v.name in inst.parameters or v.name in arrays)))]


def _ssd(system: System, mds: Mapping[str, Any], name: str, stop_time: float | None,
         values: Mapping[str, Mapping[str, Any]], version: str = "1.0") -> ET.Element:
    """The ``ssd:SystemStructureDescription`` element (schema order of children kept)."""
    root = ET.Element(q(SSD, "SystemStructureDescription"),
                      {"name": name, "version": version,
                       "generationTool": "adaptive-suspension orchestrator.cosim.exchange.ssp"})
    sys_el = ET.SubElement(root, q(SSD, "System"), {"name": system.name})
    bindings = ET.SubElement(sys_el, q(SSD, "ParameterBindings"))  # before Elements: TElement's part first
    ET.SubElement(bindings, q(SSD, "ParameterBinding"), {"source": f"resources/{name}.ssv"})
    elements = ET.SubElement(sys_el, q(SSD, "Elements"))
    for inst, spec in system.instances.items():
        elements.append(_component(spec, mds[inst], name, values[inst], version))
    if system.connections:
        conns = ET.SubElement(sys_el, q(SSD, "Connections"))
        conversions = coupling(system, mds)[2]
        for c in system.connections:
            conn = ET.SubElement(conns, q(SSD, "Connection"), {"startElement": c.source[0],
                                                                "startConnector": c.source[1],
                                                                "endElement": c.target[0], "endConnector": c.target[1]})
            if c in conversions:  # the master's unit conversion, spelled out (libcosim converts no units)
                factor, offset = conversions[c]
                conn.set("suppressUnitConversion", "true")
                ET.SubElement(conn, q(SSC, "LinearTransformation"),
                              {"factor": xs_double(factor), "offset": xs_double(offset)})
    units = _unit_table(system, mds)[0]
    if units:
        units_el = ET.SubElement(root, q(SSD, "Units"))
        for unit, base in units.items():
            unit_el = ET.SubElement(units_el, q(SSC, "Unit"), {"name": unit})
            ET.SubElement(unit_el, q(SSC, "BaseUnit"), _base_unit_attrs(base))
    root.append(_default_experiment(system.step, stop_time))
    return root


def _component(spec: InstanceSpec, md: Any, set_name: str, values: Mapping[str, Any],
               version: str = "1.0") -> ET.Element:
    """One ``ssd:Component``: connectors (an array one with its ``ssc:Dimension``, SSP 2.0), and its values bound
    inline with bare names (for libcosim)."""
    comp = ET.Element(q(SSD, "Component"), {"name": spec.name, "source": "resources/" + quote(spec.fmu.name),
                                             "type": FMU_TYPE, "implementation": "CoSimulation"})
    connectors = ET.SubElement(comp, q(SSD, "Connectors"))
    for v in _connector_variables(spec, md):
        conn = ET.SubElement(connectors, q(SSD, "Connector"), {"name": v.name, "kind": v.causality})
        ET.SubElement(conn, q(SSC, v.type), {"unit": v.unit} if v.unit and v.type == "Real" else {})
        if array_size(v) is not None:
            ET.SubElement(conn, q(SSC, "Dimension"), {"size": str(array_size(v))})
    if values:
        types = {v.name: v.type for v in md.modelVariables}
        binding = ET.SubElement(ET.SubElement(comp, q(SSD, "ParameterBindings")), q(SSD, "ParameterBinding"))
        inline = ET.SubElement(binding, q(SSD, "ParameterValues"))
        inline.append(_parameter_set(set_name, {var: (types[var], value) for var, value in values.items()}, version))
    return comp


def _parameter_set(name: str, values: Mapping[str, tuple[str, Any]], version: str = "1.0") -> ET.Element:
    """An ``ssv:ParameterSet`` of ``{parameter name: (FMI type, value)}``; a list value is an array parameter
    (its values and an ``ssc:Dimension`` of its size: SSP 2.0)."""
    pset = ET.Element(q(SSV, "ParameterSet"), {"version": version, "name": name})
    params = ET.SubElement(pset, q(SSV, "Parameters"))
    for pname, (fmi_type, value) in values.items():
        param = ET.SubElement(params, q(SSV, "Parameter"), {"name": pname})
        ET.SubElement(param, q(SSV, fmi_type), {"value": _value_text(fmi_type, value)})
        if isinstance(value, list):
            ET.SubElement(param, q(SSC, "Dimension"), {"size": str(len(value))})
    return pset


def _default_experiment(step: float, stop_time: float | None) -> ET.Element:
    """``ssd:DefaultExperiment`` with the OSP annotation that gives libcosim its fixed step."""
    attrs = {"startTime": "0.0"}
    if stop_time is not None:
        attrs["stopTime"] = xs_double(float(stop_time))
    exp = ET.Element(q(SSD, "DefaultExperiment"), attrs)
    ann = ET.SubElement(ET.SubElement(exp, q(SSD, "Annotations")), q(SSC, "Annotation"), {"type": OSP_ANNOTATION})
    algorithm = ET.SubElement(ann, q(OSP, "Algorithm"))  # no attributes: libcosim takes each child as an algorithm
    ET.SubElement(algorithm, q(OSP, "FixedStepAlgorithm"), {"baseStepSize": xs_double(step)})
    return exp


def _xml_bytes(root: ET.Element) -> bytes:
    """The document, namespaces declared on the root with the prefixes libcosim expects."""
    for prefix, uri in PREFIXES.items():
        ET.register_namespace(prefix, uri)
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def _write_zip(path: Path, members: Mapping[str, bytes | Path]) -> Path:
    """Write the archive beside ``path`` and move it into place (same bytes for the same input)."""
    from orchestrator.results import new_file_mode, writer_tag

    # named for this process (.<name>.w<pid>-<start>.<random>.tmp): a later export into the folder removes what
    # a killed one left (orchestrator.results, "what a killed writer left")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{writer_tag()}.", suffix=".tmp")
    try:
        os.fchmod(fd, new_file_mode())  # the user's umask, not mkstemp's private 0600
        with os.fdopen(fd, "wb") as f, zipfile.ZipFile(f, "w") as zf:
            for arcname, content in members.items():
                info = zipfile.ZipInfo(arcname, date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, content if isinstance(content, bytes) else Path(content).read_bytes())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
