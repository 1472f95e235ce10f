"""Scenarios: a system, a road, a stop time, parameter and input overrides, as data.

A scenario file (``orchestrator/data/scenarios/*.json``, or any path) holds::

    {"description": "...", "system": "passive_rig.json", "road": "P1",
     "stop_time": 60.0, "algorithm": "jacobi",
     "parameters": {"plant.m_c": 100.0}, "inputs": {"actuator.u_v": {"kind": "sine", ...}}}

``road`` is a named road (``suspension roads``) and sets the road instance's ``profile``;
``stop_time`` defaults to the road's length. ``"controller": {"fmu": "Mine.fmu", "map":
"mine.map.json"}`` puts a controller FMU of your own in the place of the system's controller
(:mod:`orchestrator.cosim.controller_map`; paths relative to the scenario file; ``parameters``
of ``controller.*`` then set its parameters). A scenario in Python is changed through checked
calls only (:meth:`Scenario.set`, :attr:`Scenario.parameters`); :func:`run_scenario` prepares
and runs it (:mod:`orchestrator.cosim.prepare`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterator, Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from orchestrator.cosim.execution import RunResult
from orchestrator.cosim.loaders import load_system
from orchestrator.cosim.prepare import apply_overrides, named_road_length, prepare, road_ends
from orchestrator.cosim.recording import Recorder
from orchestrator.cosim.system import System
from orchestrator.cosim.values import apply_settings, time_function
from orchestrator.datafiles import SCENARIO_DIR, SYSTEM_DIR, read_json
from plant_fmu.errors import InputError
from plant_fmu.roads import load_road, road_names


class ScenarioParameters(MutableMapping):
    """The parameters a scenario sets, by ``"instance.parameter"`` (a ``(instance, parameter)``
    pair is taken too); the FMUs' start values hold for the rest. A write is checked as ``--set``
    checks it and takes effect (:meth:`Scenario.set`); deleting one gives the parameter back its
    FMU's start value."""

    def __init__(self, scenario: Scenario):
        self._scenario = scenario

    @staticmethod
    def _ref(key: Any) -> tuple[str, str]:
        if isinstance(key, tuple) and len(key) == 2:
            return str(key[0]), str(key[1])
        inst, sep, var = str(key).partition(".")
        if not (sep and inst and var):
            raise KeyError(key)
        return inst, var

    def _params(self) -> dict[tuple[str, str], Any]:
        return {(i, k): v for i, inst in self._scenario.system.instances.items() for k, v in inst.parameters.items()}

    def __getitem__(self, key: Any) -> Any:
        return self._params()[self._ref(key)]

    def __setitem__(self, key: Any, value: Any) -> None:
        self._scenario.set(".".join(self._ref(key)), value)

    def __delitem__(self, key: Any) -> None:
        inst, var = self._ref(key)
        if (inst, var) not in self._params():
            raise KeyError(key)
        del self._scenario.system.instances[inst].parameters[var]
        self._scenario.settings.pop(f"{inst}.{var}", None)

    def __iter__(self) -> Iterator[str]:
        return iter([f"{i}.{k}" for i, k in self._params()])

    def __len__(self) -> int:
        return len(self._params())

    def __repr__(self) -> str:
        return f"ScenarioParameters({dict(self)!r})"


