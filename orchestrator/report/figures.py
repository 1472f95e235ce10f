"""Plots and result files of runs: time series, KPI gains, CSV with a JSON sidecar."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.analysis.kpis import F_STAT_DEFAULT, KPI_COLUMNS, KPIS, bounds, comfort_filter


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display needed); inside a Jupyter kernel
    on the backend the notebook has (its figures shown inline)."""
    import sys

    import matplotlib

    if "ipykernel" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: The signals the time-series plots draw, by their short names (the reference simulator's columns),
#: and where each is in a co-simulation result (``instance.variable``, :data:`~orchestrator.analysis.kpis.KPI_COLUMNS`).
PLOT_COLUMNS = {"x_g": "road.x_g", **{s: KPI_COLUMNS[s] for s in ("xdd_c", "F_dyn", "x_cw", "F")}}


def signal_frame(run: Any, signals: Sequence[str] = tuple(PLOT_COLUMNS)) -> pd.DataFrame:
    """``time`` and ``signals`` (short names of :data:`PLOT_COLUMNS`: all of them unless given) by their
    short names, from either naming: a reference simulator result or a co-simulation result
    (``RunResult``), or the ``data`` of either. InputError naming a signal that is in neither form."""
    data = getattr(run, "data", run)
    if not isinstance(data, pd.DataFrame):
        from plant_fmu.errors import InputError

        raise InputError(f"a run to plot is a result or its DataFrame, not {type(run).__name__}"
                         + (" (a streamed run holds no data: read its result file)" if hasattr(run, "data") else ""))
    out = {"time": data["time"]}
    for short in signals:
        column = PLOT_COLUMNS[short]
        if short in data.columns:
            out[short] = data[short]
        elif column in data.columns:
            out[short] = data[column]
        else:
            from plant_fmu.errors import InputError

            raise InputError(f"a run to plot has no signal {short!r} (nor {column!r}); it has "
                             f"{', '.join(c for c in data.columns[:8] if c != 'time')}"
                             f"{' ...' if len(data.columns) > 8 else ''}")
    return pd.DataFrame(out)


# --- one colour per controller: the same in every figure -------------------------------------

#: The colour of each controller of the paper, by every name it goes by (the report's, ``compare``'s, the
#: gain names of the design): fixed, so that a controller has one colour in every figure and every run.
CONTROLLER_COLORS: dict[str, str] = {
    "passive": "#000000",
    "adaptive/paper": "#1f77b4", "adaptive-lqr": "#1f77b4",  # the paper's controller, gains (36)-(38)
    "act-skyhook": "#ff7f0e", "skyhook": "#ff7f0e",
    "sa-skyhook": "#17becf",
    "sa-adaptive": "#8c564b",
    "lqr": "#bcbd22", "k_lqr": "#bcbd22",  # the classical LQR: k_lqr of the front
    "adaptive/redesigned": "#e377c2",
    "k_comf": "#2ca02c", "k_safe": "#d62728", "k_susp": "#9467bd",
}
#: The colours a controller of your own draws from, none of them one of the paper's.
OWN_COLORS = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d", "#31a354",
              "#756bb1", "#636363")
#: Suffix of a run with the estimator in the loop (``compare --estimator``): the law's colour, darker.
ESTIMATED_SUFFIX = "/est"


def _darker(color: str, f: float = 0.6) -> str:
    from matplotlib.colors import to_hex, to_rgb

    return to_hex(tuple(f * c for c in to_rgb(color)))


def _own_slot(name: str) -> int:
    import hashlib

    return int(hashlib.sha256(name.encode()).hexdigest(), 16) % len(OWN_COLORS)


def controller_colors(names) -> dict[str, str]:
    """The colour of each controller of ``names``: the paper's from :data:`CONTROLLER_COLORS`, a ``/est``
    run the law's colour darker, any other (a controller of your own) from :data:`OWN_COLORS` by a hash
    of its name, the next free one where two of them would share it (so the same names get the same
    colours in every figure)."""
    names = list(dict.fromkeys(names))
    out: dict[str, str] = {}
    for n in names:
        base = n[:-len(ESTIMATED_SUFFIX)] if n.endswith(ESTIMATED_SUFFIX) else n
        if base in CONTROLLER_COLORS:
            out[n] = CONTROLLER_COLORS[base] if base == n else _darker(CONTROLLER_COLORS[base])
    taken = set()
    for n in sorted(x for x in names if x not in out):
        slot = _own_slot(n)
        for k in range(len(OWN_COLORS)):
            c = OWN_COLORS[(slot + k) % len(OWN_COLORS)]
            if c not in taken or k == len(OWN_COLORS) - 1:
                break
        taken.add(c)
        out[n] = c
    return {n: out[n] for n in names}


