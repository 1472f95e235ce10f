"""A controller FMU of your own in the controller's place of the closed loop, by a map.

A *map* (a JSON file, docs/own-controller.md) says how a user's FMI 2.0 or 3.0 co-simulation FMU sits in
the rig: the rig signal that feeds each of its ``inputs`` (units checked and converted as in
systems), the ``output`` that drives the actuator (a voltage into ``actuator.u_v``, or a force
turned into volts by the actuator's DC gain on the connection itself, a linear transformation the
SSP export writes as ``ssc:LinearTransformation``), the ``units`` of its variables that its model
description does not declare (pythonfmu declares none; a unit declared and a different one stated is
refused) and start values of its ``parameters``. What a
map leaves out is mapped by name, as our controller's variables are called; in a rig without an
estimator a map's estimator signals are read from the true states. Every problem of a map is
refused before anything runs, one line each, naming the map's file and entry.
:func:`place_controller` returns an ordinary :class:`~orchestrator.cosim.system.System`: every
host, export and check path runs it as it runs ours.

Why this module is over 400 lines: :func:`place_controller` checks a map against the FMU's
model description and the rig in one pass, so that every problem of a map is refused at once,
and its wiring reads what those checks found; the map's reading (:func:`read_map`,
:func:`own_controller`) is the smaller rest.
"""

from __future__ import annotations

import difflib
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

from .fmu_lookup import file_sha256, model_description

#: The instance whose place a user's controller takes.
CONTROLLER = "controller"
#: The input that the controller's output drives.
ACTUATOR_INPUT = ("actuator", "u_v")
#: Fields of a map file.
MAP_FIELDS = ("description", "inputs", "output", "units", "parameters")
#: What the output that drives the actuator may be.
OUTPUT_KINDS = ("voltage", "force")


@dataclass(frozen=True)
class OwnController:
    """A user's controller FMU for the controller's place (``--controller FILE.fmu[=NAME] --map MAP.json``).

    Attributes
    ----------
    name : str
        Its name in tables, figures and file names (default: the FMU's file stem).
    fmu : Path
        The FMU file.
    map_file : Path or None
        The map file it came from (None: given as data, or mapped by name).
    map_data : dict or None
        The map's JSON object (None: mapped by name). Read once, so that worker processes
        run exactly what was checked.
    """

    name: str
    fmu: Path
    map_file: Path | None = None
    map_data: dict[str, Any] | None = field(default=None, compare=False, hash=False)

    @property
    def map_source(self) -> str:
        """How messages name the map: its file, or the FMU's name for a map by name."""
        if self.map_file is not None:
            return str(self.map_file)
        return f"{self.fmu.name} (map given as data)" if self.map_data is not None else \
            f"{self.fmu.name} (mapped by name)"

    def describe(self) -> dict[str, Any]:
        """What a sidecar records to reproduce a run: the FMU with its checksum, the map and its content."""
        return {"name": self.name, "fmu": str(self.fmu),
                "fmu_sha256": file_sha256(self.fmu) if self.fmu.is_file() else None,
                "map_file": str(self.map_file) if self.map_file else None, "map": self.map_data}

    def digest(self) -> str:
        """16 hex digits of the FMU's bytes and the map: tells two controllers apart whatever their names."""
        h = hashlib.sha256(Path(self.fmu).read_bytes() if Path(self.fmu).is_file() else str(self.fmu).encode())
        h.update(json.dumps(self.map_data, sort_keys=True).encode())
        return h.hexdigest()[:16]


def read_map(path: str | Path) -> dict[str, Any]:
    """A map file's JSON object; errors name the file."""
    from orchestrator.datafiles import read_json

    data = read_json(Path(path))
    if not isinstance(data, dict):
        raise InputError(f"{path}: a controller map is a JSON object with inputs, output, parameters; "
                         f"not a {type(data).__name__}")
    return data


