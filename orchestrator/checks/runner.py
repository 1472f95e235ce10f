"""Load and run the scenarios of the checks: plugin fields stripped, FMUs built; the run prepared as
every run is (:func:`orchestrator.cosim.prepare.prepare`).

Nothing here knows pytest; :mod:`orchestrator.checks.plugin` turns the errors into test
failures and collection errors.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from orchestrator.analysis.kpis import result_kpis
from orchestrator.checks.parse import parse_spec, read_scenario_file
from orchestrator.checks.spec import PLUGIN_FIELDS, BuildSpec, ScenarioFileError, ScenarioSpec, scenario_name
from orchestrator.checks.workspace import Workspace
from orchestrator.cosim.prepare import PreparedRun, prepare
from orchestrator.cosim.scenarios import SCENARIO_DIR, Scenario, load_scenario
from plant_fmu.errors import InputError


class BuildError(InputError):
    """pythonfmu could not build a slave script; the message carries its output."""


@dataclass
class CosimResult:
    """One co-simulation run of a check.

    Attributes
    ----------
    kpis : dict
        KPI name -> value (:func:`~orchestrator.analysis.kpis.result_kpis`), empty if the
        system lacks the plant and actuator signals the KPIs need.
    data : pandas.DataFrame
        ``time`` and one ``instance.variable`` column per recorded output, one row per tick.
    meta : dict
        The master's run metadata (system, algorithm, step, FMU checksums, warnings, log, ...).
    scenario : Scenario
        The scenario as run, with every override applied (e.g. for
        :func:`~orchestrator.reference.setup.reference_run`).
    """

    kpis: dict[str, float]
    data: pd.DataFrame = field(repr=False)
    meta: dict[str, Any] = field(repr=False)
    scenario: Scenario = field(repr=False)


def load_check_scenario(ref: str | Path, workspace: Workspace | None = None,
                        stop_time: float | None = None) -> tuple[Scenario, ScenarioSpec | None]:
    """The scenario ``ref`` (resolved already) and, for a file, its plugin fields.

    A file with plugin fields (``expect``, ``reference``, ``build``) is loaded from a copy
    without them; its ``system`` still resolves beside the original file first, then among
    the bundle's systems, and every error names the original file.

    Parameters
    ----------
    ref : str or Path
        A bundle scenario name or a scenario file (see :func:`orchestrator.checks.parse.resolve_scenario`).
    workspace : Workspace, optional
        Where the stripped copy goes (default: a system temporary folder).
    stop_time : float, optional
        The stop time of an SSP file without one (a scenario file's is set when the run is
        prepared, after its settings).
    """
    if isinstance(ref, str) and not Path(ref).suffix and (SCENARIO_DIR / f"{ref}.json").is_file():
        return load_scenario(ref), None
    path = Path(ref)
    if path.suffix.lower() != ".json":
        ssp = path.suffix.lower() in (".ssp", ".ssd")
        return load_scenario(path, stop_time=stop_time if ssp else None), None
    data = read_scenario_file(path)
    problems: list[str] = []  # the plugin's fields and the scenario's, all in one message
    spec = None
    try:
        spec = parse_spec(path, data)
    except ScenarioFileError as exc:
        problems.append(str(exc))
    try:
        if any(k in data for k in PLUGIN_FIELDS):
            stripped = (_own_controller_paths(path, spec, workspace) if spec is not None
                        else {k: v for k, v in data.items() if k not in PLUGIN_FIELDS})
            sc = _load_stripped(path, stripped, workspace)
        else:
            sc = load_scenario(path)  # no plugin fields: the file as it is
    except InputError as exc:
        problems.append(_explain_unknown(str(exc), data))
    if problems:
        raise ScenarioFileError("\n".join(problems))
    assert spec is not None
    sc.name, sc.source = spec.name, str(path)
    return sc, spec


def _own_controller_paths(path: Path, spec: ScenarioSpec, workspace: Workspace | None) -> dict[str, Any]:
    """The scenario fields with a ``controller`` of your own resolved against the original file.

    Its ``fmu`` and ``map`` files resolve beside the scenario file; an ``fmu`` that one of the
    file's ``build`` scripts makes (the same file name, e.g. ``Skyhook.fmu``) is built now, so
    that its map is checked with the file.
    """
    data = dict(spec.scenario)
    ctrl = data.get("controller")
    if not isinstance(ctrl, (str, dict)):
        return data  # load_scenario says what is wrong with it
    ctrl = {"fmu": ctrl} if isinstance(ctrl, str) else dict(ctrl)
    for key in ("fmu", "map"):
        value = ctrl.get(key)
        if isinstance(value, str) and value and not Path(value).is_absolute():
            ctrl[key] = str((path.parent / value).resolve())
    fmu = ctrl.get("fmu")
    if isinstance(fmu, str) and not Path(fmu).is_file() and spec.builds:
        ws = workspace or Workspace()
        for b in spec.builds:
            built = build_fmu(b, ws)
            if built.name == Path(fmu).name:
                ctrl["fmu"] = str(built)
                break
    data["controller"] = ctrl
    return data


def _explain_unknown(text: str, data: dict[str, Any]) -> str:
    """A load_scenario error about unknown fields, told the plugin's fields (and a near miss) too."""
    if "unknown field" not in text:
        return text
    import difflib

    known = ["algorithm", "controller", "description", "inputs", "parameters", "road", "stop_time", "system",
             *PLUGIN_FIELDS]
    hints = [f"{k!r}: did you mean {m[0]!r}?" for k in data if k not in known
             for m in [difflib.get_close_matches(k, known, n=1, cutoff=0.6)] if m]
    return text + f" (and the plugin's: {', '.join(PLUGIN_FIELDS)})" + (f"; {'; '.join(hints)}" if hints else "")


