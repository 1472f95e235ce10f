"""The closed loop as one FMU: a container of a system's FMUs, built with the FMU Manipulation
Toolbox (``pip install 'adaptive-suspension[container]'``; ``suspension export SCENARIO --format fmu``).

Many tools import exactly one FMU per block (a Simulink FMU block, a test-bench plug-in, a
single-FMU ``fmpy simulate``). :func:`write_container` packs a system, as a scenario sets it
up, into ``DIR/<name>.fmu``: an FMI 2.0 (or 3.0) co-simulation FMU whose runtime loads the
embedded FMUs from its ``resources/`` and steps them at the system's step. What the container holds:

* every FMU of the system, under its own file name (``QuarterCarPlant.fmu``); each instance
  is one embedded FMU (two instances of one FMU become ``<instance>-<file>``);
* every connection of the system as a link (the toolbox shows each link as a local
  variable, ``<embedded fmu>.<output>``, lower case); a connection that converts its value
  (a placed controller's force into the actuator's voltage by the actuator's DC gain, a unit
  conversion) through a ``LinearTransformation`` FMU of its own between its two ends
  (:mod:`.linear_transformation`; Gauss-Seidel only), its ``k`` and ``b`` exposed as
  parameters ``transform_<instance>_<input>.k`` / ``.b``;
* every output of every instance as a container output ``<instance>.<variable>``, the
  columns ``suspension run`` records (``plant.x_cw``, ``controller.q_fdyn``, ...);
* every FMU of the system in its FMI version: FMI 2.0 (``fmus/``) or FMI 3.0 (``fmus/fmi3/``, with
  ``--fmi 3``; ``--embed-fmi 2`` keeps the FMI 2 ones inside an FMI 3 container); the toolbox 2.0
  embeds either (its ``container.txt`` names each FMU's version, its runtime maps the ``fmi2*`` or
  ``fmi3*`` functions); an FMI 3 FMU's array parameters (the damper table, the gain vectors) stay
  at their start values, not exposed, and a system that sets one is refused;
* every parameter as a container parameter ``<instance>.<parameter>``, the scenario's
  values as start values (set on the embedded FMU before its initialisation, so the
  container runs the scenario as it is even in a host that sets nothing); inputs that
  nothing feeds become container inputs ``<instance>.<input>``, a fixed value of the
  scenario as their start. A text parameter the scenario sets (``estimator.kind``,
  ``road.profile``) is set inside the container but not exposed: the toolbox 2.0 writes
  text start values into the model description with a leading newline, which a host that
  sets every start value would pass on;
* every variable with the unit, display unit, bounds and description of the embedded
  variable it stands for, and the UnitDefinitions (:mod:`.container_description`);
* the algorithm: Jacobi runs the toolbox's parallel mode (every input set from the outputs
  at ``t_n``, then every FMU steps, then every output is read), Gauss-Seidel its sequential
  mode in the system's ``order`` (per FMU: set its inputs from the newest outputs, step,
  read): the same calls, in the same order, as our master's. The container's results
  equal our master's run of the same scenario and algorithm bit for bit (tested);
* its linux64 runtime: the toolbox's, built from its sources with our patch
  (:mod:`.container_native`): a communication step that is not a whole multiple of the
  system's step is refused (fmi2Error, a message naming the steps allowed) instead of being
  answered with the outputs of the last whole step; the toolbox's win64 binary as it ships;
* ``documentation/index.html`` (every variable, the system drawn, the algorithm and step,
  what a machine needs, links to each embedded FMU's page) and ``model.png``
  (:mod:`.container_page`).

The toolbox also reads SSP files (``fmucontainer -container X.ssp``), but version 2.0 of it
ignores the SSP's parameter values: a container built from our SSP export runs the FMUs'
defaults (no sensor noise on est-bump: 0.4 to 0.8 % off our run). Here the values go in as
the toolbox's start values instead.

Everything is checked before anything is written (:func:`check_container`): the toolbox
(the ``container`` extra) and a C compiler first, then what a container cannot express
(inputs given as time functions, a converting connection in Jacobi), then every value as
``suspension run`` checks it, by initialising the system and doing its first step with our
master: a value an FMU refuses (``plant.m_c=-1``) is the same message as ``suspension run``
gives, as an InputError (exit 2), and nothing is written.
"""

