"""SSP 1.0 (System Structure and Parameterization, Modelica Association): export and import.

:func:`write_ssp` packs a system into ``DIR/<name>.ssp``, a zip holding ``SystemStructure.ssd``
and ``resources/`` with copies of the FMUs and the parameter set ``resources/<name>.ssv``.
:func:`load_ssp` reads such a package, or a bare ``.ssd`` beside its FMUs, back into a
:class:`~orchestrator.cosim.master.System` for our master.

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
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote, unquote, urlsplit
from xml.etree import ElementTree as ET

from orchestrator.cosim.system import Connection, InstanceSpec, System
from orchestrator.cosim.system_check import check_system
from orchestrator.cosim.values import coupling, fmi_value
from plant_fmu.errors import InputError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
PREFIXES = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "ssm": SSM, "osp": OSP}

SSD_FILE = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
OSP_ANNOTATION = "com.opensimulationplatform"
DEFAULT_STEP = 1e-3
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
VALUE_TYPES = ("Real", "Integer", "Boolean", "String")
_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def _q(ns: str, tag: str) -> str:
    """The ElementTree (Clark) name of ``tag`` in namespace ``ns``."""
    return f"{{{ns}}}{tag}"


def _local(tag: str) -> str:
    """``ssd:Component`` style name of an element for messages (prefix from the namespace)."""
    ns, _, name = tag[1:].rpartition("}") if tag.startswith("{") else ("", "", tag)
    prefix = next((p for p, uri in PREFIXES.items() if uri == ns), None)
    return f"{prefix}:{name}" if prefix else name


# --- export -----------------------------------------------------------------------------


def write_ssp(system: System, dest_dir: Path, name: str | None = None, stop_time: float | None = None) -> Path:
    """Write ``dest_dir/<name>.ssp`` for ``system``; the path written is returned.

    Parameters
    ----------
    system : System
        Checked with :func:`~orchestrator.cosim.master.check_system` first.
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
    values = _values(system)
    types = {inst: {v.name: v.type for v in md.modelVariables} for inst, md in mds.items()}
    ssd = _ssd(system, mds, name, stop_time, values)
    ssv = _parameter_set(name, {f"{i}.{var}": (types[i][var], v) for i, vs in values.items() for var, v in vs.items()})
    members: dict[str, bytes | Path] = {SSD_FILE: _xml_bytes(ssd), f"resources/{name}.ssv": _xml_bytes(ssv)}
    members.update({f"resources/{inst.fmu.name}": inst.fmu for inst in system.instances.values()})  # names checked
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    return _write_zip(dest_dir / f"{name}.ssp", members)


def _export_problems(system: System, mds: Mapping[str, Any], name: str, stop_time: float | None) -> list[str]:
    """Values that do not fit their type, units, clashing FMU names, a bad name or stop time."""
    src = system.source
    problems = []
    if not _SAFE_NAME.fullmatch(name):
        problems.append(f"{src}: SSP name {name!r}: use letters, digits, '.', '_' and '-' only (it names files)")
    if stop_time is not None and not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time)
                                      and stop_time > 0):
        problems.append(f"{src}: stop time {stop_time!r} must be a positive number of seconds")
    for inst, vs in _values(system).items():
        types = {v.name: v.type for v in mds[inst].modelVariables}
        for var, value in vs.items():
            if var not in types:
                continue  # check_system reported it
            try:
                _value_text(types[var], value, f"{src}: {inst}.{var}")
            except InputError as exc:
                problems.append(str(exc))
    problems += _unit_table(system, mds)[1]
    by_name: dict[str, Path] = {}
    for inst in system.instances.values():
        other = by_name.setdefault(inst.fmu.name, inst.fmu)
        if other.resolve() != inst.fmu.resolve() and _sha256(other) != _sha256(inst.fmu):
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
    """``value`` as the text of an SSV ``value`` attribute; InputError where the master would refuse it."""
    converted = fmi_value(fmi_type, value, where)
    if fmi_type == "Real":
        return _xs_double(converted)
    if fmi_type == "Boolean":
        return "true" if converted else "false"
    return str(converted)


