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


def split_options(settings: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A point's settings as ``(instance.parameter settings, the engine's options)`` (``front.*``, ``ordering.*``)."""
    pseudo = option_instances()
    options = {ref.partition(".")[2]: v for ref, v in settings.items() if ref.partition(".")[0] in pseudo}
    return {ref: v for ref, v in settings.items() if ref.partition(".")[0] not in pseudo}, options


def prepare_point(task: Mapping[str, Any], engine: Engine):
    """The point's run, prepared as every run is (:func:`~orchestrator.cosim.prepare.prepare`): its
    scenario, its settings, its stop time; and the engine's options. An engine that types its
    settings itself (the reference simulator's) runs without the FMU files."""
    from orchestrator.cosim.prepare import prepare
    from orchestrator.cosim.scenarios import load_scenario

    if task.get("upload"):
        from orchestrator.sweep.upload import uploaded_scenario

        sc = load_scenario(uploaded_scenario(task["upload"]))
    else:
        sc = load_scenario(task["scenario"])
    settings, options = split_options(task["settings"])
    run = prepare(sc, settings, stop_time=float(task["stop_time"]), where="set",
                  fmus=engine.variable_type is None, variable_type=engine.variable_type)
    return run, options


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
    t0 = time.perf_counter()
    row: dict[str, Any] = {"point_id": task["point_id"], "index": int(task["index"]), **task["coords"]}
    measures: dict[str, float] = {}
    F_stat = None
    error = None
    try:
        if engine is None:
            engine = registered_engine(task["engine"])
        prepared, options = prepare_point(task, engine)
        measures, F_stat = engine.run(prepared, options)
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
