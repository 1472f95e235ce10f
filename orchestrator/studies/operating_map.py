"""Reports of the sweep studies: figures and Markdown from a sweep's rows (``suspension sweep SPEC --report``).

* ``operating-map`` (study 1, ``orchestrator/data/sweeps/operating_map.json``): ISO 8608
  classes A–E × speeds × chassis mass, every controller on the true states. Heat maps of
  (a) the comfort gain of the adaptive controller over the most comfortable fixed controller
  that keeps every bound, and (b) who keeps the bounds at all.
* ``passive-front`` (study 2, ``passive_front.json``): what puts passive on the LQR front,
  one rig variant at a time; the table of the issue reproduced and a tornado chart.
* ``ordering`` (study 2, ``ordering.json``): the combination search, which combination of
  rig variants reproduces the paper's Section V findings on P1, P2 and P1+25 %; a ranked
  table and a chart of the findings each variant reproduces.
* ``sag`` (study 2, ``sag.json``): the sag mechanism, mean deflection and q_susp against the
  gain set and the damper asymmetry; with, as a labelled extension beyond the paper, a remedy
  (integral action on the static deflection) measured against it.

"Keeps every bound" on the random roads follows SPEC: ‖F_dyn‖_rms ≤ F_stat/3 (the plant's own
F_stat), max|x_cw| ≤ 5 cm, ‖F‖_rms ≤ 800 N, max|F| ≤ 4 kN, and, for min F_dyn > -F_stat, no more
lift-off than the passive rig on the same road (the Gaussian roads lift the tire even there).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.report.figures import pyplot, save_figure
from orchestrator.results import write_csv, write_text

#: Controllers of the operating map that adapt; every other one is "fixed".
ADAPTIVE = ("adaptive/paper", "adaptive/redesigned")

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


def _md_table(frame: pd.DataFrame) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "" if math.isnan(v) else f"{v:.4g}"
        return str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(map(cell, frame.columns)) + " |", "|" + "---|" * len(frame.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def _pct(x: float, digits: int = 1) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:+.{digits}f} %"


# --- study 1: the operating map ---------------------------------------------------------------

def keeps_bounds(rows: pd.DataFrame, keys: list[str], controller: str = "controller") -> pd.Series:
    """Per row: every bound kept (:func:`orchestrator.analysis.kpis.kept_bounds` with the row's own F_stat),
    min F_dyn read as no more lift-off than passive on the same road (``keys``), and no error."""
    from orchestrator.analysis.kpis import F_STAT_DEFAULT, kept_bounds

    passive = rows[rows[controller] == "passive"].set_index(keys)["lift_off_share"]
    ref = pd.Series(rows.set_index(keys).index.map(passive), index=rows.index)
    f_stat = rows["F_stat"] if "F_stat" in rows else F_STAT_DEFAULT
    kept = kept_bounds(rows, f_stat, ref)
    ok = np.logical_and.reduce([np.asarray(v, dtype=bool) for v in kept.values()])
    return pd.Series(ok, index=rows.index) & rows["error"].isna()


def operating_map_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per (operating point, controller): comfort (mean over seeds), bounds kept on every seed."""
    where = ["road.road_class", "road.speed_kmh", "plant.m_c"]
    keys = where + (["seed"] if "seed" in rows else [])
    rows = rows.assign(keeps=keeps_bounds(rows, keys))
    agg = rows.groupby(where + ["controller"], sort=False).agg(
        comfort=("xdd_c_comf_rms", "mean"), keeps=("keeps", "all"), keeps_share=("keeps", "mean"),
        F_dyn_rms=("F_dyn_rms", "mean"), x_cw_max_abs=("x_cw_max_abs", "max"), x_cw_mean=("x_cw_mean", "mean"),
        q_susp_mean=("q_susp_mean", "mean")).reset_index()
    return agg


def adaptive_gain_table(agg: pd.DataFrame) -> pd.DataFrame:
    """Per operating point and adaptive set: the best fixed controller keeping every bound and the gain over it."""
    where = ["road.road_class", "road.speed_kmh", "plant.m_c"]
    out = []
    for key, g in agg.groupby(where, sort=False):
        fixed = g[~g["controller"].isin(ADAPTIVE) & g["keeps"]]
        best = fixed.loc[fixed["comfort"].idxmin()] if len(fixed) else None
        for a in ADAPTIVE:
            r = g[g["controller"] == a]
            if r.empty:
                continue
            r = r.iloc[0]
            out.append({**dict(zip(where, key)), "adaptive": a, "best_fixed": best["controller"] if best is not None
                        else None, "best_fixed_comfort": best["comfort"] if best is not None else math.nan,
                        "adaptive_comfort": r["comfort"], "adaptive_keeps": bool(r["keeps"]),
                        "gain": 1.0 - r["comfort"] / best["comfort"] if best is not None else math.nan})
    return pd.DataFrame(out)


def _axis_values(frame: pd.DataFrame, col: str) -> list:
    return sorted(frame[col].unique())


def adaptive_gain_figure(gains: pd.DataFrame, F_stat: float | None = None):
    """The heat maps (a) as a matplotlib figure (see :func:`plot_adaptive_gain`)."""
    from matplotlib.patches import Patch

    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    plt = pyplot()
    classes, speeds, masses = (_axis_values(gains, c) for c in ("road.road_class", "road.speed_kmh", "plant.m_c"))
    sets = list(dict.fromkeys(gains["adaptive"]))
    fig, axes = plt.subplots(len(sets), len(masses), figsize=(4.4 * len(masses) + 1.5, 3.8 * len(sets) + 0.9),
                             squeeze=False, layout="constrained")
    cmap = plt.get_cmap("RdBu").with_extremes(bad="0.85")
    lim = max(5.0, float(np.nanmax(np.abs(gains["gain"].to_numpy(dtype=float)))) * 100 if gains["gain"].notna().any()
              else 5.0)
    im = None
    for i, a in enumerate(sets):
        for j, m in enumerate(masses):
            ax = axes[i, j]
            sub = gains[(gains["adaptive"] == a) & (gains["plant.m_c"] == m)]
            grid = np.full((len(classes), len(speeds)), np.nan)
            for r in sub.to_dict("records"):
                grid[classes.index(r["road.road_class"]), speeds.index(r["road.speed_kmh"])] = 100 * r["gain"]
            im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, vmin=-lim, vmax=lim, aspect="auto")
            broken_x, broken_y = [], []
            for r in sub.to_dict("records"):
                y, x = classes.index(r["road.road_class"]), speeds.index(r["road.speed_kmh"])
                if not np.isfinite(r["gain"]):
                    ax.text(x, y, "none\nkeeps", ha="center", va="center", fontsize=7, color="0.4")
                else:
                    ax.text(x, y, f"{100 * r['gain']:+.0f}%", ha="center", va="center", fontsize=8)
                if not r["adaptive_keeps"]:
                    broken_x.append(x + 0.32)  # in the cell's corner, beside its number
                    broken_y.append(y - 0.27)
            mark_broken(ax, broken_x, broken_y, size=9)
            ax.set_xticks(range(len(speeds)), [f"{s:g}" for s in speeds])
            ax.set_yticks(range(len(classes)), classes)
            ax.set_xlabel("speed [km/h]")
            ax.set_ylabel("ISO 8608 class")
            ax.set_title(f"{a}, m_c = {m:g} kg", fontsize=9)
    fig.colorbar(im, ax=axes, shrink=0.8, label="comfort gain over the best fixed controller keeping every bound [%]")
    fig.legend([bound_mark_handle(""), Patch(fc="0.85", ec="0.6")],
               [bound_mark_label(F_stat, lift_off=True, width=None).replace("breaks a bound",
                                                                           "the adaptive controller breaks a bound"),
                "grey: no fixed controller keeps every bound (no gain to show)"],
               loc="outside lower center", ncol=1, fontsize=8, frameon=False)
    fig.suptitle("(a) Adaptive against the best fixed controller that keeps every bound")
    return fig