def _xs_double(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(x)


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
        attrs["factor"] = _xs_double(float(base.factor))
    if float(base.offset) != 0.0:
        attrs["offset"] = _xs_double(float(base.offset))
    return attrs


def _connector_variables(inst: InstanceSpec, md: Any) -> list[Any]:
    """The variables an instance shows as connectors: inputs, outputs and the parameters set."""
    return [v for v in md.modelVariables
            if v.causality in ("input", "output") or (v.causality == "parameter" and v.name in inst.parameters)]


def _ssd(system: System, mds: Mapping[str, Any], name: str, stop_time: float | None,
         values: Mapping[str, Mapping[str, Any]]) -> ET.Element:
    """The ``ssd:SystemStructureDescription`` element (schema order of children kept)."""
    root = ET.Element(_q(SSD, "SystemStructureDescription"),
                      {"name": name, "version": "1.0", "generationTool": "adaptive-suspension orchestrator.cosim.ssp"})
    sys_el = ET.SubElement(root, _q(SSD, "System"), {"name": system.name})
    bindings = ET.SubElement(sys_el, _q(SSD, "ParameterBindings"))  # before Elements: TElement's part first
    ET.SubElement(bindings, _q(SSD, "ParameterBinding"), {"source": f"resources/{name}.ssv"})
    elements = ET.SubElement(sys_el, _q(SSD, "Elements"))
    for inst, spec in system.instances.items():
        elements.append(_component(spec, mds[inst], name, values[inst]))
    if system.connections:
        conns = ET.SubElement(sys_el, _q(SSD, "Connections"))
        conversions = coupling(system, mds)[2]
        for c in system.connections:
            conn = ET.SubElement(conns, _q(SSD, "Connection"), {"startElement": c.source[0],
                                                                "startConnector": c.source[1],
                                                                "endElement": c.target[0], "endConnector": c.target[1]})
            if c in conversions:  # the master's unit conversion, spelled out (libcosim converts no units)
                factor, offset = conversions[c]
                conn.set("suppressUnitConversion", "true")
                ET.SubElement(conn, _q(SSC, "LinearTransformation"),
                              {"factor": _xs_double(factor), "offset": _xs_double(offset)})
    units = _unit_table(system, mds)[0]
    if units:
        units_el = ET.SubElement(root, _q(SSD, "Units"))
        for unit, base in units.items():
            unit_el = ET.SubElement(units_el, _q(SSC, "Unit"), {"name": unit})
            ET.SubElement(unit_el, _q(SSC, "BaseUnit"), _base_unit_attrs(base))
    root.append(_default_experiment(system.step, stop_time))
    return root


def _component(spec: InstanceSpec, md: Any, set_name: str, values: Mapping[str, Any]) -> ET.Element:
    """One ``ssd:Component``: connectors, and its values bound inline with bare names (for libcosim)."""
    comp = ET.Element(_q(SSD, "Component"), {"name": spec.name, "source": "resources/" + quote(spec.fmu.name),
                                             "type": FMU_TYPE, "implementation": "CoSimulation"})
    connectors = ET.SubElement(comp, _q(SSD, "Connectors"))
    for v in _connector_variables(spec, md):
        conn = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": v.name, "kind": v.causality})
        ET.SubElement(conn, _q(SSC, v.type), {"unit": v.unit} if v.unit and v.type == "Real" else {})
    if values:
        types = {v.name: v.type for v in md.modelVariables}
        binding = ET.SubElement(ET.SubElement(comp, _q(SSD, "ParameterBindings")), _q(SSD, "ParameterBinding"))
        inline = ET.SubElement(binding, _q(SSD, "ParameterValues"))
        inline.append(_parameter_set(set_name, {var: (types[var], value) for var, value in values.items()}))
    return comp


def _parameter_set(name: str, values: Mapping[str, tuple[str, Any]]) -> ET.Element:
    """An ``ssv:ParameterSet`` of ``{parameter name: (FMI type, value)}``."""
    pset = ET.Element(_q(SSV, "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(pset, _q(SSV, "Parameters"))
    for pname, (fmi_type, value) in values.items():
        param = ET.SubElement(params, _q(SSV, "Parameter"), {"name": pname})
        ET.SubElement(param, _q(SSV, fmi_type), {"value": _value_text(fmi_type, value)})
    return pset


def _default_experiment(step: float, stop_time: float | None) -> ET.Element:
    """``ssd:DefaultExperiment`` with the OSP annotation that gives libcosim its fixed step."""
    attrs = {"startTime": "0.0"}
    if stop_time is not None:
        attrs["stopTime"] = _xs_double(float(stop_time))
    exp = ET.Element(_q(SSD, "DefaultExperiment"), attrs)
    ann = ET.SubElement(ET.SubElement(exp, _q(SSD, "Annotations")), _q(SSC, "Annotation"), {"type": OSP_ANNOTATION})
    algorithm = ET.SubElement(ann, _q(OSP, "Algorithm"))  # no attributes: libcosim takes each child as an algorithm
    ET.SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), {"baseStepSize": _xs_double(step)})
    return exp


def _xml_bytes(root: ET.Element) -> bytes:
    """The document, namespaces declared on the root with the prefixes libcosim expects."""
    for prefix, uri in PREFIXES.items():
        ET.register_namespace(prefix, uri)
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def _write_zip(path: Path, members: Mapping[str, bytes | Path]) -> Path:
    """Write the archive beside ``path`` and move it into place (same bytes for the same input)."""
    from orchestrator.results import new_file_mode

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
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


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# --- import -----------------------------------------------------------------------------


@dataclass
class _Source:
    """Where an SSD lives: its file, the folder its relative URIs start from, how messages name it."""

    ssd: Path
    base: Path
    label: str  # e.g. "x.ssp: SystemStructure.ssd"
    archive: str | None = None  # the .ssp as given, None for a bare .ssd
    problems: list[str] = field(default_factory=list)

    def name(self, file: Path) -> str:
        """How a file beside the SSD is named in messages."""
        if self.archive is None:
            return str(file)
        try:
            return f"{self.archive}: {file.relative_to(self.base).as_posix()}"
        except ValueError:
            return str(file)


@dataclass
class _Value:
    name: str  # as bound, with the binding's prefix
    value: Any
    where: str  # "file: ... Parameter 'x'" for messages


@dataclass
class _Connector:
    kind: str
    unit: str | None


@dataclass
class _Component:
    name: str
    fmu: Path | None
    connectors: dict[str, _Connector]
    values: list[_Value]  # bound on the component (bare names)


#: A unit of ``ssd:Units``: base-unit exponents (kg, m, s, A, K, mol, cd, rad), factor, offset.
_Unit = tuple[tuple[int, ...], float, float]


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
    src = _open(path)
    root = None if src.problems else _parse_xml(src.ssd, src.label, src.problems)
    if root is None:
        raise InputError("\n".join(src.problems))
    system = _read_system(root, src, path)
    if src.problems:
        raise InputError("\n".join(src.problems))
    return system


def ssp_stop_time(path: str | Path) -> float | None:
    """The ``stopTime`` of an SSP file's DefaultExperiment, or None (or a malformed file)."""
    src = _open(Path(path))
    root = None if src.problems else _parse_xml(src.ssd, src.label, src.problems)
    exp = None if root is None else root.find(_q(SSD, "DefaultExperiment"))
    return None if exp is None else _float_or_none(exp.get("stopTime"))


def _open(path: Path) -> _Source:
    """Locate the SSD: inside an extracted ``.ssp``, a folder's ``SystemStructure.ssd``, or the file."""
    if path.is_dir():
        return _Source(path / SSD_FILE, path, str(path / SSD_FILE),
                       problems=[] if (path / SSD_FILE).is_file() else [f"{path}: no {SSD_FILE} in this folder"])
    if not path.is_file():
        return _Source(path, path.parent, str(path), problems=[f"{path}: no such file"])
    if zipfile.is_zipfile(path):
        problems: list[str] = []
        folder = _extract(path, problems)
        return _Source(folder / SSD_FILE if folder else path, folder or path.parent, f"{path}: {SSD_FILE}",
                       archive=str(path), problems=problems)
    if path.suffix.lower() == ".ssp":
        return _Source(path, path.parent, str(path),
                       problems=[f"{path}: not a zip archive (an .ssp is a zip holding {SSD_FILE} and resources/)"])
    return _Source(path, path.parent, str(path))


#: Largest uncompressed size of an ``.ssp`` extracted into the cache (bytes): the bundle's are about 3 MB.
MAX_SSP_BYTES = int(float(os.environ.get("SUSPENSION_MAX_SSP_MB", "512")) * 2**20)
#: The cache keeps the archives used most recently, at most this many ...
CACHE_ENTRIES = 16
#: ... and none unused for longer than this (s); an entry used in the last hour is never removed.
CACHE_MAX_AGE_S = 7 * 86400
_CACHE_KEEP_S = 3600


def ssp_cache() -> Path:
    """Where ``.ssp`` archives are extracted: ``$TMPDIR/suspension-ssp``, one folder per archive's SHA-256."""
    return Path(tempfile.gettempdir()) / "suspension-ssp"


def _extract(path: Path, problems: list[str]) -> Path | None:
    """Extract an ``.ssp`` once into the cache (keyed by its SHA-256); the folder, or None.

    The archive's members are checked first (safe paths, the SSD at the root, an uncompressed
    size within :data:`MAX_SSP_BYTES`); a cached folder is used only if every member is there
    with the archive's size and CRC-32 (else it is extracted again); old entries are pruned."""
    import zlib

    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    cache = ssp_cache()
    dest = cache / digest
    tmp: Path | None = None
    try:
        with zipfile.ZipFile(path) as zf:
            infos = [i for i in zf.infolist() if not i.is_dir()]
            names = [i.filename for i in infos]
            bad = [n for n in names if n.startswith(("/", "\\")) or ".." in Path(n).parts or ":" in n]
            if bad:
                problems.append(f"{path}: archive members with unsafe paths: {', '.join(bad)}")
            if SSD_FILE not in names:
                found = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "") or "nothing"
                problems.append(f"{path}: no {SSD_FILE} at the root of the archive (it holds {found})")
            total = sum(i.file_size for i in infos)
            if total > MAX_SSP_BYTES:
                problems.append(f"{path}: its members unpack to {total / 2**20:.0f} MiB, more than the "
                                f"{MAX_SSP_BYTES / 2**20:.0f} MiB allowed (SUSPENSION_MAX_SSP_MB)")
            if problems:
                return None
            if dest.is_dir() and all(_cached_ok(dest / i.filename, i) for i in infos):
                os.utime(dest)  # used now: the pruning keeps it
                return dest
            cache.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(dir=cache, prefix=f".{digest[:16]}-"))
            _extract_members(zf, infos, tmp, path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError,
            ValueError) as exc:
        problems.append(f"{path}: broken zip archive ({exc})")
    except InputError as exc:
        problems.append(str(exc))
    except OSError as exc:
        problems.append(f"{path}: cannot extract into {cache} ({exc.strerror or exc})")
    if problems:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        return None
    shutil.rmtree(dest, ignore_errors=True)
    try:
        os.replace(tmp, dest)
    except OSError:  # another process put it in place meanwhile
        shutil.rmtree(tmp, ignore_errors=True)
    _prune_cache(cache, keep=dest)
    return dest


