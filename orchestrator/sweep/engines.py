"""What one sweep point runs, on a Dask worker: the FMUs, the reference simulator, or the front study.

:func:`run_point` is the task: it never raises for a point's own failure (a refused step, a
divergence, a bad value), it returns the tidy row with the error instead. Engines:

* ``cosim``: the scenario's system through the co-simulation master (the FMUs), as
  ``suspension run SCENARIO --set ...`` runs it;
* ``reference``: the same system in the reference simulator with the master's semantics
  (``coupling="held"``, the controller stepped on the plant's true states), much faster than
  the FMUs; every FMU parameter of the road, plant, actuator and controller is mapped to the
  simulator's parameter objects exactly as the FMUs read them (:func:`reference_setup`);
* ``front``: the Pareto front's LQR gains against passive on a recalibrated road
  (:mod:`orchestrator.studies.passive_front`);
* ``ordering``: the Section V controllers on P1, P2 and P1+25 %, recalibrated per variant,
  against the paper's findings (:mod:`orchestrator.studies.ordering`).

Besides the KPIs a row has the bound flags of :func:`orchestrator.analysis.kpis.bounds` for
the point's own static wheel load, ``x_cw_mean`` (the sag), ``lift_off_share`` (share of
samples with the tire lifted, F_dyn = -F_stat), and the mean scheduling parameters
``q_fdyn_mean``/``q_susp_mean`` where a controller runs.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from plant_fmu.errors import InputError

#: Extra measures of every cosim/reference row, besides the KPIs.
EXTRAS = ("x_cw_mean", "lift_off_share", "q_fdyn_mean", "q_susp_mean")

_ROAD_PARAMS = {"profile", "scale", "dt", "gd_n0", "road_class", "waviness", "speed_kmh", "duration", "seed",
                "fade_in", "csv_path", "end"}
_PLANT_PARAMS = {"m_c", "m_w", "c_c", "c_w", "d_w", "friction_chassis_force", "friction_chassis_scaling",
                 "friction_relative_force", "friction_relative_scaling", "g", "tire_lift_off", "damper_velocity",
                 "damper_force", "n_sub"}
_ACTUATOR_PARAMS = {"a11", "a12", "a21", "a22", "b1", "b2", "c1", "c2", "force_per_current"}
_GAIN_PARAMS = {f"{n}_{i}" for n in ("k_comf", "k_safe", "k_susp", "k_lqr") for i in range(1, 5)}
_CONTROLLER_PARAMS = {"law", "gain_set", "d_cp", "d_sky", "friction_compensation", "force_limit", "wheel_dead_zone",
                      "wheel_gain_slow", "deflection_dead_zone", "deflection_gain_slow", "x_bar", "m_c", "m_w", "c_c",
                      "c_w", "friction_chassis_force", "friction_chassis_scaling", "friction_relative_force",
                      "friction_relative_scaling", "g", "damper_velocity", "damper_force"} | _GAIN_PARAMS
REFERENCE_PARAMETERS = {"road": _ROAD_PARAMS, "plant": _PLANT_PARAMS, "actuator": _ACTUATOR_PARAMS,
                        "controller": _CONTROLLER_PARAMS}


def reference_problems(system, refs) -> list[str]:
    """Why the reference engine cannot run ``system`` with the settings ``refs`` (empty: it can)."""
    problems = []
    extra = sorted(set(system.instances) - set(REFERENCE_PARAMETERS))
    if extra:
        problems.append(f"the reference engine runs road, plant, actuator and controller on the true states; "
                        f"{system.source} has {', '.join(extra)} (use engine 'cosim')")
    for name in ("road", "plant", "actuator"):
        if name not in system.instances:
            problems.append(f"the reference engine needs an instance {name!r} in {system.source}")
    given = {f"{i}.{p}" for i, inst in system.instances.items() for p in inst.parameters} | set(refs)
    for ref in sorted(given):
        inst, _, var = ref.partition(".")
        if inst in OPTION_ENGINES:
            continue
        if inst in REFERENCE_PARAMETERS and var not in REFERENCE_PARAMETERS[inst]:
            problems.append(f"{ref} has no counterpart in the reference simulator (true states, no sensor noise); "
                            "use engine 'cosim'")
    return problems


def _values(defaults_of: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """An instance's parameters over its FMU's start values (read from the model description)."""
    out = dict(_fmu_defaults(defaults_of))
    out.update(params)
    return out


_DEFAULTS: dict[str, dict[str, Any]] = {}


def _declared(kind: str) -> tuple:
    """The parameter declarations of the bundle's FMU ``kind`` (road, plant, actuator, controller), from its slave."""
    if kind == "road":
        from plant_fmu.slaves.road_profile import _PARAMS
    elif kind == "plant":
        from plant_fmu.slaves.quarter_car_plant import _PARAMS
    elif kind == "actuator":
        from plant_fmu.slaves.linear_motor_actuator import _PARAMS
    else:
        from controller_fmu.slaves.adaptive_suspension_controller import _PARAMS
    return _PARAMS


