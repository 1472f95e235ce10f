"""One way to prepare a run: a scenario plus overrides becomes one checked run, below every caller.

:func:`prepare` takes a loaded :class:`~orchestrator.cosim.scenarios.Scenario` and its overrides
(settings such as ``{"plant.m_c": 120, "controller.law": "passive"}``, a controller FMU of your
own, a stop time, an algorithm) and returns a :class:`PreparedRun`: the system with every value
applied and checked before anything runs (:func:`~orchestrator.cosim.values.typed_setting`), the
system checked against its FMUs with the coupling of its connections computed once
(:func:`~orchestrator.cosim.system_check.check`), the road-end check (:func:`road_ends`), the
columns a run records, and the run itself. ``suspension run``, the pytest plugin, the sweep
points and the report all prepare their runs here; the model descriptions behind it are read
once per process (:func:`~orchestrator.cosim.fmu_lookup.model_description`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from plant_fmu.errors import InputError

from .execution import Execution, RunResult, recorded
from .fmu_lookup import model_description
from .recording import Recorder
from .system import System
from .system_check import SystemCheck, check
from .values import apply_settings, fmi_value

#: Model identifier of the bundle's road FMU (the instances whose end behaviour is checked).
ROAD_MODEL = "RoadProfile"
ALGORITHMS = ("gauss-seidel", "jacobi")


def road_ends(system: System, stop_time: float, mds: Mapping[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """The end behaviour and length of every road FMU instance of ``system``, checked against
    ``stop_time`` before a run: a stop time past a road with ``end = error`` is refused naming the
    road's length and the parameter (SPEC "Road inputs"). Errors in the road itself (a bad CSV, an
    unknown named road) are raised here too, naming the user's file. ``mds``: the instances' model
    descriptions where they are known already."""
    from plant_fmu.roads import ROAD_ENDS, road_from_parameters

    found: dict[str, dict[str, Any]] = {}
    for name, inst in system.instances.items():
        try:
            md = mds[name] if mds is not None and name in mds else model_description(inst.fmu)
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
        length = _named_length(params)
        if length is not None and not (end == "error" and stop_time > length * (1 + 1e-9)):
            found[name] = {"road": str(params["profile"]), "end": end, "length_s": length}
            continue
        try:
            road = road_from_parameters(params)
        except (InputError, KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{name}: {exc}") from None
        if end == "error" and stop_time > road.duration * (1 + 1e-9):
            raise InputError(f"stop time {stop_time:g} s: {road.end_problem(stop_time, f'--set {name}.end')}")
        found[name] = {"road": road.name, "end": end, "length_s": road.duration}
    return found


def named_road_length(name: str, dt: float) -> float | None:
    """The length (s) of the named road ``name`` (``suspension roads``) sampled every ``dt`` s, from its data
    alone, where that says all: a bump or ISO 8608 road of the bundle's data, not scaled, with its duration
    a whole number of steps. None otherwise (make the road to know: :func:`plant_fmu.roads.load_road`).

    Making an ISO 8608 road is an inverse FFT of its record in plain Python (about 0.1 s for 60 s of road),
    which the master needs neither for the length nor for the checks: the bundle's roads pass the checks of
    their samples (finite, within the plausible elevation and velocity; tested), the road FMU makes and plays
    its own samples."""
    from plant_fmu.roads import MAX_ROAD_SAMPLES, road_names, road_spec

    if name not in road_names():
        return None
    spec = road_spec(name)
    duration = spec.get("duration")
    if spec.get("kind") not in ("bump", "iso8608") or spec.get("scale", 1.0) != 1.0 \
            or isinstance(duration, bool) or not isinstance(duration, (int, float)):
        return None
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(dt) and dt > 0):
        return None
    n = round(duration / dt)
    if not (1 <= n <= MAX_ROAD_SAMPLES) or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        return None  # refused when the road is made, with the message of its field
    return n * dt


def _named_length(params: Mapping[str, Any]) -> float | None:
    """The road FMU's road's length (s) from its parameters, where :func:`named_road_length` knows it and the
    parameters play that named road unscaled; None otherwise."""
    try:
        profile, dt, scale = str(params["profile"]), float(params["dt"]), float(params["scale"])
    except (KeyError, TypeError, ValueError):
        return None
    return named_road_length(profile, dt) if scale == 1.0 else None


def checked_stop_time(stop_time: Any, step: float, where: str = "stop_time") -> float:
    """``stop_time`` in s if it is a positive whole number of ``step`` s steps; else InputError naming ``where``."""
    if isinstance(stop_time, bool) or not isinstance(stop_time, (int, float)) or not math.isfinite(stop_time) \
            or stop_time <= 0:
        raise InputError(f"{where} {stop_time!r}: needs a positive number of seconds")
    n = round(stop_time / step)
    if n < 1 or abs(n * step - stop_time) > 1e-9 * stop_time:
        raise InputError(f"{where} {stop_time!r} s: is not a positive whole number of {step} s steps")
    return float(stop_time)


def apply_overrides(scenario, settings: Mapping[str, Any] | None = None, *, controller=None,
                    stop_time: float | None = None, algorithm: str | None = None, where: str = "set",
                    stop_where: str = "stop_time",
                    variable_type: Callable[..., str] | None = None) -> dict[str, Any]:
    """The overrides applied to ``scenario`` in the order that gives each its meaning: a controller
    of your own placed first (its parameters are then among the settings), the settings (checked
    as :func:`~orchestrator.cosim.values.apply_settings` checks them, or typed by ``variable_type``
    for an engine that runs without the FMU files), the algorithm, the stop time. Returns the typed
    settings; they are added to ``scenario.settings``."""
    if controller is not None:
        scenario.place(controller)
    applied: dict[str, Any] = {}
    if settings:
        if variable_type is None:
            applied = apply_settings(scenario.system, settings, where)
        else:
            applied = _typed_by(scenario.system, settings, where, variable_type)
        scenario.settings.update(applied)
    if algorithm is not None:
        if algorithm not in ALGORITHMS:
            raise InputError(f"algorithm {algorithm!r}: is not gauss-seidel or jacobi")
        scenario.system.algorithm = algorithm
    if stop_time is not None:
        scenario.stop_time = checked_stop_time(stop_time, scenario.system.step, stop_where)
    return applied


def _typed_by(system: System, settings: Mapping[str, Any], where: str, variable_type) -> dict[str, Any]:
    """Settings typed by an engine's ``variable_type`` hook and set as parameters (no FMU read)."""
    out: dict[str, Any] = {}
    for ref, value in settings.items():
        inst, sep, var = str(ref).partition(".")
        if not (sep and inst and var):
            raise InputError(f"{where} {ref!r}: is not instance.variable, e.g. plant.m_c")
        w = f"{where} {inst}.{var}"
        if inst not in system.instances:
            raise InputError(f"{w}: no instance {inst!r} in {system.source}")
        out[f"{inst}.{var}"] = fmi_value(variable_type(system, inst, var, w), value, w)
    for ref, value in out.items():
        inst, _, var = ref.partition(".")
        system.instances[inst].parameters[var] = value
    return out


