"""Co-simulation master on fmpy: a system description as data, checked at load time, run
with Gauss-Seidel (in a stated order) or Jacobi at integer ticks of a fixed step.

Semantics of one macro step n → n+1 (README "Timing"): every slave's outputs at ``t_n``
are what its last ``doStep`` (or initialisation) left. *Jacobi*: all inputs are set from
the outputs at ``t_n``, then every slave steps. *Gauss-Seidel*: slaves step one after the
other in ``order``; before its step a slave's inputs are set from the newest outputs, which
are already at ``t_{n+1}`` for the slaves earlier in the order. With the order
``controller, plant, actuator, road`` this is exactly the reference simulator's ``held``
coupling: the controller's demand acts over the step in which it was computed, the plant
feels the actuator force and the road sampled at ``t_n``.

Observers record; manipulators drive inputs (time functions); the algorithm does neither.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import shutil
import sys
import tempfile
import time as _time
from collections.abc import Callable, Mapping, Sequence
from ctypes import byref, c_double, c_uint
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from plant_fmu.errors import InputError

from . import cloop


def bundled_fmu_dir() -> Path:
    """The bundle's own FMUs: ``orchestrator/fmus/`` of an installed wheel (package data), else
    the checkout's ``fmus/`` (a checkout or an editable install: the folder beside the packages)."""
    installed = Path(__file__).resolve().parents[1] / "fmus"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "fmus"


def fmu_dirs() -> list[Path]:
    """Where systems look for their FMUs (after the system file's own folder), in order:
    ``$SUSPENSION_FMU_DIR``, ``./fmus`` (a user's own), then the bundle's (:func:`bundled_fmu_dir`)."""
    env = os.environ.get("SUSPENSION_FMU_DIR")
    dirs = [Path(env)] if env else []
    return [*dirs, Path.cwd() / "fmus", bundled_fmu_dir()]


def fmu_origin(path: Path) -> str:
    """Which place of :func:`fmu_dirs` (or else) an FMU file comes from, in words (for the sidecar)."""
    folder = Path(path).resolve().parent
    env = os.environ.get("SUSPENSION_FMU_DIR")
    if env and folder == Path(env).resolve():
        return "SUSPENSION_FMU_DIR"
    if folder == bundled_fmu_dir().resolve():  # also when ./fmus is the checkout's
        return "installed package" if folder.parent.name == "orchestrator" else "checkout"
    if folder == (Path.cwd() / "fmus").resolve():
        return "./fmus"
    return "the system's own path"


FMU_DIR = bundled_fmu_dir()


class MissingFMUError(InputError):
    """An FMU file a system names is not there (:func:`fmu_not_found` says where it was looked for)."""


def fmu_not_found(fmu: Path | str, source: str = "", instance: str = "") -> str:
    """The one message for an FMU file that is not there, on every path that needs one: where
    it was looked for and how to get it (``SUSPENSION_FMU_DIR``, ``suspension build-fmus --dest``)."""
    where = f"{source}: instances.{instance}: " if source and instance else f"{source}: " if source else ""
    return (f"{where}FMU file {fmu} not found (also looked in {', '.join(str(d) for d in fmu_dirs())}; run from "
            "the project folder, set SUSPENSION_FMU_DIR, or 'suspension build-fmus --dest DIR')")


class _StepRefused(Exception):
    def __init__(self, instance: str, call: str, status: int = 3):
        label = ["ok", "warning", "discard", "error", "fatal"][min(status, 4)]
        super().__init__(f"{instance}: {call} returned {label}")


#: Largest table of recorded signals a run held in memory may allocate (bytes); longer runs are
#: refused up front (a run streamed to recorders holds one block, whatever its length).
MAX_RESULT_BYTES = int(float(os.environ.get("SUSPENSION_MAX_RESULT_GB", "4")) * 2**30)

#: Ticks per recording block of a streamed run: the master holds this many rows of the recorded
#: signals (2**15 x 8 B per signal: 10.7 MB for the 41 outputs of est-P1) and hands each full
#: block to its recorders, so memory stays flat in the run length.
BLOCK_TICKS = 2**15


class Terminated(KeyboardInterrupt):
    """SIGTERM, taken like Ctrl-C (partial result kept, temporary files removed), exit status 143."""


class CoSimulationError(RuntimeError):
    """A slave refused a call (Discard, Error, Fatal): the run stopped at ``time``.

    ``result`` holds the signals recorded up to the last completed tick (a run held in memory;
    None for a run streamed to recorders, which received those ticks); ``ticks`` counts them.
    """

    def __init__(self, message: str, time: float, result: pd.DataFrame | None, ticks: int = 0):
        super().__init__(message)
        self.time = time
        self.result = result
        self.ticks = ticks if result is None else len(result)

    def __reduce__(self):  # picklable from a worker process (the partial result stays there)
        return type(self), (str(self), self.time, None)


class CoSimulationInterrupted(CoSimulationError):
    """Ctrl-C (or SIGTERM, ``signum``) during a run: ``result`` holds the ticks completed so far."""

    def __init__(self, message: str, time: float, result: pd.DataFrame | None, ticks: int = 0, signum: int = 2):
        super().__init__(message, time, result, ticks)
        self.signum = signum


