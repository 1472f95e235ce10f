"""Study 2, what puts passive on the front: the front engine and its report (``suspension study passive-front``).

The spec (``orchestrator/data/sweeps/passive_front.json``, :data:`SPEC`) runs one rig
variant at a time. The front engine (``"engine": "front"``, :func:`run_front`): one point is
one variant of the rig, expressed through the parameters of the scenario's system (plant
parameters, damper table, actuator matrices, road waviness) and the options ``front.*``
(:data:`FRONT_OPTIONS`). On the reference simulator with the true states (``simulate_batch``,
compiled; the same coupling as the shipped front):

1. the road is rescaled so that the variant's passive rig gives ‖F_dyn‖_rms =
   ``target_F_dyn_rms`` (320 N: "P1 recalibrated per variant");
2. the front's gains (``orchestrator/data/redesign.json``, every ``stride``-th of the 1733;
   with ``gains = "redesigned"`` the LQR of each front weight recomputed on the variant's
   plant) run on that road and on it scaled by ``check_scale`` (P1+25 %);
3. ``gap`` = 1 - (best LQR comfort with ‖F_dyn‖_rms ≤ passive's) / passive comfort;
   ``gap_check`` = 1 - (best LQR comfort with ‖F_dyn‖_rms ≤ F_stat/3 on the scaled road) /
   passive comfort there. Positive: an LQR beats passive; negative: passive is on (or
   beyond) the front.

Comfort is ‖ẍ_c,comf‖_rms, or ‖ẍ_c‖_rms with ``comfort = "unfiltered"``. The report
(:func:`passive_front_report`): the table of the exploratory run reproduced and a tornado chart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.datafiles import DESIGN_FILE
from orchestrator.reference.setup import reference_setup
from orchestrator.results import write_csv, write_text
from orchestrator.studies.common import md_table
from orchestrator.sweep.engines import reference_engine_problems, reference_type
from orchestrator.sweep.registry import Engine, Option, Study, register_engine, register_study
from plant_fmu.errors import InputError

#: The study's spec, in :data:`orchestrator.studies.SPEC_DIR` (without ``.json``).
SPEC = "passive_front"

#: Options of the front engine (pseudo-instance ``front``).
FRONT_OPTIONS: dict[str, Option] = {
    "gains": Option(str, "shipped", "'shipped': the front's gains as shipped; 'redesigned': the LQR of each of the "
                                    "front's weights recomputed on the variant's plant", ("shipped", "redesigned")),
    "comfort": Option(str, "filtered", "'filtered': ‖ẍ_c,comf‖_rms (6); 'unfiltered': ‖ẍ_c‖_rms",
                      ("filtered", "unfiltered")),
    "target_F_dyn_rms": Option(float, 320.0, "passive ‖F_dyn‖_rms the road is recalibrated to, N"),
    "check_scale": Option(float, 1.25, "the road scale of the second check (P1+25 %)"),
    "stride": Option(int, 4, "every stride-th gain of the front is simulated (1: all 1733)"),
}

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


def single_thread() -> None:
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
    opt = FRONT.option_values(options)
    single_thread()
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


def _run(prepared, options: Mapping[str, Any]) -> tuple[dict[str, float], None]:
    return run_front(prepared.system, prepared.stop_time, options), None  # a row of gaps: no bound flags of its own


def front_problems(system, refs) -> list[tuple[str, str]]:
    """Why the front engine cannot run ``system`` with the settings ``refs``: (spec field, message) each."""
    out = []
    if "controller" in system.instances:
        out.append(("scenario", "the front engine simulates the front's LQR gains and passive itself; give a passive "
                                "scenario (e.g. passive-P1)"))
    return out + reference_engine_problems(system, refs)


FRONT = register_engine(Engine("front", _run, options=FRONT_OPTIONS, variable_type=reference_type,
                               problems=front_problems))


# --- the report ---------------------------------------------------------------------------------

#: The exploratory run of the issue (gap on P1, and best LQR within 386.8 N on ×1.25 vs passive), in %; the
#: issue writes pairs of variants as "A / B  gap_A / gap_B, check_A / check_B".
ISSUE_TABLE: dict[str, tuple[float, float]] = {
    "default": (3.4, -5.9),
    "ideal actuator": (4.4, -6.4),
    "no 4 ms delay": (4.0, -6.4),
    "linear damper 500 N s/m (gains redesigned)": (8.6, -1.7),
    "linear damper 825 N s/m (gains redesigned)": (6.9, -2.6),
    "unfiltered comfort": (2.4, -6.2),
    "d_w = 0": (3.0, -5.5),
    "no lift-off": (3.4, -6.0),
    "waviness 2.5": (11.0, -0.2),  # the issue: "waviness 2.5 / 1.5 +11.0 / −1.8, −0.2 / −10.9"
    "waviness 1.5": (-1.8, -10.9),
    "linear 500 + waviness 2.5": (22.0, 9.2),
    "linear 500 + waviness 2.5 + ideal actuator": (23.0, 12.7),
}


def front_table(rows: pd.DataFrame) -> pd.DataFrame:
    """The variants' gaps in %, beside the issue's exploratory measurements."""
    t = rows[["variant", "gap", "gap_check", "road_scale", "passive_comfort", "lqr_comfort", "lqr_F_dyn_rms",
              "passive_F_dyn_rms_check", "n_gains", "error"]].copy()
    t["gap_pct"] = 100 * t["gap"]
    t["gap_check_pct"] = 100 * t["gap_check"]
    t["issue_gap_pct"] = [ISSUE_TABLE.get(v, (math.nan, math.nan))[0] for v in t["variant"]]
    t["issue_gap_check_pct"] = [ISSUE_TABLE.get(v, (math.nan, math.nan))[1] for v in t["variant"]]
    return t


def tornado_figure(t: pd.DataFrame):
    """The tornado chart as a matplotlib figure (see :func:`plot_tornado`)."""
    from orchestrator.report.figures import pyplot

    plt = pyplot()
    base = t[t["variant"] == "default"].iloc[0]
    v = t[t["variant"] != "default"].copy()
    v["d1"] = v["gap_pct"] - base["gap_pct"]
    v["d2"] = v["gap_check_pct"] - base["gap_check_pct"]
    v = v.reindex(v["d1"].abs().sort_values().index)
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.45 * len(v) + 1.8), sharey=True)
    panels = ((axes[0], "d1", "gap on P1 (best LQR at passive's ‖F_dyn‖_rms)", base["gap_pct"]),
              (axes[1], "d2", "P1 ×1.25: best LQR within F_stat/3 vs passive", base["gap_check_pct"]))
    for ax, col, title, ref in panels:
        vals = v[col].to_numpy(dtype=float)
        ax.barh(range(len(v)), vals, color=["tab:green" if x > 0 else "tab:red" for x in vals])
        for i, x in enumerate(vals):
            if np.isfinite(x):
                ax.text(x, i, f" {x:+.1f}", va="center", ha="left" if x >= 0 else "right", fontsize=7)
        ax.axvline(0, color="k", lw=0.8)
        ax.margins(x=0.12)
        ax.set_title(f"{title}\nchange against the default ({ref:+.1f} %)", fontsize=9)
        ax.set_xlabel("change of the gap [percentage points]")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(range(len(v)), v["variant"], fontsize=8)
    fig.suptitle("What puts passive on the front: one rig variant at a time (P1 recalibrated to 320 N passive)")
    fig.tight_layout()
    return fig


def plot_tornado(t: pd.DataFrame, path: Path) -> Path:
    """Tornado chart: each variant's change of both gaps against the default rig, in percentage points."""
    from orchestrator.report.figures import save_figure

    return save_figure(tornado_figure(t), path)