def _extract_members(zf: zipfile.ZipFile, infos: list, folder: Path, path: Path) -> None:
    """Every member into ``folder``, never more bytes than the archive declares (zipfile checks each CRC)."""
    budget = MAX_SSP_BYTES
    for info in infos:
        target = folder / info.filename
        target.parent.mkdir(parents=True, exist_ok=True)
        with zf.open(info) as src, open(target, "wb") as dst:
            while True:
                chunk = src.read(1 << 20)
                if not chunk:
                    break
                budget -= len(chunk)
                if budget < 0:
                    raise InputError(f"{path}: its members unpack to more than the {MAX_SSP_BYTES / 2**20:.0f} MiB "
                                     "allowed (SUSPENSION_MAX_SSP_MB)")
                dst.write(chunk)


def _cached_ok(file: Path, info: zipfile.ZipInfo) -> bool:
    """True if ``file`` holds what the archive's member ``info`` holds (size, then CRC-32)."""
    import zlib

    try:
        if file.stat().st_size != info.file_size:
            return False
        crc = 0
        with open(file, "rb") as f:
            while chunk := f.read(1 << 20):
                crc = zlib.crc32(chunk, crc)
        return crc == info.CRC
    except OSError:
        return False


def _prune_cache(cache: Path, keep: Path) -> None:
    """Keep the :data:`CACHE_ENTRIES` entries used last and none older than :data:`CACHE_MAX_AGE_S`;
    an entry used within the last hour stays (another process may be about to run it), and so
    do extractions under way (folders ``.<digest>-*`` younger than an hour)."""
    import time

    now = time.time()
    entries = []
    for d in cache.iterdir() if cache.is_dir() else ():
        try:
            age = now - d.stat().st_mtime
        except OSError:
            continue
        if d.name.startswith("."):
            if age > _CACHE_KEEP_S:  # left by an extraction that died
                shutil.rmtree(d, ignore_errors=True)
            continue
        entries.append((age, d))
    entries.sort()
    for rank, (age, d) in enumerate(entries):
        if d == keep or age < _CACHE_KEEP_S:
            continue
        if rank >= CACHE_ENTRIES or age > CACHE_MAX_AGE_S:
            shutil.rmtree(d, ignore_errors=True)