from __future__ import annotations

import copy
import logging
import os
import re
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.cosim.fmi3 import array_size, is_element
from orchestrator.cosim.system import Connection, InstanceSpec, System
from orchestrator.cosim.system_check import check_system
from orchestrator.cosim.values import coupling, fmi_value
from plant_fmu.errors import InputError

from . import container_page as pages
from .container_description import complete_description
from .container_native import TOOLBOX_VERSION, container_txt_version, native_problem, runtime_library

#: FMI versions of the container interface the toolbox builds.
FMI_VERSIONS = (2, 3)
_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_LOGGER = "fmu_manipulation_toolbox"
EXTRA = "container"
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def toolbox():
    """The FMU Manipulation Toolbox's container builder (``FMUContainer``), or InputError naming the extra."""
    try:
        from fmu_manipulation_toolbox.container import FMUContainer
    except ImportError:
        raise InputError(f"--format fmu needs the '{EXTRA}' extra: pip install 'adaptive-suspension[{EXTRA}]' (the "
                         f"FMU Manipulation Toolbox {TOOLBOX_VERSION}, fmu-manipulation-toolbox on PyPI); nothing "
                         "written") from None
    return FMUContainer


def container_problems(system: System, mds: dict[str, Any]) -> list[str]:
    """What of ``system`` a container cannot express: time-function inputs, a converting connection in Jacobi,
    text start values with spaces, two FMU files of one name."""
    src = system.source
    problems = [f"{src}: inputs.{inst}.{var}: is a time function "
                f"({('kind ' + repr(value.get('kind'))) if isinstance(value, dict) else repr(value)}); a container "
                "FMU has no signal sources, only values (give a constant, or drive the input from an FMU)"
                for (inst, var), value in system.inputs.items() if not isinstance(value, (int, float, bool, str))]
    if len(mds) != len(system.instances):
        return problems  # check_system said why
    by_name: dict[str, Path] = {}
    for inst, spec in system.instances.items():
        other = by_name.setdefault(spec.fmu.name, spec.fmu)
        if other.resolve() != spec.fmu.resolve():
            problems.append(f"{src}: instances.{inst}: {spec.fmu} and {other} share the file name {spec.fmu.name}; "
                            "the container embeds FMUs by file name: rename one")
    if system.algorithm == "jacobi":
        for conn, (a, b) in coupling(system, mds)[2].items():
            problems.append(f"{src}: connection {conn}: converts its value (v_in = {a:.10g} v_out + {b:g}); in "
                            "Jacobi a container can only copy values (an FMU between the two ends would delay it by "
                            "a step): export it with --algorithm gauss-seidel")
    for (inst, var), value in _values(system).items():
        v = next((x for x in mds[inst].modelVariables if x.name == var), None)
        if v is None:
            continue  # check_system said so
        if is_element(v) or array_size(v) is not None:
            name = v.array.name if is_element(v) else v.name
            problems.append(f"{src}: {inst}.{var}: sets the FMI 3 array {name} of {system.instances[inst].fmu.name}; "
                            "the toolbox's start values are scalars, a container cannot set an array: export with "
                            "--embed-fmi 2 (the FMI 2 FMUs, whose elements are scalars)")
            continue
        try:
            value = fmi_value(v.type, value, f"{src}: {inst}.{var}")
        except InputError as exc:
            problems.append(str(exc))
            continue
        if isinstance(value, str) and re.search(r"\s", value):
            problems.append(f"{src}: {inst}.{var} = {value!r}: the container's start values cannot hold text with "
                            "spaces (the toolbox splits them); leave it at the FMU's default or set it in the host")
    return problems


def _values(system: System) -> dict[tuple[str, str], Any]:
    """The values the container sets: every instance's parameters, then the fixed values of its inputs."""
    values = {(inst, k): v for inst, spec in system.instances.items() for k, v in spec.parameters.items()}
    values.update({ref: v for ref, v in system.inputs.items() if isinstance(v, (int, float, bool, str))})
    return values