def controller_color(name: str) -> str:
    """The colour of one controller (:func:`controller_colors`)."""
    return controller_colors([name])[name]


# --- the mark of a broken bound: one convention for every figure ---------------------------

#: ``gid`` of every artist that marks a broken bound (tests and readers find the marks by it).
BOUND_MARK_GID = "bound-mark"
#: The mark: a red cross with a thin black edge, visible on light, dark and coloured ground.
BOUND_MARK_STYLE = {"marker": "X", "markerfacecolor": "#e8101e", "markeredgecolor": "black", "linestyle": "none"}
#: The background of a limit line's label, so that it reads over the signals.
LIMIT_LABEL_BOX = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}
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
    return "\n".join(textwrap.wrap(text, width, break_on_hyphens=False)) if width else text


#: Where a broken bound is marked on a time series: bound → (signal, how its worst sample is found).
_SIGNAL_MARK_AT = {"F_dyn_rms": ("F_dyn", "abs"), "F_dyn_min": ("F_dyn", "min"), "x_cw_std": ("x_cw", "dev"),
                   "x_cw_max_abs": ("x_cw", "abs"), "F_rms": ("F", "abs"), "F_max_abs": ("F", "abs")}


def signal_broken_bounds(runs: Mapping[str, Any], F_stat: float, lift_off: bool = False
                         ) -> dict[str, list[str]]:
    """The bounds each run breaks, judged from its own signals ``F_dyn, x_cw, F``.

    With ``lift_off`` (a Gaussian road) and a run named ``passive``, min F_dyn reads "no
    more lift-off than passive" (:func:`orchestrator.analysis.kpis.kept_bounds`). A run is a
    result or its table in either naming (:func:`signal_frame`).
    """
    from orchestrator.analysis.kpis import bound_kpis, broken_bounds, lift_off_share

    runs = {name: signal_frame(df, ("F_dyn", "x_cw", "F")) for name, df in runs.items()}
    ref = (float(lift_off_share(runs["passive"]["F_dyn"].to_numpy(float), F_stat))
           if lift_off and "passive" in runs else None)
    out = {}
    for name, df in runs.items():
        values = bound_kpis({c: df[c].to_numpy(float) for c in ("F_dyn", "x_cw", "F")})
        values["lift_off_share"] = lift_off_share(df["F_dyn"].to_numpy(float), F_stat)
        out[name] = broken_bounds(values, F_stat, ref)
    return out


