"""The sweep studies, one module each: its engine (if it has one of its own), its spec and its report.

* :mod:`~orchestrator.studies.operating_map`: study 1, where adaptive control wins (the
  reference engine; heat maps of the comfort gain and of who keeps the bounds);
* :mod:`~orchestrator.studies.passive_front`: study 2, what puts passive on the front (the
  ``front`` engine; the gaps per rig variant, a tornado chart);
* :mod:`~orchestrator.studies.sag`: study 2, the sag mechanism (the reference engine; with a
  remedy as a labelled extension);
* :mod:`~orchestrator.studies.ordering`: study 2, which rig variant reproduces the paper's
  Section V ordering (the ``ordering`` engine; the variants ranked);
* :mod:`~orchestrator.studies.common`: what their reports share.

Importing this package registers every engine of the bundle (the ``cosim`` and ``reference``
engines of :mod:`orchestrator.sweep.engines` and the studies' own) and every study report
with :mod:`orchestrator.sweep.registry`: the sweep's spec checker imports it once, and the
sweep core knows them only from there. The studies' specs are data, in :data:`SPEC_DIR`;
:data:`COMMANDS` says which of them ``suspension study NAME`` runs.
"""

from __future__ import annotations

from pathlib import Path

# the order they join the registry is the order in which a spec's messages name them
from orchestrator.sweep import engines as _engines  # noqa: F401 - cosim and reference

# isort: split
from orchestrator.studies import operating_map, passive_front, sag

# isort: split
from orchestrator.studies import ordering
from orchestrator.studies.common import write_study_report

#: Where the studies' specs are (package data; each study names its own, e.g. ``operating_map.SPEC``).
SPEC_DIR = Path(__file__).resolve().parents[1] / "data" / "sweeps"
#: ``suspension study NAME``: its title and the specs it runs (in :data:`SPEC_DIR`), in order.
COMMANDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "operating-map": ("Study 1: where adaptive control wins (the operating map)", (operating_map.SPEC,)),
    "passive-front": ("Study 2: what puts passive on the front", (passive_front.SPEC, sag.SPEC, ordering.SPEC)),
}

__all__ = ["COMMANDS", "SPEC_DIR", "write_study_report"]