def _identifier(name: str) -> str:
    """A C identifier for the container's binaries and modelIdentifier (``est-bump`` -> ``est_bump``)."""
    ident = re.sub(r"\W", "_", name)
    return ident if ident[:1].isalpha() else f"c_{ident}"


def _embedded_names(system: System) -> dict[str, str]:
    """The name of each instance's embedded FMU: its file name, ``<instance>-<file>`` where an FMU file
    serves two instances, and never one whose link variables (``<lower stem>.<port>``) an exposed name
    ``<instance>.<variable>`` could hit."""
    by_file: dict[str, list[str]] = {}
    for inst, spec in system.instances.items():
        by_file.setdefault(spec.fmu.name, []).append(inst)
    names = {}
    for inst, spec in system.instances.items():
        name = spec.fmu.name if len(by_file[spec.fmu.name]) == 1 else f"{inst}-{spec.fmu.name}"
        while Path(name).stem.lower() in system.instances:
            name = f"_{name}"
        names[inst] = name
    return names


@contextmanager
def _toolbox_log() -> Iterator[list[str]]:
    """The toolbox's log records of WARNING and above, collected (it logs through ``logging``)."""
    records: list[str] = []
    log = logging.getLogger(_LOGGER)

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            records.append(record.getMessage())

    handler = Collect(logging.WARNING)
    saved = log.propagate, log.level
    log.addHandler(handler)
    log.propagate = False
    log.setLevel(logging.WARNING)
    try:
        yield records
    finally:
        log.removeHandler(handler)
        log.propagate, log.level = saved


def _start_text(value: Any) -> Any:
    """A start value, already of its FMI type, as the toolbox takes it: booleans as they are, numbers as
    their shortest exact text, text as it is."""
    return value if isinstance(value, (bool, str)) else repr(value)


# --- what goes in ------------------------------------------------------------------------------------------------

@dataclass
class Inside:
    """The system as the container holds it: ``system`` with every converting connection of ``original`` through a
    transformation instance (``transforms``: instance -> (connection, a, b)), in the Gauss-Seidel order right before
    the connection's target."""

    original: System
    system: System
    transforms: dict[str, tuple[Connection, float, float]] = field(default_factory=dict)


def inside(system: System, mds: dict[str, Any], work: Path | None = None) -> Inside:
    """The container's view of ``system`` (checked); with ``work``, the transformation FMUs are written there."""
    from .linear_transformation import write_linear_transformation

    conversions = coupling(system, mds)[2]
    if not conversions:
        return Inside(system, system)
    held = copy.deepcopy(system)
    held.connections, transforms = [], {}
    order = list(held.order)
    for conn in system.connections:
        if conn not in conversions:
            held.connections.append(conn)
            continue
        a, b = conversions[conn]
        (si, sv), (ti, tv) = conn.source, conn.target
        inst = f"transform_{ti}_{tv}"
        while inst in system.instances or inst in transforms:
            inst = f"_{inst}"
        what = f"{conn}, v_in = {a!r} v_out + {b!r}" + (
            f" (1 / the DC gain of {conn.follows_dc_gain[0]}, {1 / a:.10g} N/V, as its parameters are at export)"
            if conn.follows_dc_gain is not None and b == 0 else "")
        path = (work or Path(tempfile.gettempdir())) / f"LinearTransformation_{ti}_{tv}.fmu"
        if work is not None:
            svar = next(v for v in mds[si].modelVariables if v.name == sv)
            tvar = next(v for v in mds[ti].modelVariables if v.name == tv)
            write_linear_transformation(path, a, b, ((mds[si], svar), (mds[ti], tvar)), what)
        held.instances[inst] = InstanceSpec(inst, path, {"k": a, "b": b})
        held.connections += [Connection(conn.source, (inst, "u")), Connection((inst, "y"), conn.target)]
        order.insert(order.index(ti), inst)
        transforms[inst] = (conn, a, b)
    held.order = order
    return Inside(system, held, transforms)