def mark_signal_breaks(axes: Mapping[str, Any], scale: Mapping[str, float], run: pd.DataFrame,
                       broken: list[str]) -> None:
    """Mark each bound in ``broken`` on the time series of one run, at the worst sample of its signal.

    ``axes``: signal → the axes it is drawn on; ``scale``: signal → the factor it is drawn
    with (100 for cm). Bounds whose signal has no axes are left to the legend.
    """
    t = run["time"].to_numpy(float)
    for b in broken:
        col, how = _SIGNAL_MARK_AT.get(b, ("F_dyn", "abs"))
        if col not in axes or col not in run:
            continue
        v = run[col].to_numpy(float)
        i = int(np.argmin(v) if how == "min" else np.argmax(np.abs(v - v.mean()) if how == "dev" else np.abs(v)))
        mark_broken(axes[col], t[i], v[i] * scale.get(col, 1.0))


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG (whole or not at all; creating the folder), close it, return the path."""
    from orchestrator.results import atomic_write

    try:
        return atomic_write(Path(path), lambda p: fig.savefig(p, dpi=dpi, format="png"))
    finally:
        pyplot().close(fig)


def time_series_figure(runs: Mapping[str, Any], title: str, F_stat: float = F_STAT_DEFAULT,
                       lift_off: bool = False):
    """The stacked time series as a matplotlib figure (see :func:`plot_time_series`)."""
    plt = pyplot()

    if not runs:
        from plant_fmu.errors import InputError

        raise InputError("time_series_figure: give at least one run, e.g. {'passive': result}")
    runs = {name: signal_frame(df) for name, df in runs.items()}
    symbol = {k.name: k.symbol for k in KPIS}
    first = next(iter(runs.values()))
    t = first["time"].to_numpy()
    dt = float(t[1] - t[0])
    fig, axes = plt.subplots(5, 1, figsize=(12.5, 11.5), sharex=True)
    axes[0].plot(t, first["x_g"] * 100, color="0.3")
    axes[0].set_ylabel("road x_g [cm]")
    by_col = {"F_dyn": axes[2], "x_cw": axes[3], "F": axes[4]}
    broken = signal_broken_bounds(runs, F_stat, lift_off)
    colors = controller_colors(runs)
    handles, labels = [], []
    for name, df in runs.items():
        (line,) = axes[1].plot(t, comfort_filter(df["xdd_c"].to_numpy(), dt), lw=1, color=colors[name],
                               label=name)
        axes[2].plot(t, df["F_dyn"], lw=1, color=line.get_color())
        axes[3].plot(t, df["x_cw"] * 100, lw=1, color=line.get_color())
        axes[4].plot(t, df["F"], lw=1, color=line.get_color())
        mark_signal_breaks(by_col, {"x_cw": 100.0}, df, broken[name])
        handles.append(line)
        labels.append(name + (f" ✗ {', '.join(symbol.get(b, b) for b in broken[name])}" if broken[name] else ""))
    axes[1].set_ylabel("ẍ_c,comf [m/s²]")
    axes[2].set_ylabel("F_dyn [N]")
    axes[2].axhline(-F_stat, color="r", ls="--", lw=0.8)
    axes[2].annotate(f"−F_stat = −{F_stat:.1f} N (lift-off)", (1.0, -F_stat), xycoords=("axes fraction", "data"),
                     xytext=(-4, 3), textcoords="offset points", ha="right", fontsize=7.5, color="r", zorder=10,
                     bbox=LIMIT_LABEL_BOX)
    axes[3].set_ylabel("x_cw [cm]")
    for lim in (-5, 5):
        axes[3].axhline(lim, color="r", ls="--", lw=0.8)
        sign = "+" if lim > 0 else "−"
        axes[3].annotate(f"{sign}x̄_cw = {sign}5 cm (deflection limit)", (1.0, lim), xycoords=("axes fraction", "data"),
                         xytext=(-4, -3 if lim > 0 else 3), textcoords="offset points", ha="right",
                         va="top" if lim > 0 else "bottom", fontsize=7.5, color="r", zorder=10,
                         bbox=LIMIT_LABEL_BOX)
    axes[4].set_ylabel("F [N]")
    axes[4].set_xlabel("time [s]")
    handles.append(bound_mark_handle(""))
    labels.append(bound_mark_label(F_stat, lift_off, width=32))
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 0.73, 1))  # the legend right of the axes, off the data
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.735, 0.95), fontsize=7.5)
    return fig


def plot_time_series(runs: Mapping[str, Any], path: Path, title: str, F_stat: float = F_STAT_DEFAULT,
                     lift_off: bool = False) -> Path:
    """Road, comfort-weighted ẍ_c, F_dyn, x_cw and actuator force of several runs, stacked.

    ``runs``: name → a run: a co-simulation result (``run_scenario``'s, columns ``plant.x_cw``), a
    reference simulator result (``simulate``'s, columns ``x_cw``) or the table of either
    (:func:`signal_frame`). ``F_stat``: the static wheel load of the runs, N.

    The limits −F_stat and ±x̄_cw are drawn and labelled; a run that breaks a bound (judged
    from its signals; ``lift_off``: a Gaussian road, min F_dyn against the run ``passive``)
    carries the broken-bound mark at its worst sample and in the legend.
    """
    return save_figure(time_series_figure(runs, title, F_stat, lift_off), path)


def gains_figure(table: pd.DataFrame, title: str, F_stat: float | None = None, lift_off: bool = False):
    """The bar chart of the gains as a matplotlib figure (see :func:`plot_gains`)."""
    plt = pyplot()

    symbol = {k.name: k.symbol for k in KPIS}
    runs = [r for r in dict.fromkeys(table["run"]) if r != "passive"]
    kpis = [k for k in KPIS if k.name not in ("F_rms", "F_max_abs", "P_plus_rms")]
    fig, ax = plt.subplots(figsize=(13, 5))
    width = 0.8 / max(1, len(runs))
    x = np.arange(len(kpis))
    colors = controller_colors(runs)
    handles, labels = [], []
    for i, run in enumerate(runs):
        sub = table[table["run"] == run].set_index("kpi")
        heights = np.array([100 * sub.loc[k.name, "gain"] for k in kpis], dtype=float)
        bars = ax.bar(x + i * width, heights, width, color=colors[run], label=run)
        bad = [j for j, k in enumerate(kpis) if sub.loc[k.name, "within"] is False]
        mark_broken(ax, x[bad] + i * width, np.nan_to_num(heights[bad]), size=8)
        every = [k for k in sub.index if sub.loc[k, "within"] is False and k in symbol]
        handles.append(bars)
        labels.append(run + (f" ✗ {', '.join(symbol.get(b, b) for b in every)}" if every else ""))
    ax.set_xticks(x + 0.4 - width / 2, [k.symbol for k in kpis], rotation=20)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("gain P_g vs passive [%]")
    handles.append(bound_mark_handle("", size=8))
    import textwrap

    labels.append("\n".join(textwrap.wrap(bound_mark_label(F_stat, lift_off, width=None) + " (at the bar's end)",
                                           32, break_on_hyphens=False)))
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(title)
    fig.tight_layout(rect=(0, 0, 0.73, 1))  # the legend right of the axes, off the bars
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.735, 0.93), fontsize=7.5)
    return fig


def plot_gains(table: pd.DataFrame, path: Path, title: str, F_stat: float | None = None,
               lift_off: bool = False) -> Path:
    """Bar chart of the performance gains (41) of every run against passive.

    ``table``: a tidy KPI table (:func:`orchestrator.analysis.kpis.kpi_table`). The bar of
    every (run, KPI) whose bound is broken (``within`` False) carries the broken-bound mark at
    its end; the legend names every bound a run breaks.
    """
    return save_figure(gains_figure(table, title, F_stat, lift_off), path)


#: Width of the console table of :func:`format_comparison` (characters): it wraps into blocks of runs.
CONSOLE_WIDTH = 100


def format_comparison(table: pd.DataFrame, F_stat: float, width: int = CONSOLE_WIDTH) -> str:
    """Text table: one row per KPI with its unit and bound, value (gain %) per run, ``!`` where a bound is
    violated; the runs in blocks of as many as fit ``width`` characters, each block with the KPI columns."""
    runs = list(dict.fromkeys(table["run"]))
    lim = bounds(F_stat)
    cells: dict[tuple[str, str], str] = {}
    for k in KPIS:
        for r in runs:
            row = table[(table["run"] == r) & (table["kpi"] == k.name)].iloc[0]
            flag = "!" if row["within"] is False else ""
            g = "" if r == "passive" or not np.isfinite(row["gain"]) else f" ({100 * row['gain']:+.1f}%)"
            cells[k.name, r] = f"{row['value']:.4g}{g}{flag}"
    label = {k.name: k.symbol for k in KPIS}
    unit = {k.name: k.unit.replace("s2", "s²") for k in KPIS}
    bound = {k.name: f"{lim[k.name][0]} {lim[k.name][1]:.4g}" if k.name in lim else "" for k in KPIS}
    w_kpi = max(len(v) for v in label.values()) + 1
    w_unit = max(len(v) for v in unit.values()) + 1
    w_bound = max(len(v) for v in bound.values()) + 2
    w_run = {r: max(len(r), *(len(cells[k.name, r]) for k in KPIS)) + 2 for r in runs}
    blocks: list[list[str]] = [[]]
    room = width - w_kpi - w_unit - w_bound
    for r in runs:
        if blocks[-1] and sum(w_run[x] for x in blocks[-1]) + w_run[r] > room:
            blocks.append([])
        blocks[-1].append(r)
    per = -(-len(runs) // len(blocks))  # as many blocks, evenly filled where they fit
    even = [runs[i:i + per] for i in range(0, len(runs), per)]
    if len(even) == len(blocks) and all(sum(w_run[x] for x in b) <= room for b in even):
        blocks = even
    out = []
    for block in blocks:
        head = f"{'KPI':<{w_kpi}}{'unit':<{w_unit}}{'bound':<{w_bound}}" + "".join(f"{r:>{w_run[r]}}" for r in block)
        out += [head, "-" * len(head)]
        for k in KPIS:
            out.append(f"{label[k.name]:<{w_kpi}}{unit[k.name]:<{w_unit}}{bound[k.name]:<{w_bound}}"
                       + "".join(f"{cells[k.name, r]:>{w_run[r]}}" for r in block))
        out.append("")
    out.append("(gain (41) against passive in brackets; ! = bound violated)")
    return "\n".join(out)


_KEY_SIGNALS = ("x_g", "xdd_c", "F_dyn", "x_cw", "F")


def default_plot_columns(names: list[str]) -> list[str]:
    """The columns ``suspension plot`` draws without ``--columns``: the key rig signals, else the first five."""
    signals = [c for c in names if c != "time"]
    return [c for c in signals if c.split(".")[-1] in _KEY_SIGNALS] or signals[:5]


def plot_columns(data: pd.DataFrame, columns: list[str] | None, path: Path, title: str,
                 units: Mapping[str, str] | None = None) -> Path:
    """Stacked time series of ``columns`` of a result table (default: key rig signals), each
    labelled with its unit (``units``: column → unit, e.g. from the run's FMUs)."""
    plt = pyplot()

    if columns is None:
        columns = default_plot_columns(list(data.columns))
    missing = [c for c in columns if c not in data.columns]
    if missing:
        from plant_fmu.errors import InputError

        raise InputError(f"{path}: no column(s) {missing}; columns: {list(data.columns)}")
    fig, axes = plt.subplots(len(columns), 1, figsize=(10, 2.0 * len(columns) + 1), sharex=True, squeeze=False)
    for ax, col in zip(axes[:, 0], columns):
        ax.plot(data["time"], data[col], lw=1)
        ax.set_ylabel(f"{col} [{(units or {}).get(col) or 'unit unknown'}]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
