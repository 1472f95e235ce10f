"""Plots and result files of runs: time series, KPI gains, CSV with a JSON sidecar."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis.kpis import KPIS, bounds, comfort_filter


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# --- the mark of a broken bound: one convention for every figure ---------------------------

#: ``gid`` of every artist that marks a broken bound (tests and readers find the marks by it).
BOUND_MARK_GID = "bound-mark"
#: The mark: a red cross with a thin black edge, visible on light, dark and coloured ground.
BOUND_MARK_STYLE = {"marker": "X", "markerfacecolor": "#e8101e", "markeredgecolor": "black", "linestyle": "none"}
#: What the mark says in a legend; :func:`bound_mark_label` adds which bounds.
BOUND_MARK_TEXT = "✗ breaks a bound"


def mark_broken(ax, x, y, size: float = 11.0):
    """Draw the broken-bound mark at the data points ``(x, y)`` of ``ax`` (for a polar axes: θ, r).

    The one visual mark of a broken bound in every figure (:data:`BOUND_MARK_STYLE`), above
    everything else and without changing the axes' limits. Returns the artist (its ``gid`` is
    :data:`BOUND_MARK_GID`), or None for no points.
    """
    x, y = np.atleast_1d(np.asarray(x, dtype=float)), np.atleast_1d(np.asarray(y, dtype=float))
    if x.size == 0:
        return None
    (line,) = ax.plot(x, y, markersize=size, markeredgewidth=0.6 if size < 8 else 0.9, zorder=11, clip_on=False,
                      gid=BOUND_MARK_GID, label="_nolegend_", scalex=False, scaley=False, **BOUND_MARK_STYLE)
    return line


def bound_mark_handle(label: str, size: float = 10.0):
    """A legend entry of the mark, with ``label`` (:func:`bound_mark_label`)."""
    from matplotlib.lines import Line2D

    return Line2D([], [], markersize=size, markeredgewidth=0.9, label=label, **BOUND_MARK_STYLE)


def bound_mark_label(F_stat: float | None = None, lift_off: bool = False, which=None, width: int | None = 60) -> str:
    """The legend text of the mark: "✗ breaks a bound: ‖F_dyn‖_rms ≤ F_stat/3 = 386.8 N, …".

    ``which``: the bound names (:func:`orchestrator.analysis.kpis.bounds`) a figure can
    show, default all; ``lift_off``: the Gaussian-road reading of min F_dyn; ``width``:
    wrap the text at about this many characters (None: one line).
    """
    import textwrap

    from orchestrator.analysis.kpis import F_STAT_DEFAULT, bound_labels

    labels = bound_labels(F_STAT_DEFAULT if F_stat is None else F_stat, lift_off)
    text = f"{BOUND_MARK_TEXT}: " + ", ".join(labels[k] for k in (which or labels))
    return "\n".join(textwrap.wrap(text, width)) if width else text


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG (whole or not at all; creating the folder), close it, return the path."""
    from orchestrator.results import atomic_write

    try:
        return atomic_write(Path(path), lambda p: fig.savefig(p, dpi=dpi, format="png"))
    finally:
        pyplot().close(fig)


def plot_time_series(runs: Mapping[str, pd.DataFrame], path: Path, title: str, F_stat: float) -> Path:
    """Road, comfort-weighted ẍ_c, F_dyn, x_cw and actuator force of several runs, stacked."""
    plt = pyplot()

    first = next(iter(runs.values()))
    t = first["time"].to_numpy()
    dt = float(t[1] - t[0])
    fig, axes = plt.subplots(5, 1, figsize=(10, 11), sharex=True)
    axes[0].plot(t, first["x_g"] * 100, color="0.3")
    axes[0].set_ylabel("road x_g [cm]")
    for name, df in runs.items():
        axes[1].plot(t, comfort_filter(df["xdd_c"].to_numpy(), dt), label=name, lw=1)
        axes[2].plot(t, df["F_dyn"], lw=1)
        axes[3].plot(t, df["x_cw"] * 100, lw=1)
        axes[4].plot(t, df["F"], lw=1)
    axes[1].set_ylabel("ẍ_c,comf [m/s²]")
    axes[2].set_ylabel("F_dyn [N]")
    axes[2].axhline(-F_stat, color="r", ls="--", lw=0.8, label="-F_stat")
    axes[3].set_ylabel("x_cw [cm]")
    for lim in (-5, 5):
        axes[3].axhline(lim, color="r", ls="--", lw=0.8)
    axes[4].set_ylabel("F [N]")
    axes[4].set_xlabel("time [s]")
    axes[1].legend(loc="upper right", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_gains(table: pd.DataFrame, path: Path, title: str) -> Path:
    """Bar chart of the performance gains (41) of every run against passive."""
    plt = pyplot()

    runs = [r for r in dict.fromkeys(table["run"]) if r != "passive"]
    kpis = [k for k in KPIS if k.name not in ("F_rms", "F_max_abs", "P_plus_rms")]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    width = 0.8 / max(1, len(runs))
    x = np.arange(len(kpis))
    for i, run in enumerate(runs):
        sub = table[table["run"] == run].set_index("kpi")
        ax.bar(x + i * width, [100 * sub.loc[k.name, "gain"] for k in kpis], width, label=run)
    ax.set_xticks(x + 0.4 - width / 2, [k.symbol for k in kpis], rotation=20)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("gain P_g vs passive [%]")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def format_comparison(table: pd.DataFrame, F_stat: float) -> str:
    """Text table: one row per KPI, value (gain %) per run, and bound violations."""
    runs = list(dict.fromkeys(table["run"]))
    lim = bounds(F_stat)
    head = f"{'KPI':<16}{'unit':<6}" + "".join(f"{r:>20}" for r in runs) + f"{'bound':>12}"
    lines = [head, "-" * len(head)]
    for k in KPIS:
        cells = []
        for r in runs:
            row = table[(table["run"] == r) & (table["kpi"] == k.name)].iloc[0]
            flag = "!" if row["within"] is False else " "
            g = "" if not np.isfinite(row["gain"]) else f" ({100 * row['gain']:+.1f}%)"
            cells.append(f"{row['value']:.4g}{g}{flag}".rjust(20))
        bound = f"{lim[k.name][0]} {lim[k.name][1]:.4g}" if k.name in lim else ""
        lines.append(f"{k.symbol:<16}{k.unit:<6}" + "".join(cells) + f"{bound:>12}")
    lines.append("(gain (41) against passive in brackets; ! = bound violated)")
    return "\n".join(lines)


_KEY_SIGNALS = ("x_g", "xdd_c", "F_dyn", "x_cw", "F")


def plot_columns(data: pd.DataFrame, columns: list[str] | None, path: Path, title: str) -> Path:
    """Stacked time series of ``columns`` of a result table (default: key rig signals)."""
    plt = pyplot()

    if columns is None:
        columns = [c for c in data.columns if c != "time" and c.split(".")[-1] in _KEY_SIGNALS] or \
            [c for c in data.columns if c != "time"][:5]
    missing = [c for c in columns if c not in data.columns]
    if missing:
        from plant_fmu.errors import InputError

        raise InputError(f"{path.with_suffix('.csv')}: no column(s) {missing}; columns: {list(data.columns)}")
    fig, axes = plt.subplots(len(columns), 1, figsize=(10, 2.0 * len(columns) + 1), sharex=True, squeeze=False)
    for ax, col in zip(axes[:, 0], columns):
        ax.plot(data["time"], data[col], lw=1)
        ax.set_ylabel(col, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