@dataclass
class PreparedRun:
    """One run, prepared and checked (:func:`prepare`): ``scenario`` as it will run, what the check
    of its system found (``checked``; None for a run prepared without the FMU files), the roads'
    end behaviour (``roads``) and the settings this preparation applied, typed (``applied``)."""

    scenario: Any
    checked: SystemCheck | None
    roads: dict[str, dict[str, Any]] = field(default_factory=dict)
    applied: dict[str, Any] = field(default_factory=dict)

    @property
    def system(self) -> System:
        return self.scenario.system

    @property
    def stop_time(self) -> float:
        """Seconds."""
        return self.scenario.stop_time

    @property
    def n_steps(self) -> int:
        return round(self.scenario.stop_time / self.scenario.system.step)

    def _require_fmus(self) -> SystemCheck:
        if self.checked is None:
            raise InputError("this run was prepared without its FMUs (an engine of the reference simulator)")
        return self.checked

    def columns(self, record: Sequence[str] | None = None) -> list[str]:
        """The names (``instance.variable``) of the signals a run records: ``record``, or every Real output."""
        return [f"{i}.{v}" for i, v in recorded(self._require_fmus().mds, record)]

    def execution(self, record: Sequence[str] | None = None,
                  progress: Callable[[float, float], None] | None = None, **kwargs: Any) -> Execution:
        """The :class:`~orchestrator.cosim.execution.Execution` of this run (nothing checked again)."""
        return Execution(self.system, record=record, progress=progress, checked=self._require_fmus(), **kwargs)

    def used(self) -> dict[str, Any]:
        """What the run uses, for its result's ``meta``: the settings applied after loading, every
        parameter and input the system sets, the control law in effect, the stop time."""
        system = self.system
        params = {f"{i}.{k}": _plain(v) for i, inst in system.instances.items() for k, v in inst.parameters.items()}
        law = None
        if "controller" in system.instances and self.checked is not None:
            md = self.checked.mds["controller"]
            start = next((v.start for v in md.modelVariables if v.name == "law" and v.causality == "parameter"), None)
            law = system.instances["controller"].parameters.get("law", start)
        return {"settings": {k: _plain(v) for k, v in self.scenario.settings.items()}, "parameters": params,
                "inputs": {f"{i}.{v}": _plain(x) for (i, v), x in system.inputs.items()}, "law": law,
                "stop_time": self.stop_time}

    def run(self, record: Sequence[str] | None = None, progress: Callable[[float, float], None] | None = None,
            recorders: Sequence[Recorder] = ()) -> RunResult:
        """Co-simulate: the signals held in memory as ``data`` (a short run), or streamed to ``recorders``;
        ``meta`` records the scenario and what the run used (:meth:`used`)."""
        sc = self.scenario
        ex = self.execution(record=record, progress=progress)
        res = ex.run(sc.stop_time, recorders)
        res.meta.update({"scenario": sc.name, "scenario_file": sc.source, "road": sc.road,
                         "description": sc.description, "roads": self.roads, **self.used()})
        if sc.controller is not None:
            from .values import actuator_dc_gain

            own, placement = sc.controller
            ran = (actuator_dc_gain(sc.system, self.checked.mds, "actuator") if placement.kind == "force"
                   else None)  # as the run set it
            res.meta["controller"] = {**own.describe(), "inputs": placement.inputs, "output": placement.output,
                                      "output_as": placement.kind, "dc_gain_N_per_V": ran, "notes": placement.notes}
        return res


