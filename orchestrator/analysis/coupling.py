"""Coupling error of the co-simulation: the FMUs against the monolithic rig (no hold).

In the co-simulation the actuator force crosses a communication point and is held over
each step; the reference with ``coupling="continuous"`` integrates actuator and plant
together. Both see the same sampled road and the same voltage, so the difference is the
coupling error alone. ``suspension coupling-study`` prints it for several steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from orchestrator.analysis.kpis import KPI_NAMES, result_kpis
from orchestrator.cosim.scenarios import load_scenario, run_scenario
from orchestrator.reference.setup import reference_run


def coupling_study(scenario: str = "actuator-open-loop", steps: Sequence[float] = (1e-3, 5e-4, 1e-4)) -> pd.DataFrame:
    """Relative KPI differences, co-simulation against the monolithic reference, per step (s)."""
    import math

    from plant_fmu.errors import InputError

    for h in steps:
        if isinstance(h, bool) or not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
            raise InputError(f"coupling study: step {h!r} s is not a positive number of seconds")
    rows = []
    for h in steps:
        sc = load_scenario(scenario)
        sc.system.step = h
        for inst in sc.system.instances.values():  # every FMU's model step: the coupling error at that step
            inst.parameters["dt"] = h
        data = run_scenario(sc).data
        got = result_kpis(data, h)
        want = reference_run(sc, coupling="continuous").kpis()
        for k in KPI_NAMES:
            if want[k] != 0:
                rows.append({"step": h, "kpi": k, "cosim": float(got[k]), "monolithic": want[k],
                             "rel_error": abs(float(got[k]) / want[k] - 1.0)})
    return pd.DataFrame(rows)


def format_coupling(study: pd.DataFrame) -> str:
    wide = study.pivot(index="kpi", columns="step", values="rel_error")
    wide = wide[sorted(wide.columns, reverse=True)]
    wide.columns = [f"{1e3 * c:g} ms" for c in wide.columns]
    return ("relative KPI difference, co-simulation (force held over each step) vs monolithic rig:\n"
            + wide.to_string(float_format=lambda v: f"{v:.2e}"))