def _parse_xml(file: Path, label: str, problems: list[str]) -> ET.Element | None:
    try:
        return ET.parse(file).getroot()
    except ET.ParseError as exc:
        problems.append(f"{label}: not well-formed XML ({exc})")
    except OSError as exc:
        problems.append(f"{label}: cannot read ({exc.strerror})")
    return None


def _read_system(root: ET.Element, src: _Source, path: Path) -> System:
    """Everything of the SSD; problems are collected in ``src.problems``."""
    where, problems = src.label, src.problems
    if root.tag != _q(SSD, "SystemStructureDescription"):
        problems.append(f"{where}: root element is <{_local(root.tag)}>, not ssd:SystemStructureDescription "
                        f"(namespace {SSD})")
        return System(path.stem, {}, [])
    for attr in ("name", "version"):
        if not root.get(attr):
            problems.append(f"{where}: ssd:SystemStructureDescription has no '{attr}' attribute")
    sys_el = root.find(_q(SSD, "System"))
    if sys_el is None:
        problems.append(f"{where}: no ssd:System element")
        return System(path.stem, {}, [])
    units = _read_units(root.find(_q(SSD, "Units")), where, problems)
    components = _read_elements(sys_el, src, units)
    system_values = _read_bindings(sys_el, f"{where}: System", src, units)
    connections = _read_connections(sys_el, f"{where}: Connection", components, units, problems)
    step = _read_step(root.find(_q(SSD, "DefaultExperiment")), where, problems)
    instances, inputs = _assemble(components, system_values, src)
    name = sys_el.get("name") or root.get("name") or path.stem
    return System(name, instances, connections, inputs, "jacobi", list(instances), step, str(path))