def own_controller(spec: str, map_path: str | Path | None = None, base: Path | None = None) -> OwnController:
    """The :class:`OwnController` of ``--controller FILE.fmu[=NAME]`` and ``--map MAP.json``.

    The FMU and the map are read now (a missing file is refused naming the option); whether
    the map fits a rig is checked by :func:`place_controller`.
    """
    text = str(spec)
    path_text, sep, name = text.rpartition("=")
    if not sep or Path(text).is_file():  # a file whose name holds '=' is a file
        path_text, sep, name = text, "", ""
    name = name.strip()
    fmu = Path(path_text).expanduser()
    if base is not None and not fmu.is_absolute():
        fmu = base / fmu
    if fmu.suffix.lower() != ".fmu":
        raise InputError(f"--controller {text!r}: expected FILE.fmu or FILE.fmu=NAME")
    if not fmu.is_file():
        raise InputError(f"--controller {text!r}: FMU file {fmu} not found")
    if sep and not name:
        raise InputError(f"--controller {text!r}: the name after '=' is empty")
    name = name or fmu.stem
    bad = sorted({c for c in name if not (c.isalnum() or c in "-_.")})
    if bad or name.startswith("."):  # it becomes part of file names
        raise InputError(f"--controller {text!r}: name {name!r} may hold letters, digits and - _ . only")
    map_file = None
    data = None
    if map_path is not None:
        map_file = Path(map_path).expanduser()
        if base is not None and not map_file.is_absolute():
            map_file = base / map_file
        data = read_map(map_file)
    return OwnController(name, fmu.resolve(), map_file.resolve() if map_file else None, data)


def controller_from_field(value: Any, where: str, base: Path) -> OwnController:
    """The ``"controller": {"fmu": ..., "map": ..., "name": ...}`` field of a scenario file.

    ``fmu`` and a ``map`` file resolve against ``base`` (the scenario file's folder); ``map``
    may also be the map itself (an object); without it the FMU is mapped by name.
    """
    if isinstance(value, str):
        value = {"fmu": value}
    if not isinstance(value, dict):
        raise InputError(f"{where}: controller: must be {{\"fmu\": \"FILE.fmu\", \"map\": \"MAP.json\"}}, got "
                         f"{json.dumps(value)}")
    unknown = sorted(set(value) - {"fmu", "map", "name"})
    if unknown:
        raise InputError(f"{where}: controller: unknown key(s) {unknown} (known: fmu, map, name)")
    fmu = value.get("fmu")
    if not isinstance(fmu, str) or not fmu:
        raise InputError(f"{where}: controller.fmu: {json.dumps(fmu)} is not an FMU file name")
    path = Path(fmu).expanduser()
    if not path.is_absolute():
        path = base / path
    if not path.is_file():
        raise InputError(f"{where}: controller.fmu: FMU file {path} not found")
    name = value.get("name", path.stem)
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: controller.name: {json.dumps(name)} is not a name")
    m = value.get("map")
    if m is None:
        return OwnController(name.strip(), path.resolve())
    if isinstance(m, dict):
        return OwnController(name.strip(), path.resolve(), None, m)
    if not isinstance(m, str) or not m:
        raise InputError(f"{where}: controller.map: {json.dumps(m)} is not a map file or a map object")
    map_file = Path(m).expanduser()
    if not map_file.is_absolute():
        map_file = base / map_file
    return OwnController(name.strip(), path.resolve(), map_file.resolve(), read_map(map_file))


# --- placing it in a rig ------------------------------------------------------------------------

@dataclass(frozen=True)
class Placement:
    """What :func:`place_controller` did, for logs and sidecars.

    Attributes
    ----------
    system : System
        The rig with the user's FMU as ``controller``.
    inputs : dict
        FMU input -> the rig signal feeding it, as run.
    output : str
        The FMU output driving ``actuator.u_v``.
    kind : str
        ``"voltage"`` or ``"force"``.
    dc_gain : float or None
        N/V, for a force output.
    notes : list of str
        True states read in an estimated rig, estimator signals read as true states.
    rig_source : str
        Where the rig came from (its system file).
    """

    system: Any
    inputs: dict[str, str]
    output: str
    kind: str
    dc_gain: float | None
    notes: list[str]
    rig_source: str = ""


