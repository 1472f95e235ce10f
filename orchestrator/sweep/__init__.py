"""Parameter sweeps on Dask: a spec (a scenario, an engine, a grid), one tidy Parquet row per run.

The core runs any engine and names none:

* :mod:`orchestrator.sweep.spec`: the spec file, checked whole (:func:`load_spec`), expanded into
  points with stable ids;
* :mod:`orchestrator.sweep.registry`: the engines and studies, each joined by name
  (:func:`~orchestrator.sweep.registry.register_engine`, :func:`~orchestrator.sweep.registry.register_study`);
* :mod:`orchestrator.sweep.point`: what a point runs on a worker (:func:`run_point`) and the row it returns;
* :mod:`orchestrator.sweep.store`: Parquet parts as points finish, the consolidated table;
* :mod:`orchestrator.sweep.runner`: the Dask loop (:func:`run_sweep`), resume, progress;
* :mod:`orchestrator.sweep.upload`: the FMUs sent to the workers of a remote scheduler.

The engines: :mod:`orchestrator.sweep.engines` (``cosim``, the FMUs; ``reference``, the
reference simulator) and those of the studies in :mod:`orchestrator.studies` (``front``,
``ordering``), which also hold the studies' reports.

``suspension sweep SPEC.json --out DIR`` is the command (:mod:`orchestrator.cli.sweep`).
"""

from __future__ import annotations

import importlib
from typing import Any

_API = {
    "load_spec": "orchestrator.sweep.spec",
    "spec_from_dict": "orchestrator.sweep.spec",
    "SweepSpec": "orchestrator.sweep.spec",
    "point_id": "orchestrator.sweep.spec",
    "run_sweep": "orchestrator.sweep.runner",
    "run_point": "orchestrator.sweep.point",
    "consolidate": "orchestrator.sweep.store",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'orchestrator.sweep' has no attribute {name!r}")