@dataclass(repr=False)
class Scenario:
    """A loaded scenario (:func:`load_scenario`): its ``system`` (:class:`~orchestrator.cosim.system.System`),
    named ``road``, ``stop_time`` (s), the file it came from (``source``) and a controller of your
    own placed in it (``controller``: ``(OwnController, Placement)`` or None).

    Change it through :meth:`set` (or :attr:`parameters`), checked as ``suspension run --set`` is;
    ``settings`` keeps what was set so since loading, typed, and a run records it in its ``meta``."""

    name: str
    description: str
    system: System
    road: str | None
    stop_time: float
    source: str = ""
    controller: Any = None
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def parameters(self) -> ScenarioParameters:
        """Every parameter the scenario sets, by ``"instance.parameter"``: a checked mapping (writes
        go through :meth:`set`)."""
        return ScenarioParameters(self)

    @property
    def inputs(self) -> Mapping[str, Any]:
        """The inputs the scenario gives a value or a time function, by ``"instance.input"`` (read only:
        set one with :meth:`set`)."""
        return MappingProxyType({f"{i}.{v}": x for (i, v), x in self.system.inputs.items()})

    def set(self, ref: str, value: Any, where: str = "set") -> Any:
        """Set the parameter or unconnected input ``ref`` (``"plant.m_c"``) to ``value``, checked and
        typed as ``--set`` is (:func:`~orchestrator.cosim.values.typed_setting`: unknown names with
        "did you mean", types, ranges with their units, the values a text parameter takes); returns
        the typed value."""
        typed = apply_settings(self.system, {ref: value}, where)
        self.settings.update(typed)
        return next(iter(typed.values()))

    def __repr__(self) -> str:
        from .display import scenario_text

        return scenario_text(self)

    def _repr_html_(self) -> str:
        from .display import scenario_html

        return scenario_html(self)

    def place(self, own) -> Scenario:
        """This scenario with the :class:`~orchestrator.cosim.controller_map.OwnController` ``own``
        in its controller's place (checked first: every problem of the map refused by name). The
        settings of the replaced controller are dropped with it."""
        from orchestrator.cosim.controller_map import place_controller

        placement = place_controller(self.system, own)
        self.system = placement.system
        self.controller = (own, placement)
        self.settings = {k: v for k, v in self.settings.items() if not k.startswith("controller.")}
        return self


def replace_controller(scenario: Scenario, own) -> Scenario:
    """``scenario`` with ``own`` in its controller's place (:meth:`Scenario.place`); returns it."""
    return scenario.place(own)


def scenario_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))


def load_scenario(name_or_path: str | Path, stop_time: float | None = None,
                  settings: Mapping[str, Any] | None = None, *, controller=None,
                  algorithm: str | None = None) -> Scenario:
    """A scenario by name (``suspension scenarios``) or by file path; errors name file and field.

    An SSP file (``.ssp``, ``.ssd``) is a scenario too: its system, run until its
    DefaultExperiment's ``stopTime``. Every argument holds for every kind of scenario: a
    ``controller`` of your own is placed first, then ``settings`` are applied as
    :meth:`Scenario.set` applies them, then ``algorithm``; ``stop_time`` (s) replaces the
    scenario's own, checked against the roads' ends with the settings in effect."""
    sc = _load(name_or_path, stop_time)
    apply_overrides(sc, settings, controller=controller, stop_time=stop_time, algorithm=algorithm)
    if stop_time is not None:
        road_ends(sc.system, sc.stop_time)
    return sc


