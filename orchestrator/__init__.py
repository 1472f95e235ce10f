"""Everything around the FMUs, in subpackages by job.

* :mod:`orchestrator.cosim`: the co-simulation master on fmpy, systems and scenarios as
  data, one way to prepare a run (:mod:`orchestrator.cosim.prepare`); exchange with other
  tools (SSP, OSP, the container FMU) in :mod:`orchestrator.cosim.exchange`;
* :mod:`orchestrator.fmubuild`: making the FMUs (build, runtime, documentation, freshness);
* :mod:`orchestrator.reference`: the monolithic reference simulator (compiled with numba);
* :mod:`orchestrator.analysis`: performance measures (KPIs) and studies (convergence,
  coupling, calibration, estimation);
* :mod:`orchestrator.design`: the offline design toolchain (LQR, circle criterion, CQLF,
  NSGA-II, interpolation, estimator tuning);
* :mod:`orchestrator.report`: figures and the Section V report;
* :mod:`orchestrator.cli`: the ``suspension`` command.

The main entry points are importable from here; each is loaded on first use, so that
``import orchestrator`` stays light. A scenario is changed through checked calls only
(``load_scenario(name, stop_time=..., settings={...})``, ``Scenario.set``); a result carries its
KPIs with their units (``result.kpis``), the units of its columns (``result.units``) and in its
``meta`` what its run used (docs/python.md).
"""

from __future__ import annotations

import importlib
from typing import Any

_API = {
    "run_scenario": "orchestrator.cosim.scenarios",
    "load_scenario": "orchestrator.cosim.scenarios",
    "prepare": "orchestrator.cosim.prepare",
    "reference_run": "orchestrator.reference.setup",
    "Execution": "orchestrator.cosim.master",
    "load_system": "orchestrator.cosim.master",
    "CoSimulationError": "orchestrator.cosim.master",
    "CoSimulationInterrupted": "orchestrator.cosim.execution",
    "RunResult": "orchestrator.cosim.execution",
    "Scenario": "orchestrator.cosim.scenarios",
    "simulate": "orchestrator.reference.simulator",
    "simulate_batch": "orchestrator.reference.simulator",
    "compute_kpis": "orchestrator.analysis.kpis",
    "kpi_table": "orchestrator.analysis.kpis",
    "result_kpis": "orchestrator.analysis.kpis",
    "KpiRecorder": "orchestrator.analysis.kpis",
    "KpiValues": "orchestrator.analysis.kpis",
    "kpi_units": "orchestrator.analysis.kpis",
    "ResultWriter": "orchestrator.results",
    "time_series_figure": "orchestrator.report.figures",
    "plot_time_series": "orchestrator.report.figures",
    "load_road": "plant_fmu.roads",
    "gain_set": "controller_fmu.gains",
    "PAPER_GAINS": "controller_fmu.gains",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'orchestrator' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