def check_container(system: System, name: str | None = None, stop_time: float | None = None,
                    fmi_version: int = 2) -> dict[str, Any]:
    """Everything :func:`write_container` checks before it writes; returns the instances' model descriptions.

    In this order: the toolbox (the ``container`` extra) and a C compiler; the system's problems and what a
    container cannot express, the name, the FMI version and the stop time (all listed at once); then the
    values as ``suspension run`` checks them: the roads' ends against ``stop_time`` and the system
    initialised and stepped once by our master, a refusal in the words ``suspension run`` would print.
    Raises InputError."""
    toolbox()
    problem = native_problem()
    if problem:
        raise InputError(problem)
    name = system.name if name is None else name
    problems, mds = check_system(system)
    problems += container_problems(system, mds)
    if not _SAFE_NAME.fullmatch(name):
        problems.append(f"{system.source}: container name {name!r}: use letters, digits, '.', '_' and '-' only "
                        "(it names the file)")
    if fmi_version not in FMI_VERSIONS:
        problems.append(f"--fmi {fmi_version!r}: the container's interface is FMI 2 or 3")
    if stop_time is not None and not stop_time > 0:
        problems.append(f"{system.source}: stop time {stop_time!r} must be a positive number of seconds")
    if problems:
        raise InputError("\n".join(problems))
    _check_as_run(system, stop_time)
    return mds


def _check_as_run(system: System, stop_time: float | None) -> None:
    """The checks of ``suspension run``: the roads' ends, then one step of the system with our master."""
    from orchestrator.cosim.execution import CoSimulationError, Execution
    from orchestrator.cosim.prepare import road_ends

    if stop_time is not None:
        road_ends(system, stop_time)
    try:
        Execution(system, record=[]).run(system.step)
    except CoSimulationError as exc:
        raise InputError(f"{exc}; checked as 'suspension run' runs it, before the container is built") from None