def _load_stripped(path: Path, data: dict[str, Any], workspace: Workspace | None) -> Scenario:
    data = dict(data)
    system = data.get("system")
    if isinstance(system, str) and not Path(system).is_absolute() and (path.parent / system).is_file():
        data["system"] = str((path.parent / system).resolve())  # beside the original first, as load_scenario does
    parent = workspace.folder("scenarios") if workspace is not None else None
    with tempfile.TemporaryDirectory(prefix="scenario-", dir=parent) as tmp:
        copy = Path(tmp) / f"{scenario_name(path)}.json"
        copy.write_text(json.dumps(data), encoding="utf-8")
        try:
            return load_scenario(copy)
        except InputError as exc:
            raise InputError(str(exc).replace(str(copy), str(path))) from None


# --- FMUs built from slave scripts ----------------------------------------------------------

_BUILD = """
import json, sys
from pythonfmu.builder import FmuBuilder
script, dest, files = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
FmuBuilder.build_FMU(script, dest=dest, project_files=files)
"""


def _digest(spec: BuildSpec) -> str:
    h = hashlib.sha256()
    for root in (spec.script, *spec.project_files):
        files = sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts) \
            if root.is_dir() else [root]
        for f in files:
            h.update(str(f).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def build_fmu(spec: BuildSpec, workspace: Workspace) -> Path:
    """Build the slave script of ``spec`` with pythonfmu into the workspace; the FMU's path.

    Built once per session and content: a changed script (or project file) is built again.
    pythonfmu runs in a fresh interpreter (``-B``: no ``.pyc`` beside the script), as
    :func:`orchestrator.fmubuild.build.build_one` does: in a process that has loaded FMUs the
    name ``pythonfmu`` may resolve to an FMU's embedded copy, which lacks the binaries.

    Raises
    ------
    BuildError
        With pythonfmu's output.
    """
    digest = _digest(spec)
    key = (str(spec.script), digest)
    if key in workspace.builds and workspace.builds[key].is_file():
        return workspace.builds[key]
    dest = workspace.folder("fmus") / digest[:16]
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="build-", dir=workspace.root) as tmp:
        proc = subprocess.run([sys.executable, "-B", "-c", _BUILD, str(spec.script), tmp,
                               json.dumps([str(f) for f in spec.project_files])],
                              capture_output=True, text=True, cwd=tmp)
        built = sorted(Path(tmp).glob("*.fmu"))
        if proc.returncode != 0 or len(built) != 1:
            out = (proc.stderr or proc.stdout).strip().splitlines()
            raise BuildError(f"pythonfmu could not build {spec.script}:\n" + "\n".join(out[-15:]))
        target = dest / built[0].name
        os.replace(built[0], target)
    workspace.builds[key] = target
    return target


def apply_builds(sc: Scenario, spec: ScenarioSpec, workspace: Workspace) -> dict[str, Path]:
    """Build the ``build`` scripts of ``spec`` and point the instances using them at the FMUs.

    Returns
    -------
    dict
        FMU file name -> built FMU.
    """
    built: dict[str, Path] = {}
    for i, b in enumerate(spec.builds):
        fmu = build_fmu(b, workspace)
        users = [inst for inst in sc.system.instances.values() if inst.fmu.name == fmu.name]
        if not users:
            used = ", ".join(f"{n}: {inst.fmu.name}" for n, inst in sc.system.instances.items())
            raise InputError(f"{spec.path}: build[{i}]: {b.script.name} builds {fmu.name}, but no instance of "
                             f"{sc.system.source} uses an FMU of that name ({used})")
        for inst in users:
            inst.fmu = fmu
        built[fmu.name] = fmu
    return built


# --- runs ---------------------------------------------------------------------------------------

def prepare_check(sc: Scenario, settings: Mapping[str, Any] | None = None, stop_time: float | None = None,
                  algorithm: str | None = None) -> PreparedRun:
    """``set``, ``stop_time`` and ``algorithm`` of :meth:`~orchestrator.checks.plugin.Cosim.run` applied to
    ``sc`` and the run prepared (:func:`~orchestrator.cosim.prepare.prepare`); every message names ``set``."""
    if settings is not None and not isinstance(settings, Mapping):
        raise InputError(f"set: must be a dict of \"instance.variable\": value, got {type(settings).__name__}")
    return prepare(sc, settings, stop_time=stop_time, algorithm=algorithm, where="set", stop_where="stop_time")


def run(sc: Scenario | PreparedRun) -> CosimResult:
    """Co-simulate ``sc`` (prepared first if it is not); raises
    :class:`~orchestrator.cosim.master.CoSimulationError` if a slave refuses."""
    prepared = sc if isinstance(sc, PreparedRun) else prepare(sc)
    res = prepared.run()
    kpis = result_kpis(res.data, prepared.system.step) or {}
    return CosimResult(kpis, res.data, res.meta, prepared.scenario)
