"""Scenarios: a system, a road, a stop time, parameter and input overrides, as data.

A scenario file (``orchestrator/scenarios/*.json``, or any path) holds::

    {"description": "...", "system": "passive_rig.json", "road": "P1",
     "stop_time": 60.0, "algorithm": "jacobi",
     "parameters": {"plant.m_c": 100.0}, "inputs": {"actuator.u_v": {"kind": "sine", ...}}}

``road`` is a named road (``suspension roads``) and sets the road instance's ``profile``;
``stop_time`` defaults to the road's length. ``"controller": {"fmu": "Mine.fmu", "map":
"mine.map.json"}`` puts a controller FMU of your own in the place of the system's controller
(:mod:`orchestrator.cosim.controller_map`; paths relative to the scenario file; ``parameters``
of ``controller.*`` then set its parameters). :func:`reference_run` simulates the same
scenario with the monolithic reference simulator under the master's semantics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.cosim.bundled import SCENARIO_DIR, SYSTEM_DIR
from orchestrator.cosim.execution import Execution, RunResult
from orchestrator.cosim.json_files import read_json
from orchestrator.cosim.loaders import load_system
from orchestrator.cosim.system import System
from orchestrator.cosim.values import time_function
from plant_fmu.errors import InputError
from plant_fmu.roads import DEFAULT_PROFILE, ROAD_ENDS, load_road, road_names


@dataclass
class Scenario:
    name: str
    description: str
    system: System
    road: str | None
    stop_time: float
    parameters: dict[tuple[str, str], Any] = field(default_factory=dict)
    inputs: dict[tuple[str, str], Any] = field(default_factory=dict)
    source: str = ""
    controller: Any = None  # (OwnController, Placement) of a controller FMU of your own (controller_map), or None


def replace_controller(scenario: Scenario, own) -> Scenario:
    """``scenario`` with the :class:`~orchestrator.cosim.controller_map.OwnController` ``own`` in its
    controller's place (checked first: every problem of the map refused by name); returns it."""
    from orchestrator.cosim.controller_map import place_controller

    placement = place_controller(scenario.system, own)
    scenario.system = placement.system
    scenario.controller = (own, placement)
    scenario.parameters = {k: v for k, v in scenario.parameters.items() if k[0] != "controller"}
    scenario.inputs = {k: v for k, v in scenario.inputs.items() if k[0] != "controller"}
    return scenario


def scenario_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))