def _plain(value: Any) -> Any:
    """A value as the sidecar's JSON holds it."""
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return str(value)


def prepare(scenario, settings: Mapping[str, Any] | None = None, *, controller=None,
            stop_time: float | None = None, algorithm: str | None = None, where: str = "set",
            stop_where: str = "stop_time", fmus: bool = True,
            variable_type: Callable[..., str] | None = None) -> PreparedRun:
    """``scenario`` (a loaded :class:`~orchestrator.cosim.scenarios.Scenario`, changed in place) with
    its overrides (:func:`apply_overrides`), checked whole before anything runs.

    Parameters
    ----------
    settings : mapping, optional
        ``{"instance.variable": value}``: parameters and unconnected inputs; a string is read as
        ``--set`` reads it. Unknown names (with "did you mean"), wrong types, values out of range
        (with the unit) and text parameters outside the values they take (``law``, ``gain_set``,
        ``kind``, ``profile``, ``end``) are refused naming ``where`` and the setting.
    controller : OwnController, optional
        A controller FMU of your own, placed by its map before the settings.
    stop_time : float, optional
        Seconds, a whole number of steps; checked against every road's end.
    algorithm : {"gauss-seidel", "jacobi"}, optional
    fmus : bool
        False for an engine that runs without the FMU files (the reference simulator's): the
        settings are typed by ``variable_type`` and the system is not checked against FMUs.
    """
    applied = apply_overrides(scenario, settings, controller=controller, stop_time=stop_time, algorithm=algorithm,
                              where=where, stop_where=stop_where, variable_type=variable_type)
    if not fmus:
        return PreparedRun(scenario, None, applied=applied)
    checked_stop_time(scenario.stop_time, scenario.system.step, stop_where)
    found = check(scenario.system)
    if found.problems:
        raise InputError("\n".join(found.problems))
    return PreparedRun(scenario, found, road_ends(scenario.system, scenario.stop_time, found.mds), applied)