def plot_adaptive_gain(gains: pd.DataFrame, path: Path, F_stat: float | None = None) -> Path:
    """Heat maps (a): class × speed per mass (columns) and adaptive gain set (rows).

    Colour: the comfort gain of the adaptive set over the most comfortable fixed controller
    that keeps every bound at that point (grey: none keeps them). Every cell where the
    adaptive controller itself breaks a bound (``adaptive_keeps`` False) carries the
    broken-bound mark.
    """
    return save_figure(adaptive_gain_figure(gains, F_stat), path)


def who_keeps_figure(agg: pd.DataFrame, F_stat: float | None = None):
    """The maps (b) as a matplotlib figure (see :func:`plot_who_keeps`)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    plt = pyplot()
    classes, speeds, masses = (_axis_values(agg, c) for c in ("road.road_class", "road.speed_kmh", "plant.m_c"))
    ctrls = list(dict.fromkeys(agg["controller"]))
    cols = [(c, v) for c in classes for v in speeds]
    fig, axes = plt.subplots(len(masses), 1, figsize=(max(9.0, 0.5 * len(cols) + 3.5), 0.36 * len(ctrls) * len(masses)
                                                      + 1.2 * len(masses) + 1.6),
                             squeeze=False, layout="constrained")
    # three steps of one hue: kept on every seed, on some, on none (white would vanish into the page)
    cmap = ListedColormap(["#f7f4f0", "#a1d99b", "#238b45"])
    norm = BoundaryNorm([0.0, 1e-9, 1.0 - 1e-9, 1.0 + 1e-9], cmap.N)
    im = None
    for i, m in enumerate(masses):
        ax = axes[i, 0]
        sub = agg[agg["plant.m_c"] == m]
        grid = np.full((len(ctrls), len(cols)), np.nan)
        bx, by = [], []
        for r in sub.to_dict("records"):
            y, x = ctrls.index(r["controller"]), cols.index((r["road.road_class"], r["road.speed_kmh"]))
            grid[y, x] = r["keeps_share"]
            if not r["keeps"]:
                bx.append(x)
                by.append(y)
        im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, norm=norm, aspect="auto")
        mark_broken(ax, bx, by, size=6)
        ax.set_xticks(range(len(cols)), [f"{v:g}" for _, v in cols], fontsize=7)
        ax.set_yticks(range(len(ctrls)), ctrls, fontsize=8)
        for k in range(1, len(classes)):
            ax.axvline(k * len(speeds) - 0.5, color="0.2", lw=1.2)
        for k, c in enumerate(classes):
            ax.text((k + 0.5) * len(speeds) - 0.5, -0.75, f"class {c}", ha="center", va="bottom", fontsize=8.5,
                    fontweight="bold")
        ax.set_xlabel("speed [km/h], grouped by ISO 8608 road class", fontsize=8)
        ax.set_title(f"chassis mass m_c = {m:g} kg", fontsize=9.5, pad=22, fontweight="bold")
    cb = fig.colorbar(im, ax=axes, shrink=0.5, ticks=[0.5e-9, 0.5, 1.0])
    cb.ax.set_yticklabels(["on no seed", "on some seeds", "on every seed"], fontsize=8)
    cb.set_label("keeps every bound [share of seeds]", fontsize=8)
    fig.legend([bound_mark_handle("", size=7)],
               [bound_mark_label(F_stat, lift_off=True, width=None) + " (on at least one seed)"],
               loc="outside lower center", fontsize=8, frameon=False)
    fig.suptitle("(b) Who keeps every bound: dark green on every seed, light green on some, "
                 "off-white on none; ✗ breaks one", fontsize=10)
    return fig


def plot_who_keeps(agg: pd.DataFrame, path: Path, F_stat: float | None = None) -> Path:
    """Maps (b): one panel per chassis mass, a row per controller, a column per (class, speed).

    Colour: the share of seeds on which the controller keeps every bound (three steps, with a
    key); every cell where it breaks a bound on at least one seed carries the broken-bound mark.
    """
    return save_figure(who_keeps_figure(agg, F_stat), path)


def operating_map_report(spec, rows: pd.DataFrame, out: Path, wall: float | None = None) -> dict[str, Path]:
    """Figures (a), (b), tables and ``operating_map.md`` in ``out``."""
    out = Path(out)
    fig = out / "figures"
    agg = operating_map_table(rows)
    gains = adaptive_gain_table(agg)
    files = {"table": write_csv(out / "operating_map_table.csv", agg), "gains": write_csv(out / "adaptive_gain.csv",
                                                                                          gains)}
    files["gain_map"] = plot_adaptive_gain(gains, fig / "adaptive_gain.png")
    files["keeps_map"] = plot_who_keeps(agg, fig / "who_keeps.png")
    n_points = len(agg.groupby(["road.road_class", "road.speed_kmh", "plant.m_c"]))
    share = agg.groupby("controller", sort=False)["keeps"].mean()
    share_tbl = pd.DataFrame({"controller": share.index,
                              "keeps every bound (share of points)": [f"{100 * v:.0f} %" for v in share]})
    lines = ["# Study 1: the operating map", "",
             f"{spec.description}", "",
             f"{len(rows)} runs ({n_points} operating points × {agg['controller'].nunique()} controllers"
             f"{' × ' + str(rows['seed'].nunique()) + ' seeds' if 'seed' in rows else ''}), engine `{spec.engine}`, "
             f"{spec.stop_time:g} s per road" + (f", sweep wall time {wall:.0f} s" if wall else "") + ".", "",
             "Bounds on these random roads (SPEC): ‖F_dyn‖_rms ≤ F_stat/3 with the plant's own F_stat, "
             "max|x_cw| ≤ 5 cm, ‖F‖_rms ≤ 800 N, max|F| ≤ 4 kN, and no more lift-off than the passive rig on the "
             "same road and seed; a controller keeps the bounds at a point if it keeps them on every seed. "
             "Comfort is ‖ẍ_c,comf‖_rms averaged over the seeds.", "",
             "## (a) Adaptive against the best fixed controller that keeps every bound", "",
             "![adaptive gain](figures/adaptive_gain.png)", ""]
    for a in ADAPTIVE:
        g = gains[gains["adaptive"] == a]
        defined = g[g["gain"].notna()]
        ok = defined[defined["adaptive_keeps"]]
        better = ok[ok["gain"] > 0]
        lines.append(f"- `{a}`: a fixed controller keeps every bound at {len(defined)} of {len(g)} points; there "
                     f"the adaptive controller keeps them too at {len(ok)}, and is more comfortable than the best such "
                     f"fixed controller at {len(better)} (median gain {_pct(float(ok['gain'].median()))}, range "
                     f"{_pct(float(ok['gain'].min()))} … {_pct(float(ok['gain'].max()))})." if len(ok) else
                     f"- `{a}`: keeps every bound where a fixed controller does at no point.")
    best_counts = gains[gains["adaptive"] == ADAPTIVE[0]]["best_fixed"].value_counts()
    if len(best_counts):
        lines += ["", "Most comfortable fixed controller within the bounds, by number of points: " +
                  ", ".join(f"`{k}` {v}" for k, v in best_counts.items()) + "."]
    lines += ["", "## (b) Who keeps the bounds at all", "", "![who keeps](figures/who_keeps.png)", "",
              _md_table(share_tbl), ""]
    by_class = agg.groupby("road.road_class")["keeps"].mean()
    lines += ["Share of (point, controller) pairs within every bound by road class: " +
              ", ".join(f"{c} {100 * v:.0f} %" for c, v in by_class.items()) + ".", "",
              "Tables: `operating_map_table.csv` (per point and controller), `adaptive_gain.csv` (panel a)."]
    files["report"] = write_text(out / "operating_map.md", "\n".join(lines) + "\n")
    return files


# --- study 2: what puts passive on the front --------------------------------------------------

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
             _md_table(show), "",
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


# --- study 2: the sag mechanism and a remedy --------------------------------------------------

class IntegralSagRemedy:
    """EXTENSION beyond the paper: the controller FMU's law plus integral action on the deflection.

    ``F = F_law - k_i ∫ x_cw dt``: the integral removes the static (mean) deflection that a
    low net static stiffness (c_c + k_1 of the gain) and the damper's asymmetry leave. A
    reference-simulator callback (no FMU code is changed); ``k_i = 0`` is the law alone.
    """

    def __init__(self, inner, k_i: float, h: float, plant_dc_gain: float, force_limit: float = 4000.0):
        self.inner, self.k_i, self.h, self.dc, self.f_max = inner, float(k_i), h, plant_dc_gain, force_limit
        self.integral = 0.0

    def reset(self) -> None:
        self.inner.reset()
        self.integral = 0.0

    def __call__(self, t: float, sample) -> float:
        f = self.inner(t, sample) - self.k_i * self.integral
        self.integral += sample["x_cw"] * self.h
        return float(np.clip(f, -self.f_max, self.f_max))


def sag_remedy_runs(gain_sets=("paper", "redesigned"), k_i_values=(0.0, 2000.0, 5000.0),
                    scales=(1.0, 1.25), road: str = "P1") -> pd.DataFrame:
    """The adaptive controller with and without the integral remedy on ``road`` (true states, held coupling)."""
    from orchestrator.analysis.kpis import bounds, compute_kpis
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.reference.simulator import simulate
    from orchestrator.sweep.engines import TrueStateController, reference_setup

    out = []
    for gs in gain_sets:
        for scale in scales:
            for k_i in k_i_values:
                sc = load_scenario(f"ideal-{road}")
                sc.system.instances["controller"].parameters.update({"law": "adaptive-lqr", "gain_set": gs})
                sc.system.instances["road"].parameters["scale"] = scale
                rd, ctrl, plant, act, n_sub = reference_setup(sc.system, sc.stop_time)
                assert isinstance(ctrl, TrueStateController)
                cb = IntegralSagRemedy(ctrl, k_i, sc.system.step, act.dc_gain)
                res = simulate(rd, cb, plant, act, n_sub=n_sub, coupling="held")
                d = res.data
                kp = {k: float(v) for k, v in compute_kpis({s: d[s].to_numpy() for s in
                                                           ("xdd_c", "F_dyn", "x_cw", "F", "v_act")}, rd.dt).items()}
                lim = bounds(plant.F_stat)
                out.append({"gain_set": gs, "road.scale": scale, "k_i": k_i, **kp,
                            "x_cw_mean": float(d["x_cw"].mean()), "q_susp_mean": float(np.mean(ctrl.q_susp)),
                            "q_fdyn_mean": float(np.mean(ctrl.q_fdyn)),
                            "within_F_dyn_rms": kp["F_dyn_rms"] <= lim["F_dyn_rms"][1],
                            "within_x_cw_max_abs": kp["x_cw_max_abs"] <= lim["x_cw_max_abs"][1]})
    return pd.DataFrame(out)


def sag_figure(rows: pd.DataFrame, F_stat: float | None = None):
    """The sag figure as a matplotlib figure (see :func:`plot_sag`)."""
    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    plt = pyplot()
    scales = sorted(rows["road.scale"].unique())
    ctrls = list(dict.fromkeys(rows["controller"]))
    dampers = list(dict.fromkeys(rows["damper"]))
    rows = rows.assign(keeps=keeps_bounds(rows, ["road.scale", "damper"]))
    fig, axes = plt.subplots(2, len(scales), figsize=(7 * len(scales), 8.2), squeeze=False, sharex=True)
    w = 0.8 / len(dampers)
    for j, s in enumerate(scales):
        for i, (col, label, f) in enumerate((("x_cw_mean", "mean x_cw [mm]", 1e3),
                                             ("q_susp_mean", "mean q_susp [–]", 1))):
            ax = axes[i, j]
            for k, dmp in enumerate(dampers):
                sub = rows[(rows["road.scale"] == s) & (rows["damper"] == dmp)].set_index("controller")
                vals = np.array([f * float(sub.loc[c, col]) if c in sub.index else np.nan for c in ctrls])
                x = np.arange(len(ctrls)) + (k - (len(dampers) - 1) / 2) * w
                ax.bar(x, vals, w, label=dmp)
                bad = np.array([c in sub.index and not bool(sub.loc[c, "keeps"]) for c in ctrls])
                mark_broken(ax, x[bad], np.nan_to_num(vals[bad]), size=7)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_ylabel(label)
            ax.set_title(f"P1 × {s:g}", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
            ax.set_xticks(range(len(ctrls)), ctrls, rotation=45, ha="right", fontsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    axes[0, 0].legend(handles, labels, fontsize=7, title="damper table", title_fontsize=7)
    fig.legend([bound_mark_handle("", size=8)], [bound_mark_label(F_stat, lift_off=True, width=None)
                                                  + " (at the bar's end)"],
               loc="lower center", fontsize=8, frameon=False)
    fig.suptitle("The sag: mean deflection and mean q_susp against the gain set and the damper asymmetry")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


def plot_sag(rows: pd.DataFrame, path: Path, F_stat: float | None = None) -> Path:
    """Mean x_cw and mean q_susp per controller, one bar per damper table, per road scale.

    Every bar of a run that breaks a bound (:func:`keeps_bounds`, min F_dyn as no more
    lift-off than passive with the same damper and road) carries the broken-bound mark at its end.
    """
    return save_figure(sag_figure(rows, F_stat), path)


def sag_report(spec, rows: pd.DataFrame, out: Path, wall: float | None = None,
               remedy: pd.DataFrame | None = None) -> dict[str, Path]:
    """The sag figure and tables, the remedy (extension) measured, ``sag.md``."""
    from controller_fmu.gains import gain_set

    out = Path(out)
    files = {"figure": plot_sag(rows, out / "figures" / "sag.png")}
    cols = ["road.scale", "damper", "controller", "x_cw_mean", "q_susp_mean", "q_fdyn_mean", "xdd_c_comf_rms",
            "F_dyn_rms", "x_cw_max_abs", "within_F_dyn_rms", "within_x_cw_max_abs"]
    files["table"] = write_csv(out / "sag_table.csv", rows[cols])
    remedy = sag_remedy_runs() if remedy is None else remedy
    files["remedy"] = write_csv(out / "sag_remedy.csv", remedy)
    stiff = {f"{k}/{gs}": 8400.0 + float(gain_set(gs)[k][0]) for gs in ("paper", "redesigned")
             for k in ("k_comf", "k_safe", "k_susp")}
    stiff["lqr"] = 8400.0 + float(gain_set("redesigned")["k_lqr"][0])
    nominal = rows[(rows["road.scale"] == 1.0)]
    piv = nominal.pivot_table(index="controller", columns="damper", values="x_cw_mean", sort=False) * 1e3
    piv_q = nominal.pivot_table(index="controller", columns="damper", values="q_susp_mean", sort=False)
    show = pd.DataFrame({"controller": piv.index,
                         "net static stiffness c_c + k_1 [N/m]": [stiff.get(c, math.nan) if c != "passive" else 8400.0
                                                                  for c in piv.index]})
    for d in piv.columns:
        show[f"mean x_cw [mm], {d}"] = piv[d].round(2).to_numpy()
    for d in piv_q.columns:
        show[f"mean q_susp, {d}"] = piv_q[d].round(3).to_numpy()
    rem = remedy.copy()
    from orchestrator.cosim.master import read_json
    from orchestrator.studies.passive_front import DESIGN_FILE

    front = read_json(DESIGN_FILE)["front"]
    f_dyn, comf = np.asarray(front["F_dyn_rms"]), np.asarray(front["xdd_c_comf_rms"])
    rem["front_best"] = [float(comf[f_dyn <= f].min()) if s == 1.0 and (f_dyn <= f).any() else math.nan
                         for f, s in zip(rem["F_dyn_rms"], rem["road.scale"])]
    rem_show = pd.DataFrame({"gain set": rem["gain_set"], "P1 ×": rem["road.scale"], "k_i [N/(m s)]": rem["k_i"],
                             "mean x_cw [mm]": (1e3 * rem["x_cw_mean"]).round(2),
                             "mean q_susp": rem["q_susp_mean"].round(3),
                             "‖ẍ_c,comf‖_rms": rem["xdd_c_comf_rms"].round(4),
                             "‖F_dyn‖_rms [N]": rem["F_dyn_rms"].round(1),
                             "best fixed LQR of the front at that ‖F_dyn‖_rms (P1)": rem["front_best"].round(4),
                             "max|x_cw| [mm]": (1e3 * rem["x_cw_max_abs"]).round(1)})
    adp = nominal[nominal["controller"].str.startswith("adaptive")]
    asym = adp[adp["damper"] == adp["damper"].iloc[0]] if len(adp) else adp
    lines = ["# Study 2: the sag mechanism", "", spec.description, "",
             f"{len(rows)} runs" + (f", sweep wall time {wall:.0f} s" if wall else "") + ". "
             "Mean deflection x_cw (negative: the chassis sits lower, the spring compressed) and mean q_susp on P1.",
             "", _md_table(show), "", "![sag](figures/sag.png)", "",
             "Reading: the damper's asymmetry (rebound stronger than compression) turns the road's vibration into "
             "a mean force; the rig's net static stiffness turns it into a mean deflection. A gain whose x_cw term "
             "k_1 nearly cancels the spring (net c_c + k_1 of a few hundred N/m) multiplies the sag, the deflection "
             "scheduling reads the offset as a large |x_cw| and raises q_susp, and the adaptive controller leaves "
             "its comfort gain for k_susp. "
             + ("Adaptive controllers on P1 with the SPEC damper: " +
                ", ".join(f"{r.controller} {1e3 * r.x_cw_mean:.1f} mm, q_susp {r.q_susp_mean:.2f}"
                          for r in asym.itertuples()) + "." if len(asym) else ""),
             "", "## A remedy (EXTENSION beyond the paper): integral action on the static deflection", "",
             "`F = F_law − k_i ∫ x_cw dt` added to the adaptive controller in the reference simulator (true states, "
             "held coupling; `orchestrator.report.studies.IntegralSagRemedy`, no FMU code changed). k_i = 0 is the "
             "paper's controller.", "", _md_table(rem_show), ""]
    files["report"] = write_text(out / "sag.md", "\n".join(lines) + "\n")
    return files


# --- study 2: the combination search for the Section V ordering ------------------------------

#: The variant axes of an ordering sweep: every coordinate of a row that is not a measure.
_ORDERING_NOT_AXES = {"point_id", "index", "wall_time_s", "worker", "error", "settings", "differs", "F_stat"}


def ordering_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per variant, the most findings reproduced first (ties: the adaptive gain on P1+25 %)."""
    from orchestrator.studies.ordering import ORDERING_MEASURES

    axes = [c for c in rows.columns if c not in _ORDERING_NOT_AXES and c not in ORDERING_MEASURES]
    ok = rows[rows["error"].isna()] if "error" in rows else rows
    t = ok.copy()
    short = {a: a.split(".")[-1] for a in axes}
    t["variant"] = (t[axes].astype(str).apply(lambda r: "; ".join(f"{short[a]} {r[a]}" for a in axes), axis=1)
                    if axes else "default")
    best_gain = t[["adaptive/paper_gain_P1+25%", "adaptive/redesigned_gain_P1+25%"]].max(axis=1)
    t = t.assign(best_adaptive_gain_check=best_gain)
    return t.sort_values(["agree", "best_adaptive_gain_check"], ascending=False).reset_index(drop=True)


