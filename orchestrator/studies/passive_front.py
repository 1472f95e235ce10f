"""The front engine: how far the Pareto front's LQR gains beat passive on one rig variant (study 2).

One point is one variant of the rig, expressed through the parameters of the scenario's
system (plant parameters, damper table, actuator matrices, road waviness) and the options
``front.*`` (:data:`orchestrator.sweep.spec.FRONT_OPTIONS`). On the reference simulator with
the true states (``simulate_batch``, compiled; the same coupling as the shipped front):

1. the road is rescaled so that the variant's passive rig gives ‖F_dyn‖_rms =
   ``target_F_dyn_rms`` (320 N: "P1 recalibrated per variant");
2. the front's gains (``orchestrator/data/redesign.json``, every ``stride``-th of the 1733;
   with ``gains = "redesigned"`` the LQR of each front weight recomputed on the variant's
   plant) run on that road and on it scaled by ``check_scale`` (P1+25 %);
3. ``gap`` = 1 - (best LQR comfort with ‖F_dyn‖_rms ≤ passive's) / passive comfort;
   ``gap_check`` = 1 - (best LQR comfort with ‖F_dyn‖_rms ≤ F_stat/3 on the scaled road) /
   passive comfort there. Positive: an LQR beats passive; negative: passive is on (or
   beyond) the front.

Comfort is ‖ẍ_c,comf‖_rms, or ‖ẍ_c‖_rms with ``comfort = "unfiltered"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from plant_fmu.errors import InputError

DESIGN_FILE = Path(__file__).resolve().parents[1] / "data" / "redesign.json"

#: Measures of a front row.
FRONT_MEASURES = ("road_scale", "passive_comfort", "passive_F_dyn_rms", "lqr_comfort", "lqr_F_dyn_rms", "gap",
                  "passive_comfort_check", "passive_F_dyn_rms_check", "lqr_comfort_check", "lqr_F_dyn_rms_check",
                  "gap_check", "passive_within_check", "n_gains", "F_stat")


def front_gains(stride: int = 1, plant=None, redesign: bool = False) -> np.ndarray:
    """The shipped front's gains (every ``stride``-th), or the LQR of its weights on ``plant``."""
    from orchestrator.cosim.master import read_json

    front = read_json(DESIGN_FILE)["front"]
    K = np.array([front[f"k{i}"] for i in range(1, 5)], dtype=float).T[::stride]
    if not redesign:
        return K
    from orchestrator.design.lqr import lqr_gain

    eta = np.array([front[f"log10_{w}"] for w in ("q_xdd_c", "q_F_dyn", "q_x_cw")], dtype=float).T[::stride]
    out = []
    for le in eta:
        try:
            k, _, _ = lqr_gain(10.0 ** le, plant)
        except Exception:  # noqa: BLE001 - weights without a stabilising Riccati solution give no design
            continue
        if np.all(np.isfinite(k)):
            out.append(k)
    if not out:
        raise InputError("front: no weight of the front gives an LQR design on this plant")
    return np.array(out)


def batch_kpis(road, K: np.ndarray, plant, actuator, scale: float, comfort: str = "filtered",
               chunk: int = 32) -> dict[str, np.ndarray]:
    """KPIs of every gain row of ``K`` on ``road`` × ``scale``; ``comfort`` picks the comfort measure."""
    from orchestrator.reference.simulator import simulate_batch

    if comfort == "filtered":
        t = simulate_batch(road, K, plants=plant, actuator=actuator, road_scale=scale, chunk=chunk)
        return {c: t[c].to_numpy() for c in t.columns}
    # ‖ẍ_c‖_rms needs the signal, which simulate_batch does not return: its chunk loop, with the signals
    from orchestrator.analysis.kpis import KPI_SIGNALS, compute_kpis
    from orchestrator.reference import simulator as sim

    mode = sim._check_setup(road, sim.DEFAULT_SUBSTEPS, "continuous")
    rec = np.array([sim._IDX[s] for s in KPI_SIGNALS])
    parts: dict[str, list[np.ndarray]] = {}
    for start in range(0, len(K), chunk):
        k = np.ascontiguousarray(K[start:start + chunk])
        out = sim._run_batch(road, k, [plant], actuator, np.full(len(k), scale), sim.DEFAULT_SUBSTEPS, mode, None,
                             rec)
        sig = {s: out[:, j, :] for j, s in enumerate(KPI_SIGNALS)}
        kp = compute_kpis(sig, road.dt)
        kp["xdd_c_comf_rms"] = np.sqrt(np.mean(sig["xdd_c"] ** 2, axis=-1))
        for name, v in kp.items():
            parts.setdefault(name, []).append(np.asarray(v))
    return {name: np.concatenate(v) for name, v in parts.items()}