def _md(path: Path, where: str):
    try:
        md = model_description(path)
    except Exception as exc:  # noqa: BLE001 - fmpy raises several kinds on a broken file
        raise InputError(f"{where}: {path} is not a readable FMU ({str(exc).splitlines()[0] if str(exc) else exc})"
                         ) from None
    if md.coSimulation is None:
        raise InputError(f"{where}: {path.name} has no co-simulation interface (FMI 2.0 or 3.0 co-simulation "
                         "needed)")
    if not str(md.fmiVersion).startswith(("2.", "3.")):
        raise InputError(f"{where}: {path.name} is FMI {md.fmiVersion}; the rig runs FMI 2.0 and 3.0 co-simulation "
                         "FMUs")
    return md


def _close(name: str, names: list[str]) -> str:
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
    return f"; did you mean {', '.join(close)}?" if close else ""


def _true_states() -> dict[str, str]:
    """Estimator signal -> the true state the ideal rig feeds our controller in its place."""
    from orchestrator.datafiles import SYSTEM_DIR, read_json

    def feeds(name: str) -> dict[str, str]:
        return {dst: src for src, dst, *_ in read_json(SYSTEM_DIR / name)["connections"]
                if dst.startswith(f"{CONTROLLER}.")}

    est, ideal = feeds("controlled_rig_estimated.json"), feeds("controlled_rig_ideal.json")
    return {src: ideal[dst] for dst, src in est.items() if src.startswith("estimator.") and dst in ideal}


def _measured(ref: str) -> bool:
    """Whether a rig signal is something the real rig has: a measurement or an estimate."""
    inst, _, var = ref.partition(".")
    return inst == "estimator" or var.endswith("_meas")


class _WithUnit:
    """A model variable seen with the unit a map states for it (the FMU declares none)."""

    def __init__(self, var, unit: str):
        self._var, self.unit = var, unit

    def __getattr__(self, name: str):
        return getattr(self._var, name)


def _stated_units(raw: Any, where: str, own: OwnController, mine: Mapping[str, Any], mds: Mapping[str, Any],
                  system, problems: list[str]) -> dict[str, tuple[str, Any]]:
    """The map's ``units``: FMU variable -> (unit, a rig model description that defines it); problems appended."""
    if raw is None:
        return {}
    if not isinstance(raw, dict) or not all(isinstance(k, str) and isinstance(u, str) for k, u in raw.items()):
        problems.append(f"{where}: units: must be an object of input or output: \"unit\", e.g. "
                        f"{{\"xd_c_hat\": \"m/s\", \"F_act\": \"N\"}}, got {json.dumps(raw)}")
        return {}
    defining: dict[str, Any] = {}
    descriptions = list(mds.values())
    if CONTROLLER in system.instances:  # the units of the controller being replaced are the rig's too
        try:
            descriptions.append(model_description(system.instances[CONTROLLER].fmu))
        except Exception:  # noqa: BLE001 - without it, the other FMUs' units
            pass
    for d in descriptions:
        for u in getattr(d, "unitDefinitions", None) or []:
            if u.baseUnit is not None:
                defining.setdefault(u.name, d)
    ports = [n for n, v in mine.items() if v.causality in ("input", "output") and v.type == "Real"]
    out: dict[str, tuple[str, Any]] = {}
    for name, unit in raw.items():
        entry = f"{where}: units.{name}"
        v = mine.get(name)
        if v is None or v.causality not in ("input", "output") or v.type != "Real":
            what = f"{own.fmu.name} has no variable {name!r}{_close(name, ports)}" if v is None else \
                f"{name} is a {v.causality} {v.type} of {own.fmu.name}"
            problems.append(f"{entry}: {what}; the map states units of its Real inputs and outputs "
                            f"({', '.join(ports) or 'none'})")
            continue
        unit = unit.strip()
        if unit not in defining:
            problems.append(f"{entry}: unit {unit!r} is not one the rig knows{_close(unit, sorted(defining))} "
                            f"(its units: {', '.join(sorted(defining))})")
            continue
        if v.unit and v.unit != unit:
            problems.append(f"{entry}: the map says {unit} but {own.fmu.name} declares {name} in {v.unit}; "
                            "leave it out of the map, or make them agree")
            continue
        out[name] = (unit, defining[unit])
    return out