def write_container(system: System, dest_dir: Path, name: str | None = None, stop_time: float | None = None,
                    fmi_version: int = 2, checked: dict[str, Any] | None = None) -> Path:
    """Write ``dest_dir/<name>.fmu``, one container FMU of ``system``; the path written is returned.

    Parameters
    ----------
    system : System
        With the scenario's parameters and fixed inputs applied; checked with :func:`check_container` first.
    dest_dir : Path
        Created if missing (only once the checks pass). The container is built in a temporary folder
        there and renamed into place, so a reader never sees half an FMU.
    name : str, optional
        File name without ``.fmu`` (letters, digits, ``.``, ``_``, ``-``); defaults to
        ``system.name``. The modelIdentifier is the same with every other character as ``_``.
    stop_time : float, optional
        The DefaultExperiment's ``stopTime`` (s); its ``stepSize`` is ``system.step``.
    fmi_version : int
        2 (default) or 3: the FMI version of the container's interface. The embedded FMUs are the system's,
        FMI 2.0 or 3.0 (``fmus/fmi3/``: ``suspension export --fmi 3`` loads the system with them): the toolbox's
        runtime drives each in its own version. An FMI 3 FMU's arrays stay at their start values (not exposed).
    checked : dict, optional
        What :func:`check_container` returned for these same arguments (the checks are not repeated).

    Raises
    ------
    InputError
        Listing every problem :func:`check_container` finds, or the toolbox's own refusal.
    """
    name = system.name if name is None else name
    mds = checked if checked is not None else check_container(system, name, stop_time, fmi_version)
    FMUContainer = toolbox()
    from fmpy import read_model_description
    from fmu_manipulation_toolbox.container.errors import FMUContainerError
    from fmu_manipulation_toolbox.operations import FMUError

    library = runtime_library()
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{name}.fmu"
    from orchestrator.results import writer_tag

    # named for this process (.<name>.fmu.w<pid>-<start>.<random>.tmp): a later export into the folder removes
    # what a killed one left (orchestrator.results, "what a killed writer left")
    work = Path(tempfile.mkdtemp(prefix=f".{name}.fmu.{writer_tag()}.", suffix=".tmp", dir=dest_dir))
    try:
        held = inside(system, mds, work)
        mds = {**mds, **{inst: read_model_description(str(held.system.instances[inst].fmu))
                         for inst in held.transforms}}
        for spec in held.system.instances.values():
            if spec.fmu.parent != work:
                shutil.copyfile(spec.fmu, work / spec.fmu.name)
        embedded = _embedded_names(held.system)
        with _toolbox_log() as log:
            try:
                container = _assemble(FMUContainer, held, mds, embedded, work, name, fmi_version)
                container.start_time, container.stop_time = 0.0, stop_time
                container.make_fmu(f"{name}.fmu", step_size=system.step,
                                   sequential=system.algorithm == "gauss-seidel")
            except (FMUContainerError, FMUError) as exc:
                raise InputError(f"{system.source}: the FMU Manipulation Toolbox refused the container: {exc}"
                                 + ("".join(f"\n  {m}" for m in log[-5:]))) from None
        built = work / f"{name}.fmu"
        if not built.is_file():
            raise InputError(f"{system.source}: the FMU Manipulation Toolbox built no {built.name}"
                             + "".join(f"\n  {m}" for m in log[-5:]))
        final = work / f".{name}.final.fmu"
        _finish(built, final, held, mds, embedded, name, stop_time, fmi_version, library)
        os.replace(final, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target


def _assemble(FMUContainer, held: Inside, mds: dict[str, Any], embedded: dict[str, str], work: Path, name: str,
              fmi_version: int):
    """The toolbox's container object: FMUs in the system's order, links, exposed variables."""
    system = held.system
    container = FMUContainer(_identifier(name), work, fmi_version=fmi_version)
    for inst in system.order:
        container.get_fmu(system.instances[inst].fmu.name, name=embedded[inst])
    fed = set()
    for conn in system.connections:
        container.add_link(embedded[conn.source[0]], conn.source[1], embedded[conn.target[0]], conn.target[1])
        fed.add(conn.target)
    values = _values(system)
    for inst in system.order:
        fmu = embedded[inst]
        for v in mds[inst].modelVariables:
            if is_element(v) or array_size(v) is not None or v.causality == "independent":
                continue  # an FMI 3 array (and the FMI 2 names of its elements) stays at its start, inside
            exposed = f"{inst}.{v.name}"
            if v.causality == "output":
                if inst not in held.transforms:  # a transformation's output is the link into its target
                    container.add_output(fmu, v.name, exposed)
            elif v.causality == "parameter" or (v.causality == "input" and (inst, v.name) not in fed):
                given = (inst, v.name) in values
                if given:
                    value = fmi_value(v.type, values[inst, v.name], exposed)  # checked by container_problems
                    container.add_start_value(fmu, v.name, _start_text(value))
                # toolbox 2.0 writes a text start value into the model description with a leading newline (its
                # container.txt format), which a host setting start values would pass on: a text value the
                # scenario gives stays inside the container, not exposed
                if not (given and v.type == "String"):
                    container.add_input(exposed, fmu, v.name)
    return container


def stands_for(held: Inside, mds: dict[str, Any], embedded: dict[str, str]) -> dict[str, tuple[Any, Any]]:
    """Each container variable's name -> (model description, variable) of the embedded variable it stands for:
    ``<instance>.<variable>``, and each link ``<embedded fmu stem, lower case>.<output>`` (the toolbox's name)."""
    out: dict[str, tuple[Any, Any]] = {}
    for inst in held.system.instances:
        for v in mds[inst].modelVariables:
            out[f"{inst}.{v.name}"] = (mds[inst], v)
    for conn in held.system.connections:
        inst, var = conn.source
        v = next(x for x in mds[inst].modelVariables if x.name == var)
        out[f"{Path(embedded[inst]).stem.lower()}.{var}"] = (mds[inst], v)
    return out


def _folders(container_txt: str, embedded: dict[str, str]) -> dict[str, str]:
    """Each instance's folder in ``resources/`` (``00``, ``01``, ...: the order of ``container.txt``), checking that
    the file is of the format this runtime reads."""
    lines = container_txt.splitlines()
    version = int(lines[0].split()[-1]) if lines and lines[0].startswith("# Version") else None
    if version != container_txt_version():
        raise InputError(f"the FMU Manipulation Toolbox installed writes container.txt version {version}, the "
                         f"runtime of this bundle reads version {container_txt_version()} (toolbox "
                         f"{TOOLBOX_VERSION}): pip install 'fmu-manipulation-toolbox=={TOOLBOX_VERSION}'")
    start = lines.index("# NB of embedded FMU's") + 1
    count = int(lines[start].split()[0])
    files = [lines[start + 1 + 3 * k].rsplit(" ", 2)[0] for k in range(count)]
    by_file = {f: inst for inst, f in embedded.items()}
    return {by_file[f]: f"{k:02d}" for k, f in enumerate(files)}


def _finish(built: Path, final: Path, held: Inside, mds: dict[str, Any], embedded: dict[str, str], name: str,
            stop_time: float | None, fmi_version: int, library: bytes) -> None:
    """``built`` (the toolbox's container) into ``final``: our runtime for linux64, the model description
    completed, the documentation and icon."""
    ident = _identifier(name)
    with zipfile.ZipFile(built) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    data = {info.filename: blob for info, blob in members}
    xml = complete_description(data["modelDescription.xml"], stands_for(held, mds, embedded))
    folders = _folders(data["resources/container.txt"].decode("utf-8"), embedded)
    variables = pages.variables(xml)
    system = held.system
    shown = [pages.Embedded(inst, embedded[inst], folders[inst], mds[inst], inst in held.transforms)
             for inst in system.order]
    links: dict[tuple[str, str], list[str]] = {}
    for conn in system.connections:
        links.setdefault((conn.source[0], conn.target[0]), []).append(
            conn.source[1] if conn.source[1] == conn.target[1] else f"{conn.source[1]} → {conn.target[1]}")
    figure = pages.system_svg(f"{name}: {len(system.instances)} FMUs, {system.algorithm}, step {system.step:g} s",
                              [(inst, embedded[inst]) for inst in system.order], links)
    values = {f"{i}.{k}": v for (i, k), v in _values(system).items()}
    hidden = [f"{i}.{k}" for (i, k), v in _values(system).items() if isinstance(v, str)]
    how = {}
    for inst, (conn, a, b) in held.transforms.items():
        how[conn.source, (inst, "u")] = f"copied into {inst} (LinearTransformation)"
        how[(inst, "y"), conn.target] = f"{inst}.y = {a!r} × {'.'.join(conn.source)}" + (f" + {b!r}" if b else "")
    connections = [(".".join(c.source), ".".join(c.target), how.get((c.source, c.target), "copied"))
                   for c in system.connections]
    page = pages.render_page(name=name, system=system, source_name=Path(held.original.source).name, embedded=shown,
                             variables_=variables, connections=connections, values=values, stop_time=stop_time,
                             fmi_version=fmi_version, hidden=hidden)
    counts = [sum(v["causality"] == c for v in variables) for c in ("input", "output")]
    linux = [n for n in data if n in (f"binaries/linux64/{ident}.so", f"binaries/x86_64-linux/{ident}.so")]
    if len(linux) != 1:  # FMI 2 and 3 name the platform differently
        raise InputError(f"the FMU Manipulation Toolbox wrote no linux binary {ident}.so to replace "
                         f"({sorted(data)[:8]})")
    replace = {"modelDescription.xml": xml, linux[0]: library,
               pages.INDEX: page.encode("utf-8"), pages.SYSTEM_SVG: figure, pages.ICON: pages.icon_png(name, *counts)}
    with zipfile.ZipFile(final, "w", zipfile.ZIP_DEFLATED) as z:
        for info, blob in members:
            if info.filename not in replace:
                z.writestr(info, blob)
        for rel, blob in replace.items():
            info = zipfile.ZipInfo(rel, ZIP_TIME)
            info.external_attr = (0o755 if rel.endswith(".so") else 0o644) << 16
            z.writestr(info, blob, zipfile.ZIP_DEFLATED)