def _read_units(units_el: ET.Element | None, where: str, problems: list[str]) -> dict[str, _Unit | None]:
    """The units defined in an ``ssd:Units``/``ssv:Units`` (None where the definition is broken)."""
    units: dict[str, _Unit | None] = {}
    for i, unit in enumerate(units_el if units_el is not None else [], 1):
        if unit.tag != _q(SSC, "Unit"):
            problems.append(f"{where}: Units: unknown element <{_local(unit.tag)}> (expected ssc:Unit)")
            continue
        name = unit.get("name")
        label = f"{where}: Unit '{name}'" if name else f"{where}: Unit {i}"
        if not name:
            problems.append(f"{label}: no 'name' attribute")
        for child in unit:
            if child.tag not in (_q(SSC, "BaseUnit"), _q(SSC, "Annotations")):
                problems.append(f"{label}: unknown element <{_local(child.tag)}> (expected ssc:BaseUnit)")
        base = unit.find(_q(SSC, "BaseUnit"))
        if base is None:
            problems.append(f"{label}: no ssc:BaseUnit")
        units[name or ""] = None if base is None else _base_unit(base, label, problems)
    return units


def _base_unit(base: ET.Element, label: str, problems: list[str]) -> _Unit | None:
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
    scale = [_float_or_none(base.get(attr, default)) for attr, default in (("factor", "1"), ("offset", "0"))]
    for attr, value in zip(("factor", "offset"), scale):
        if value is None:
            problems.append(f"{label}: ssc:BaseUnit {attr}={base.get(attr)!r} is not a number")
    if len(problems) > n:
        return None
    return tuple(exponents), scale[0], scale[1]


