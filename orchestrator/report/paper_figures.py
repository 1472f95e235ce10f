"""Figures of the report that reproduces Section V of Koch & Kloiber.

- :func:`plot_damping_conflict` — Fig. 2(a): Bode magnitude of the chassis acceleration per
  road velocity, G_ẍc,ẋg(jω), for several constant damping coefficients d_c (the
  damping–isolation conflict).
- :func:`plot_comfort_filter_bode` — Fig. 2(b): Bode plot of the comfort filter G_f,comf(s) (6),
  with the discrete filter the KPIs actually use.
- :func:`plot_bump_signals` — Fig. 12: signals of the singular disturbance event (bump), with
  the limits −F_stat and ±x_cw,max and the adaptation parameters q_fdyn, q_susp.
- :func:`plot_spider` — Fig. 13: spider chart of the performance gains (41) against passive;
  the centre stands for a gain of −40 % or less.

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
    A, B, C, D = linear_matrices(plant or QuarterCarParameters(), d_c)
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
              f"discrete, Tustin at {dt * 1e3:g} ms": (comfort_filter_response(f, dt), "tab:blue", "--")}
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

def plot_bump_signals(runs: Mapping[str, pd.DataFrame], path: Path, F_stat: float, x_limit: float = 0.05,
                      title: str = "Singular disturbance event (Fig. 12)") -> Path:
    """Stacked ẍ_c, F_dyn, x_cw, q_fdyn, q_susp and F of several runs over time.

    Each frame has ``time, xdd_c, F_dyn, x_cw, F`` and, for adaptive runs, ``q_fdyn, q_susp``;
    the q panels are left out if no run has them, and runs without them are skipped there.
    """
    plt = pyplot()
    panels = [("xdd_c", "ẍ_c [m/s²]", 1.0), ("F_dyn", "F_dyn [N]", 1.0), ("x_cw", "x_cw [cm]", 100.0)]
    panels += [(q, f"{q} [-]", 1.0) for q in ("q_fdyn", "q_susp") if any(q in df for df in runs.values())]
    panels += [("F", "F [N]", 1.0)]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.9 * len(panels) + 1), sharex=True, squeeze=False)
    axes = axes[:, 0]
    colors = _colors(runs)
    for name, df in runs.items():
        for ax, (col, _, scale) in zip(axes, panels):
            if col in df:
                ax.plot(df["time"], df[col] * scale, color=colors[name], lw=1.1, label=name)
    by_col = {col: ax for ax, (col, _, _) in zip(axes, panels)}
    by_col["F_dyn"].axhline(-F_stat, color="r", ls="--", lw=0.9, label="−F_stat")
    for lim in (-x_limit, x_limit):
        by_col["x_cw"].axhline(100 * lim, color="r", ls="--", lw=0.9)
    for q in ("q_fdyn", "q_susp"):
        if q in by_col:
            by_col[q].set_ylim(-0.05, 1.05)
    for ax, (_, label, _) in zip(axes, panels):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right", ncol=len(runs), framealpha=0.9)
    by_col["F_dyn"].legend(handles=by_col["F_dyn"].lines[-1:], fontsize=8, loc="lower right")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


# --- Fig. 13: spider chart ---------------------------------------------------------------------

def spider_radii(gains: pd.DataFrame, floor: float = -0.40) -> pd.DataFrame:
    """Spider radii: run × KPI symbol, both in order of appearance; gains clipped at ``floor``, NaN → floor."""
    wide = gains.pivot(index="run", columns="symbol", values="gain")
    wide = wide.reindex(index=pd.unique(gains["run"]), columns=pd.unique(gains["symbol"]))
    return wide.astype(float).fillna(floor).clip(lower=floor)


def plot_spider(gains: pd.DataFrame, path: Path, title: str = "Performance gains against passive (Fig. 13)",
                floor: float = -0.40) -> Path:
    """One polygon per run (not passive) of the gains (41) on the KPI axes; bold circle = passive (0 %)."""
    plt = pyplot()
    radii = spider_radii(gains, floor).drop(index="passive", errors="ignore")
    theta = np.linspace(0.0, 2 * np.pi, radii.shape[1], endpoint=False)
    closed = np.append(theta, theta[0])
    colors = _colors(radii.index)
    fig, ax = plt.subplots(figsize=(7, 7), subplot_kw={"projection": "polar"})
    for run, r in radii.iterrows():
        values = np.append(r.to_numpy(), r.iloc[0])
        ax.plot(closed, values, color=colors[run], lw=1.6, marker="o", ms=4, label=run)
        ax.fill(closed, values, color=colors[run], alpha=0.12)
    top = max(0.2, float(np.ceil(np.nanmax(radii.to_numpy(), initial=0.0) * 10 + 1) / 10))
    ring = np.linspace(0.0, 2 * np.pi, 361)
    ax.plot(ring, np.zeros_like(ring), color="k", lw=2.2, label="passive (0 %)")
    inner = np.arange(np.ceil(floor / 0.2 - 1e-9) * 0.2, top + 1e-9, 0.2)
    ticks = np.r_[floor, inner[inner > floor + 0.05]]
    labels = [f"≤ {100 * floor:.0f} %"] + [f"{100 * t:+.0f} %" if abs(t) > 1e-9 else "0 %" for t in ticks[1:]]
    ax.set_ylim(floor, top)
    ax.set_yticks(ticks, labels, fontsize=7)
    ax.set_xticks(theta, list(radii.columns), fontsize=9)
    ax.set_rlabel_position(180 / max(1, radii.shape[1]))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", bbox_to_anchor=(1.25, 1.1))
    ax.set_title(title, pad=24)
    fig.text(0.5, 0.02, f"gain P_g (41) against passive; centre: ≤ {100 * floor:.0f} %, bold circle: passive (0 %)",
             ha="center", fontsize=8, color="0.3")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return save_figure(fig, path)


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