def calibrate_scale(road, plant, actuator, target: float, tol: float = 1e-6, max_iter: int = 12,
                    kpi: str = "F_dyn_rms") -> float:
    """The road scale at which the passive rig's ``kpi`` (‖F_dyn‖_rms by default) equals ``target``
    (secant on the scale)."""
    zero = np.zeros((1, 4))

    def f(s: float) -> float:
        return float(batch_kpis(road, zero, plant, actuator, s)[kpi][0]) - target

    s0, f0 = 1.0, f(1.0)
    if not math.isfinite(f0) or f0 + target <= 0:
        raise InputError(f"recalibrating the road: the passive rig gives no finite {kpi} on it")
    s1 = target / (f0 + target)
    f1 = f(s1)
    for _ in range(max_iter):
        if abs(f1) <= tol * target:
            return s1
        if f1 == f0:
            break
        s0, s1, f0 = s1, s1 - f1 * (s1 - s0) / (f1 - f0), f1
        f1 = f(s1)
    if abs(f1) > 1e-3 * target:
        raise InputError(f"recalibrating the road: could not reach {kpi} = {target:g} (got {f1 + target:.4g})")
    return s1


def _best(comfort: np.ndarray, f_dyn: np.ndarray, limit: float) -> tuple[float, float]:
    ok = np.isfinite(comfort) & np.isfinite(f_dyn) & (f_dyn <= limit)
    if not ok.any():
        return math.nan, math.nan
    i = int(np.flatnonzero(ok)[np.argmin(comfort[ok])])
    return float(comfort[i]), float(f_dyn[i])


def _single_thread() -> None:
    """On a Dask worker: one numba thread (the workers share the cores)."""
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return
    import numba

    numba.set_num_threads(1)


def run_front(system, stop_time: float, options: Mapping[str, Any]) -> dict[str, float]:
    """The measures of one variant (:data:`FRONT_MEASURES`); see the module docstring."""
    from orchestrator.sweep.engines import reference_setup
    from orchestrator.sweep.spec import FRONT_OPTIONS

    opt = {k: v[1] for k, v in FRONT_OPTIONS.items()}
    opt.update(options)
    _single_thread()
    road, _, plant, actuator, n_sub = reference_setup(system, stop_time)
    if n_sub != 3:
        raise InputError("front: plant.n_sub is fixed at the simulator's 3 sub-steps for the front's gains")
    scale = calibrate_scale(road, plant, actuator, float(opt["target_F_dyn_rms"]))
    K = front_gains(int(opt["stride"]), plant, opt["gains"] == "redesigned")
    K = np.vstack([np.zeros((1, 4)), K])  # row 0: passive (no force)
    limit = plant.F_stat / 3.0
    base = batch_kpis(road, K, plant, actuator, scale, opt["comfort"])
    check = batch_kpis(road, K, plant, actuator, scale * float(opt["check_scale"]), opt["comfort"])
    pc, pf = float(base["xdd_c_comf_rms"][0]), float(base["F_dyn_rms"][0])
    lc, lf = _best(base["xdd_c_comf_rms"][1:], base["F_dyn_rms"][1:], pf)
    cc, cf = float(check["xdd_c_comf_rms"][0]), float(check["F_dyn_rms"][0])
    kc, kf = _best(check["xdd_c_comf_rms"][1:], check["F_dyn_rms"][1:], limit)
    return {"road_scale": scale, "passive_comfort": pc, "passive_F_dyn_rms": pf, "lqr_comfort": lc,
            "lqr_F_dyn_rms": lf, "gap": 1.0 - lc / pc, "passive_comfort_check": cc, "passive_F_dyn_rms_check": cf,
            "lqr_comfort_check": kc, "lqr_F_dyn_rms_check": kf, "gap_check": 1.0 - kc / cc,
            "passive_within_check": float(cf <= limit), "n_gains": float(len(K) - 1), "F_stat": plant.F_stat}
