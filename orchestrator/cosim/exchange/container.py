"""The closed loop as one FMU: a container of a system's FMUs, built with the FMU Manipulation
Toolbox (``pip install 'adaptive-suspension[container]'``; ``suspension export SCENARIO --format fmu``).

Many tools import exactly one FMU per block (a Simulink FMU block, a test-bench plug-in, a
single-FMU ``fmpy simulate``). :func:`write_container` packs a system, as a scenario sets it
up, into ``DIR/<name>.fmu``: an FMI 2.0 (or 3.0) co-simulation FMU whose runtime, the
toolbox's ``container`` library (C, linux64 and win64), loads the embedded FMUs from its
``resources/`` and steps them at the system's step. What the container holds:

* every FMU of the system, under its own file name (``QuarterCarPlant.fmu``); each instance
  is one embedded FMU (two instances of one FMU become ``<instance>-<file>``);
* every connection of the system as a link (the toolbox shows each link as a local
  variable, ``<embedded fmu>.<output>``, lower case);
* every output of every instance as a container output ``<instance>.<variable>``, the
  columns ``suspension run`` records (``plant.x_cw``, ``controller.q_fdyn``, ...);
* every parameter as a container parameter ``<instance>.<parameter>``, the scenario's
  values as start values (set on the embedded FMU before its initialisation, so the
  container runs the scenario as it is even in a host that sets nothing); inputs that
  nothing feeds become container inputs ``<instance>.<input>``, a fixed value of the
  scenario as their start. A text parameter the scenario sets (``estimator.kind``,
  ``road.profile``) is set inside the container but not exposed: the toolbox 2.0 writes
  text start values into the model description with a leading newline, which a host that
  sets every start value would pass on;
* the algorithm: Jacobi runs the toolbox's parallel mode (every input set from the outputs
  at ``t_n``, then every FMU steps, then every output is read), Gauss-Seidel its sequential
  mode in the system's ``order`` (per FMU: set its inputs from the newest outputs, step,
  read): the same calls, in the same order, as our master's. The container's results
  equal our master's run of the same scenario and algorithm bit for bit (tested).

The toolbox also reads SSP files (``fmucontainer -container X.ssp``), but version 2.0 of it
ignores the SSP's parameter values: a container built from our SSP export runs the FMUs'
defaults (no sensor noise on est-bump: 0.4 to 0.8 % off our run). Here the values go in as
the toolbox's start values instead.

What a container cannot express is refused before anything is written, naming it: inputs
given as time functions (the container has no signal source; give a constant or drive the
input from an FMU) and connections whose units the master converts (the container copies
values, it has no linear transformation).
"""

from __future__ import annotations

import html
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from orchestrator.cosim.system import System
from orchestrator.cosim.system_check import check_system
from orchestrator.cosim.values import coupling, fmi_value
from plant_fmu.errors import InputError

#: FMI versions of the container interface the toolbox builds.
FMI_VERSIONS = (2, 3)
_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_LOGGER = "fmu_manipulation_toolbox"


def toolbox():
    """The FMU Manipulation Toolbox's container builder (``FMUContainer``), or InputError saying how to install it."""
    try:
        from fmu_manipulation_toolbox.container import FMUContainer
    except ImportError:
        raise InputError("--format fmu needs the FMU Manipulation Toolbox: pip install "
                         "'adaptive-suspension[container]' (or pip install fmu-manipulation-toolbox)") from None
    return FMUContainer


def container_problems(system: System, mds: dict[str, Any]) -> list[str]:
    """What of ``system`` a container cannot express: time-function inputs, converted units."""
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
    for conn, (a, b) in coupling(system, mds)[2].items():
        problems.append(f"{src}: connection {conn}: converts units (v_in = {a:g} v_out + {b:g}); a container "
                        "copies values unconverted: give both ends the same unit")
    for (inst, var), value in _values(system).items():
        v = next((x for x in mds[inst].modelVariables if x.name == var), None)
        if v is None:
            continue  # check_system said so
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