def _fmu_defaults(kind: str) -> dict[str, Any]:
    """Start values of the parameters of the FMU ``kind`` (road, plant, actuator, controller), from the model code."""
    if kind not in _DEFAULTS:
        _DEFAULTS[kind] = {v.name: v.start for v in _declared(kind)}
    return _DEFAULTS[kind]


def reference_variable_type(instance: str, name: str, where: str) -> str:
    """The FMI type of a parameter of the reference engine, from the model code (no FMU file needed).

    The engines that run the reference simulator map road, plant, actuator and controller
    parameters as the bundle's FMUs declare them, so their settings are typed as those
    declare them, on a machine without the FMU files too.
    """
    import difflib

    if instance not in REFERENCE_PARAMETERS:
        raise InputError(f"{where}: the reference engine has no instance {instance!r} "
                         f"(it runs {', '.join(REFERENCE_PARAMETERS)})")
    declared = {v.name: v for v in _declared(instance) if v.causality == "parameter"}
    if name not in declared:
        close = difflib.get_close_matches(name, list(declared), n=5, cutoff=0.6)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise InputError(f"{where}: {instance} has no parameter {name!r}{hint}")
    return {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}[declared[name].kind]


def _floats(text: Any, name: str) -> list[float]:
    try:
        return [float(t) for t in str(text).replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{name}: {text!r} is not a list of numbers") from None


def plant_of(params: Mapping[str, Any]):
    """:class:`QuarterCarParameters` from plant (or controller) FMU parameters, as the FMU builds it."""
    from plant_fmu.damper import DamperTable
    from plant_fmu.parameters import QuarterCarParameters

    names = set(QuarterCarParameters.field_names()) - {"damper"}
    damper = DamperTable(_floats(params["damper_velocity"], "damper_velocity"),
                         _floats(params["damper_force"], "damper_force"))
    return QuarterCarParameters(**{n: params[n] for n in names if n in params}, damper=damper)


def actuator_of(params: Mapping[str, Any]):
    """:class:`ActuatorParameters` from the actuator FMU's parameters."""
    from plant_fmu.parameters import ActuatorParameters

    p = params
    return ActuatorParameters(A_lm=[[p["a11"], p["a12"]], [p["a21"], p["a22"]]], b_lm=[p["b1"], p["b2"]],
                              c_lm=[p["c1"], p["c2"]], force_per_current=p["force_per_current"])


def road_of(params: Mapping[str, Any], base_dir: Path | None = None):
    """The :class:`~plant_fmu.roads.RoadSignal` the road FMU builds from these parameters."""
    from plant_fmu.roads import road_from_parameters

    return road_from_parameters(params)


def controller_of(params: Mapping[str, Any]):
    """:class:`ControllerParameters` from the controller FMU's parameters, as its ``initialize`` builds them."""
    from dataclasses import replace

    from controller_fmu.adaptation import deflection_branch, wheel_load_branch
    from controller_fmu.controller import ControllerParameters
    from controller_fmu.gains import GAIN_NAMES, GAIN_SET_NAMES, gain_set
    from plant_fmu.parameters import ActuatorParameters

    p = params
    plant = plant_of(p)
    wheel = replace(wheel_load_branch(plant), dead_zone=p["wheel_dead_zone"], gain_slow=p["wheel_gain_slow"])
    defl = replace(deflection_branch(plant, p["x_bar"]), dead_zone=p["deflection_dead_zone"],
                   gain_slow=p["deflection_gain_slow"])
    given = {n: [float(p[f"{n}_{i}"]) for i in range(1, 5)] for n in GAIN_NAMES}
    name = str(p["gain_set"])
    if name == "custom":
        gains = given
    elif name not in GAIN_SET_NAMES:
        raise InputError(f"controller.gain_set = {name!r}: known: {', '.join(GAIN_SET_NAMES)}, custom")
    else:
        defaults = _fmu_defaults("controller")
        changed = [f"{n}_{i + 1}" for n in GAIN_NAMES for i in range(4)
                   if given[n][i] != float(defaults[f"{n}_{i + 1}"])]
        if changed:
            raise InputError(f"{', '.join(changed)} set while gain_set = {name!r}; set gain_set = 'custom' "
                             "to use your own gains")
        gains = {n: k.tolist() for n, k in gain_set(name).items()}
    return ControllerParameters(law=str(p["law"]), d_cp=p["d_cp"], d_sky=p["d_sky"],
                                friction_compensation=bool(p["friction_compensation"]), plant=plant,
                                actuator=ActuatorParameters(force_limit=p["force_limit"]), wheel_load=wheel,
                                deflection=defl, **gains)


class TrueStateController:
    """Reference-simulator callback: the controller FMU's code on the plant's true states.

    Returns a demand that the simulated actuator turns into the voltage the controller FMU
    sends (the controller converts with its own actuator's static gain), and keeps the
    scheduling parameters q_fdyn and q_susp of every tick.
    """

    def __init__(self, params, h: float, plant_dc_gain: float):
        from controller_fmu.controller import SuspensionController

        self.controller = SuspensionController(params, h)
        self.dc = plant_dc_gain
        self.q_fdyn: list[float] = []
        self.q_susp: list[float] = []

    def reset(self) -> None:
        self.controller.reset()
        self.q_fdyn.clear()
        self.q_susp.clear()

    def __call__(self, t: float, sample) -> float:
        x = (sample["x_cw"], sample["xd_c"], sample["x_wg"], sample["xd_w"])
        out = self.controller.step(x, sample["F_dyn"], sample["v_d"], x[0])
        self.q_fdyn.append(out.q_fdyn)
        self.q_susp.append(out.q_susp)
        return out.u_v * self.dc


def reference_setup(system, stop_time: float):
    """Road, controller callback, plant, actuator and sub-steps for :func:`simulate` of ``system``."""
    from orchestrator.cosim.master import time_function

    inst = system.instances
    road_p = _values("road", inst["road"].parameters)
    plant_p = _values("plant", inst["plant"].parameters)
    act_p = _values("actuator", inst["actuator"].parameters)
    if abs(float(road_p["dt"]) - system.step) > 1e-12:
        raise InputError(f"road.dt = {road_p['dt']} differs from the communication step {system.step} s")
    plant, actuator = plant_of(plant_p), actuator_of(act_p)
    road = road_of(road_p)
    n = round(stop_time / system.step)
    if n != road.n_steps:  # as the road FMU plays it: shorter, or past its end as its parameter end says
        road = road.played(n, str(road_p["end"]))
    if "controller" in inst:
        ctrl = TrueStateController(controller_of(_values("controller", inst["controller"].parameters)),
                                   system.step, actuator.dc_gain)
    else:
        u = system.inputs.get(("actuator", "u_v"), 0.0)
        fn = time_function(u, "actuator.u_v")
        gain = actuator.dc_gain
        value = 0.0 if fn is not None else float(u) * gain

        def ctrl(t: float, s, fn=fn, value=value) -> float:
            return fn(t) * gain if fn is not None else value

    return road, ctrl, plant, actuator, int(plant_p["n_sub"])


def _extras(x_cw: np.ndarray, f_dyn: np.ndarray, F_stat: float, q_fdyn=None, q_susp=None) -> dict[str, float]:
    from orchestrator.analysis.kpis import lift_off_share

    return {"x_cw_mean": float(np.mean(x_cw)),
            "lift_off_share": float(lift_off_share(f_dyn, F_stat)),
            "q_fdyn_mean": float(np.mean(q_fdyn)) if q_fdyn is not None and len(q_fdyn) else math.nan,
            "q_susp_mean": float(np.mean(q_susp)) if q_susp is not None and len(q_susp) else math.nan}


def plant_F_stat(system) -> float:
    """Static wheel load (m_c + m_w) g of the system's plant, N."""
    p = _values("plant", system.instances["plant"].parameters) if "plant" in system.instances else {}
    return (float(p.get("m_c", 94.38)) + float(p.get("m_w", 23.92))) * float(p.get("g", 9.81))


def run_reference(system, stop_time: float) -> tuple[dict[str, float], float]:
    """KPIs and extras of one reference run of ``system``; and its F_stat."""
    from orchestrator.analysis.kpis import compute_kpis
    from orchestrator.reference.simulator import simulate

    road, ctrl, plant, actuator, n_sub = reference_setup(system, stop_time)
    res = simulate(road, ctrl, plant, actuator, n_sub=n_sub, coupling="held")
    d = res.data
    sig = {"xdd_c": d["xdd_c"].to_numpy(), "F_dyn": d["F_dyn"].to_numpy(), "x_cw": d["x_cw"].to_numpy(),
           "F": d["F"].to_numpy(), "v_act": d["v_act"].to_numpy()}
    kp = {k: float(v) for k, v in compute_kpis(sig, road.dt).items()}
    # the controller FMU publishes at t_n what it computed from the inputs at t_(n-1) (0 at t_0)
    q = ((np.r_[0.0, ctrl.q_fdyn[:-1]], np.r_[0.0, ctrl.q_susp[:-1]]) if isinstance(ctrl, TrueStateController)
         else (None, None))
    kp.update(_extras(sig["x_cw"], sig["F_dyn"], plant.F_stat, *q))
    return kp, plant.F_stat


def run_cosim(system, stop_time: float) -> tuple[dict[str, float], float]:
    """KPIs and extras of one co-simulation of ``system`` (the FMUs); and its F_stat."""
    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import KPI_COLUMNS, result_kpis, road_ends

    road_ends(system, stop_time)  # a stop time past a road's end is refused before the run
    record = list(KPI_COLUMNS.values())
    scheduled = False
    if "controller" in system.instances:
        from fmpy import read_model_description

        md = read_model_description(str(system.instances["controller"].fmu))
        # a controller of your own may have no scheduling parameters: their means are then NaN
        scheduled = {"q_fdyn", "q_susp"} <= {v.name for v in md.modelVariables if v.causality == "output"}
        if scheduled:
            record += ["controller.q_fdyn", "controller.q_susp"]
    before = list(sys.path)
    try:
        res = Execution(system, record=record).run(stop_time)
    finally:
        # each run puts its (deleted) FMU extraction folders on sys.path; a worker runs many
        sys.path[:] = [p for p in sys.path if p in before or os.path.exists(p)]
    d = res.data
    kp = result_kpis(d, system.step)
    if kp is None:
        raise InputError(f"{system.source}: the system lacks the plant and actuator signals the KPIs need")
    F_stat = plant_F_stat(system)
    q = (d["controller.q_fdyn"].to_numpy(), d["controller.q_susp"].to_numpy()) if scheduled else (None, None)
    kp.update(_extras(d["plant.x_cw"].to_numpy(), d["plant.F_dyn"].to_numpy(), F_stat, *q))
    return kp, F_stat


def _front(system, stop_time: float, options: Mapping[str, Any]) -> tuple[dict[str, float], float | None]:
    from orchestrator.studies.passive_front import run_front

    return run_front(system, stop_time, options), None


def _ordering(system, stop_time: float, options: Mapping[str, Any]) -> tuple[dict[str, Any], float | None]:
    from orchestrator.studies.ordering import run_ordering

    return run_ordering(system, stop_time, options), None


ENGINE_RUNNERS: dict[str, Callable[..., tuple[dict[str, float], float | None]]] = {
    "cosim": run_cosim, "reference": run_reference}
#: Engines with options of their own (pseudo-instance ``<engine>.*``), run with them.
OPTION_ENGINES: dict[str, Callable[..., tuple[dict[str, Any], float | None]]] = {
    "front": _front, "ordering": _ordering}


def apply(system, settings: Mapping[str, Any]) -> dict[str, Any]:
    """Set ``instance.parameter`` values on ``system``; returns the engine's options (``front.*``, ``ordering.*``)."""
    options = {}
    for ref, value in settings.items():
        inst, _, var = ref.partition(".")
        if inst in OPTION_ENGINES:
            options[var] = value
            continue
        if inst not in system.instances:
            raise InputError(f"{ref}: no instance {inst!r} in {system.source}")
        system.instances[inst].parameters[var] = value
    return options


def bound_flags(kpis: Mapping[str, float], F_stat: float) -> dict[str, bool]:
    """``within_<kpi>`` for each bound of requirements 2–4 (strict: min F_dyn > −F_stat), and ``within_all``."""
    from orchestrator.analysis.kpis import bounds, kept_bounds

    kept = kept_bounds({name: kpis.get(name, math.nan) for name in bounds(F_stat)}, F_stat)
    out = {f"within_{name}": bool(ok) for name, ok in kept.items()}
    out["within_all"] = all(out.values())
    return out


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"local:{os.getpid()}"


def run_point(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one point; returns its tidy row (never raises for the point's own failure).

    ``task`` holds ``engine``, ``scenario`` (a name or file as the worker sees it),
    ``stop_time``, ``settings``, ``coords``, ``point_id`` and ``index``.
    """
    from orchestrator.cosim.scenarios import load_scenario

    t0 = time.perf_counter()
    row: dict[str, Any] = {"point_id": task["point_id"], "index": int(task["index"]), **task["coords"]}
    measures: dict[str, float] = {}
    F_stat = None
    error = None
    try:
        if task.get("upload"):
            from orchestrator.sweep.runner import uploaded_scenario

            sc = load_scenario(uploaded_scenario(task["upload"]))
        else:
            sc = load_scenario(task["scenario"])
        options = apply(sc.system, task["settings"])
        if task["engine"] in OPTION_ENGINES:
            measures, F_stat = OPTION_ENGINES[task["engine"]](sc.system, float(task["stop_time"]), options)
        else:
            measures, F_stat = ENGINE_RUNNERS[task["engine"]](sc.system, float(task["stop_time"]))
            bad = [k for k, v in measures.items() if k not in EXTRAS and not math.isfinite(v)]
            if bad:
                error = f"the run diverged: KPIs {', '.join(bad)} are not finite"
    except Exception as exc:  # noqa: BLE001 - a failed point is a row with its error, never a lost sweep
        error = f"{type(exc).__name__}: {exc}".replace("\n", "; ")
    row.update(measures)
    if F_stat is not None:
        row["F_stat"] = F_stat
        if measures:
            row.update(bound_flags(measures, F_stat))
    row.update({"wall_time_s": time.perf_counter() - t0, "worker": _worker_name(), "error": error,
                "settings": json.dumps(task["settings"], sort_keys=True)})
    return row