class Recorder:
    """What a streamed run hands its recorded signals to (:meth:`Execution.run`, ``recorders``).

    :meth:`open` is called once before tick 0 with the column names (``instance.variable``)
    and the step (s); :meth:`block` with consecutive blocks of ticks, ``rows[k]`` being tick
    ``first + k`` (one value per column; the array is reused after the call returns).
    """

    def open(self, columns: Sequence[str], step: float) -> None:  # pragma: no cover - interface
        pass

    def block(self, first: int, rows: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError


class _Blocks:
    """The recording buffer: ``size`` ticks of the recorded signals, tick ``m`` in row ``m - first``.

    Held whole (a run in memory: one block for the run) or handed to ``sinks`` block by block."""

    def __init__(self, size: int, col_src: list, sinks: Sequence[Recorder]):
        self.rows = np.full((size, len(col_src)), np.nan)
        self.first = 0
        self.col_src = col_src
        self.copies = None  # (column offset, source array, bytes) per slave, see Execution._record_blocks
        self.sinks = list(sinks)

    @property
    def last(self) -> int:
        """The last tick that fits in the buffer."""
        return self.first + len(self.rows) - 1

    def record(self, n: int) -> None:
        row = self.rows[n - self.first]
        for k, (s, j) in enumerate(self.col_src):
            row[k] = s.out_val[j]

    def hand_over(self, upto: int) -> None:
        """Give ticks ``first .. upto`` to the sinks; the buffer then starts at ``upto + 1``."""
        k = upto - self.first + 1
        if k > 0 and self.sinks:
            for sink in self.sinks:
                sink.block(self.first, self.rows[:k])
            self.first = upto + 1


@dataclass(frozen=True)
class Connection:
    """``source`` output feeds ``target`` input, converted by their units; or, with ``transform``
    ``(a, b)``, as ``v_target = a * v_source + b`` and nothing else (SSP's ``ssc:LinearTransformation``
    with ``suppressUnitConversion="true"``: the transformation is the whole conversion, e.g. a force in
    N into an actuator voltage in V)."""

    source: tuple[str, str]  # (instance, output)
    target: tuple[str, str]  # (instance, input)
    transform: tuple[float, float] | None = None

    def __str__(self) -> str:
        return f"{'.'.join(self.source)} -> {'.'.join(self.target)}"


@dataclass
class InstanceSpec:
    name: str
    fmu: Path
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass
class System:
    """Which FMUs, which instances, which connections, which fixed inputs; how to step."""

    name: str
    instances: dict[str, InstanceSpec]
    connections: list[Connection]
    inputs: dict[tuple[str, str], Any] = field(default_factory=dict)  # fixed values or time functions
    algorithm: str = "gauss-seidel"
    order: list[str] = field(default_factory=list)
    step: float = 1e-3
    source: str = "<system>"


def _split(ref: str, where: str) -> tuple[str, str]:
    inst, sep, var = str(ref).partition(".")
    if not sep or not inst or not var:
        raise InputError(f"{where}: {ref!r} is not of the form instance.variable")
    return inst, var


def _transform(spec: Mapping[str, Any], where: str) -> tuple[float, float]:
    """``(factor, offset)`` of a connection's ``{"factor": a, "offset": b}`` (offset 0 by default)."""
    unknown = sorted(set(spec) - {"factor", "offset"})
    if unknown:
        raise InputError(f"{where}: unknown key(s) {unknown} of the transformation (known: factor, offset)")
    if "factor" not in spec:
        raise InputError(f"{where}: the transformation needs a 'factor' (v_in = factor * v_out + offset)")
    values = []
    for key in ("factor", "offset"):
        v = spec.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: transformation {key} {v!r} is not a finite number")
        values.append(float(v))
    return values[0], values[1]


def connection_item(c: Connection) -> list[Any]:
    """A connection in the JSON form of a system file (the inverse of :func:`system_from_dict`'s reading)."""
    item: list[Any] = [".".join(c.source), ".".join(c.target)]
    if c.transform is not None:
        item.append({"factor": c.transform[0], "offset": c.transform[1]})
    return item


def system_from_dict(data: Mapping[str, Any], source: str = "<system>", base: Path | None = None) -> System:
    """Build a :class:`System` from its JSON form; every problem is reported at once."""
    if not isinstance(data, Mapping):
        raise InputError(f"{source}: a system is a JSON object, not a {type(data).__name__}")
    problems: list[str] = []

    def need(key, kind):
        if key not in data:
            problems.append(f"{source}: missing field '{key}'")
            return kind()
        if not isinstance(data[key], kind):
            problems.append(f"{source}: field '{key}' must be a {kind.__name__}")
            return kind()
        return data[key]

    base = base or FMU_DIR
    instances = {}
    for name, spec in need("instances", dict).items():
        if not isinstance(spec, dict) or "fmu" not in spec:
            problems.append(f"{source}: instances.{name}: needs a field 'fmu'")
            continue
        if not isinstance(spec["fmu"], str) or not spec["fmu"]:
            problems.append(f"{source}: instances.{name}.fmu: {spec['fmu']!r} is not a file name")
            continue
        if not isinstance(spec.get("parameters", {}), dict):
            problems.append(f"{source}: instances.{name}.parameters: must be an object of name: value")
            continue
        if "." in name or not name:
            problems.append(f"{source}: instances: {name!r} is not a valid instance name (no dots)")
        fmu = Path(spec["fmu"])
        if not fmu.is_absolute():
            found = [d / fmu for d in (base, *fmu_dirs()) if (d / fmu).exists()]
            fmu = found[0] if found else base / fmu
        instances[name] = InstanceSpec(name, fmu, dict(spec.get("parameters", {})))
    connections = []
    for i, item in enumerate(need("connections", list)):
        where = f"{source}: connections[{i}]"
        try:
            if not (isinstance(item, list) and len(item) in (2, 3) and all(isinstance(x, str) for x in item[:2])
                    and (len(item) == 2 or isinstance(item[2], dict))):
                raise InputError(f"{where}: expected [\"instance.output\", \"instance.input\"] or with a third "
                                 f"element {{\"factor\": a, \"offset\": b}}, got {item!r}")
            transform = _transform(item[2], where) if len(item) == 3 else None
            connections.append(Connection(_split(item[0], where), _split(item[1], where), transform))
        except InputError as exc:
            problems.append(str(exc))
    inputs = {}
    if not isinstance(data.get("inputs", {}), dict):
        problems.append(f"{source}: field 'inputs' must be an object of instance.input: value")
        data = {**data, "inputs": {}}
    for ref, value in data.get("inputs", {}).items():
        try:
            inputs[_split(ref, f"{source}: inputs")] = value
        except InputError as exc:
            problems.append(str(exc))
    algorithm = data.get("algorithm", "gauss-seidel")
    if algorithm not in ("gauss-seidel", "jacobi"):
        problems.append(f"{source}: algorithm {algorithm!r} is not gauss-seidel or jacobi")
    order = data.get("order", list(instances))
    if not (isinstance(order, list) and all(isinstance(o, str) for o in order)):
        problems.append(f"{source}: field 'order' must be a list of instance names")
        order = list(instances)
    step = data.get("step", 1e-3)
    if isinstance(step, bool) or not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        problems.append(f"{source}: step {step!r} must be a positive number of seconds")
    if problems:
        raise InputError("\n".join(problems))
    system = System(str(data.get("name", Path(source).stem)), instances, connections, inputs, algorithm, order,
                    float(step), source)
    return system


#: Largest JSON data file read (bytes): systems, scenarios and designs are small.
MAX_JSON_BYTES = 256 * 2**20


def read_json(path: Path) -> Any:
    """A JSON data file (UTF-8, or UTF-16/32 with a byte-order mark); errors name the file
    (and the line of a syntax error, or the offending byte of a wrong encoding)."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_JSON_BYTES:
            raise InputError(f"{path}: {path.stat().st_size} bytes is too large for a data file")
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return json.loads(data)
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                         "save it as UTF-8") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply") from None


def load_system(path: str | Path) -> System:
    """A system from its JSON file, or from an SSP file (``.ssp``, ``.ssd``) made by any tool."""
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from orchestrator.cosim.ssp import load_ssp

        return load_ssp(path)
    return system_from_dict(read_json(path), str(path), path.parent)


# --- time functions (manipulators of inputs) ------------------------------------------

def time_function(spec: Any, where: str) -> Callable[[float], float] | None:
    """A fixed value (None returned, set once) or a time function for an input.

    Forms: a number; ``{"kind": "step", "value": v, "time": t0}``;
    ``{"kind": "sine", "amplitude": a, "frequency": f, "start": t0, "offset": c}``.
    """
    if isinstance(spec, (int, float, bool, str)):
        return None
    if not isinstance(spec, dict) or spec.get("kind") not in ("step", "sine"):
        raise InputError(f"{where}: expected a number or {{\"kind\": \"step\"|\"sine\", ...}}, got {spec!r}")
    try:
        if spec["kind"] == "step":
            v, t0, before = float(spec["value"]), float(spec.get("time", 0.0)), float(spec.get("before", 0.0))
            return lambda t: v if t >= t0 - 1e-12 else before
        a, f = float(spec["amplitude"]), float(spec["frequency"])
        t0, c = float(spec.get("start", 0.0)), float(spec.get("offset", 0.0))
        return lambda t: c + (a * math.sin(2 * math.pi * f * (t - t0)) if t >= t0 else 0.0)
    except KeyError as exc:
        raise InputError(f"{where}: time function {spec['kind']!r} needs field {exc.args[0]!r}") from None
    except (TypeError, ValueError):
        raise InputError(f"{where}: time function fields must be numbers, got {spec!r}") from None


# --- the slaves -------------------------------------------------------------------------

class _Slave:
    """One instantiated FMU with preallocated value-reference arrays (raw fmi2 calls)."""

    def __init__(self, spec: InstanceSpec, md, unzip_dir: str, callbacks):
        from fmpy.fmi2 import FMU2Slave

        self.name = spec.name
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec.name)
        try:
            self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        except Exception:  # fmpy raises a bare Exception; the slave's log says why
            raise _StepRefused(self.name, "fmi2Instantiate") from None
        self.in_vr = self.in_val = self.out_vr = self.out_val = None
        # fmpy wraps every call in Python for logging; the loop calls the library directly
        dll = self.fmu.dll
        self.raw_set, self.raw_get, self.raw_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep

    def prepare(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        self.inputs, self.outputs = list(inputs), list(outputs)
        self.in_vr = (c_uint * len(inputs))(*[self.vars[n].valueReference for n in inputs])
        self.in_val = (c_double * len(inputs))()
        self.out_vr = (c_uint * len(outputs))(*[self.vars[n].valueReference for n in outputs])
        self.out_val = (c_double * len(outputs))()
        self.n_in, self.n_out = len(inputs), len(outputs)

    def set_parameter(self, name: str, value: Any, where: str) -> None:
        var = self.vars[name]
        vr = [var.valueReference]
        converted = fmi_value(var.type, value, f"{where}: {self.name}.{name}")
        {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
         "String": self.fmu.setString}[var.type](vr, [converted])

    def push(self) -> None:
        if self.n_in and self.raw_set(self.fmu.component, self.in_vr, self.n_in, self.in_val) > 1:
            raise _StepRefused(self.name, "fmi2SetReal")

    def pull(self) -> None:
        if self.n_out and self.raw_get(self.fmu.component, self.out_vr, self.n_out, self.out_val) > 1:
            raise _StepRefused(self.name, "fmi2GetReal")


BOOLEAN_WORDS = {"true": True, "false": False, "1": True, "0": False, "yes": True, "no": False, "on": True,
                 "off": False}


def parse_setting(text: str, fmi_type: str, where: str) -> Any:
    """A value typed on the command line (``--set instance.name=TEXT``) as the variable's FMI type."""
    t = text.strip()
    if fmi_type == "Real":
        try:
            value = float(t)
        except ValueError:
            raise InputError(f"{where} = {text!r}: needs a number") from None
        if not math.isfinite(value):
            raise InputError(f"{where} = {text!r}: needs a finite number")
        return value
    if fmi_type == "Integer":
        try:
            value = float(t)
        except ValueError:
            raise InputError(f"{where} = {text!r}: needs a whole number") from None
        return fmi_value("Integer", value, where)
    if fmi_type == "Boolean":
        return fmi_value("Boolean", t, where)
    return fmi_value(fmi_type, text, where)


def variable_type(system: System, instance: str, name: str, where: str) -> str:
    """The FMI type of ``instance.name`` in ``system`` (a parameter or an input), read from its FMU.

    Raises :class:`MissingFMUError` (naming the system and the instance, not ``where``) if
    the FMU file is not there."""
    from fmpy import read_model_description

    if instance not in system.instances:
        raise InputError(f"{where}: no instance {instance!r} (instances: {', '.join(system.instances)})")
    fmu = system.instances[instance].fmu
    if not Path(fmu).is_file():
        raise MissingFMUError(fmu_not_found(fmu, system.source, instance))
    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # noqa: BLE001 - fmpy raises several kinds on a broken file
        raise InputError(f"{where}: cannot read {fmu} ({exc})") from None
    v = next((x for x in md.modelVariables if x.name == name), None)
    if v is None:
        import difflib

        close = difflib.get_close_matches(name, [x.name for x in md.modelVariables
                                                 if x.causality in ("parameter", "input")], n=5, cutoff=0.6)
        hint = f"; did you mean {', '.join(close[:5])}?" if close else ""
        raise InputError(f"{where}: {fmu.name} has no variable {name!r}{hint}")
    if v.causality not in ("parameter", "input"):
        raise InputError(f"{where}: {instance}.{name} is an {v.causality}, not a parameter")
    return v.type


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def fmi_value(fmi_type: str, value: Any, where: str) -> Any:
    """``value`` as the FMI type of a variable; refuses what would be silently changed
    (2.7 for an Integer, "off" for a Boolean, a string for a Real)."""
    if fmi_type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where} = {value!r}: needs a number")
        return float(value)
    if fmi_type == "Integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
            raise InputError(f"{where} = {value!r}: needs a whole number")
        if not -2**31 <= value < 2**31:
            raise InputError(f"{where} = {value!r}: outside the 32-bit integer range")
        return int(value)
    if fmi_type == "Boolean":
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in BOOLEAN_WORDS:
            return BOOLEAN_WORDS[value.strip().lower()]
        raise InputError(f"{where} = {value!r}: needs true or false ({'/'.join(BOOLEAN_WORDS)})")
    if fmi_type == "String":
        if not isinstance(value, str):
            raise InputError(f"{where} = {value!r}: needs a string")
        return value
    raise InputError(f"{where}: variables of type {fmi_type} cannot be set")


