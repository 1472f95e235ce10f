"""Convergence study of the RK4 sub-step count against solve_ivp (docs/model.md, "Integration").

Both integrators see the same sampled inputs held over every 1 ms step, so the study
measures only the integration error inside a step.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from controller_fmu.gains import PAPER_GAINS
from orchestrator.analysis.kpis import KPI_NAMES
from orchestrator.reference.simulator import Passive, StateFeedback, simulate
from plant_fmu.errors import InputError
from plant_fmu.roads import load_road


def _controller(name: str):
    if name == "passive":
        return Passive()
    if name in PAPER_GAINS:
        return StateFeedback(PAPER_GAINS[name])
    raise InputError(f"convergence: unknown controller {name!r}; known: passive, {', '.join(PAPER_GAINS)}")


def substep_study(road_name: str, counts: Sequence[int], controllers: Sequence[str] = ("passive",),
                  rtol: float = 1e-9) -> pd.DataFrame:
    """Relative KPI error of RK4 with each sub-step count against solve_ivp (DOP853, ``rtol``).

    Returns one row per (controller, n_sub, kpi) with ``value``, ``reference`` and
    ``rel_error`` (NaN where the reference is 0, e.g. the force of the passive rig).
    """
    road = load_road(road_name)
    rows = []
    for cname in controllers:
        ctrl = _controller(cname)
        ref = simulate(road, ctrl, integrator="solve_ivp", rtol=rtol).kpis()
        for n in counts:
            got = simulate(road, ctrl, n_sub=n).kpis()
            for k in KPI_NAMES:
                err = abs(got[k] - ref[k]) / abs(ref[k]) if ref[k] != 0 else float("nan")
                rows.append({"road": road_name, "controller": cname, "n_sub": n, "kpi": k,
                             "value": got[k], "reference": ref[k], "rel_error": err})
    return pd.DataFrame(rows)


def format_study(study: pd.DataFrame) -> str:
    worst = study.groupby(["controller", "n_sub"])["rel_error"].max().unstack("controller")
    return ("largest relative KPI error against solve_ivp (rtol 1e-9), by RK4 sub-steps per 1 ms:\n"
            + worst.to_string(float_format=lambda v: f"{v:.2e}"))
