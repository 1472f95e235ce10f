"""Figures of the report that reproduces Section V of Koch & Kloiber.

- :func:`plot_damping_conflict` — Fig. 2(a): Bode magnitude of the chassis acceleration per
  road velocity, G_ẍc,ẋg(jω), for several constant damping coefficients d_c (the
  damping–isolation conflict).
- :func:`plot_comfort_filter_bode` — Fig. 2(b): Bode plot of the comfort filter G_f,comf(s) (6),
  with the discrete filter the KPIs actually use.
- :func:`plot_bump_signals` — Fig. 12: signals of the singular disturbance event (bump), with
  the limits −F_stat and ±x_cw,max and the adaptation parameters q_fdyn, q_susp.
- :func:`plot_spider` — Fig. 13: spider chart of the performance gains (41) against passive,
  on one radial scale for every road (:data:`SPIDER_RANGE`), broken bounds marked.

Each plot function writes a PNG (dpi 110) and returns its path. The data behind the Bode
plots come from the pure functions :func:`comfort_filter_response` and
:func:`chassis_acceleration_response`; :func:`count_ink` tells a drawn image from a blank one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import signal

from orchestrator.analysis.kpis import COMFORT_GAIN, COMFORT_POLES, COMFORT_ZEROS, comfort_filter_sos
from orchestrator.report.figures import pyplot, save_figure
from plant_fmu.linear import linear_matrices, natural_frequencies
from plant_fmu.parameters import QuarterCarParameters

COMFORT_BAND_HZ = (4.0, 8.0)


def _shade_band(ax) -> None:
    ax.axvspan(*COMFORT_BAND_HZ, color="tab:orange", alpha=0.12, lw=0, label="4–8 Hz")


def _colors(names) -> dict[str, str]:
    """One colour per run, the same in every figure: passive black, the others C0, C1, ..."""
    others = [n for n in names if n != "passive"]
    return {n: "k" if n == "passive" else f"C{others.index(n)}" for n in names}


def _db(h: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.abs(h))


# --- Fig. 2: frequency responses ---------------------------------------------------------------

def comfort_filter_response(f_hz: np.ndarray, dt: float | None = None) -> np.ndarray:
    """G_f,comf at the frequencies ``f_hz`` (Hz): continuous (6), or the discrete filter of sample time ``dt``."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    if dt is None:
        return signal.freqs_zpk(COMFORT_ZEROS, COMFORT_POLES, COMFORT_GAIN, worN=2 * np.pi * f)[1]
    return signal.sosfreqz(comfort_filter_sos(dt), worN=f, fs=1.0 / dt)[1]


def chassis_acceleration_response(f_hz: np.ndarray, d_c: float,
                                  plant: QuarterCarParameters | None = None) -> np.ndarray:
    """G_ẍc,ẋg(jω) = C[0] (jωI − A)⁻¹ B[:, 1] + D[0, 1] of the linear model (3) with damper ``d_c``, in 1/s."""
    A, B, C, D = (np.asarray(m) for m in linear_matrices(plant or QuarterCarParameters(), d_c))
    w = 2 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
    M = 1j * w[:, None, None] * np.eye(4) - A
    x = np.linalg.solve(M, np.broadcast_to(B[:, 1:2], (w.size, 4, 1)))[..., 0]
    return x @ C[0] + D[0, 1]