def ordering_figure(t: pd.DataFrame, limit: float):
    """The ordering chart as a matplotlib figure (see :func:`plot_ordering`)."""
    plt = pyplot()
    n = len(t)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(15, 0.26 * n + 2.2), gridspec_kw={"width_ratios": [1.1, 1]})
    y = np.arange(n)[::-1]
    left = np.zeros(n)
    for road, color in (("P1", "#1f77b4"), ("P2", "#2ca02c"), ("P1+25%", "#d62728")):
        v = t[f"agree_{road}"].to_numpy()
        ax.barh(y, v, left=left, color=color, label=f"{road} (of {int(t[f'checked_{road}'].max())})")
        left += v
    ax.set_yticks(y, t["variant"], fontsize=6.5)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(f"findings reproduced [count, of {int(t['checked'].max())}]")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    from orchestrator.analysis.kpis import kept_bounds
    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    for gain_set, marker in (("paper", "o"), ("redesigned", "s")):
        f_dyn = t[f"adaptive/{gain_set}_F_dyn_rms_P1+25%"].to_numpy(float)
        gain = 100 * t[f"adaptive/{gain_set}_gain_P1+25%"].to_numpy(float)
        bx.scatter(f_dyn, gain, marker=marker, alpha=0.7, label=f"adaptive/{gain_set}, one point per variant")
        bad = ~np.asarray(kept_bounds({"F_dyn_rms": f_dyn}, 3.0 * limit)["F_dyn_rms"], dtype=bool)
        mark_broken(bx, f_dyn[bad], gain[bad], size=7)
    bx.axvline(limit, color="k", lw=1, ls="--", label=f"bound F_stat/3 = {limit:.1f} N")
    bx.axhline(0, color="0.5", lw=0.8)
    bx.scatter([limit - 5], [31.41], marker="*", s=180, color="gold", edgecolor="k", zorder=5,
               label="the paper: +31.41 %, all limits kept")
    bx.set_xlabel("‖F_dyn‖_rms on P1+25 % [N]")
    bx.set_ylabel("comfort gain over passive on P1+25 % [%]")
    handles, labels = bx.get_legend_handles_labels()
    handles.append(bound_mark_handle("", size=8))
    labels.append(bound_mark_label(3.0 * limit, which=["F_dyn_rms"], width=None))
    bx.legend(handles, labels, fontsize=8)
    bx.grid(alpha=0.3)
    fig.suptitle("Which combination of rig variants reproduces the paper's Section V ordering? (true states)")
    fig.tight_layout()
    return fig