def _base_unit(md, unit: str):
    """(exponents, factor, offset) of ``unit`` from ``md``'s UnitDefinitions, or None."""
    for u in getattr(md, "unitDefinitions", None) or []:
        if u.name == unit and u.baseUnit is not None:
            b = u.baseUnit
            return (b.kg, b.m, b.s, b.A, b.K, b.mol, b.cd, b.rad), float(b.factor), float(b.offset)
    return None


def unit_conversion(src_md, src_var, dst_md, dst_var) -> tuple[float, float] | str:
    """How a value crosses a connection: ``(a, b)`` with ``v_target = a * v_source + b``, or a
    warning (one side has no unit: passed unchanged). Raises InputError for units that do not
    convert (different base units, or a unit without a definition)."""
    su, tu = src_var.unit or "", dst_var.unit or ""
    if su == tu:
        return 1.0, 0.0
    if not su or not tu:
        side = "source" if not su else "target"
        return f"{side} has no unit ({su or 'none'} -> {tu or 'none'}): value passed unchanged"
    s, t = _base_unit(src_md, su), _base_unit(dst_md, tu)
    if s is None or t is None:
        raise InputError(f"units {su} -> {tu} differ and {su if s is None else tu} has no definition in its FMU's "
                         "UnitDefinitions, so they cannot be converted")
    if s[0] != t[0]:
        raise InputError(f"units {su} -> {tu} are incompatible (different base units)")
    (_, fs, os_), (_, ft, ot) = s, t
    return fs / ft, (os_ - ot) / ft