def _load(name_or_path: str | Path, stop_time: float | None) -> Scenario:
    path = Path(name_or_path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from orchestrator.cosim.exchange.ssp.reader import ssp_stop_time

        system = load_system(path)
        stop = stop_time if stop_time is not None else ssp_stop_time(path)
        if stop is None:
            raise InputError(f"{path}: no stopTime in its DefaultExperiment; give --stop-time")
        return Scenario(path.stem, f"system {system.name} from {path.name}", system, None, float(stop),
                        source=str(path))
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.json"
        if not path.is_file():
            raise InputError(f"scenario {str(name_or_path)!r} not found; known: {', '.join(scenario_names())}")
    data = read_json(path)
    where = str(path)
    if not isinstance(data, dict):
        raise InputError(f"{where}: a scenario is a JSON object, not a {type(data).__name__}")
    # every problem of the file at once, one line each naming the file and the field
    problems: list[str] = []
    kinds = {"description": str, "system": str, "road": str, "parameters": dict, "inputs": dict, "algorithm": str}
    wrong = [k for k, t in kinds.items() if k in data and not isinstance(data[k], t)]
    problems += [f"{where}: field '{k}' must be a {kinds[k].__name__}" for k in wrong]
    data = {k: v for k, v in data.items() if k not in wrong}
    known = {"description", "system", "road", "stop_time", "algorithm", "parameters", "inputs", "controller"}
    unknown = sorted(set(data) - known)
    if unknown:
        problems.append(f"{where}: unknown field(s) {unknown}; known: {sorted(known)}")
    system = None
    if "system" not in data:
        if "system" not in wrong:
            problems.append(f"{where}: missing field 'system'")
    else:
        sys_path = Path(data["system"])
        if not sys_path.is_absolute():
            sys_path = (path.parent / sys_path) if (path.parent / sys_path).is_file() else SYSTEM_DIR / sys_path
        try:
            system = load_system(sys_path)
        except InputError as exc:
            problems += str(exc).splitlines()  # each names the system file and its field
    if "algorithm" in data and data["algorithm"] not in ("gauss-seidel", "jacobi"):
        problems.append(f"{where}: algorithm {data['algorithm']!r} is not gauss-seidel or jacobi")
    elif "algorithm" in data and system is not None:
        system.algorithm = data["algorithm"]
    road = data.get("road")
    if road is not None:
        if road not in road_names():
            problems.append(f"{where}: road {road!r} is not a named road ({', '.join(road_names())})")
            road = None
        elif system is not None and "road" not in system.instances:
            problems.append(f"{where}: field 'road' needs an instance named 'road' in {system.source}")
        elif system is not None:
            system.instances["road"].parameters["profile"] = road
    params = {}
    for ref, value in data.get("parameters", {}).items():
        inst, _, var = str(ref).partition(".")
        if system is None:
            continue
        if inst not in system.instances or not var:
            problems.append(f"{where}: parameters: {ref!r} is not instance.parameter of {system.source}")
            continue
        params[(inst, var)] = value
    for (inst, var), value in params.items():  # the rig's first: a controller of your own is placed in it
        if inst != "controller" or "controller" not in data:
            system.instances[inst].parameters[var] = value
    placed = None
    if "controller" in data and system is not None:
        from orchestrator.cosim.controller_map import controller_from_field, place_controller

        try:
            own = controller_from_field(data["controller"], where, path.parent)
            placed = (own, place_controller(system, own))
        except InputError as exc:
            problems += str(exc).splitlines()
        else:
            system = placed[1].system
            for (inst, var), value in params.items():
                if inst == "controller":
                    system.instances[inst].parameters[var] = value
    inputs = {}
    for ref, value in data.get("inputs", {}).items():
        inst, _, var = str(ref).partition(".")
        try:
            time_function(value, f"{where}: inputs.{ref}")  # check the form now
        except InputError as exc:
            problems.append(str(exc))
            continue
        if system is None:
            continue
        if inst not in system.instances or not var:
            problems.append(f"{where}: inputs: {ref!r} is not instance.input of {system.source}")
            continue
        inputs[(inst, var)] = value
        system.inputs[(inst, var)] = value
    stop = data.get("stop_time")
    if stop is not None and (isinstance(stop, bool) or not (isinstance(stop, (int, float)) and math.isfinite(stop)
                                                            and stop > 0)):
        problems.append(f"{where}: stop_time {stop!r} must be a positive number of seconds")
    elif stop is None and road is None and "road" not in data:
        problems.append(f"{where}: give 'stop_time' (no named road to take it from)")
    if problems:
        raise InputError("\n".join(problems))
    assert system is not None
    if stop is None:
        stop = named_road_length(road, system.step) or load_road(road, system.step).duration
    return Scenario(path.stem, str(data.get("description", "")), system, road, float(stop), source=where,
                    controller=placed)


def run_scenario(scenario: Scenario, record: Sequence[str] | None = None,
                 progress: Callable[[float, float], None] | bool | None = None,
                 recorders: Sequence[Recorder] = ()) -> RunResult:
    """Co-simulate ``scenario`` (prepared and checked first, :func:`~orchestrator.cosim.prepare.prepare`).

    Parameters
    ----------
    record : list of str, optional
        The signals to record (``"plant.x_cw"``); default every Real output.
    progress : callable, True or None
        ``progress(t, stop_time)`` (both in s) is called at every 1 % of the run; ``True`` shows a
        progress bar (tqdm's where it is installed, in a notebook its widget; else one line on stderr
        that is rewritten).
    recorders : sequence
        Where a long run streams its signals (e.g. :class:`~orchestrator.results.ResultWriter`,
        :class:`~orchestrator.analysis.kpis.KpiRecorder`); without them the signals are held in
        memory as the result's ``data``.

    Returns
    -------
    RunResult
        ``data`` (a run held in memory), ``kpis`` (every KPI with its unit, computed as the run
        goes: what ``suspension run`` writes), ``units`` of the columns, and ``meta``: the settings,
        every parameter and input set, the control law, the stop time.

    Raises
    ------
    CoSimulationInterrupted
        Ctrl-C (or SIGTERM) during the run; its ``result`` holds the ticks completed until then.
    CoSimulationError
        A slave refused a call; ``result`` likewise.
    """
    run = prepare(scenario)
    record = checked_record(run.checked.mds, record)
    for r in recorders:
        if not (callable(getattr(r, "open", None)) and callable(getattr(r, "block", None))):
            raise InputError(f"recorders: {type(r).__name__} is not a recorder (it needs open(columns, step) and "
                             "block(first, rows); e.g. ResultWriter, KpiRecorder)")
    report, close = progress_reporter(progress, scenario.name)
    try:
        return run.run(record=record, progress=report, recorders=recorders)
    finally:
        close()


def checked_record(mds: Mapping[str, Any], record: Sequence[str] | None) -> list[str] | None:
    """``record`` (signal names ``instance.variable``) checked against the instances' model descriptions
    ``mds``: InputError for a text instead of a list, an unknown instance or variable (with "did you mean")."""
    import difflib

    if record is None:
        return None
    if isinstance(record, str) or not all(isinstance(r, str) for r in record):
        raise InputError(f"record {record!r}: give a list of signal names, e.g. ['plant.x_cw', 'actuator.F']")
    for ref in record:
        inst, sep, var = ref.partition(".")
        if not (sep and inst and var):
            raise InputError(f"record: {ref!r} is not of the form instance.variable, e.g. plant.x_cw")
        if inst not in mds:
            raise InputError(f"record: {ref!r}: no instance {inst!r}; the instances: {', '.join(mds)}")
        names = [v.name for v in mds[inst].modelVariables]
        if var not in names:
            near = difflib.get_close_matches(var, names, n=1)
            raise InputError(f"record: {ref!r}: {inst} has no variable {var!r}"
                             + (f"; did you mean {inst}.{near[0]}?" if near else ""))
    return list(record)


def progress_reporter(progress: Callable[[float, float], None] | bool | None, name: str
                      ) -> tuple[Callable[[float, float], None] | None, Callable[[], None]]:
    """``(report, close)`` for a run's ``progress``: a callable is used as it is, ``True`` becomes a
    tqdm bar (or a line on stderr without tqdm), None and False report nothing."""
    if progress is None or progress is False:
        return None, lambda: None
    if progress is not True:
        if not callable(progress):
            raise InputError(f"progress {progress!r}: give True, a callable progress(t, stop_time) or None")
        return progress, lambda: None
    try:
        import warnings

        with warnings.catch_warnings():  # tqdm.auto warns where a notebook lacks ipywidgets, then draws text
            warnings.simplefilter("ignore")
            from tqdm.auto import tqdm
    except ImportError:
        shown = []

        def line(t: float, stop: float) -> None:
            shown.append(t)
            print(f"\r  {name}: {t:7.2f} / {stop:g} s simulated", end="", file=sys.stderr, flush=True)

        return line, lambda: print(file=sys.stderr) if shown else None
    bars = []

    def bar(t: float, stop: float) -> None:
        if not bars:
            bars.append(tqdm(total=stop, desc=name, unit="s", bar_format="{l_bar}{bar}| {n:.2f}/{total:g} s "
                                                                          "[{elapsed}<{remaining}]"))
        bars[0].update(t - bars[0].n)

    return bar, lambda: bars[0].close() if bars else None
