"""Figures of the design toolchain: Pareto front (Fig. 10), conflict diagrams of the
interpolated gains (Fig. 11) and the circle criterion in the Nyquist plane (23)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.report.figures import pyplot, save_figure

_MARK = {"k_comf": ("tab:green", "o"), "k_safe": ("tab:red", "s"), "k_susp": ("tab:purple", "D"),
         "k_lqr": ("tab:orange", "^")}


def plot_pareto(design: dict, path: Path, title: str = "Pareto front of the LQR weights") -> Path:
    """Front in (‖F_dyn‖_rms, ‖ẍ_c,comf‖_rms) with the chosen gains, the passive rig and F_stat/3
    (Fig. 10); with a ``check_road`` result, a second panel shows the same gains on that road."""
    plt = pyplot()
    front = pd.DataFrame(design["front"])
    check = design.get("check_road")
    fig, axes = plt.subplots(1, 2 if check else 1, figsize=(14 if check else 7.5, 5.5), squeeze=False)
    ax = axes[0, 0]
    ax.plot(front["F_dyn_rms"], front["xdd_c_comf_rms"], ".", color="0.45", ms=4, label="Pareto front (NSGA-II)")
    p = design["passive"]
    ax.plot(p["F_dyn_rms"], p["xdd_c_comf_rms"], "k*", ms=13, label="passive")
    for name, g in design.get("gains", {}).items():
        c, m = _MARK.get(name, ("tab:blue", "o"))
        ax.plot(g["kpis"]["F_dyn_rms"], g["kpis"]["xdd_c_comf_rms"], m, color=c, ms=9, mec="k", label=name)
    ax.set_title(f"{title}, road {design['settings']['road']}")
    if check:
        bx = axes[0, 1]
        cf = pd.DataFrame(check["front"])
        bx.plot(cf["F_dyn_rms"], cf["xdd_c_comf_rms"], ".", color="0.45", ms=4, label="gains of the front")
        q = check["passive"]
        bx.plot(q["F_dyn_rms"], q["xdd_c_comf_rms"], "k*", ms=13, label="passive")
        if check.get("best_within_bound"):
            b = check["best_within_bound"]
            bx.plot(b["F_dyn_rms"], b["xdd_c_comf_rms"], "o", mfc="none", mec="tab:blue", ms=12,
                    label="most comfortable within F_stat/3")
        bx.set_title(f"The same gains on {check['road']}")
    for a in axes[0]:
        if "F_stat" in design:
            a.axvline(design["F_stat"] / 3, color="r", ls="--", lw=0.9, label="F_stat/3")
        a.set_xlabel("‖F_dyn‖_rms [N]")
        a.set_ylabel("‖ẍ_c,comf‖_rms [m/s²]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


_EDGES = {"comf-safe": "tab:green", "comf-susp": "tab:purple", "safe-susp": "tab:red"}


def plot_interpolation(study: pd.DataFrame, design: dict | None, path: Path, F_stat: float,
                       title: str = "Interpolated gains (17) on P1") -> Path:
    """The three conflict diagrams of Fig. 11 with the grid's edges (carpet lines), the
    interior points, the front and the passive rig, and the bounds."""
    plt = pyplot()
    pairs = (("F_dyn_rms", "xdd_c_comf_rms"), ("x_cw_std", "xdd_c_comf_rms"), ("x_cw_std", "F_dyn_rms"))
    labels = {"F_dyn_rms": "‖F_dyn‖_rms [N]", "xdd_c_comf_rms": "‖ẍ_c,comf‖_rms [m/s²]",
              "x_cw_std": "‖x_cw‖_std [cm]"}
    scale = {"F_dyn_rms": 1.0, "xdd_c_comf_rms": 1.0, "x_cw_std": 100.0}
    limits = {"F_dyn_rms": F_stat / 3.0, "x_cw_std": 100 * 0.05 / 3.0}
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    front = pd.DataFrame(design["front"]) if design else None
    for ax, (xk, yk) in zip(axes, pairs):
        inner = study[study["edge"] == ""]
        ax.plot(inner[xk] * scale[xk], inner[yk] * scale[yk], ".", color="0.7", ms=4, label="interior of the grid")
        for edge, color in _EDGES.items():
            e = study[study["edge"] == edge].sort_values(["q_fdyn", "q_susp"])
            ax.plot(e[xk] * scale[xk], e[yk] * scale[yk], "-o", color=color, ms=3, lw=1.2, label=edge)
        if front is not None:
            ax.plot(front[xk] * scale[xk], front[yk] * scale[yk], "x", color="0.3", ms=3, label="Pareto front")
        if design:
            p = design["passive"]
            ax.plot(p[xk] * scale[xk], p[yk] * scale[yk], "k*", ms=12, label="passive")
        for key, axis in ((xk, ax.axvline), (yk, ax.axhline)):
            if key in limits:
                axis(limits[key], color="r", ls="--", lw=0.9)
        ax.set_xlabel(labels[xk])
        ax.set_ylabel(labels[yk])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_circle(gains: dict, path: Path, plant=None, title: str = "Circle criterion (23)") -> Path:
    """Nyquist curves G(jω) of every gain and the line Re = -1/(d_c,max - d_c,min)."""
    from orchestrator.design.stability import circle_criterion, circle_response

    plt = pyplot()
    fig, (ax, axr) = plt.subplots(1, 2, figsize=(13, 5))
    res = None
    for name, k in gains.items():
        res = circle_criterion(k, plant)
        w, G = circle_response(k, plant, res.sector[0])
        c = _MARK.get(name, ("tab:blue", "o"))[0]
        ax.plot(G.real, G.imag, color=c, lw=1.2, label=f"{name} (margin {res.margin:.2e} "
                f"{'as ω → ∞' if np.isinf(res.frequency_hz) else f'at {res.frequency_hz:.1f} Hz'})")
        ax.plot(G.real, -G.imag, color=c, lw=0.6, ls=":")
        axr.semilogx(w / (2 * np.pi), G.real, color=c, lw=1.2, label=name)
    if res is not None:
        line = -1.0 / (res.sector[1] - res.sector[0])
        ax.axvline(line, color="r", ls="--", lw=1, label=f"-1/(d_max - d_min) = {line:.2e}")
        axr.axhline(line, color="r", ls="--", lw=1)
    ax.set_xlabel("Re G(jω) [m/(N s)]")
    ax.set_ylabel("Im G(jω)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    axr.set_xlim(0.1, 100.0)
    axr.set_xlabel("frequency [Hz]")
    axr.set_ylabel("Re G(jω)")
    axr.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