def plot_comfort_filter_bode(path: Path, dt: float = 1e-3,
                             title: str = "Comfort filter G_f,comf (Fig. 2b)") -> Path:
    """Bode magnitude and phase of G_f,comf(s) over 0.1–100 Hz and of its discretisation at ``dt``."""
    plt = pyplot()
    f = np.logspace(-1, 2, 600)
    curves = {"continuous G_f,comf(s) (6)": (comfort_filter_response(f), "k", "-"),
              f"discrete, Tustin at {dt * 1e3:g} ms, pre-warped at 6 Hz": (comfort_filter_response(f, dt),
                                                                             "tab:blue", "--")}
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, (h, color, ls) in curves.items():
        ax_m.semilogx(f, _db(h), color=color, ls=ls, lw=1.4, label=label)
        ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(h))), color=color, ls=ls, lw=1.4)
    for ax in (ax_m, ax_p):
        _shade_band(ax)
        ax.grid(alpha=0.3, which="both")
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [°]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_p.set_xlim(f[0], f[-1])
    ax_m.legend(fontsize=8, loc="lower center")
    ax_m.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_damping_conflict(path: Path, dampings: Sequence[float] = (365.0, 600.0, 900.0, 1500.0, 3000.0),
                          plant: QuarterCarParameters | None = None,
                          title: str = "Damping–isolation conflict (Fig. 2a)") -> Path:
    """|G_ẍc,ẋg(jω)| in dB over 0.5–30 Hz for constant dampers d_c, with f_c, f_w and 4–8 Hz marked."""
    plt = pyplot()
    plant = plant or QuarterCarParameters()
    f = np.logspace(np.log10(0.5), np.log10(30.0), 600)
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(dampings)))
    fig, ax = plt.subplots(figsize=(8, 5))
    for d_c, color in zip(dampings, colors):
        ax.semilogx(f, _db(chassis_acceleration_response(f, d_c, plant)), color=color, lw=1.5,
                    label=f"d_c = {d_c:g} N s/m")
    for name, fn in zip(("f_c", "f_w"), natural_frequencies(plant)):
        ax.axvline(fn, color="0.4", lw=0.8, ls=":")
        ax.annotate(f"{name} = {fn:.2f} Hz", (fn, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                    textcoords="offset points", fontsize=8, color="0.3")
    _shade_band(ax)
    ax.set_xlim(f[0], f[-1])
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|G_ẍc,ẋg(jω)| [dB re 1 s⁻¹]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


# --- Fig. 12: bump signals ---------------------------------------------------------------------

def bump_broken_bounds(runs: Mapping[str, pd.DataFrame], F_stat: float) -> dict[str, list[str]]:
    """The bounds each run breaks, from its own signals (``F_dyn, x_cw, F``; strict bounds)."""
    from orchestrator.report.figures import signal_broken_bounds

    return signal_broken_bounds(runs, F_stat)


def bump_figure(runs: Mapping[str, pd.DataFrame], F_stat: float, x_limit: float = 0.05,
                title: str = "Singular disturbance event (Fig. 12)", scheduled: Sequence[str] | None = None,
                broken: Mapping[str, Sequence[str]] | None = None):
    """The bump figure as a matplotlib figure (see :func:`plot_bump_signals`)."""
    from orchestrator.analysis.kpis import KPIS
    from orchestrator.report.figures import LIMIT_LABEL_BOX, bound_mark_handle, bound_mark_label, mark_signal_breaks

    plt = pyplot()
    has_q = [q for q in ("q_fdyn", "q_susp") if any(q in df for df in runs.values())]
    scheduled = [n for n in runs if any(q in runs[n] for q in has_q)] if scheduled is None else list(scheduled)
    panels = [("xdd_c", "ẍ_c [m/s²]", 1.0), ("F_dyn", "F_dyn [N]", 1.0), ("x_cw", "x_cw [cm]", 100.0)]
    panels += [(q, f"{q} [–]", 1.0) for q in has_q if scheduled]
    panels += [("F", "F [N]", 1.0)]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.9 * len(panels) + 1.4), sharex=True, squeeze=False)
    axes = axes[:, 0]
    by_col = {col: ax for ax, (col, _, _) in zip(axes, panels)}
    scale = {col: f for col, _, f in panels}
    colors = _colors(runs)
    broken = bump_broken_bounds(runs, F_stat) if broken is None else {n: list(broken.get(n, [])) for n in runs}
    symbol = {k.name: k.symbol for k in KPIS}
    lines = {}
    for name, df in runs.items():
        for ax, (col, _, f) in zip(axes, panels):
            if col in df and (col not in ("q_fdyn", "q_susp") or name in scheduled):
                (lines[name, col],) = ax.plot(df["time"], df[col] * f, color=colors[name], lw=1.1, label=name)
        mark_signal_breaks(by_col, scale, df, broken[name])
    ax_f, ax_x = by_col["F_dyn"], by_col["x_cw"]
    ax_f.axhline(-F_stat, color="r", ls="--", lw=0.9)
    ax_f.annotate(f"−F_stat = −{F_stat:.1f} N (lift-off)", (1.0, -F_stat), xycoords=("axes fraction", "data"),
                  xytext=(-4, 3), textcoords="offset points", ha="right", va="bottom", fontsize=7.5, color="r",
                  zorder=10, bbox=LIMIT_LABEL_BOX)
    for lim in (-x_limit, x_limit):
        ax_x.axhline(100 * lim, color="r", ls="--", lw=0.9)
        sign = "+" if lim > 0 else "−"
        ax_x.annotate(f"{sign}x̄_cw = {sign}{100 * abs(lim):g} cm (deflection limit)", (1.0, 100 * lim),
                      xycoords=("axes fraction", "data"), xytext=(-4, -3 if lim > 0 else 3),
                      textcoords="offset points", ha="right", va="top" if lim > 0 else "bottom", fontsize=7.5,
                      color="r", zorder=10, bbox=LIMIT_LABEL_BOX)
    ax_x.set_ylim(-100 * x_limit * 1.15, 100 * x_limit * 1.15)
    unscheduled = [n for n in runs if n not in scheduled]
    for q in has_q:
        if q in by_col:
            by_col[q].set_ylim(-0.05, 1.05)
            if unscheduled:
                by_col[q].text(0.01, 0.93, f"not drawn: {', '.join(unscheduled)} (no scheduling in that control law)",
                               transform=by_col[q].transAxes, fontsize=7.5, color="0.35", va="top")
    for ax, (_, label, _) in zip(axes, panels):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles = [lines[n, "xdd_c"] for n in runs if (n, "xdd_c") in lines]
    labels = [n + (f" ✗ {', '.join(symbol.get(b, b) for b in broken[n])}" if broken[n] else "")
              for n in runs if (n, "xdd_c") in lines]
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=max(1, len(handles)),
               fontsize=7.5, framealpha=0.9)
    fig.legend([bound_mark_handle("")], [bound_mark_label(F_stat, width=120)], loc="upper center",
               bbox_to_anchor=(0.5, 0.94), fontsize=7.5, frameon=False)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 0.915))
    return fig