def load_scenario(name_or_path: str | Path, stop_time: float | None = None) -> Scenario:
    """A scenario by name (``suspension scenarios``) or by file path; errors name file and field.

    An SSP file (``.ssp``, ``.ssd``) is a scenario too: its system, run until its
    DefaultExperiment's ``stopTime`` (or ``stop_time``, which a scenario file ignores)."""
    path = Path(name_or_path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from orchestrator.cosim.exchange.ssp.reader import ssp_stop_time

        system = load_system(path)
        stop = stop_time if stop_time is not None else ssp_stop_time(path)
        if stop is None:
            raise InputError(f"{path}: no stopTime in its DefaultExperiment; give --stop-time")
        return Scenario(path.stem, f"system {system.name} from {path.name}", system, None, float(stop), {}, {},
                        str(path))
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
        stop = load_road(road, system.step).duration
    return Scenario(path.stem, str(data.get("description", "")), system, road, float(stop), params, inputs, where,
                    placed)


#: Where the KPI signals live in a co-simulation result (instance.variable columns).
KPI_COLUMNS = {"xdd_c": "plant.xdd_c", "F_dyn": "plant.F_dyn", "x_cw": "plant.x_cw", "F": "actuator.F",
               "v_act": "plant.v_act"}


def result_kpis(data, h: float) -> dict[str, float] | None:
    """Every KPI of a co-simulation result table, or None if it lacks the plant/actuator columns."""
    from orchestrator.analysis.kpis import compute_kpis

    if not set(KPI_COLUMNS.values()) <= set(data.columns):
        return None
    return {k: float(v) for k, v in compute_kpis({s: data[c] for s, c in KPI_COLUMNS.items()}, h).items()}


#: Model identifier of the bundle's road FMU (the instances whose end behaviour is checked).
ROAD_MODEL = "RoadProfile"


def road_ends(system: System, stop_time: float) -> dict[str, dict[str, Any]]:
    """The end behaviour and length of every road FMU instance of ``system``, checked against
    ``stop_time`` before a run: a stop time past a road with ``end = error`` is refused
    naming the road's length and the parameter (SPEC "Road inputs"). Errors in the road
    itself (a bad CSV, an unknown named road) are raised here too, naming the user's file."""
    from orchestrator.cosim.fmi3 import read_model_description  # FMI 3 types named as in FMI 2
    from plant_fmu.roads import ROAD_ENDS, road_from_parameters

    found: dict[str, dict[str, Any]] = {}
    for name, inst in system.instances.items():
        try:
            md = read_model_description(str(inst.fmu))
        except Exception:  # noqa: BLE001 - not readable: the master's own checks say why
            continue
        if md.coSimulation is None or md.coSimulation.modelIdentifier != ROAD_MODEL:
            continue
        kinds = {"String": str, "Integer": int, "Boolean": bool}
        params = {v.name: kinds.get(v.type, float)(v.start) for v in md.modelVariables
                  if v.causality == "parameter" and v.start is not None}
        params.update(inst.parameters)
        end = str(params.get("end", ROAD_ENDS[0]))
        if end not in ROAD_ENDS:
            raise InputError(f"{name}.end = {end!r}: the end behaviour is one of {', '.join(ROAD_ENDS)}")
        try:
            road = road_from_parameters(params)
        except (InputError, KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{name}: {exc}") from None
        if end == "error" and stop_time > road.duration * (1 + 1e-9):
            raise InputError(f"stop time {stop_time:g} s: {road.end_problem(stop_time, f'--set {name}.end')}")
        found[name] = {"road": road.name, "end": end, "length_s": road.duration}
    return found


class KpiRecorder:
    """A recorder (:class:`~orchestrator.cosim.master.Recorder`) that computes the KPIs of a streamed
    run as its blocks go by (:class:`~orchestrator.analysis.kpis.KpiStream`): :attr:`kpis` after the
    run, None if the run lacks the plant/actuator signals. ``comfort=False`` leaves the comfort KPI
    out (a step the comfort filter cannot represent)."""

    def __init__(self, comfort: bool = True):
        self.comfort = comfort
        self._stream = None
        self._index: list[int] = []

    def open(self, columns, step: float) -> None:
        from orchestrator.analysis.kpis import KpiStream

        if set(KPI_COLUMNS.values()) <= set(columns):
            self._index = [list(columns).index(c) for c in KPI_COLUMNS.values()]
            self._stream = KpiStream(step, comfort=self.comfort)

    def block(self, first: int, rows) -> None:
        if self._stream is not None:
            self._stream.update({s: rows[:, k] for s, k in zip(KPI_COLUMNS, self._index)})

    @property
    def kpis(self) -> dict[str, float] | None:
        if self._stream is None:
            return None
        return {k: float(v) for k, v in self._stream.result().items()}


def run_scenario(scenario: Scenario, record: list[str] | None = None, progress=None,
                 recorders=()) -> RunResult:
    """Co-simulate ``scenario``: its signals held in memory as ``data`` (a short run), or streamed
    to ``recorders`` (e.g. :class:`~orchestrator.results.ResultWriter`, :class:`KpiRecorder`)."""
    roads = road_ends(scenario.system, scenario.stop_time)
    ex = Execution(scenario.system, record=record, progress=progress)
    res = ex.run(scenario.stop_time, recorders)
    res.meta.update({"scenario": scenario.name, "scenario_file": scenario.source, "road": scenario.road,
                     "description": scenario.description, "roads": roads})
    if scenario.controller is not None:
        from orchestrator.cosim.controller_map import dc_gain_of

        own, placement = scenario.controller
        ran = dc_gain_of(scenario.system, ex._mds) if placement.kind == "force" else None  # as the run set it
        res.meta["controller"] = {**own.describe(), "inputs": placement.inputs, "output": placement.output,
                                  "output_as": placement.kind, "dc_gain_N_per_V": ran, "notes": placement.notes}
    return res


def reference_run(scenario: Scenario, coupling: str = "held"):
    """The scenario in the reference simulator with the master's semantics (docs/timing.md).

    Supports the systems of ``orchestrator/systems``: plant parameters from the scenario;
    either the controller (its ``law`` and ``gain_set``, with the ideal or the Kalman
    estimator) or the actuator voltage as a
    time function or a constant.
    """
    from orchestrator.reference.simulator import simulate
    from plant_fmu.parameters import ActuatorParameters, QuarterCarParameters

    system = scenario.system
    plant_params = {k: v for k, v in system.instances["plant"].parameters.items()
                    if k in QuarterCarParameters.field_names()}  # noise settings are read below
    plant = QuarterCarParameters(**plant_params)
    actuator = ActuatorParameters()
    road_p = system.instances["road"].parameters
    road = load_road(road_p.get("profile", DEFAULT_PROFILE), system.step)
    scale = float(road_p.get("scale", 1.0))
    if scale != 1.0:
        road = road.scaled(scale)
    n = round(scenario.stop_time / system.step)
    if n != road.n_steps:
        road = road.played(n, str(road_p.get("end", ROAD_ENDS[0])))
    if "controller" in system.instances:
        from controller_fmu.controller import ControllerParameters
        from controller_fmu.estimator import EstimatorParameters
        from orchestrator.reference.controllers import EstimatedController, IdealEstimatorController, SensorNoise

        cparams = dict(system.instances["controller"].parameters)
        law = cparams.pop("law", "adaptive-lqr")
        gains = cparams.pop("gain_set", "paper")
        if cparams:
            raise InputError(f"{scenario.source}: reference_run takes the controller's 'law' and 'gain_set' only, "
                             f"not {sorted(cparams)}")
        params = ControllerParameters.from_gain_set(gains, law=law, plant=plant, actuator=actuator)
        if "estimator" not in system.instances:
            controller = IdealEstimatorController(params, system.step)
        else:
            kind = system.instances["estimator"].parameters.get("kind", "two-filter")
            pp, ap = system.instances["plant"].parameters, system.instances["actuator"].parameters
            if bool(pp.get("sensor_noise", False)) != bool(ap.get("sensor_noise", False)):
                raise InputError(f"{scenario.source}: reference_run needs sensor noise on both plant and actuator, "
                                 "or on neither")
            noise = (SensorNoise(plant_seed=int(pp.get("noise_seed", 1)), actuator_seed=int(ap.get("noise_seed", 2)))
                     if pp.get("sensor_noise", False) else None)
            controller = EstimatedController(params, EstimatorParameters(kind=kind, plant=plant), system.step,
                                             noise)
        return simulate(road, controller, plant, actuator, coupling=coupling)
    u = system.inputs.get(("actuator", "u_v"), 0.0)
    fn = time_function(u, "actuator.u_v")
    gain = actuator.dc_gain
    if fn is None:
        value = float(u) * gain
        controller = (lambda t, s: value)  # noqa: E731
    else:
        controller = (lambda t, s: fn(t) * gain)  # noqa: E731
    return simulate(road, controller, plant, actuator, coupling=coupling)
