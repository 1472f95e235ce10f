"""Interpolation performance (Section IV-D, Fig. 11): the gains (17) for quantised scheduling
parameters, each simulated as a fixed state feedback on one road, with the bound checks.

The grid covers ``q_fdyn, q_susp ∈ [0, 1]``; the paper's carpet plots are its three edges
``k_comf ↔ k_safe`` (q_susp = 0), ``k_comf ↔ k_susp`` (q_fdyn = 0) and
``k_safe ↔ k_susp`` (q_fdyn = 1). The whole grid is simulated too, to check that the edges
bound the interior, as the paper states.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from controller_fmu.controller import adaptive_gain
from orchestrator.analysis.kpis import X_CW_STD_LIMIT  # noqa: F401 - the ‖x_cw‖_std bound of Fig. 11, re-exported
from plant_fmu.errors import InputError


def interpolation_bounds(F_stat: float) -> dict[str, tuple[str, float]]:
    """The bounds every interpolated gain is checked against: those of requirements 2–4
    (:func:`orchestrator.analysis.kpis.bounds`, ‖x_cw‖_std ≤ x̄_cw/3 of Fig. 11 among them)."""
    from orchestrator.analysis.kpis import bounds

    return bounds(F_stat)


def interpolation_study(gains: dict, road: str = "P1", levels: int = 11, plant=None,
                        progress=None) -> pd.DataFrame:
    """KPIs of ``k_adp(q_fdyn, q_susp)`` on a ``levels × levels`` grid; one row per grid point.

    Columns: ``q_fdyn, q_susp, edge`` (``comf-safe``, ``comf-susp``, ``safe-susp`` or empty for
    the interior), the four gains ``k1..k4``, every KPI, ``lift_off_share``, ``ok_<bound>`` per
    bound and ``within_bounds``; on a Gaussian road also ``passive_lift_off_share``, against
    which min F_dyn is judged there (SPEC, "Road inputs").
    """
    from orchestrator.reference.simulator import simulate_batch
    from plant_fmu.parameters import QuarterCarParameters
    from plant_fmu.roads import load_road

    if not isinstance(levels, int) or isinstance(levels, bool) or levels < 2:
        raise InputError(f"interpolation levels: {levels!r} must be an integer >= 2")
    missing = [n for n in ("k_comf", "k_safe", "k_susp") if n not in gains]
    if missing:
        raise InputError(f"interpolation: gain set lacks {', '.join(missing)}")
    plant = plant or QuarterCarParameters()
    q = np.linspace(0.0, 1.0, levels)
    rows = []
    for qf in q:
        for qs in q:
            edge = ("comf-safe" if qs == 0.0 else "comf-susp" if qf == 0.0 else
                    "safe-susp" if qf == 1.0 else "")
            rows.append({"q_fdyn": qf, "q_susp": qs, "edge": edge,
                         "k": adaptive_gain(gains["k_comf"], gains["k_safe"], gains["k_susp"], qf, qs)})
    K = np.array([r.pop("k") for r in rows])
    rd = load_road(road)
    kpis = simulate_batch(rd, K, plants=plant, progress=progress)
    out = pd.DataFrame(rows)
    for i in range(4):
        out[f"k{i + 1}"] = K[:, i]
    out = pd.concat([out, kpis.reset_index(drop=True)], axis=1)
    from orchestrator.analysis.kpis import gaussian_road, kept_bounds

    if gaussian_road(road):  # min F_dyn reads "no more lift-off than passive" there
        passive = simulate_batch(rd, np.zeros((1, 4)), plants=plant)
        out["passive_lift_off_share"] = float(passive["lift_off_share"].iloc[0])
    ok = np.ones(len(out), dtype=bool)
    for name, kept in kept_bounds(out, plant.F_stat, out.get("passive_lift_off_share")).items():
        out[f"ok_{name}"] = kept
        ok &= kept
    out["within_bounds"] = ok
    return out