def passive_front_report(spec, rows: pd.DataFrame, out: Path, wall: float | None = None) -> dict[str, Path]:
    """The table of the issue reproduced, the tornado chart and ``passive_front.md``."""
    out = Path(out)
    t = front_table(rows)
    files = {"table": write_csv(out / "passive_front_table.csv", t)}
    files["tornado"] = plot_tornado(t, out / "figures" / "tornado.png")
    stride = spec.fixed.get("front.stride", 4)
    show = pd.DataFrame({
        "variant": t["variant"],
        "gap P1 [%]": t["gap_pct"].round(1), "issue [%]": t["issue_gap_pct"],
        "×1.25: best LQR within 386.8 N vs passive [%]": t["gap_check_pct"].round(1),
        "issue [%] ": t["issue_gap_check_pct"],
        "P1 scale for 320 N": t["road_scale"].round(4),
        "passive ‖F_dyn‖_rms ×1.25 [N]": t["passive_F_dyn_rms_check"].round(1),
    })
    base = t[t["variant"] == "default"]
    base_gap = float(base["gap_pct"].iloc[0]) if len(base) else math.nan
    base_chk = float(base["gap_check_pct"].iloc[0]) if len(base) else math.nan
    ranked = t[t["variant"] != "default"].assign(d=lambda f: f["gap_pct"] - base_gap).sort_values("d", ascending=False)
    top = ", ".join(f"{r.variant} ({r.d:+.1f} pp)" for r in ranked.head(3).itertuples())
    small = ranked[ranked["d"].abs() < 1.0]["variant"].tolist()
    positive_check = t[t["gap_check_pct"] > 0]["variant"].tolist()
    dev = (t["gap_pct"] - t["issue_gap_pct"]).abs()
    dev_chk = (t["gap_check_pct"] - t["issue_gap_check_pct"]).abs()
    lines = ["# Study 2: what puts passive on the front", "", spec.description, "",
             f"Every {stride}-th gain of the shipped front ({int(t['n_gains'].max())} gains per variant), each "
             "variant's P1 recalibrated so that its passive rig gives ‖F_dyn‖_rms = 320 N; the gap is "
             "1 − (comfort of the best LQR with ‖F_dyn‖_rms ≤ passive's) / passive comfort, and on P1 ×1.25 the "
             "best LQR within F_stat/3 = 386.8 N against passive. Positive: an LQR beats passive." +
             (f" Sweep wall time {wall:.0f} s." if wall else ""), "",
             md_table(show), "",
             "![tornado](figures/tornado.png)", "",
             "## What the data show", "",
             f"On the default rig the best LQR that does not load the wheel more than passive is only "
             f"{base_gap:+.1f} % more comfortable than passive on P1, and on P1 ×1.25 the best LQR that keeps the "
             f"wheel-load bound is {base_chk:+.1f} % against passive (which itself breaks the bound there): passive "
             f"sits on the front. The variants that move the gap most are {top}. "
             + (f"Barely moving it (under 1 pp): {', '.join(small)}. " if small else "")
             + ("Only " + ", ".join(positive_check) + " bring an LQR within the bound on ×1.25 that beats passive. "
                if positive_check else "No single variant brings an LQR within the bound on ×1.25 that beats "
                                        "passive. ")
             + f"Against the issue's exploratory numbers the largest difference is {dev.max():.1f} pp on P1 and "
               f"{dev_chk.max():.1f} pp on ×1.25 (the issue used all 1733 gains; here every {stride}-th, which "
               "can only make the best LQR slightly worse).", ""]
    files["report"] = write_text(out / "passive_front.md", "\n".join(lines) + "\n")
    return files


STUDY = register_study(Study("passive-front", passive_front_report))
