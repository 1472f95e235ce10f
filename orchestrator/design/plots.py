"""Figures of the design toolchain: Pareto front (Fig. 10), conflict diagrams of the
interpolated gains (Fig. 11) and the circle criterion in the Nyquist plane (23)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.report.figures import CONTROLLER_COLORS, controller_color, pyplot, save_figure

#: Colour (the controller's, as in every figure) and marker of each gain of the design.
_MARK = {name: (CONTROLLER_COLORS[name], m) for name, m in (("k_comf", "o"), ("k_safe", "s"), ("k_susp", "D"),
                                                             ("k_lqr", "^"))}


def pareto_figure(design: dict, title: str = "Pareto front of the LQR weights"):
    """The Pareto figure as a matplotlib figure (see :func:`plot_pareto`)."""
    from orchestrator.analysis.kpis import F_STAT_DEFAULT, bounds, broken_bounds, gaussian_road
    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    plt = pyplot()
    F_stat = float(design.get("F_stat", F_STAT_DEFAULT))
    front = pd.DataFrame(design["front"])
    check = design.get("check_road")
    fig, axes = plt.subplots(1, 2 if check else 1, figsize=(14 if check else 7.5, 6.0), squeeze=False)

    def panel(ax, points: pd.DataFrame, passive: dict, gains: dict, label: str, road: str) -> None:
        # on a Gaussian road min F_dyn reads "no more lift-off than passive": judged where the design
        # file holds the lift-off shares, else left out there (the legend says so)
        gaussian = gaussian_road(road)
        ref = passive.get("lift_off_share") if gaussian else None
        skip = {"F_dyn_min"} if gaussian and (ref is None or "lift_off_share" not in points) else set()

        def breaks(kp) -> bool:
            values = {k: v for k, v in kp.items() if k not in skip}
            return bool(broken_bounds(values, F_stat, ref if "lift_off_share" in values else None))

        bad = np.array([breaks(r) for r in points.to_dict("records")], dtype=bool)
        ax.plot(points["F_dyn_rms"][~bad], points["xdd_c_comf_rms"][~bad], ".", color="0.45", ms=4, label=label)
        mark_broken(ax, points["F_dyn_rms"][bad], points["xdd_c_comf_rms"][bad], size=5)
        ax.plot(passive["F_dyn_rms"], passive["xdd_c_comf_rms"], "k*", ms=13, label="passive")
        if breaks(passive):
            mark_broken(ax, passive["F_dyn_rms"], passive["xdd_c_comf_rms"], size=8)
        for name, kp in gains.items():
            c, m = _MARK.get(name, (controller_color(name), "o"))
            ax.plot(kp["F_dyn_rms"], kp["xdd_c_comf_rms"], m, color=c, ms=10, mec="k", label=f"{name} (chosen)")
            if breaks(kp):
                mark_broken(ax, kp["F_dyn_rms"], kp["xdd_c_comf_rms"], size=8)
        handles, labels = ax.get_legend_handles_labels()
        handles.append(bound_mark_handle("", size=8))
        which = [k for k in bounds(F_stat) if k not in skip]
        labels.append(bound_mark_label(F_stat, which=which, width=48)
                      + ("\n(min F_dyn not judged: no lift-off shares here)" if skip else ""))
        ax.legend(handles, labels, fontsize=7.5)

    for a in axes[0]:
        a.axvline(F_stat / 3, color="r", ls="--", lw=0.9, label=f"F_stat/3 = {F_stat / 3:.1f} N")
    ax = axes[0, 0]
    panel(ax, front, design["passive"], {n: g["kpis"] for n, g in design.get("gains", {}).items()},
          "Pareto front (NSGA-II)", design["settings"]["road"])
    ax.set_title(f"{title}, road {design['settings']['road']}")
    if check:
        bx = axes[0, 1]
        chosen = check.get("gains") or {}
        b = check.get("best_within_bound")
        if b:
            bx.plot(b["F_dyn_rms"], b["xdd_c_comf_rms"], "o", mfc="none", mec="tab:blue", ms=14,
                    label="most comfortable within F_stat/3")
        panel(bx, pd.DataFrame(check["front"]), check["passive"], chosen, "gains of the front", check["road"])
        if not chosen:
            bx.text(0.02, 0.02, "the chosen gains on this road are not in this design file "
                    "(run 'suspension design' again)", transform=bx.transAxes, fontsize=7.5, color="0.35")
        bx.set_title(f"The same gains on {check['road']}")
    for a in axes[0]:
        a.set_xlabel("‖F_dyn‖_rms [N]")
        a.set_ylabel("‖ẍ_c,comf‖_rms [m/s²]")
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_pareto(design: dict, path: Path, title: str = "Pareto front of the LQR weights") -> Path:
    """Front in (‖F_dyn‖_rms, ‖ẍ_c,comf‖_rms) with the chosen gains, the passive rig and F_stat/3
    (Fig. 10); with a ``check_road`` result, a second panel shows the same gains on that road,
    the chosen ones among them (``check_road["gains"]``). Every point that breaks a bound (of
    the KPIs the design file holds for it) is drawn as, or carries, the broken-bound mark."""
    return save_figure(pareto_figure(design, title), path)


_EDGES = {"comf-safe": "tab:green", "comf-susp": "tab:purple", "safe-susp": "tab:red"}


def interpolation_figure(study: pd.DataFrame, design: dict | None, F_stat: float,
                         title: str = "Interpolated gains (17) on P1"):
    """The conflict diagrams as a matplotlib figure (see :func:`plot_interpolation`)."""
    from orchestrator.analysis.kpis import X_CW_STD_LIMIT, kept_bounds
    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken

    plt = pyplot()
    pairs = (("F_dyn_rms", "xdd_c_comf_rms"), ("x_cw_std", "xdd_c_comf_rms"), ("x_cw_std", "F_dyn_rms"))
    labels = {"F_dyn_rms": "‖F_dyn‖_rms [N]", "xdd_c_comf_rms": "‖ẍ_c,comf‖_rms [m/s²]",
              "x_cw_std": "‖x_cw‖_std [cm]"}
    scale = {"F_dyn_rms": 1.0, "xdd_c_comf_rms": 1.0, "x_cw_std": 100.0}
    limits = {"F_dyn_rms": F_stat / 3.0, "x_cw_std": 100 * X_CW_STD_LIMIT}
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.6))
    front = pd.DataFrame(design["front"]) if design else None
    kept = kept_bounds(study, F_stat, study.get("passive_lift_off_share"))
    bad = ~np.logical_and.reduce([np.asarray(v, dtype=bool) for v in kept.values()])
    lift_off = "passive_lift_off_share" in study
    for ax, (xk, yk) in zip(axes, pairs):
        inner = study[study["edge"] == ""]
        ax.plot(inner[xk] * scale[xk], inner[yk] * scale[yk], ".", color="0.7", ms=4, label="interior of the grid")
        for edge, color in _EDGES.items():
            e = study[study["edge"] == edge].sort_values(["q_fdyn", "q_susp"])
            ax.plot(e[xk] * scale[xk], e[yk] * scale[yk], "-o", color=color, ms=3, lw=1.2, label=edge)
        mark_broken(ax, study[xk][bad] * scale[xk], study[yk][bad] * scale[yk], size=6)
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
    handles, texts = axes[0].get_legend_handles_labels()
    handles.append(bound_mark_handle("", size=7))
    texts.append(bound_mark_label(F_stat, lift_off, width=44) + " (interpolated gains)")
    axes[0].legend(handles, texts, fontsize=7)
    fig.suptitle(title + f"; red dashed: the bounds F_stat/3 = {F_stat / 3:.1f} N, x̄_cw/3 = "
                 f"{100 * X_CW_STD_LIMIT:.2f} cm")
    fig.tight_layout()
    return fig


def plot_interpolation(study: pd.DataFrame, design: dict | None, path: Path, F_stat: float,
                       title: str = "Interpolated gains (17) on P1") -> Path:
    """The three conflict diagrams of Fig. 11 with the grid's edges (carpet lines), the
    interior points, the front and the passive rig, and the bounds; every interpolated gain
    that breaks a bound carries the broken-bound mark."""
    return save_figure(interpolation_figure(study, design, F_stat, title), path)


def plot_circle(gains: dict, path: Path, plant=None, title: str = "Circle criterion (23)") -> Path:
    """Nyquist curves G(jω) of every gain and the line Re = -1/(d_c,max - d_c,min)."""
    return save_figure(circle_figure(gains, plant, title), path)


def circle_figure(gains: dict, plant=None, title: str = "Circle criterion (23)"):
    """The circle-criterion figure as a matplotlib figure (see :func:`plot_circle`); each gain in its
    controller's colour."""
    from orchestrator.design.stability import circle_criterion, circle_response

    plt = pyplot()
    fig, (ax, axr) = plt.subplots(1, 2, figsize=(13, 5))
    res = None
    for name, k in gains.items():
        res = circle_criterion(k, plant)
        w, G = circle_response(k, plant, res.sector[0])
        c = controller_color(name)
        ax.plot(G.real, G.imag, color=c, lw=1.2, label=f"{name} (margin {res.margin:.2e} "
                f"{'as ω → ∞' if np.isinf(res.frequency_hz) else f'at {res.frequency_hz:.1f} Hz'})")
        ax.plot(G.real, -G.imag, color=c, lw=0.6, ls=":")
        axr.semilogx(w / (2 * np.pi), G.real, color=c, lw=1.2, label=name)
    if res is not None:
        line = -1.0 / (res.sector[1] - res.sector[0])
        ax.axvline(line, color="r", ls="--", lw=1, label=f"-1/(d_max - d_min) = {line:.2e}")
        axr.axhline(line, color="r", ls="--", lw=1)
    ax.set_xlabel("Re G(jω) [m/(N s)]")
    ax.set_ylabel("Im G(jω) [m/(N s)]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    axr.set_xlim(0.1, 100.0)
    axr.set_xlabel("frequency [Hz]")
    axr.set_ylabel("Re G(jω) [m/(N s)]")
    axr.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    return fig