def plot_ordering(t: pd.DataFrame, path: Path, limit: float) -> Path:
    """Left: the findings each variant reproduces on P1, P2 and P1+25 %. Right: the adaptive
    controllers on P1+25 %, comfort gain against the wheel load, with the bound and the paper's point."""
    return save_figure(ordering_figure(t, limit), path)


def ordering_report(spec, rows: pd.DataFrame, out: Path, wall: float | None = None) -> dict[str, Path]:
    """The ranked table, the chart and ``ordering.md`` with what the data show."""
    out = Path(out)
    t = ordering_table(rows)
    files = {"table": write_csv(out / "ordering_table.csv", t)}
    if not len(t):
        files["report"] = write_text(out / "ordering.md", "# Study 2: the Section V ordering\n\nNo point ran "
                                                          "without error.\n")
        return files
    limit = float(t["F_stat"].iloc[0]) / 3.0 if "F_stat" in t else math.nan
    files["chart"] = plot_ordering(t, out / "figures" / "ordering.png", limit)
    show = pd.DataFrame({
        "variant": t["variant"],
        "reproduced": [f"{int(a)}/{int(c)}" for a, c in zip(t["agree"], t["checked"])],
        "P1": t["agree_P1"].astype(int), "P2": t["agree_P2"].astype(int), "P1+25%": t["agree_P1+25%"].astype(int),
        "adaptive/paper ×1.25 comfort [%]": (100 * t["adaptive/paper_gain_P1+25%"]).round(1),
        "adaptive/redesigned ×1.25 comfort [%]": (100 * t["adaptive/redesigned_gain_P1+25%"]).round(1),
        "paper ×1.25 ‖F_dyn‖_rms [N]": t["adaptive/paper_F_dyn_rms_P1+25%"].round(1),
        "redesigned ×1.25 ‖F_dyn‖_rms [N]": t["adaptive/redesigned_F_dyn_rms_P1+25%"].round(1),
        "passive ×1.25 ‖F_dyn‖_rms [N]": t["passive_F_dyn_rms_P1+25%"].round(1),
    })
    top, last = t.iloc[0], t.iloc[-1]
    paper_like = t[(t[["adaptive/paper_gain_P1+25%", "adaptive/redesigned_gain_P1+25%"]].max(axis=1) > 0.25)]
    both = [(t[f"adaptive/{g}_gain_P1+25%"] > 0) & (t[f"adaptive/{g}_F_dyn_rms_P1+25%"] <= limit)
            for g in ("paper", "redesigned")]
    reconciled = t[both[0] | both[1]]
    within = t[(t["adaptive/redesigned_F_dyn_rms_P1+25%"] <= limit) | (t["adaptive/paper_F_dyn_rms_P1+25%"] <= limit)]
    all_ok = t[t["agree"] == t["checked"]]
    missed: dict[str, int] = {}
    for d in t["differs"].fillna(""):
        for m in dict.fromkeys(x for x in str(d).split(" | ") if x):
            missed[m] = missed.get(m, 0) + 1
    missed_lines = [f"- {m} ({n} of {len(t)} variants)" for m, n in sorted(missed.items(), key=lambda x: -x[1])]
    lines = ["# Study 2: which rig variant reproduces the Section V ordering?", "", spec.description, "",
             f"{len(t)} variants" + (f", sweep wall time {wall:.0f} s" if wall else "") + ". A finding is one of "
             "the paper's statements on P1, P2 or P1+25 % as `suspension report` checks them (`[agrees]`/"
             "`[differs]`), here on the true states; the adaptive comfort gains are against passive on the same "
             "recalibrated road.", "",
             "![ordering](figures/ordering.png)", "",
             _md_table(show), "",
             "## What the data show", "",
             (f"No combination reproduces every finding: the best, {top['variant']}, reproduces "
              f"{int(top['agree'])} of {int(top['checked'])}; the worst, {last['variant']}, "
              f"{int(last['agree'])}. " if all_ok.empty else
              f"{len(all_ok)} combination(s) reproduce every finding: {', '.join(all_ok['variant'])}. ")
             + (f"The paper's headline on P1+25 % (adaptive about +31 % comfort within the wheel-load bound of "
                f"{limit:.1f} N) needs both: a comfort gain above 25 % occurs in {len(paper_like)} variant(s), an "
                f"adaptive controller within the bound in {len(within)}, both a comfort gain and the bound kept "
                f"in {len(reconciled)}"
                + (f" ({', '.join(reconciled['variant'])})" if len(reconciled) else "") + ". ")
             + ("No variant therefore reconciles the paper, and the report keeps SPEC's model as its default. "
                if all_ok.empty and reconciled.empty else
                "Such a variant is a labelled model variant, never the report's default (SPEC's model). "), "",
             "The paper's findings each variant misses:", "", *missed_lines, ""]
    files["report"] = write_text(out / "ordering.md", "\n".join(lines) + "\n")
    return files