def plot_bump_signals(runs: Mapping[str, pd.DataFrame], path: Path, F_stat: float, x_limit: float = 0.05,
                      title: str = "Singular disturbance event (Fig. 12)", scheduled: Sequence[str] | None = None,
                      broken: Mapping[str, Sequence[str]] | None = None) -> Path:
    """Stacked ẍ_c, F_dyn, x_cw, q_fdyn, q_susp and F of several runs over time.

    Each frame has ``time, xdd_c, F_dyn, x_cw, F`` and, for adaptive runs, ``q_fdyn, q_susp``.
    The q panels show the runs named in ``scheduled`` (default: every run with them; a
    controller whose law does not schedule is left out there, and the panel says so), and
    are left out if none. The limits −F_stat and ±x̄_cw are drawn and labelled. A run that
    breaks a bound (``broken``: run → bound names; default from its own signals) carries the
    broken-bound mark at its worst sample of that signal and in the legend.
    """
    return save_figure(bump_figure(runs, F_stat, x_limit, title, scheduled, broken), path)


# --- Fig. 13: spider chart ---------------------------------------------------------------------

#: The radial scale of every spider chart (gain P_g (41)): one scale for all roads, so that the
#: charts compare; gains beyond it sit on the centre or on the outer ring (their labels say so).
SPIDER_RANGE = (-0.40, 0.60)


def spider_radii(gains: pd.DataFrame, floor: float = SPIDER_RANGE[0], top: float | None = None) -> pd.DataFrame:
    """Spider radii: run × KPI symbol, in order of appearance; gains clipped to [``floor``, ``top``], NaN → floor."""
    wide = gains.pivot(index="run", columns="symbol", values="gain")
    wide = wide.reindex(index=pd.unique(gains["run"]), columns=pd.unique(gains["symbol"]))
    return wide.astype(float).fillna(floor).clip(lower=floor, upper=top)