def coupling(system: System, mds: Mapping[str, Any]) -> tuple[list[str], list[str], dict[Connection, tuple]]:
    """Per connection the unit conversion (identity ones left out), the warnings (units on one
    side only, inputs left to their start values) and the problems (incompatible units)."""
    problems: list[str] = []
    warnings: list[str] = []
    conversions: dict[Connection, tuple[float, float]] = {}
    src = system.source
    fed = {c.target for c in system.connections}
    for c in system.connections:
        (si, sv), (ti, tv) = c.source, c.target
        svar = next(v for v in mds[si].modelVariables if v.name == sv)
        tvar = next(v for v in mds[ti].modelVariables if v.name == tv)
        if c.transform is not None:  # stated by the system: it replaces the conversion by units
            conversions[c] = c.transform
            warnings.append(f"{src}: connection {c}: transformed x {c.transform[0]:.10g}"
                            f"{f' + {c.transform[1]:.10g}' if c.transform[1] else ''} "
                            f"({svar.unit or 'no unit'} -> {tvar.unit or 'no unit'}, as the system states)")
            continue
        try:
            conv = unit_conversion(mds[si], svar, mds[ti], tvar)
        except InputError as exc:
            problems.append(f"{src}: connection {c}: {exc}")
            continue
        if isinstance(conv, str):
            warnings.append(f"{src}: connection {c}: {conv}")
        elif conv != (1.0, 0.0):
            conversions[c] = conv
            warnings.append(f"{src}: connection {c}: converted {svar.unit} -> {tvar.unit} "
                            f"(x {conv[0]:.10g}{f' + {conv[1]:.10g}' if conv[1] else ''})")
    for name, md in mds.items():
        for v in md.modelVariables:
            if v.causality == "input" and (name, v.name) not in fed and (name, v.name) not in system.inputs:
                warnings.append(f"{src}: input {name}.{v.name} is neither connected nor given a value: it keeps its "
                                f"start value {v.start if v.start is not None else 'of the FMU'}")
    return problems, warnings, conversions


def check_system(system: System) -> tuple[list[str], dict]:
    """Every problem of a system (load-time checks), and the model descriptions read."""
    from fmpy import read_model_description

    problems: list[str] = []
    mds = {}
    src = system.source
    for name, inst in system.instances.items():
        if not inst.fmu.is_file():
            problems.append(fmu_not_found(inst.fmu, src, name))
            continue
        try:
            mds[name] = read_model_description(str(inst.fmu))
        except Exception as exc:  # fmpy raises several kinds on a broken file
            problems.append(f"{src}: instances.{name}: {inst.fmu} is not a readable FMU ({exc})")
            continue
        if mds[name].coSimulation is None:
            problems.append(f"{src}: instances.{name}: {inst.fmu.name} has no co-simulation interface")
        vars_ = {v.name: v for v in mds[name].modelVariables}
        for pname in inst.parameters:
            v = vars_.get(pname)
            if v is None:
                problems.append(f"{src}: instances.{name}.parameters: {inst.fmu.name} has no variable {pname!r}")
            elif v.causality != "parameter":
                problems.append(f"{src}: instances.{name}.parameters: {pname} is {_article(v.causality)} "
                                f"{v.causality}, not a parameter")
    if problems:
        return problems, mds

    def var(ref: tuple[str, str], where: str):
        inst, name = ref
        if inst not in mds:
            problems.append(f"{src}: {where}: no instance {inst!r} (instances: {', '.join(mds)})")
            return None
        v = next((x for x in mds[inst].modelVariables if x.name == name), None)
        if v is None:
            problems.append(f"{src}: {where}: {system.instances[inst].fmu.name} has no variable {name!r}")
        return v

    fed: dict[tuple[str, str], str] = {}
    for c in system.connections:
        s, t = var(c.source, f"connection {c}"), var(c.target, f"connection {c}")
        if s is None or t is None:
            continue
        if s.causality != "output":
            problems.append(f"{src}: connection {c}: source {'.'.join(c.source)} is a {s.causality}, not an output")
        if t.causality != "input":
            problems.append(f"{src}: connection {c}: target {'.'.join(c.target)} is a {t.causality}, not an input")
        if s.type != t.type or s.type != "Real":
            problems.append(f"{src}: connection {c}: types {s.type} -> {t.type} (only Real to Real is coupled)")
        if c.target in fed:
            problems.append(f"{src}: connection {c}: input {'.'.join(c.target)} is already fed by {fed[c.target]}")
        fed[c.target] = str(c)
    for ref in system.inputs:
        v = var(ref, f"inputs.{'.'.join(ref)}")
        if v is not None and v.causality != "input":
            problems.append(f"{src}: inputs.{'.'.join(ref)}: is a {v.causality}, not an input")
        if ref in fed:
            problems.append(f"{src}: inputs.{'.'.join(ref)}: is connected already ({fed[ref]})")
    if not problems:
        problems.extend(coupling(system, mds)[0])
    if sorted(system.order) != sorted(system.instances):
        problems.append(f"{src}: order {system.order} must list every instance exactly once "
                        f"({', '.join(system.instances)})")
    return problems, mds


@dataclass
class RunResult:
    """``data``: the signals (``time`` and one column per recorded output) of a run held in memory,
    None for a run streamed to recorders; ``meta``: what the sidecar records."""

    data: pd.DataFrame | None
    meta: dict