def _read_elements(sys_el: ET.Element, src: _Source, units: Mapping[str, Any]) -> dict[str, _Component]:
    components: dict[str, _Component] = {}
    elements = sys_el.find(_q(SSD, "Elements"))
    if elements is None or len(elements) == 0:
        src.problems.append(f"{src.label}: System has no ssd:Elements (no components)")
        return components
    for i, el in enumerate(elements, 1):
        if el.tag != _q(SSD, "Component"):
            src.problems.append(f"{src.label}: Elements: <{_local(el.tag)}> {el.get('name', '')!r} is not supported "
                                "(only ssd:Component, no nested systems)")
            continue
        comp = _read_component(el, i, src, units)
        if comp.name in components:
            src.problems.append(f"{src.label}: Component '{comp.name}': a second component of that name")
        components[comp.name] = comp
    return components


def _read_component(el: ET.Element, index: int, src: _Source, units: Mapping[str, Any]) -> _Component:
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
        fmu = _resolve(source, src, label)
    connectors = _read_connectors(el.find(_q(SSD, "Connectors")), label, units, src.problems)
    return _Component(name or f"#{index}", fmu, connectors, _read_bindings(el, label, src, units))


def _resolve(source: str, src: _Source, label: str) -> Path | None:
    """The file a relative URI (from the SSD) names, if it exists; else a problem is noted."""
    parts = urlsplit(source)
    if parts.scheme or parts.netloc:
        src.problems.append(f"{label}: source {source!r}: only relative references are supported")
        return None
    file = Path(os.path.normpath(src.base / unquote(parts.path)))
    if src.archive is not None and not file.is_relative_to(src.base):
        src.problems.append(f"{label}: source {source!r} points outside the archive")
        return None
    if not file.is_file():
        where = "is not in the archive" if src.archive is not None else f"not found ({file})"
        src.problems.append(f"{label}: source {source!r} {where}")
        return None
    return file


def _read_connectors(conns: ET.Element | None, label: str, units: Mapping[str, Any],
                     problems: list[str]) -> dict[str, _Connector]:
    connectors: dict[str, _Connector] = {}
    for i, conn in enumerate(conns if conns is not None else [], 1):
        if conn.tag != _q(SSD, "Connector"):
            problems.append(f"{label}: Connectors: unknown element <{_local(conn.tag)}>")
            continue
        name, kind = conn.get("name", ""), conn.get("kind", "")
        clabel = f"{label}: Connector '{name}'" if name else f"{label}: Connector {i}"
        if not name:
            problems.append(f"{clabel}: no 'name' attribute")
        if kind not in KINDS:
            problems.append(f"{clabel}: kind {kind!r} is not one of {', '.join(KINDS)}")
        types = [c for c in conn if c.tag.startswith(f"{{{SSC}}}")]
        if not types:
            problems.append(f"{clabel}: no type element (ssc:Real, ssc:Integer, ssc:Boolean or ssc:String)")
        elif types[0].tag not in [_q(SSC, t) for t in VALUE_TYPES]:
            problems.append(f"{clabel}: type <{_local(types[0].tag)}> is not supported")
        elif types[0].get("unit") is not None and types[0].get("unit") not in units:
            problems.append(f"{clabel}: unit {types[0].get('unit')!r} is not defined in ssd:Units")
        if name in connectors:
            problems.append(f"{clabel}: a second connector of that name")
        connectors[name] = _Connector(kind, types[0].get("unit") if types else None)
    return connectors


def _read_bindings(el: ET.Element, label: str, src: _Source, units: Mapping[str, Any]) -> list[_Value]:
    """The values of an element's ``ssd:ParameterBindings``, later bindings after earlier ones."""
    values: list[_Value] = []
    bindings = el.find(_q(SSD, "ParameterBindings"))
    for i, pb in enumerate(bindings if bindings is not None else [], 1):
        blabel = f"{label}: ParameterBinding {i}"
        if pb.tag != _q(SSD, "ParameterBinding"):
            src.problems.append(f"{label}: ParameterBindings: unknown element <{_local(pb.tag)}>")
            continue
        if pb.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
            src.problems.append(f"{blabel}: type {pb.get('type')!r} is not supported (only {PARAMETER_SET_TYPE})")
            continue
        if pb.get("sourceBase", "SSD") != "SSD":
            src.problems.append(f"{blabel}: sourceBase {pb.get('sourceBase')!r} is not supported (only SSD)")
            continue
        if pb.find(_q(SSD, "ParameterMapping")) is not None:
            src.problems.append(f"{blabel}: ssd:ParameterMapping is not supported")
        pset, where = _binding_parameter_set(pb, blabel, src)
        if pset is not None:
            prefix = pb.get("prefix", "")
            values += [_Value(prefix + v.name, v.value, v.where) for v in _read_parameter_set(pset, where, src, units)]
    return values