def spider_figure(table: pd.DataFrame, title: str = "Performance gains against passive (Fig. 13)",
                  kpis: Sequence[str] | None = None, scale: tuple[float, float] = SPIDER_RANGE,
                  F_stat: float | None = None, lift_off: bool = False):
    """The spider chart of one road as a matplotlib figure (see :func:`plot_spider`)."""
    from matplotlib.legend_handler import HandlerTuple

    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    plt = pyplot()
    floor, top = scale
    kpis = list(kpis) if kpis is not None else list(dict.fromkeys(table["kpi"]))
    axes_rows = table[table["kpi"].isin(kpis)].copy()
    axes_rows["order"] = axes_rows["kpi"].map({k: i for i, k in enumerate(kpis)})
    axes_rows = axes_rows.sort_values("order", kind="stable")
    radii = spider_radii(axes_rows, floor, top).drop(index="passive", errors="ignore")
    symbols = list(radii.columns)
    kpi_of = dict(zip(axes_rows["symbol"], axes_rows["kpi"]))
    from orchestrator.analysis.kpis import KPI_NAMES

    # a bound per KPI (the lift-off share row repeats min F_dyn's verdict on the Gaussian roads)
    broken = {run: [r.kpi for r in g.itertuples() if r.within is False and r.kpi in KPI_NAMES]
              for run, g in table.groupby("run", sort=False)} if "within" in table else {}
    theta = np.linspace(0.0, 2 * np.pi, len(symbols), endpoint=False)
    closed = np.append(theta, theta[0])
    colors = _colors(radii.index)
    fig, ax = plt.subplots(figsize=(11.5, 7.2), subplot_kw={"projection": "polar"})
    fig.subplots_adjust(left=0.07, right=0.6, top=0.86, bottom=0.1)
    handles, labels = [], []
    mark = bound_mark_handle("", size=8)

    def entry(line, run: str, label: str) -> None:
        bad = broken.get(run, [])
        if bad:
            from orchestrator.analysis.kpis import KPIS

            sym = {k.name: k.symbol for k in KPIS}
            handles.append((line, mark))
            labels.append(f"{label} ✗ {', '.join(sym.get(b, b) for b in bad)}")
        else:
            handles.append(line)
            labels.append(label)
        where = [i for i, s in enumerate(symbols) if kpi_of[s] in bad]
        r = radii.loc[run].to_numpy() if run in radii.index else np.zeros(len(symbols))
        mark_broken(ax, theta[where], r[where])

    ring = np.linspace(0.0, 2 * np.pi, 361)
    (passive_line,) = ax.plot(ring, np.zeros_like(ring), color="k", lw=2.2, zorder=3)
    for run, r in radii.iterrows():
        values = np.append(r.to_numpy(), r.iloc[0])
        (line,) = ax.plot(closed, values, color=colors[run], lw=1.6, marker="o", ms=4, zorder=4)
        ax.fill(closed, values, color=colors[run], alpha=0.10, zorder=2)
        entry(line, run, run)
    if "passive" in set(table["run"]):
        entry(passive_line, "passive", "passive (0 %)")
    ax.set_ylim(floor, top)
    ticks = np.arange(np.ceil(floor / 0.2 - 1e-9) * 0.2, top + 1e-9, 0.2)
    ax.set_yticks(ticks, [""] * len(ticks))  # the rings stay; their labels are drawn above the polygons
    between = theta[0] + (theta[1] - theta[0]) / 2 if len(theta) > 1 else np.pi / 4
    for t in ticks:
        text = (f"≤ {100 * t:.0f} %" if abs(t - floor) < 1e-9 else f"≥ +{100 * t:.0f} %" if abs(t - top) < 1e-9
                else "0 %" if abs(t) < 1e-9 else f"{100 * t:+.0f} %")
        ax.text(between, t, text, fontsize=7.5, ha="center", va="center", zorder=10, gid="spider-tick",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "0.6", "lw": 0.5, "alpha": 0.9})
    ax.set_xticks(theta, symbols, fontsize=9)
    ax.grid(alpha=0.35)
    handles.append(mark)
    labels.append(bound_mark_label(F_stat, lift_off, width=42))
    fig.legend(handles, labels, handler_map={tuple: HandlerTuple(ndivide=None)}, fontsize=8, loc="center left",
               bbox_to_anchor=(0.64, 0.5), frameon=True)
    fig.suptitle(title, x=0.335, y=0.975)
    fig.text(0.335, 0.02, f"gain P_g (41) against passive, one scale for every road: centre ≤ {100 * floor:.0f} %, "
             f"outer ring ≥ +{100 * top:.0f} %; bold circle: passive (0 %)", ha="center", fontsize=8, color="0.3")
    return fig


def plot_spider(table: pd.DataFrame, path: Path, title: str = "Performance gains against passive (Fig. 13)",
                kpis: Sequence[str] | None = None, scale: tuple[float, float] = SPIDER_RANGE,
                F_stat: float | None = None, lift_off: bool = False) -> Path:
    """One polygon per run (not passive) of the gains (41) on the KPI axes; bold circle = passive (0 %).

    ``table`` is one road's tidy KPI table (:func:`orchestrator.analysis.kpis.kpi_table`):
    ``run, kpi, symbol, gain, within``, any runs. ``kpis`` are the axes (default: every KPI
    of the table). Every run that breaks a bound (``within`` False, any KPI of the table) has
    the broken-bound mark on the axes of the bounds it breaks and beside its legend entry,
    which names them. ``scale`` is the radial range (the same for every road by default).
    """
    return save_figure(spider_figure(table, title, kpis, scale, F_stat, lift_off), path)


# --- images ------------------------------------------------------------------------------------

def count_ink(path: Path) -> float:
    """Fraction of the pixels of a PNG that differ from its background (the most common pixel value)."""
    from matplotlib import image

    img = image.imread(Path(path))
    if img.dtype.kind == "f":
        img = np.round(img * 255)
    px = img.astype(np.int64).reshape(img.shape[0] * img.shape[1], -1)
    codes = px @ (256 ** np.arange(px.shape[1], dtype=np.int64))
    values, counts = np.unique(codes, return_counts=True)
    return float(np.mean(codes != values[np.argmax(counts)]))