def dc_gain_of(system, mds: Mapping[str, Any]) -> float:
    """The DC gain (N/V) of the system's actuator, from its FMU's start values and the system's parameters."""
    from orchestrator.cosim.values import actuator_dc_gain

    return actuator_dc_gain(system, mds, ACTUATOR_INPUT[0])


def place_controller(system, own: OwnController):
    """``system`` with ``own``'s FMU in the place of its ``controller`` instance, wired by the map.

    Parameters
    ----------
    system : System
        A controlled rig (an instance ``controller`` whose output drives ``actuator.u_v``).
        It is not changed.
    own : OwnController
        The FMU and its map.

    Returns
    -------
    Placement
        The new system (an ordinary :class:`~orchestrator.cosim.master.System`), and what was
        wired.

    Raises
    ------
    InputError
        Every problem at once, one line each, naming the map's file and entry (or the FMU).
    """
    import copy

    from orchestrator.cosim.system import Connection, InstanceSpec
    from orchestrator.cosim.values import fmi_value, unit_conversion

    where = own.map_source
    if CONTROLLER not in system.instances:
        raise InputError(f"{system.source}: has no instance '{CONTROLLER}' whose place {own.fmu.name} could take "
                         "(use a controlled rig, e.g. the scenarios est-bump or ideal-bump)")
    if ACTUATOR_INPUT[0] not in system.instances:
        raise InputError(f"{system.source}: has no instance '{ACTUATOR_INPUT[0]}' for {own.fmu.name} to drive")
    md = _md(own.fmu, f"--controller {own.name}")
    rig = {n: i for n, i in system.instances.items() if n != CONTROLLER}
    mds = {n: _md(i.fmu, f"{system.source}: instances.{n}") for n, i in rig.items()}
    mine = {v.name: v for v in md.modelVariables}
    data = dict(own.map_data or {})
    problems: list[str] = []
    notes: list[str] = []

    unknown = [k for k in data if k not in MAP_FIELDS]
    for k in unknown:
        problems.append(f"{where}: unknown entry {k!r}{_close(k, list(MAP_FIELDS))} (known: {', '.join(MAP_FIELDS)})")
    stated = _stated_units(data.get("units"), where, own, mine, mds, system, problems)
    by = f"{own.fmu.name}" + (f" (map {own.map_file.name})" if own.map_file is not None else "")

    def unit_side(name: str):
        """(model description, variable) that the unit conversion reads for the FMU's ``name``: the map's unit
        where it states one."""
        if name in stated:
            unit, md_u = stated[name]
            return md_u, _WithUnit(mine[name], unit)
        return md, mine[name]

    old_feeds = {c.target[1]: ".".join(c.source) for c in system.connections if c.target[0] == CONTROLLER}
    old_out = [c.source[1] for c in system.connections
               if c.source[0] == CONTROLLER and c.target == ACTUATOR_INPUT]
    estimated = "estimator" in system.instances
    substitutes = {} if estimated else _true_states()

    # inputs: the map's, or by name
    fmu_inputs = [n for n, v in mine.items() if v.causality == "input"]
    if "inputs" in data:
        raw = data["inputs"]
        if not isinstance(raw, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in raw.items()):
            problems.append(f"{where}: inputs: must be an object of FMU input: \"instance.output\", got "
                            f"{json.dumps(raw)}")
            raw = {}
        wanted = dict(raw)
    else:
        wanted = {}
        for n in fmu_inputs:
            if n in old_feeds:
                wanted[n] = old_feeds[n]
            else:
                problems.append(f"{where}: input {n} of {own.fmu.name} is not an input of the controller it replaces "
                                f"({', '.join(old_feeds)}): give a map (--map) whose 'inputs' name its rig signal")
        if fmu_inputs and not wanted and not problems:
            problems.append(f"{where}: {own.fmu.name} shares no input name with the controller it replaces "
                            f"({', '.join(old_feeds)}): give a map (--map) with 'inputs'")
    inputs: dict[str, str] = {}
    connections = [c for c in system.connections if CONTROLLER not in (c.source[0], c.target[0])]
    for name, ref in wanted.items():
        entry = f"{where}: inputs.{name}"
        v = mine.get(name)
        if v is None:
            problems.append(f"{entry}: {own.fmu.name} has no variable {name!r}{_close(name, fmu_inputs)} "
                            f"(its inputs: {', '.join(fmu_inputs) or 'none'})")
            continue
        if v.causality != "input" or v.type != "Real":
            problems.append(f"{entry}: {name} is a{'n' if v.causality[0] in 'aeiou' else ''} {v.causality} "
                            f"{v.type} of {own.fmu.name}, not a Real input")
            continue
        inst, sep, var = ref.partition(".")
        if not sep or not inst or not var:
            problems.append(f"{entry}: {ref!r} is not instance.output (e.g. plant.x_cw, estimator.xd_c_hat)")
            continue
        if inst == CONTROLLER:
            problems.append(f"{entry}: {ref} is an output of the controller being replaced, not of the rig")
            continue
        if inst not in rig and ref in substitutes:
            notes.append(f"{name} reads {substitutes[ref]} in place of {ref} (true states: this rig has no estimator)")
            ref = substitutes[ref]
            inst, _, var = ref.partition(".")
        if inst not in rig:
            problems.append(f"{entry}: unknown signal {ref!r}: the rig has no instance {inst!r} (instances: "
                            f"{', '.join(rig)})")
            continue
        outs = [x.name for x in mds[inst].modelVariables if x.causality == "output" and x.type == "Real"]
        src = next((x for x in mds[inst].modelVariables if x.name == var), None)
        if src is None or src.causality != "output":
            what = "has no output" if src is None else f"has {var} as a{'n' if src.causality[0] in 'aeiou' else ''} " \
                                                       f"{src.causality}, not an output:"
            problems.append(f"{entry}: unknown signal {ref!r}: {inst} {what} {var!r}{_close(var, outs)} "
                            f"(its outputs: {', '.join(outs)})")
            continue
        md_v, v_u = unit_side(name)
        try:
            conv = unit_conversion(mds[inst], src, md_v, v_u)
        except InputError as exc:
            problems.append(f"{entry}: {ref} [{src.unit or 'no unit'}] cannot feed {name} [{v_u.unit or 'no unit'}]: "
                            f"{exc}")
            continue
        inputs[name] = ref
        if estimated and not _measured(ref):
            notes.append(f"{name} reads {ref}, a true state that the rig does not measure")
        # a unit the map states: its conversion is the connection's (the FMU declares none to convert by)
        transform = conv if name in stated and not isinstance(conv, str) else None
        connections.append(Connection((inst, var), (CONTROLLER, name), transform, stated_by=by))

    # the output that drives the actuator
    fmu_outputs = [n for n, v in mine.items() if v.causality == "output" and v.type == "Real"]
    raw_out = data.get("output")
    kind = None
    if raw_out is None:
        out = old_out[0] if old_out else ACTUATOR_INPUT[1]
        if out not in mine:
            problems.append(f"{where}: output: {own.fmu.name} has no output {out!r} (the name our controller drives "
                            f"the actuator with): give a map whose 'output' names yours "
                            f"({', '.join(fmu_outputs) or 'it has no Real outputs'})")
            out = None
    elif isinstance(raw_out, str):
        out = raw_out
    elif isinstance(raw_out, dict) and set(raw_out) <= {"variable", "as"} and isinstance(raw_out.get("variable"), str):
        out, kind = raw_out["variable"], raw_out.get("as")
        if kind not in (None, *OUTPUT_KINDS):
            problems.append(f"{where}: output.as: {json.dumps(kind)} is not one of {', '.join(OUTPUT_KINDS)}")
            out = None
    else:
        problems.append(f"{where}: output: must be an output's name or {{\"variable\": name, \"as\": "
                        f"\"voltage\"|\"force\"}}, got {json.dumps(raw_out)}")
        out = None
    dc = None
    transform = None
    if out is not None:
        v = mine.get(out)
        md_out = md
        if v is not None and out in stated:
            md_out, v = unit_side(out)
        act_md = mds[ACTUATOR_INPUT[0]]
        u_v = next(x for x in act_md.modelVariables if x.name == ACTUATOR_INPUT[1])
        force = next((x for x in act_md.modelVariables if x.name == "F" and x.causality == "output"), None)
        if v is None or v.causality != "output" or v.type != "Real":
            what = "has no variable" if v is None else f"has {out} as a {v.causality} {v.type}, not a Real output:"
            problems.append(f"{where}: output: {own.fmu.name} {what} {out!r}{_close(out, fmu_outputs)} "
                            f"(its outputs: {', '.join(fmu_outputs) or 'none'})")
        else:
            def converts(target) -> bool:
                """Whether the output's unit converts to ``target``'s (no unit: passed as it is)."""
                if target is None:
                    return False
                try:
                    unit_conversion(md_out, v, act_md, target)
                except InputError:
                    return False
                return True

            if kind is None:
                if not v.unit:
                    problems.append(f"{where}: output: {out} has no unit: say what it is, \"output\": "
                                    f"{{\"variable\": \"{out}\", \"as\": \"voltage\"}} (or \"force\", in N)")
                elif converts(u_v):
                    kind = "voltage"
                elif converts(force):
                    kind = "force"
                else:
                    problems.append(f"{where}: output: {out} is in {v.unit}, neither a voltage ({u_v.unit}) nor a "
                                    f"force ({force.unit if force else 'N'}): it cannot drive the actuator")
            elif kind == "voltage" and not converts(u_v):
                problems.append(f"{where}: output: {out} is in {v.unit}, which does not convert to the actuator's "
                                f"voltage [{u_v.unit}]")
                kind = None
            elif kind == "force" and not converts(force):
                problems.append(f"{where}: output: {out} is in {v.unit}, which does not convert to a force "
                                f"[{force.unit if force else 'N'}]")
                kind = None
            if kind == "force":
                try:
                    dc = dc_gain_of(system, mds)
                except InputError as exc:
                    problems.append(f"{where}: output: a force needs the actuator's DC gain: {exc}")
                    kind = None
                else:
                    conv = unit_conversion(md_out, v, act_md, force) if v.unit else (1.0, 0.0)
                    a, b = conv if not isinstance(conv, str) else (1.0, 0.0)
                    transform = (a / dc, b / dc)
            elif kind == "voltage" and out in stated:
                conv = unit_conversion(md_out, v, act_md, u_v)
                transform = conv if not isinstance(conv, str) else None
    # parameters
    params: dict[str, Any] = {}
    raw_params = data.get("parameters", {})
    if not isinstance(raw_params, dict):
        problems.append(f"{where}: parameters: must be an object of name: value, got {json.dumps(raw_params)}")
        raw_params = {}
    names = [n for n, v in mine.items() if v.causality == "parameter"]
    for pname, value in raw_params.items():
        v = mine.get(pname)
        if v is None or v.causality != "parameter":
            what = "has no parameter" if v is None else f"has {pname} as an {v.causality}, not a parameter:"
            problems.append(f"{where}: parameters.{pname}: {own.fmu.name} {what} {pname!r}{_close(pname, names)}")
            continue
        try:
            params[pname] = fmi_value(v.type, value, f"{where}: parameters.{pname}")
        except InputError as exc:
            problems.append(str(exc))
    if problems:
        raise InputError("\n".join(problems))

    assert out is not None and kind is not None
    connections.append(Connection((CONTROLLER, out), ACTUATOR_INPUT, transform,
                                  (ACTUATOR_INPUT[0], dc) if kind == "force" else None, stated_by=by))
    instances = {n: copy.deepcopy(i) for n, i in system.instances.items()}
    instances[CONTROLLER] = InstanceSpec(CONTROLLER, own.fmu, params)
    placed = copy.copy(system)
    placed.instances = instances
    placed.connections = connections
    placed.inputs = {k: v for k, v in system.inputs.items() if k[0] != CONTROLLER}
    placed.order = list(system.order)
    placed.name = f"{system.name}+{own.name}"
    placed.source = f"{system.source} with {own.fmu.name} as the controller"
    return Placement(placed, inputs, out, kind, dc, notes, system.source)
