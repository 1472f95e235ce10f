"""Sweep specifications: a scenario, an engine, a grid of settings; checked whole, expanded into points.

A spec (a JSON object, docs/sweeps.md) names a ``scenario``, an ``engine`` of the registry
(:mod:`orchestrator.sweep.registry`; importing this module registers the bundle's, from
:mod:`orchestrator.studies`), a ``stop_time``, fixed settings (``set``), a ``grid`` whose axes
multiply, ``zip`` groups of grid axes that vary together, named ``cases``, ``seeds`` (of
``road.seed``, or of ``seed_parameter``) and a ``study`` whose report ``--report`` writes. Every
setting is ``instance.parameter`` of the scenario's system, typed and checked as every setting is
(:func:`orchestrator.cosim.values.typed_setting`), or as the engine types it
(:attr:`~orchestrator.sweep.registry.Engine.variable_type`); an engine's own options are
``<engine>.<option>``. :func:`load_spec` reports every problem of a file in one
:class:`~plant_fmu.errors.InputError`, one line per problem, each naming the file and the field.

A point's id (:func:`point_id`) is a hash of its typed settings and of the spec's scenario,
engine and stop time: the same point in another spec, or after the spec's other points
changed, has the same id, which is what lets a sweep resume.

Why this module is over 400 lines: :func:`spec_from_dict` checks the fields of one file against
its scenario in one pass, so that every problem of the file is said at once; its checks share
what they found (the problems, the typed settings, the settings already refused), which a
split would pass around instead.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orchestrator.studies  # noqa: F401 - every engine and study of the bundle joins the registry
from orchestrator.sweep import registry
from plant_fmu.errors import InputError
from plant_fmu.roads import DEFAULT_PROFILE

#: Most points a sweep may have (counted from the axis lengths before anything is expanded).
MAX_POINTS = 10**6
KNOWN_FIELDS = ("description", "scenario", "engine", "stop_time", "set", "grid", "zip", "cases", "seeds",
                "seed_parameter", "study")
@dataclass(frozen=True)
class Point:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the spec's expansion (the order of the results).
    point_id : str
        Stable hash of the settings and the spec's scenario, engine and stop time.
    coords : dict
        Column → value for the tidy row: one entry per grid axis, per case axis (its label)
        and ``seed`` when the spec has seeds.
    settings : dict
        ``instance.parameter`` → typed value, everything this point sets (``set`` included).
    """

    index: int
    point_id: str
    coords: dict[str, Any]
    settings: dict[str, Any]


@dataclass
class SweepSpec:
    """A checked sweep specification (:func:`load_spec`)."""

    source: str
    scenario: str
    engine: str
    stop_time: float
    description: str = ""
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    zip_groups: list[list[str]] = field(default_factory=list)
    cases: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    seeds: list[int] = field(default_factory=list)
    seed_parameter: str = "road.seed"
    study: str | None = None
    types: dict[str, str] = field(default_factory=dict)  # instance.parameter → FMI type
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def axes(self) -> list[str]:
        """Columns that tell points apart: grid axes, case axes, then ``seed``."""
        return [*self.grid, *self.cases, *(["seed"] if self.seeds else [])]

    def dimensions(self) -> list[list[tuple[dict[str, Any], dict[str, Any]]]]:
        """The spec as a list of dimensions, each a list of (coords, settings) choices."""
        dims: list[list[tuple[dict[str, Any], dict[str, Any]]]] = []
        zipped = {a: g for g in self.zip_groups for a in g}
        done: set[str] = set()
        for axis in self.grid:
            if axis in done:
                continue
            group = zipped.get(axis, [axis])
            done.update(group)
            n = len(self.grid[group[0]])
            dims.append([({a: self.grid[a][i] for a in group}, {a: self.grid[a][i] for a in group})
                         for i in range(n)])
        for axis, labels in self.cases.items():
            dims.append([({axis: label}, dict(settings)) for label, settings in labels.items()])
        if self.seeds:
            dims.append([({"seed": s}, {self.seed_parameter: s}) for s in self.seeds])
        return dims

    def points(self) -> list[Point]:
        """Every point, in the order of the grid (the last dimension varies fastest)."""
        out = []
        for i, combo in enumerate(itertools.product(*self.dimensions())):
            coords: dict[str, Any] = {}
            settings: dict[str, Any] = dict(self.fixed)
            for c, s in combo:
                coords.update(c)
                settings.update(s)
            out.append(Point(i, point_id(self.scenario, self.engine, self.stop_time, settings), coords, settings))
        return out

    def identity(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "engine": self.engine, "stop_time": self.stop_time}