REPORTS = {"operating-map": operating_map_report, "passive-front": passive_front_report, "sag": sag_report,
           "ordering": ordering_report}


def write_study_report(spec, rows: pd.DataFrame, out: Path, sidecar: Mapping[str, Any] | None = None
                       ) -> dict[str, Path]:
    """The report of ``spec.study`` from the sweep's rows into ``out``; returns the files (key ``report``)."""
    import json

    from plant_fmu.errors import InputError

    if spec.study not in REPORTS:
        raise InputError(f"{spec.source}: no report for study {spec.study!r}; known: {', '.join(REPORTS)}")
    failed = rows[rows["error"].notna()] if "error" in rows else rows.iloc[:0]
    if len(failed) == len(rows):
        first = str(failed["error"].iloc[0]) if len(failed) else "the sweep has no rows"
        raise InputError(f"{spec.source}: no report: none of the {len(rows)} points ran without error (the first: "
                         f"{first}); the rows and their errors are in {Path(out) / 'results.parquet'}")
    if len(failed):  # the study reads the points that ran; the failed ones are named in the report
        rows = rows[rows["error"].isna()]
    if sidecar is None:
        try:
            sidecar = json.loads((Path(out) / "sweep.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            sidecar = {}
    wall = sidecar.get("wall_time_total_s")
    files = REPORTS[spec.study](spec, rows, Path(out), wall)
    if len(failed):
        lines = [f"- point {r.point_id} ({r.settings}): {r.error}" for r in failed.itertuples()]
        text = files["report"].read_text(encoding="utf-8")
        files["report"] = write_text(files["report"], text + f"\n## {len(failed)} point(s) failed and are left out\n\n"
                                     + "\n".join(lines) + "\n")
    return files
