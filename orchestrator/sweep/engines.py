"""The two engines every scenario runs on: the FMUs (``cosim``) and the reference simulator (``reference``).

* ``cosim``: the scenario's system through the co-simulation master (the FMUs), prepared as
  ``suspension run SCENARIO --set ...`` prepares it (:mod:`orchestrator.cosim.prepare`);
* ``reference``: the same system in the reference simulator with the master's semantics
  (``coupling="held"``, the controller stepped on the plant's true states), much faster than
  the FMUs; every FMU parameter of the road, plant, actuator and controller is mapped to the
  simulator's parameter objects exactly as the FMUs read them
  (:func:`orchestrator.reference.setup.reference_setup`).

Both join the sweep's registry (:mod:`orchestrator.sweep.registry`) when this module is
imported; the studies' engines (:mod:`orchestrator.studies`) build on the reference one.
Besides the KPIs a row has the bound flags of :func:`orchestrator.analysis.kpis.bounds` for
the point's own static wheel load, ``x_cw_mean`` (the sag), ``lift_off_share`` (share of
samples with the tire lifted, F_dyn = -F_stat), and the mean scheduling parameters
``q_fdyn_mean``/``q_susp_mean`` where a controller runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from orchestrator.reference.controllers import TrueStateController
from orchestrator.reference.setup import declared, fmu_values, reference_setup
from orchestrator.sweep.registry import Engine, option_instances, register_engine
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
    options = option_instances()  # the settings of an engine's options are no parameters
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
        if inst in options:
            continue
        if inst in REFERENCE_PARAMETERS and var not in REFERENCE_PARAMETERS[inst]:
            problems.append(f"{ref} has no counterpart in the reference simulator (true states, no sensor noise); "
                            "use engine 'cosim'")
    return problems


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
    params = {n: v for n, v in declared(instance).items() if v.causality == "parameter"}
    if name not in params:
        close = difflib.get_close_matches(name, list(params), n=5, cutoff=0.6)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise InputError(f"{where}: {instance} has no parameter {name!r}{hint}")
    return {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}[params[name].kind]


def _extras(x_cw: np.ndarray, f_dyn: np.ndarray, F_stat: float, q_fdyn=None, q_susp=None) -> dict[str, float]:
    from orchestrator.analysis.kpis import lift_off_share

    return {"x_cw_mean": float(np.mean(x_cw)),
            "lift_off_share": float(lift_off_share(f_dyn, F_stat)),
            "q_fdyn_mean": float(np.mean(q_fdyn)) if q_fdyn is not None and len(q_fdyn) else math.nan,
            "q_susp_mean": float(np.mean(q_susp)) if q_susp is not None and len(q_susp) else math.nan}


def plant_F_stat(system) -> float:
    """Static wheel load (m_c + m_w) g of the system's plant, N."""
    p = fmu_values("plant", system.instances["plant"].parameters) if "plant" in system.instances else {}
    return (float(p.get("m_c", 94.38)) + float(p.get("m_w", 23.92))) * float(p.get("g", 9.81))


def run_reference(system, stop_time: float, options: Mapping[str, Any] | None = None) -> tuple[dict[str, float], float]:
    """KPIs and extras of one reference run of ``system``; and its F_stat (the engine has no ``options``)."""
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


def run_cosim(prepared, options: Mapping[str, Any] | None = None) -> tuple[dict[str, float], float]:
    """KPIs and extras of one co-simulation of a prepared run (the FMUs); and its F_stat (the engine has no
    ``options``)."""
    from orchestrator.analysis.kpis import KPI_COLUMNS, result_kpis

    system = prepared.system
    record = list(KPI_COLUMNS.values())
    # a controller of your own may have no scheduling parameters: their means are then NaN
    scheduled = {"controller.q_fdyn", "controller.q_susp"} <= set(prepared.columns())
    if scheduled:
        record += ["controller.q_fdyn", "controller.q_susp"]
    d = prepared.run(record=record).data
    kp = result_kpis(d, system.step)
    if kp is None:
        raise InputError(f"{system.source}: the system lacks the plant and actuator signals the KPIs need")
    F_stat = plant_F_stat(system)
    q = (d["controller.q_fdyn"].to_numpy(), d["controller.q_susp"].to_numpy()) if scheduled else (None, None)
    kp.update(_extras(d["plant.x_cw"].to_numpy(), d["plant.F_dyn"].to_numpy(), F_stat, *q))
    return kp, F_stat


def reference_type(system, instance: str, name: str, where: str) -> str:
    """The engine hook of :func:`reference_variable_type`: settings typed from the model code."""
    return reference_variable_type(instance, name, where)


def reference_engine_problems(system, refs) -> list[tuple[str, str]]:
    """The engine hook of :func:`reference_problems`: each problem against the spec's field ``engine``."""
    return [("engine", msg) for msg in reference_problems(system, refs)]


def _reference(prepared, options: Mapping[str, Any]) -> tuple[dict[str, float], float]:
    return run_reference(prepared.system, prepared.stop_time, options)


COSIM = register_engine(Engine("cosim", run_cosim, extras=EXTRAS))
REFERENCE = register_engine(Engine("reference", _reference, variable_type=reference_type,
                                   problems=reference_engine_problems, extras=EXTRAS))