def point_id(scenario: str, engine: str, stop_time: float, settings: Mapping[str, Any]) -> str:
    """A stable 16-hex-digit id of one point: SHA-256 of its settings, scenario, engine and stop time."""
    text = json.dumps({"scenario": scenario, "engine": engine, "stop_time": float(stop_time),
                       "settings": {k: settings[k] for k in sorted(settings)}}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _scenario_ref(value: str, spec_path: Path) -> str:
    """A scenario name as given, or a file path made absolute against the spec's folder."""
    p = Path(value)
    if p.suffix:
        if not p.is_absolute():
            p = (spec_path.parent / p) if (spec_path.parent / p).exists() else p
        return str(p.resolve()) if p.exists() else str(p)
    return value


def count_points(data: Mapping[str, Any]) -> tuple[int, str] | None:
    """The number of points of a spec given as data, from its axis lengths (nothing expanded), and
    how it comes about (``"10 x 10 x 3"``); None where the fields are not lists and objects (the
    checks of :func:`spec_from_dict` report them)."""
    grid, cases, seeds = data.get("grid", {}), data.get("cases", {}), data.get("seeds", [])
    zips = data.get("zip", [])
    if not (isinstance(grid, dict) and isinstance(cases, dict) and isinstance(seeds, list) and isinstance(zips, list)):
        return None
    lengths: list[int] = []
    zipped: dict[str, int] = {}
    for gi, group in enumerate(zips):
        if isinstance(group, list):
            for a in group:
                if isinstance(a, str):
                    zipped.setdefault(a, gi)
    groups_done: set[int] = set()
    for axis, values in grid.items():
        if not isinstance(values, list):
            return None
        if axis in zipped:
            if zipped[axis] in groups_done:
                continue
            groups_done.add(zipped[axis])
        lengths.append(len(values))
    lengths += [len(labels) for labels in cases.values() if isinstance(labels, dict)]
    if seeds:
        lengths.append(len(seeds))
    return math.prod(lengths) if lengths else 0, " x ".join(str(n) for n in lengths)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec; raises one :class:`InputError` listing every problem."""
    from orchestrator.cosim.master import read_json

    path = Path(path)
    data = read_json(path)
    return spec_from_dict(data, str(path), base=path)


def spec_from_dict(data: Any, source: str = "<spec>", base: Path | None = None) -> SweepSpec:
    """Check a spec given as data (``source`` names it in messages)."""
    from orchestrator.cosim.scenarios import load_scenario

    where = source
    if not isinstance(data, dict):
        raise InputError(f"{where}: a sweep spec is a JSON object, not a {type(data).__name__}")
    problems: list[str] = []

    def bad(field_: str, message: str) -> None:
        problems.append(f"{where}: field '{field_}': {message}")

    unknown = sorted(set(data) - set(KNOWN_FIELDS))
    if unknown:
        problems.append(f"{where}: unknown field(s) {unknown}; known: {', '.join(KNOWN_FIELDS)}")
    count = count_points(data)
    if count is not None and count[0] > MAX_POINTS:  # refused before a value is typed or a point expanded
        raise InputError(f"{where}: the sweep has {count[0]:,} points ({count[1]}), more than the {MAX_POINTS:,} "
                         "a sweep may hold; split it into several sweeps or use fewer values per axis")
    engine = data.get("engine", "cosim")
    if engine not in registry.engine_names():
        bad("engine", f"{engine!r} is not one of {', '.join(registry.engine_names())}")
        engine = "cosim"
    runs_on = registry.engine(engine)
    study = data.get("study")
    if study is not None and study not in registry.study_names():
        bad("study", f"{study!r} is not one of {', '.join(registry.study_names())}")
        study = None
    description = data.get("description", "")
    if not isinstance(description, str):
        bad("description", "must be a string")
        description = ""
    scenario_ref = data.get("scenario")
    scenario = None
    if scenario_ref is None:
        problems.append(f"{where}: missing field 'scenario' (a scenario name or file; 'suspension scenarios')")
    elif not isinstance(scenario_ref, str) or not scenario_ref:
        bad("scenario", f"{scenario_ref!r} is not a scenario name or file")
        scenario_ref = None
    else:
        scenario_ref = _scenario_ref(scenario_ref, base or Path(where))
        try:
            scenario = load_scenario(scenario_ref)
        except InputError as exc:
            bad("scenario", str(exc).replace("\n", "; "))
    stop = data.get("stop_time")
    if stop is not None and (isinstance(stop, bool) or not isinstance(stop, (int, float)) or not math.isfinite(stop)
                             or stop <= 0):
        bad("stop_time", f"{stop!r} must be a positive number of seconds")
        stop = None
    if stop is None and scenario is not None:
        stop = scenario.stop_time
    if scenario is not None and stop is not None:
        n = round(stop / scenario.system.step)
        if n < 1 or abs(n * scenario.system.step - stop) > 1e-9 * stop:
            bad("stop_time", f"{stop!r} s is not a whole number of {scenario.system.step} s steps")

    types: dict[str, str] = {}
    bad_refs: set[str] = set()
    missing_fmus: dict[str, str] = {}

    def typed_option(field_: str, ref: str, name: str, value: Any) -> tuple[bool, Any]:
        """Check ``name`` is an option of the engine and ``value`` of its kind; record problems."""
        if name not in runs_on.options:
            bad(field_, f"{engine} has no option {name!r}; options: {', '.join(runs_on.options)}")
            return False, None
        option = runs_on.options[name]
        kind = option.kind
        if kind is bool and not isinstance(value, bool):
            bad(field_, f"{ref} = {value!r}: needs true or false")
            return False, None
        if kind is float and (isinstance(value, bool) or not isinstance(value, (int, float))
                              or not math.isfinite(value) or value <= 0):
            bad(field_, f"{ref} = {value!r}: needs a positive number")
            return False, None
        if kind is int and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            bad(field_, f"{ref} = {value!r}: needs a whole number >= 1")
            return False, None
        if kind is str and value not in option.choices:
            bad(field_, f"{ref} = {value!r}: needs one of {', '.join(option.choices)}")
            return False, None
        types[ref] = registry.OPTION_TYPES[kind]
        return True, kind(value)

    def typed(field_: str, ref: Any, value: Any) -> tuple[bool, Any]:
        """Check ``ref`` names a settable variable and type ``value`` as it; record problems."""
        from orchestrator.cosim.master import MissingFMUError, fmi_value, variable_type
        from orchestrator.cosim.values import typed_setting

        if not isinstance(ref, str) or "." not in ref or ref.startswith(".") or ref.endswith("."):
            bad(field_, f"{ref!r} is not instance.parameter")
            return False, None
        inst, _, var = ref.partition(".")
        if inst == engine and runs_on.options:
            return typed_option(field_, ref, var, value)
        if scenario is None or ref in bad_refs:
            return False, None
        try:
            if runs_on.variable_type is not None:  # e.g. from the model code: no FMU files needed
                t = types.get(ref) or runs_on.variable_type(scenario.system, inst, var, f"{ref}")
            else:
                t = types.get(ref) or variable_type(scenario.system, inst, var, f"{ref}")
        except MissingFMUError as exc:  # not the spec's fault: said once per FMU, naming the system
            missing_fmus.setdefault(inst, str(exc))
            bad_refs.add(ref)
            return False, None
        except InputError as exc:
            bad(field_.split("[")[0], str(exc))
            bad_refs.add(ref)
            return False, None
        types[ref] = t
        try:
            if runs_on.variable_type is not None:
                return True, fmi_value(t, value, ref)
            return True, typed_setting(scenario.system, inst, var, value, ref)[0]  # ranges, choices too
        except InputError as exc:
            bad(field_, str(exc))
            return False, None

    fixed: dict[str, Any] = {}
    raw_set = data.get("set", {})
    if not isinstance(raw_set, dict):
        bad("set", "must be an object of instance.parameter: value")
        raw_set = {}
    for ref, value in raw_set.items():
        ok, v = typed(f"set.{ref}", ref, value)
        if ok:
            fixed[ref] = v

    grid: dict[str, list[Any]] = {}
    raw_grid = data.get("grid", {})
    if not isinstance(raw_grid, dict):
        bad("grid", "must be an object of instance.parameter: [values]")
        raw_grid = {}
    for ref, values in raw_grid.items():
        if not isinstance(values, list):
            bad(f"grid.{ref}", f"must be a list of values, not {type(values).__name__}")
            continue
        if not values:
            bad(f"grid.{ref}", "is an empty list: an axis needs at least one value")
            continue
        out, ok_all = [], True
        for i, value in enumerate(values):
            ok, v = typed(f"grid.{ref}[{i}]", ref, value)
            ok_all &= ok
            out.append(v)
        if ok_all:
            if len({json.dumps(v) for v in out}) != len(out):
                bad(f"grid.{ref}", "lists a value twice (the points would be duplicates)")
            grid[ref] = out
        else:
            grid[ref] = out  # keep the axis for the zip checks
        if ref in fixed:
            bad(f"grid.{ref}", "is also in 'set'; give it in one place")

    zip_groups: list[list[str]] = []
    raw_zip = data.get("zip", [])
    if not isinstance(raw_zip, list):
        bad("zip", "must be a list of lists of grid axes, e.g. [[\"plant.m_c\", \"plant.m_w\"]]")
        raw_zip = []
    seen: dict[str, int] = {}
    for gi, group in enumerate(raw_zip):
        if not (isinstance(group, list) and len(group) >= 2 and all(isinstance(a, str) for a in group)):
            bad(f"zip[{gi}]", f"{group!r} must list at least two grid axes")
            continue
        missing = [a for a in group if a not in raw_grid]
        if missing:
            bad(f"zip[{gi}]", f"{', '.join(missing)} not in 'grid' (zipped axes are grid axes)")
        twice = [a for a in group if a in seen]
        if twice:
            bad(f"zip[{gi}]", f"{', '.join(twice)} already zipped in zip[{seen[twice[0]]}]")
        lengths = {a: len(raw_grid[a]) for a in group if a in raw_grid and isinstance(raw_grid[a], list)}
        if len(set(lengths.values())) > 1:
            bad(f"zip[{gi}]", "zipped axes of unequal length: " + ", ".join(f"{a} has {n}" for a, n in lengths.items()))
        for a in group:
            seen.setdefault(a, gi)
        zip_groups.append(list(group))

    cases: dict[str, dict[str, dict[str, Any]]] = {}
    raw_cases = data.get("cases", {})
    if not isinstance(raw_cases, dict):
        bad("cases", "must be an object of axis: {label: {instance.parameter: value}}")
        raw_cases = {}
    for axis, labels in raw_cases.items():
        if "." in axis or not axis or axis == "seed":
            bad(f"cases.{axis}", "a case axis is a column name without dots (not 'seed')")
            continue
        if not isinstance(labels, dict) or not labels:
            bad(f"cases.{axis}", "must be a non-empty object of label: {instance.parameter: value}")
            continue
        cases[axis] = {}
        for label, settings in labels.items():
            if not isinstance(settings, dict):
                bad(f"cases.{axis}.{label}", "must be an object of instance.parameter: value")
                continue
            got: dict[str, Any] = {}
            for ref, value in settings.items():
                ok, v = typed(f"cases.{axis}.{label}.{ref}", ref, value)
                if ok:
                    got[ref] = v
                if ref in raw_grid:
                    bad(f"cases.{axis}.{label}.{ref}", "is also a grid axis; give it in one place")
            cases[axis][str(label)] = got
    case_refs: dict[str, str] = {}
    for axis, labels in cases.items():
        for ref in {r for s in labels.values() for r in s}:
            if ref in case_refs and case_refs[ref] != axis:
                bad(f"cases.{axis}", f"sets {ref}, which case axis {case_refs[ref]!r} sets too")
            case_refs.setdefault(ref, axis)

    seeds: list[int] = []
    seed_parameter = data.get("seed_parameter", "road.seed")
    if "seeds" in data:
        raw_seeds = data["seeds"]
        if (not isinstance(raw_seeds, list) or not raw_seeds
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in raw_seeds)):
            bad("seeds", f"{raw_seeds!r} must be a non-empty list of whole numbers >= 0")
        elif len(set(raw_seeds)) != len(raw_seeds):
            bad("seeds", "lists a seed twice")
        else:
            seeds = list(raw_seeds)
        ok, _ = typed("seed_parameter", seed_parameter, 1)
        if ok and types.get(seed_parameter) != "Integer":
            bad("seed_parameter", f"{seed_parameter} is a {types.get(seed_parameter)}, not an Integer seed")
        if seed_parameter in raw_grid or seed_parameter in raw_set or seed_parameter in case_refs:
            bad("seeds", f"{seed_parameter} is set elsewhere in the spec too; give it in one place")
        if seed_parameter == "road.seed" and scenario is not None:
            profiles = {str(fixed.get("road.profile", scenario.system.instances.get("road") and
                                      scenario.system.instances["road"].parameters.get("profile", DEFAULT_PROFILE)))}
            profiles |= set(map(str, grid.get("road.profile", [])))
            profiles |= {str(s["road.profile"]) for ls in cases.values() for s in ls.values() if "road.profile" in s}
            if "iso8608" not in profiles:
                bad("seeds", "road.seed acts only with road.profile = 'iso8608' (a named road carries its own "
                             "seed); set road.profile or give 'seed_parameter', e.g. plant.noise_seed")
    elif "seed_parameter" in data:
        bad("seed_parameter", "given without 'seeds'")

    if not raw_grid and not raw_cases:
        problems.append(f"{where}: field 'grid': empty; a sweep needs at least one axis in 'grid' or 'cases'")
    if runs_on.problems is not None and scenario is not None:
        refs = (set(fixed) | set(grid) | set(case_refs)) - bad_refs
        for field_, msg in runs_on.problems(scenario.system, refs):
            bad(field_, msg)
    problems += [f"{msg}; its variables type the settings of {where}" for msg in missing_fmus.values()]
    if problems:
        raise InputError("\n".join(problems))
    assert scenario_ref is not None and stop is not None
    spec = SweepSpec(source=where, scenario=scenario_ref, engine=engine, stop_time=float(stop),
                     description=description, fixed=fixed, grid=grid, zip_groups=zip_groups, cases=cases,
                     seeds=seeds, seed_parameter=seed_parameter, study=study, types=types, raw=dict(data))
    past = road_end_problems(spec, scenario, by_name=runs_on.variable_type is not None)
    if past:
        raise InputError(f"{where}: {past}")
    return spec


#: The road parameters a road's length and end behaviour depend on (a sweep's points are grouped by them).
_ROAD_LENGTH_PARAMETERS = ("profile", "dt", "duration", "csv_path", "speed_kmh", "end")


def road_end_problems(spec: SweepSpec, scenario, by_name: bool = False) -> str | None:
    """Why points of ``spec`` would fail at the end of their road (a stop time past a road with
    ``end = error``), as one message naming how many points and which (their axis values), the
    road's length and what to set; None where every point's road lasts. Known before the first point
    runs, from the model code (``plant_fmu.roads``): each road is made once per distinct length
    setting. ``by_name``: the road is the instance named ``road`` (an engine that runs without the FMU
    files), else every instance of the road FMU."""
    from orchestrator.cosim.fmu_lookup import model_description
    from orchestrator.cosim.prepare import ROAD_MODEL
    from orchestrator.cosim.values import bundle_declarations
    from plant_fmu.roads import road_from_parameters

    defaults = {v.name: v.start for v in bundle_declarations(ROAD_MODEL).values() if v.causality == "parameter"}
    roads = []
    for name, inst in scenario.system.instances.items():
        if by_name:
            is_road = name == "road"
        else:
            try:
                md = model_description(inst.fmu)
            except Exception:  # noqa: BLE001 - not readable: the points' own checks say why
                continue
            is_road = md.coSimulation is not None and md.coSimulation.modelIdentifier == ROAD_MODEL
        if is_road:
            roads.append(name)
    if not roads:
        return None
    points = spec.points()
    lengths: dict[tuple, float | None] = {}
    past: list[tuple[Any, str, str, float]] = []
    for p in points:
        for name in roads:
            params = {**defaults, **scenario.system.instances[name].parameters,
                      **{ref.partition(".")[2]: v for ref, v in p.settings.items() if ref.partition(".")[0] == name}}
            if str(params.get("end", "error")) != "error":
                continue
            key = (name, *(json.dumps(params.get(k), default=str) for k in _ROAD_LENGTH_PARAMETERS))
            if key not in lengths:
                try:
                    road = road_from_parameters(params)
                    lengths[key] = road.duration
                except (InputError, OSError, KeyError, TypeError, ValueError):
                    lengths[key] = None  # the point's own run names what is wrong with its road
            length = lengths[key]
            if length is not None and spec.stop_time > length * (1 + 1e-9):
                past.append((p, name, str(params.get("profile")), length))
    if not past:
        return None
    shown = "; ".join(f"{', '.join(f'{k} = {v}' for k, v in p.coords.items())} ({name} {profile!r} ends at "
                      f"{length:g} s)" for p, name, profile, length in past[:3])
    more = f" and {len(past) - 3} more" if len(past) > 3 else ""
    shortest = min(length for *_, length in past)
    inst = past[0][1]
    return (f"stop_time {spec.stop_time:g} s lies past the end of the road in {len(past)} of {len(points)} points "
            f"({shown}{more}): set {inst}.end to hold (last height, velocity 0) or repeat (the road loops) in "
            f"'set', or a stop_time of at most {shortest:g} s")
