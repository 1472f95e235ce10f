"""Study 1, the operating map: where adaptive control wins (``suspension study operating-map``).

The spec (``orchestrator/data/sweeps/operating_map.json``, :data:`SPEC`): ISO 8608 classes
A–E × speeds × chassis mass, every controller on the true states (the reference engine).
The report (:func:`operating_map_report`): heat maps of (a) the comfort gain of the adaptive
controller over the most comfortable fixed controller that keeps every bound
(:func:`~orchestrator.studies.common.keeps_bounds`), and (b) who keeps the bounds at all.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.results import write_csv, write_text
from orchestrator.studies.common import keeps_bounds, md_table, pct
from orchestrator.sweep.registry import Study, register_study

#: The study's spec, in :data:`orchestrator.studies.SPEC_DIR` (without ``.json``).
SPEC = "operating_map"
#: Controllers of the operating map that adapt; every other one is "fixed".
ADAPTIVE = ("adaptive/paper", "adaptive/redesigned")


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

    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken, pyplot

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
    from orchestrator.report.figures import save_figure

    return save_figure(adaptive_gain_figure(gains, F_stat), path)


def who_keeps_figure(agg: pd.DataFrame, F_stat: float | None = None):
    """The maps (b) as a matplotlib figure (see :func:`plot_who_keeps`)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken, pyplot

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
    from orchestrator.report.figures import save_figure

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
                     f"fixed controller at {len(better)} (median gain {pct(float(ok['gain'].median()))}, range "
                     f"{pct(float(ok['gain'].min()))} … {pct(float(ok['gain'].max()))})." if len(ok) else
                     f"- `{a}`: keeps every bound where a fixed controller does at no point.")
    best_counts = gains[gains["adaptive"] == ADAPTIVE[0]]["best_fixed"].value_counts()
    if len(best_counts):
        lines += ["", "Most comfortable fixed controller within the bounds, by number of points: " +
                  ", ".join(f"`{k}` {v}" for k, v in best_counts.items()) + "."]
    lines += ["", "## (b) Who keeps the bounds at all", "", "![who keeps](figures/who_keeps.png)", "",
              md_table(share_tbl), ""]
    by_class = agg.groupby("road.road_class")["keeps"].mean()
    lines += ["Share of (point, controller) pairs within every bound by road class: " +
              ", ".join(f"{c} {100 * v:.0f} %" for c, v in by_class.items()) + ".", "",
              "Tables: `operating_map_table.csv` (per point and controller), `adaptive_gain.csv` (panel a)."]
    files["report"] = write_text(out / "operating_map.md", "\n".join(lines) + "\n")
    return files


STUDY = register_study(Study("operating-map", operating_map_report))