def _binding_parameter_set(pb: ET.Element, blabel: str, src: _Source) -> tuple[ET.Element | None, str]:
    """A binding's ``ssv:ParameterSet`` (from its source file or inline), and how to name it."""
    source = pb.get("source")
    if source:
        file = _resolve(source, src, blabel)
        if file is None:
            return None, blabel
        root = _parse_xml(file, src.name(file), src.problems)
        return root, src.name(file)
    inline = pb.find(_q(SSD, "ParameterValues"))
    pset = inline.find(_q(SSV, "ParameterSet")) if inline is not None else None
    if pset is None:
        src.problems.append(f"{blabel}: neither a 'source' nor inline ssd:ParameterValues/ssv:ParameterSet")
    return pset, f"{blabel}: ParameterValues"


def _read_parameter_set(pset: ET.Element, where: str, src: _Source, units: Mapping[str, Any]) -> list[_Value]:
    if pset.tag != _q(SSV, "ParameterSet"):
        src.problems.append(f"{where}: root element is <{_local(pset.tag)}>, not ssv:ParameterSet (namespace {SSV})")
        return []
    params = pset.find(_q(SSV, "Parameters"))
    if params is None:
        src.problems.append(f"{where}: ssv:ParameterSet has no ssv:Parameters")
        return []
    units = {**units, **_read_units(pset.find(_q(SSV, "Units")), where, src.problems)}
    values = []
    for i, param in enumerate(params, 1):
        name = param.get("name", "")
        plabel = f"{where}: Parameter '{name}'" if name else f"{where}: Parameter {i}"
        if param.tag != _q(SSV, "Parameter"):
            src.problems.append(f"{where}: Parameters: unknown element <{_local(param.tag)}>")
            continue
        if not name:
            src.problems.append(f"{plabel}: no 'name' attribute")
        typed = [c for c in param if c.tag.startswith(f"{{{SSV}}}")]
        if len(typed) != 1:
            src.problems.append(f"{plabel}: needs exactly one value element (ssv:Real, ssv:Integer, ssv:Boolean or "
                                f"ssv:String), has {len(typed)}")
            continue
        value = _parse_value(typed[0], plabel, units, src.problems)
        if value is not None and name:
            values.append(_Value(name, value, plabel))
    return values


def _parse_value(el: ET.Element, plabel: str, units: Mapping[str, Any], problems: list[str]) -> Any:
    """The Python value of an ``ssv:Real``/``Integer``/``Boolean``/``String``; None (and a problem) if bad."""
    kind = el.tag.rpartition("}")[2]
    text = el.get("value")
    if kind not in VALUE_TYPES:
        problems.append(f"{plabel}: <{_local(el.tag)}> values are not supported")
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


def _read_connections(sys_el: ET.Element, where: str, components: Mapping[str, _Component],
                      units: Mapping[str, _Unit | None], problems: list[str]) -> list[Connection]:
    """Connections, oriented from the output connector to the input one (SSP's start/end do not say)."""
    connections = []
    conns = sys_el.find(_q(SSD, "Connections"))
    for i, conn in enumerate(conns if conns is not None else [], 1):
        ends = [(conn.get(f"{e}Element"), conn.get(f"{e}Connector")) for e in ("start", "end")]
        label = f"{where} {i} ({' -> '.join(_dotted(e, c) for e, c in ends)})"
        if conn.tag != _q(SSD, "Connection"):
            problems.append(f"{where}s: unknown element <{_local(conn.tag)}>")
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
        transform = _check_transformation(conn, found[0], found[1], units, label, problems)
        connections.append(Connection(ends[0], ends[1], transform))
    return connections


def _dotted(element: str | None, connector: str | None) -> str:
    return f"{element or '?'}.{connector or '?'}"


def _end(element: str | None, connector: str | None, label: str, components: Mapping[str, _Component],
         problems: list[str]) -> _Connector | None:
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