class Execution:
    """Slaves, one algorithm, observers: ``Execution(system).run(stop_time)``."""

    def __init__(self, system: System, record: Sequence[str] | None = None,
                 progress: Callable[[float, float], None] | None = None, timing: bool = False,
                 block_ticks: int = BLOCK_TICKS):
        problems, self._mds = check_system(system)
        if problems:
            raise InputError("\n".join(problems))
        _, self.warnings, self._conversions = coupling(system, self._mds)
        self.system = system
        self.record = record
        self.progress = progress
        self.timing = timing  # accumulate wall time inside each slave's FMI calls (benchmarks)
        self.loop_kind: str | None = None  # "compiled" or "python": which macro-step loop ran
        self.log: list[tuple[str, int, str]] = []
        self._n_done = -1
        self.block_ticks = int(block_ticks)

    # the process-wide logger hands this the messages of this run's FMUs
    def _logger(self, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.log.append((instance.decode("utf-8", "replace") if instance else "?", int(status), text))

    def columns(self) -> list[str]:
        """The recorded signals' names (``instance.variable``), in the order of the result's columns."""
        return [f"{i}.{v}" for i, v in self._columns_of_mds()]

    def run(self, stop_time: float, recorders: Sequence[Recorder] = ()) -> RunResult:
        """Co-simulate from 0 to ``stop_time`` (s).

        Without ``recorders`` the signals are held in memory and returned as ``data`` (a short
        run). With them, the run is streamed: the signals go to the recorders in blocks of
        ``block_ticks`` ticks as the run goes (memory flat in the run length) and ``data`` is None.
        """
        from fmpy import calloc, extract, free
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
        )
        from fmpy.logging import addLoggerProxy

        system, h = self.system, self.system.step
        if isinstance(stop_time, bool) or not isinstance(stop_time, (int, float)) or not math.isfinite(stop_time):
            raise InputError(f"stop time {stop_time!r} s is not a finite number")
        n_steps = round(stop_time / h)
        if not stop_time > 0 or abs(n_steps * h - stop_time) > 1e-9 * stop_time or n_steps < 1:
            raise InputError(f"stop time {stop_time!r} s is not a positive whole number of {h} s steps")
        n_cols = len(self._columns_of_mds())
        need = (n_steps + 1) * max(n_cols, 1) * 8
        streamed = bool(recorders)
        if not streamed and need > MAX_RESULT_BYTES:
            raise InputError(f"stop time {stop_time:g} s: {n_steps + 1} ticks x {n_cols} recorded signals need "
                             f"{need / 2**30:.1f} GiB, more than the {MAX_RESULT_BYTES / 2**30:.1f} GiB allowed "
                             "(SUSPENSION_MAX_RESULT_GB); record fewer signals, run shorter or stream the run to "
                             "a file ('suspension run' does)")
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = process_logger()
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        key = next(_RUN_KEYS)
        callbacks.componentEnvironment = key  # routes this run's messages to self._logger
        _LOG_SINKS[key] = self._logger
        addLoggerProxy(byref(callbacks))
        self._callbacks = callbacks  # keep alive while the slaves live

        tmp = Path(tempfile.mkdtemp(prefix="suspension-cosim-"))
        slaves: dict[str, _Slave] = {}
        stop_requested: list[bool] = []
        restore_sigint = _sigint_as_flag(stop_requested)
        t_wall = _time.perf_counter()
        rec: _Blocks | None = None
        n_done = self._n_done = -1
        try:
            unzipped: dict[Path, str] = {}
            self.log.extend(("master", 1, w) for w in self.warnings)
            for name, spec in system.instances.items():
                if spec.fmu not in unzipped:
                    unzipped[spec.fmu] = extract(str(spec.fmu), unzipdir=str(tmp / f"{len(unzipped)}"))
                    _forget_stale_modules(Path(unzipped[spec.fmu]))
                _loaded_fmus()
                slaves[name] = _Slave(spec, self._mds[name], unzipped[spec.fmu], callbacks)
            # inputs fed per slave, and which outputs are needed (connected or recorded)
            feeds: dict[str, list[tuple[str, Connection]]] = {n: [] for n in slaves}
            for c in system.connections:
                feeds[c.target[0]].append((c.target[1], c))
            manip: dict[str, list[tuple[str, Callable[[float], float]]]] = {n: [] for n in slaves}
            fixed: dict[str, list[tuple[str, Any]]] = {n: [] for n in slaves}
            for (inst, var), value in system.inputs.items():
                fn = time_function(value, f"{system.source}: inputs.{inst}.{var}")
                (manip[inst].append((var, fn)) if fn else fixed[inst].append((var, value)))
            columns = self._columns(slaves)
            for name, s in slaves.items():
                ins = [v for v, _ in feeds[name]] + [v for v, _ in manip[name]]
                outs = [c[1] for c in columns if c[0] == name]
                outs += [c.source[1] for c in system.connections if c.source[0] == name and c.source[1] not in outs]
                s.prepare(ins, outs)
            # where each fed input reads from: (source slave, index in its output buffer)
            # where each fed input reads from: (input slot, source slave, index in its output buffer),
            # and for connections whose units convert also (a, b) of v_in = a * v_out + b
            routes: dict[str, list] = {name: [] for name in slaves}
            converted: dict[str, list] = {name: [] for name in slaves}
            for name in slaves:
                for k, (_, c) in enumerate(feeds[name]):
                    src = slaves[c.source[0]]
                    hop = (k, src, src.outputs.index(c.source[1]))
                    if c in self._conversions:
                        converted[name].append((*hop, *self._conversions[c]))
                    else:
                        routes[name].append(hop)
            n_manip = {name: len(feeds[name]) for name in slaves}
            col_src = [(slaves[i], slaves[i].outputs.index(v)) for i, v in columns]
            rec = _Blocks(min(max(self.block_ticks, 2), n_steps + 1) if streamed else n_steps + 1, col_src,
                          recorders)
            for r in recorders:
                r.open([f"{i}.{v}" for i, v in columns], h)

            def set_inputs(name: str, t: float) -> None:
                s = slaves[name]
                for k, src, j in routes[name]:
                    s.in_val[k] = src.out_val[j]
                for k, src, j, a, b in converted[name]:
                    s.in_val[k] = a * src.out_val[j] + b
                for k, (_, fn) in enumerate(manip[name]):
                    s.in_val[n_manip[name] + k] = fn(t)
                s.push()

            # initialisation: parameters, fixed inputs, then exit in dependency order
            for name, s in slaves.items():
                with _refusal_names(name):
                    s.fmu.setupExperiment(startTime=0.0)
                    s.fmu.enterInitializationMode()
                    for pname, value in system.instances[name].parameters.items():
                        s.set_parameter(pname, value, f"{system.source}: parameters")
                    for var, value in fixed[name]:
                        s.set_parameter(var, value, f"{system.source}: inputs")
            for name in self._init_order(feeds):
                set_inputs(name, 0.0)
                with _refusal_names(name):
                    slaves[name].fmu.exitInitializationMode()
                slaves[name].pull()
            for name in slaves:  # inputs at t_0 as every slave sees them
                set_inputs(name, 0.0)

            rec.record(0)
            n_done = self._n_done = 0
            order = [slaves[n] for n in system.order]
            jacobi = system.algorithm == "jacobi"
            report_every = max(1, n_steps // 100)
            # every lookup resolved beforehand; with timing, each raw FMI call is wrapped in a clock
            calls = {s.name: ((_timed(s, s.raw_set), _timed(s, s.raw_step), _timed(s, s.raw_get)) if self.timing
                              else (s.raw_set, s.raw_step, s.raw_get)) for s in order}
            plan = [(calls[s.name][0], s.fmu.component, s.in_vr, s.n_in, s.in_val, routes[s.name],
                     converted[s.name], [(n_manip[s.name] + k, fn) for k, (_, fn) in enumerate(manip[s.name])],
                     calls[s.name][1], calls[s.name][2], s.out_vr, s.n_out, s.out_val, s.name) for s in order]
            rec.copies = self._record_blocks(slaves, columns, rec.rows)
            n_done = self._loop(plan, rec, n_steps, h, jacobi, stop_requested, report_every, stop_time)
            rec.hand_over(n_done)
        except KeyboardInterrupt as exc:
            n_done = max(n_done, self._n_done)
            t_fail = max(n_done, 0) * h
            partial, ticks = self._partial(rec, n_done, h, slaves)
            signum = 15 if isinstance(exc, Terminated) or stop_requested[-1:] == [15] else 2
            raise CoSimulationInterrupted(f"{'terminated' if signum == 15 else 'interrupted'} at t = {t_fail:.6g} s",
                                          t_fail, partial, ticks, signum) from None
        except (FMICallException, _StepRefused) as exc:
            n_done = max(n_done, self._n_done)
            t_fail = (n_done if n_done >= 0 else 0) * h
            msgs = "; ".join(dict.fromkeys(f"{i}: {m}" for i, st, m in self.log if st >= 2))
            msgs = msgs or "no message from the slave"
            partial, ticks = self._partial(rec, n_done, h, slaves)
            if "interrupted (KeyboardInterrupt)" in msgs:
                signum = 15 if stop_requested[-1:] == [15] else 2
                raise CoSimulationInterrupted(f"{'terminated' if signum == 15 else 'interrupted'} at "
                                              f"t = {t_fail:.6g} s", t_fail, partial, ticks, signum) from None
            raise CoSimulationError(f"co-simulation stopped at t = {t_fail:.6g} s: {exc} ({msgs})", t_fail,
                                    partial, ticks) from None
        finally:
            restore_sigint()
            for s in slaves.values():
                try:
                    s.fmu.terminate()
                except Exception:  # noqa: BLE001 - freeing must go on for every slave
                    pass
                try:
                    s.fmu.freeInstance()
                except Exception:  # noqa: BLE001
                    pass
            _LOG_SINKS.pop(key, None)  # after freeing: what an FMU logs then is this run's, not stdout's
            shutil.rmtree(tmp, ignore_errors=True)
        wall = _time.perf_counter() - t_wall
        data = None if streamed else self._frame(rec.rows, h, self._columns(slaves))
        meta = {"system": system.name, "algorithm": system.algorithm, "order": system.order, "step": h,
                "stop_time": stop_time, "wall_time_s": wall, "realtime_factor": stop_time / wall if wall else None,
                "fmus": {n: {"file": str(s.fmu), "sha256": _sha256(s.fmu), "guid": self._mds[n].guid,
                             "found_in": fmu_origin(s.fmu)} for n, s in system.instances.items()},
                "master_loop": self.loop_kind, "warnings": list(self.warnings), "log": [list(x) for x in self.log],
                "ticks": n_steps + 1, "recording": {"streamed": streamed, "block_ticks": len(rec.rows)}}
        if self.timing:
            meta["time_in_fmus_s"] = {n: s.time_in_fmu for n, s in slaves.items()}
            meta["fmi_calls"] = {n: s.fmi_calls for n, s in slaves.items()}
        return RunResult(data, meta)

    @staticmethod
    def _record_blocks(slaves: Mapping[str, _Slave], columns: list[tuple[str, str]], rows: np.ndarray):
        """(column offset, source array, bytes) per slave when each slave's recorded columns are
        its first outputs in buffer order (every output recorded), else None (copy one by one)."""
        blocks, k = [], 0
        for name, s in slaves.items():
            mine = [v for i, v in columns if i == name]
            if not mine:
                continue
            if columns[k:k + len(mine)] != [(name, v) for v in mine] or s.outputs[:len(mine)] != mine:
                return None
            blocks.append((8 * k, s.out_val, 8 * len(mine)))
            k += len(mine)
        return blocks if k == len(columns) and rows.flags.c_contiguous else None

    def _partial(self, rec: _Blocks | None, n_done: int, h: float, slaves) -> tuple[pd.DataFrame | None, int]:
        """After a failure: (the ticks 0 .. n_done as a frame, or None once they went to the recorders; their count)."""
        if rec is None or n_done < 0:
            return None, 0
        if rec.sinks:
            rec.hand_over(n_done)
            return None, n_done + 1
        return self._frame(rec.rows[: n_done + 1], h, self._columns(slaves)), n_done + 1

    def _loop(self, plan, rec: _Blocks, n_steps, h, jacobi, stop_requested, report_every, stop_time) -> int:
        """The macro steps 1 … n_steps (README "Timing"); returns the last tick completed. The
        compiled loop (:mod:`orchestrator.cosim.cloop`) runs them where it can, else
        :meth:`_loop_python` (the results are the same), in stretches that end at every progress
        tick, when the recording block is full (it is handed to the recorders) and after at most
        ``cloop.STRETCH`` steps (Ctrl-C and SIGTERM are taken between them)."""
        compiled = None if self.timing else cloop.compile_plan(plan, rec.rows, rec.col_src, h, jacobi)
        self.loop_kind = "compiled" if compiled is not None else "python"
        progress = self.progress
        n = 0
        while n < n_steps:
            end = min(n_steps, (n // report_every + 1) * report_every, n + cloop.STRETCH, rec.last)
            if compiled is not None:
                n, refused = compiled.run(n, end, rec.first)
                self._n_done = n
                if refused is not None:
                    name, call, status = refused
                    raise _StepRefused(name, call, status) if call == "fmi2DoStep" else _StepRefused(name, call)
            else:
                n = self._loop_python(plan, rec, n, end, h, jacobi)
            if n == rec.last and n < n_steps:
                rec.hand_over(n)
            if stop_requested:  # Ctrl-C or SIGTERM, taken between stretches (see _sigint_as_flag)
                raise Terminated if stop_requested[0] == 15 else KeyboardInterrupt
            if progress is not None and n % report_every == 0:
                progress(n * h, stop_time)
        return n_steps

    def _loop_python(self, plan, rec: _Blocks, n0: int, n1: int, h, jacobi) -> int:
        """The macro steps n0 … n1-1 in Python (the compiled loop does the same); returns n1."""
        from ctypes import memmove

        rows, blocks, col_src = rec.rows, rec.copies, rec.col_src
        base, stride = rows.ctypes.data, rows.strides[0]
        for n in range(n0, n1):
            t = n * h
            for (set_fn, comp, in_vr, n_in, in_val, copies, conv, manips, step_fn, get_fn, out_vr, n_out, out_val,
                 name) in plan:
                for k, src, j in copies:
                    in_val[k] = src.out_val[j]
                for k, src, j, a, b in conv:
                    in_val[k] = a * src.out_val[j] + b
                for k, fn in manips:
                    in_val[k] = fn(t)
                if n_in and set_fn(comp, in_vr, n_in, in_val) > 1:
                    raise _StepRefused(name, "fmi2SetReal")
                if not jacobi:
                    status = step_fn(comp, t, h, 1)
                    if status > 1:
                        raise _StepRefused(name, "fmi2DoStep", status)
                    if n_out and get_fn(comp, out_vr, n_out, out_val) > 1:
                        raise _StepRefused(name, "fmi2GetReal")
            if jacobi:
                for (_, comp, _, _, _, _, _, _, step_fn, _, _, _, _, name) in plan:
                    status = step_fn(comp, t, h, 1)
                    if status > 1:
                        raise _StepRefused(name, "fmi2DoStep", status)
                for (_, comp, _, _, _, _, _, _, _, get_fn, out_vr, n_out, out_val, name) in plan:
                    if n_out and get_fn(comp, out_vr, n_out, out_val) > 1:
                        raise _StepRefused(name, "fmi2GetReal")
            i = n + 1 - rec.first
            if blocks is not None:
                row = base + i * stride
                for offset, src, size in blocks:
                    memmove(row + offset, src, size)
            else:
                r = rows[i]
                for k, (s, j) in enumerate(col_src):
                    r[k] = s.out_val[j]
            self._n_done = n + 1
        return n1

    def _columns_of_mds(self) -> list[tuple[str, str]]:
        if self.record is not None:
            return [_split(r, "record") for r in self.record]
        return [(name, v.name) for name, md in self._mds.items() for v in md.modelVariables
                if v.causality == "output" and v.type == "Real"]

    def _columns(self, slaves: Mapping[str, _Slave]) -> list[tuple[str, str]]:
        if self.record is not None:
            return [_split(r, "record") for r in self.record]
        return [(name, v.name) for name, s in slaves.items() for v in s.md.modelVariables
                if v.causality == "output" and v.type == "Real"]

    @staticmethod
    def _frame(rows: np.ndarray, h: float, columns: list[tuple[str, str]]) -> pd.DataFrame:
        df = pd.DataFrame(rows, columns=[f"{i}.{v}" for i, v in columns])
        df.insert(0, "time", np.arange(len(df)) * h)
        return df

    def _init_order(self, feeds: Mapping[str, list]) -> list[str]:
        """Sources first; a cycle is broken in the order the instances are listed."""
        deps = {n: {c.source[0] for _, c in f} - {n} for n, f in feeds.items()}
        done: list[str] = []
        remaining = list(self.system.instances)
        while remaining:
            ready = [n for n in remaining if deps[n] <= set(done)] or remaining[:1]
            done.append(ready[0])
            remaining.remove(ready[0])
        return done


# fmpy formats FMU messages in a native proxy that keeps ONE process-wide pointer to the
# Python logger of the last callbacks it was given (fmpy/logging: s_logger). A logger that dies
# with its run leaves that pointer dangling, and the next message of any FMU instantiated with
# fmpy's default callbacks (or simulate_fmu) crashes the process. So there is one logger for the
# process, never freed; it hands each run's messages to that run (by componentEnvironment) and
# every other message to fmpy's own printer.
_LOG_SINKS: dict[int, Callable] = {}
_RUN_KEYS = itertools.count(1)
_PROCESS_LOGGER: list = []


def _dispatch(env, instance, status, category, message) -> None:
    sink = _LOG_SINKS.get(env or 0)
    if sink is not None:
        sink(instance, status, category, message)
        return
    from fmpy.fmi2 import printLogMessage

    printLogMessage(env, instance, status, category, message)


def process_logger():
    """The process-wide FMI logger callback of this module (created once, never freed)."""
    if not _PROCESS_LOGGER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _PROCESS_LOGGER.append(fmi2CallbackLoggerTYPE(_dispatch))
    return _PROCESS_LOGGER[0]


def heal_fmpy_logger() -> None:
    """Point fmpy's native logger proxy at :func:`process_logger` (it outlives everything).

    Call after ``fmpy.simulate_fmu`` in a process that goes on instantiating FMUs with fmpy's
    default callbacks: simulate_fmu leaves the proxy pointing at its own logger, freed when it
    returns."""
    from fmpy.fmi2 import fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    holder = fmi2CallbackFunctions()
    holder.logger = process_logger()
    addLoggerProxy(byref(holder))


#: Set once this process has loaded a pythonfmu FMU through the master.
_FMU_LIBRARIES_LOADED: list[bool] = []


def release_pythonfmu_state() -> int:
    """Empty the static interpreter state of every loaded pythonfmu FMU library, now (Linux).

    Only FMUs that carry pythonfmu's own binary have one (a user's FMU built with plain
    ``pythonfmu build``, a bundle FMU built without a C compiler); the bundle's own runtime
    has no such state and is not touched. pythonfmu 0.7 libraries stay mapped after dlclose.
    At ``exit()`` a library's static ``std::shared_ptr<PyState>`` is destroyed by its C++ static
    destructor, and *then* its ``__attribute__((destructor))`` ``finalizePythonInterpreter()`` assigns to that destroyed
    pointer: a write into freed memory (valgrind shows it in every such process), which now and
    then aborts the process ("corrupted double-linked list"). Calling
    ``finalizePythonInterpreter()`` before exit empties the pointer properly, so both exit-time
    destructors find nothing to do. In a Python host the state holds no interpreter of its own,
    so this is safe with instances still alive. Returns how many libraries it reached.
    """
    done = 0
    for fin in _pythonfmu_finalizers():
        fin()
        done += 1
    return done


def pythonfmu_binaries_loaded() -> int:
    """How many libraries mapped in this process are pythonfmu 0.7 FMU binaries (Linux)."""
    return len(_pythonfmu_finalizers())


def _pythonfmu_finalizers() -> list:
    """``finalizePythonInterpreter`` of every pythonfmu FMU library mapped in this process."""
    if not sys.platform.startswith("linux"):
        return []
    import ctypes

    class _Info(ctypes.Structure):
        _fields_ = [("addr", ctypes.c_void_p), ("name", ctypes.c_char_p), ("phdr", ctypes.c_void_p),
                    ("phnum", ctypes.c_uint16)]

    names: list[bytes] = []

    @ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_Info), ctypes.c_size_t, ctypes.c_void_p)
    def collect(info, size, data):
        if info.contents.name:
            names.append(info.contents.name)
        return 0

    try:
        ctypes.CDLL(None).dl_iterate_phdr(collect, None)
    except (OSError, AttributeError):
        return []
    found = []
    for name in names:
        if not name.endswith(b".so"):
            continue
        try:  # RTLD_NOLOAD: a handle on an already loaded library; never loads anything
            lib = ctypes.CDLL(name.decode(errors="surrogateescape"), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
            fin = lib.finalizePythonInterpreter
            lib.fmi2Instantiate  # noqa: B018 - only pythonfmu FMU libraries have both symbols
        except (OSError, AttributeError):
            continue
        fin.restype, fin.argtypes = None, []
        found.append(fin)
    return found


def _loaded_fmus() -> None:
    if not _FMU_LIBRARIES_LOADED:
        import atexit

        atexit.register(release_pythonfmu_state)
    _FMU_LIBRARIES_LOADED[:] = [True]


def exit_process(code: int, fmus_loaded: bool = False) -> None:
    """End the process with ``code``: ``sys.exit``, unless a pythonfmu 0.7 binary was loaded.

    The bundle's FMUs carry their own runtime, which leaves the process clean. An FMU with
    pythonfmu's own binary (a user's FMU built with plain ``pythonfmu build``, given to
    ``--controller`` or the plugin) is different: in a few per cent of processes its library's
    teardown at interpreter exit corrupts the heap and the process aborts ("corrupted
    double-linked list") after the results were written, with exit status 134 instead of ours.
    Only when such a library is mapped (``fmus_loaded`` or the master loaded FMUs, and
    :func:`pythonfmu_binaries_loaded`) flush and leave with ``os._exit``; our files are closed by then.
    """
    import logging

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe must not change the exit status
            pass
    if not (_FMU_LIBRARIES_LOADED or fmus_loaded) or not pythonfmu_binaries_loaded():
        sys.exit(code)
    logging.shutdown()
    os._exit(code if isinstance(code, int) else 1)


@contextlib.contextmanager
def _refusal_names(instance: str):
    """An FMI call refused inside (fmpy's FMICallException) becomes one that names ``instance``."""
    from fmpy.fmi1 import FMICallException

    try:
        yield
    except FMICallException as exc:
        raise _StepRefused(instance, exc.function, exc.status) from None


def _sigint_as_flag(flag: list) -> Callable[[], None]:
    """While a run lasts, Ctrl-C (SIGINT) or SIGTERM appends its number to ``flag`` and the loop
    stops after the current stretch of ticks.

    A KeyboardInterrupt raised inside an FMU's Python code (wherever the signal happens to
    land) would otherwise turn an FMI call into fmi2Fatal. A second signal interrupts at once.
    Returns the function that restores the previous handlers (a no-op off the main thread).
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    # SIGTERM only where the process takes it as an interrupt (the command line: terminate_as_interrupt);
    # elsewhere it keeps its own meaning (by default, the end of the process)
    signals = [signal.SIGINT] + ([signal.SIGTERM] if signal.getsignal(signal.SIGTERM) is _raise_terminated else [])
    previous = {sig: signal.getsignal(sig) for sig in signals}

    def handler(signum, frame):
        if flag:
            raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt
        flag.append(int(signum))

    try:
        for sig in previous:
            signal.signal(sig, handler)
    except ValueError:  # not the main interpreter
        return lambda: None

    def restore() -> None:
        for sig, h in previous.items():
            signal.signal(sig, h if h is not None else signal.SIG_DFL)

    return restore


def _raise_terminated(signum, frame):
    raise Terminated


def terminate_as_interrupt() -> None:
    """Make SIGTERM raise :class:`Terminated` (a KeyboardInterrupt) in the main thread, so that a
    command stopped by it cleans up as after Ctrl-C: partial result, temporary files and lock removed;
    a run in progress stops after its current stretch of ticks, as on Ctrl-C."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        try:
            signal.signal(signal.SIGTERM, _raise_terminated)
        except ValueError:  # not the main interpreter
            pass


#: Fingerprints of the bundled code this process loaded last, per private module name.
_LOADED: dict[str, str] = {}


def _forget_stale_modules(unzip_dir: Path) -> None:
    """Make an FMU of the bundle import the code it carries.

    Its slave module and private packages (README "Architecture") have names unique to a
    build, but a hand-edited copy keeps the name: if this process holds modules of that name
    loaded from other code, drop them from ``sys.modules`` so that the FMU imports its own.
    """
    import hashlib

    res = unzip_dir / "resources"
    note = res / "slavemodule.txt"
    if not note.is_file():
        return  # not a pythonfmu FMU
    module = note.read_text(encoding="utf-8").strip()
    names = [module, *(d.name for d in res.iterdir() if d.is_dir() and d.name.startswith("_")
                       and (d / "__init__.py").is_file())]
    digest = hashlib.sha256()
    for f in sorted(p for n in names for p in ([res / f"{n}.py"] if n == module else (res / n).rglob("*"))
                    if p.is_file() and p.suffix in (".py", ".json")):
        digest.update(f.relative_to(res).as_posix().encode() + b"\0" + f.read_bytes())
    fingerprint = digest.hexdigest()
    if _LOADED.get(module) == fingerprint:
        return
    for key in list(sys.modules):
        if key.split(".")[0] in names:
            del sys.modules[key]
    _LOADED[module] = fingerprint


def _timed(slave: _Slave, fn: Callable) -> Callable:
    """``fn`` with the wall time inside it added to ``slave.time_in_fmu`` (and the calls counted)."""
    clock = _time.perf_counter
    slave.time_in_fmu = getattr(slave, "time_in_fmu", 0.0)
    slave.fmi_calls = getattr(slave, "fmi_calls", 0)

    def call(*args):
        t0 = clock()
        status = fn(*args)
        slave.time_in_fmu += clock() - t0
        slave.fmi_calls += 1
        return status

    return call


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
