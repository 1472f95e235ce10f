"""Parameter sweeps on Dask: a spec (scenario or reference engine, a grid), one tidy Parquet row per run.

* :mod:`orchestrator.sweep.spec`: the spec file, checked whole (:func:`load_spec`), expanded into
  points with stable ids;
* :mod:`orchestrator.sweep.engines`: what a point runs on a worker (the FMUs, the reference
  simulator, the front study) and the row it returns;
* :mod:`orchestrator.sweep.store`: Parquet parts as points finish, the consolidated table;
* :mod:`orchestrator.sweep.runner`: the Dask loop (:func:`run_sweep`), resume, upload, progress;
* :mod:`orchestrator.studies.passive_front`: the front engine of study 2 (what puts passive on the front);
* :mod:`orchestrator.studies.ordering`: the ordering engine of study 2 (which rig variant reproduces
  the paper's Section V ordering).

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
    "run_point": "orchestrator.sweep.engines",
    "consolidate": "orchestrator.sweep.store",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'orchestrator.sweep' has no attribute {name!r}")