def _check_transformation(conn: ET.Element, out: _Connector, into: _Connector, units: Mapping[str, _Unit | None],
                          label: str, problems: list[str]) -> tuple[float, float] | None:
    """The connection's stated transformation ``(a, b)``, or None where the master converts by units.

    The master converts ``v_in = a v_out + b`` by the FMUs' units (identity where a side has
    none), or applies a connection's own transformation instead
    (:class:`~orchestrator.cosim.master.Connection`). The SSD may therefore give no
    transformation (automatic conversion), one equal to that conversion (with
    ``suppressUnitConversion="true"``, or between equal units), or, with
    ``suppressUnitConversion="true"``, any ``ssc:LinearTransformation`` as the whole conversion
    (a force in N into a voltage in V, say).
    """
    others = [c for c in conn if c.tag.endswith("Transformation") and c.tag != _q(SSC, "LinearTransformation")]
    if others:
        problems.append(f"{label}: <{_local(others[0].tag)}> is not supported (only ssc:LinearTransformation)")
        return None
    linear = conn.find(_q(SSC, "LinearTransformation"))
    suppress = conn.get("suppressUnitConversion", "false").strip() in ("true", "1")
    given = None
    if linear is not None:
        given = tuple(_float_or_none(linear.get(attr, default)) for attr, default in (("factor", "1"),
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


def _conversion(out: str | None, into: str | None, units: Mapping[str, _Unit | None]) -> tuple[float, float] | None:
    """``(a, b)`` of ``v_in = a v_out + b`` between two units as the master converts; None if it cannot."""
    if not out or not into or out == into:
        return 1.0, 0.0
    s, t = units.get(out), units.get(into)
    if s is None or t is None or s[0] != t[0]:
        return None
    return s[1] / t[1], (s[2] - t[2]) / t[1]


def _read_step(exp: ET.Element | None, where: str, problems: list[str]) -> float:
    """The OSP fixed step (``baseStepSize``) of the DefaultExperiment; 1 ms without one."""
    if exp is None:
        return DEFAULT_STEP
    label = f"{where}: DefaultExperiment"
    for attr in ("startTime", "stopTime"):
        if exp.get(attr) is not None and _float_or_none(exp.get(attr)) is None:
            problems.append(f"{label}: {attr} {exp.get(attr)!r} is not a number")
    if _float_or_none(exp.get("startTime")) not in (None, 0.0):
        problems.append(f"{label}: startTime {exp.get('startTime')} is not 0 (the master starts at t = 0)")
    step = DEFAULT_STEP
    for ann in exp.iterfind(f"{_q(SSD, 'Annotations')}/{_q(SSC, 'Annotation')}"):
        if ann.get("type") != OSP_ANNOTATION:
            continue
        for algorithm in _children_named(ann, "Algorithm"):
            for alg in algorithm:
                step = _fixed_step(alg, f"{label}: OSP annotation", problems) or step
    return step


def _fixed_step(alg: ET.Element, label: str, problems: list[str]) -> float | None:
    if alg.tag.rpartition("}")[2] != "FixedStepAlgorithm":
        problems.append(f"{label}: unknown algorithm <{_local(alg.tag)}> (only osp:FixedStepAlgorithm)")
        return None
    value = _float_or_none(alg.get("baseStepSize"))
    if value is None or not (math.isfinite(value) and value > 0):
        problems.append(f"{label}: osp:FixedStepAlgorithm baseStepSize {alg.get('baseStepSize')!r} must be a "
                        "positive number of seconds")
        return None
    return value


def _children_named(el: ET.Element, local: str) -> Iterable[ET.Element]:
    return (c for c in el if c.tag.rpartition("}")[2] == local)


def _float_or_none(text: str | None) -> float | None:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


def _assemble(components: Mapping[str, _Component], system_values: list[_Value],
              src: _Source) -> tuple[dict[str, InstanceSpec], dict[tuple[str, str], Any]]:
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
        from fmpy import read_model_description

        try:
            md = read_model_description(str(comp.fmu))
        except Exception:  # noqa: BLE001 - an unreadable FMU is reported when the system is checked
            return kinds
        kinds.update({v.name: v.causality for v in md.modelVariables if v.name not in kinds})
    return kinds