def write_container(system: System, dest_dir: Path, name: str | None = None, stop_time: float | None = None,
                    fmi_version: int = 2) -> Path:
    """Write ``dest_dir/<name>.fmu``, one container FMU of ``system``; the path written is returned.

    Parameters
    ----------
    system : System
        With the scenario's parameters and fixed inputs applied; checked with
        :func:`~orchestrator.cosim.master.check_system` first.
    dest_dir : Path
        Created if missing. The container is built in a temporary folder there and renamed into
        place, so a reader never sees half an FMU.
    name : str, optional
        File name without ``.fmu`` (letters, digits, ``.``, ``_``, ``-``); defaults to
        ``system.name``. The modelIdentifier is the same with every other character as ``_``.
    stop_time : float, optional
        The DefaultExperiment's ``stopTime`` (s); the step is ``system.step``.
    fmi_version : int
        2 (default) or 3: the FMI version of the container's interface (the embedded FMUs stay FMI 2.0).

    Raises
    ------
    InputError
        Listing every problem: those of ``check_system``, time-function inputs, unit conversions,
        a bad name, stop time or FMI version; or the toolbox's own refusal; or the toolbox missing.
    """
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
    FMUContainer = toolbox()
    from fmu_manipulation_toolbox.container.errors import FMUContainerError
    from fmu_manipulation_toolbox.operations import FMUError

    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{name}.fmu"
    embedded = _embedded_names(system)
    work = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=dest_dir))
    try:
        for spec in system.instances.values():
            shutil.copyfile(spec.fmu, work / spec.fmu.name)
        with _toolbox_log() as log:
            try:
                container = _assemble(FMUContainer, system, mds, embedded, work, name, fmi_version, stop_time)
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
        os.replace(built, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target


def container_page(system: System, mds: dict[str, Any], name: str, stop_time: float | None) -> str:
    """``documentation/index.html`` of the container: what it holds, how it steps, what it exposes."""
    esc = html.escape
    rows = "".join(f"<tr><td><code>{esc(inst)}</code></td><td>{esc(spec.fmu.name)}</td>"
                   f"<td>{esc(mds[inst].version or '')}</td><td>{esc(mds[inst].description or '')}</td></tr>"
                   for inst, spec in system.instances.items())
    links = "".join(f"<li><code>{esc(str(c))}</code></li>" for c in system.connections)
    values = "".join(f"<li><code>{esc(inst)}.{esc(var)}</code> = {esc(repr(v))}</li>"
                     for (inst, var), v in _values(system).items())
    schedule = ("Gauss-Seidel, in the order " + ", ".join(system.order) if system.algorithm == "gauss-seidel"
                else "Jacobi: every input from the outputs at t_n, then every FMU steps")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{esc(name)}</title></head><body>\n'
            f"<h1>{esc(name)}</h1>\n<p>The system {esc(system.name)} ({esc(Path(system.source).name)}) as one "
            f"co-simulation FMU: a container of the FMU Manipulation Toolbox holding the FMUs below, unchanged "
            f"(each has its own documentation/index.html). Step {system.step:g} s (any whole multiple of it as the "
            f"communication step); {esc(schedule)}; stop time {stop_time if stop_time is not None else '-'} s. "
            "Outputs: every output of every instance as &lt;instance&gt;.&lt;variable&gt;; parameters as "
            "&lt;instance&gt;.&lt;parameter&gt;, start values as below.</p>\n"
            f"<h2>FMUs</h2>\n<table><tr><th>instance</th><th>FMU</th><th>version</th><th>what</th></tr>{rows}"
            f"</table>\n<h2>Connections</h2>\n<ul>{links}</ul>\n<h2>Values set</h2>\n<ul>{values}</ul>\n"
            "</body></html>\n")


def _assemble(FMUContainer, system: System, mds: dict[str, Any], embedded: dict[str, str], work: Path, name: str,
              fmi_version: int, stop_time: float | None = None):
    """The toolbox's container object for ``system``: FMUs in the system's order, links, exposed variables."""
    page = work / "index.html"  # the toolbox copies it into the container's documentation/
    page.write_text(container_page(system, mds, name, stop_time), encoding="utf-8")
    container = FMUContainer(_identifier(name), work, description_pathname=page, fmi_version=fmi_version)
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
            exposed = f"{inst}.{v.name}"
            if v.causality == "output":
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
