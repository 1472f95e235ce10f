"""What one sweep point runs, on a Dask worker: :func:`run_point`, its engine, the tidy row it returns.

:func:`run_point` is the task: it never raises for a point's own failure (a refused step, a
divergence, a bad value), it returns the tidy row with the error instead. The engine comes
from the registry (:mod:`orchestrator.sweep.registry`); the runner sends it with the task,
so that a worker imports the engine's module (and the engine joins the worker's registry) as
it unpickles it.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping
from typing import Any

from orchestrator.sweep.registry import Engine, option_instances
from orchestrator.sweep.registry import engine as registered_engine
from plant_fmu.errors import InputError


def apply(system, settings: Mapping[str, Any]) -> dict[str, Any]:
    """Set ``instance.parameter`` values on ``system``; returns the engine's options (``front.*``, ``ordering.*``)."""
    options = {}
    pseudo = option_instances()
    for ref, value in settings.items():
        inst, _, var = ref.partition(".")
        if inst in pseudo:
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


def run_point(task: Mapping[str, Any], engine: Engine | None = None) -> dict[str, Any]:
    """Run one point; returns its tidy row (never raises for the point's own failure).

    ``task`` holds ``engine``, ``scenario`` (a name or file as the worker sees it),
    ``stop_time``, ``settings``, ``coords``, ``point_id`` and ``index``; ``engine`` is the
    registered engine of that name (default: looked up in this process's registry).
    """
    from orchestrator.cosim.scenarios import load_scenario

    t0 = time.perf_counter()
    row: dict[str, Any] = {"point_id": task["point_id"], "index": int(task["index"]), **task["coords"]}
    measures: dict[str, float] = {}
    F_stat = None
    error = None
    try:
        if engine is None:
            engine = registered_engine(task["engine"])
        if task.get("upload"):
            from orchestrator.sweep.upload import uploaded_scenario

            sc = load_scenario(uploaded_scenario(task["upload"]))
        else:
            sc = load_scenario(task["scenario"])
        options = apply(sc.system, task["settings"])
        measures, F_stat = engine.run(sc.system, float(task["stop_time"]), options)
        if engine.extras is not None:
            bad = [k for k, v in measures.items() if k not in engine.extras and not math.isfinite(v)]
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
