"""Study 2, the sag mechanism: mean deflection and q_susp against the gain set and the damper asymmetry.

The spec (``orchestrator/data/sweeps/sag.json``, :data:`SPEC`, run by ``suspension study
passive-front``) runs on the reference engine. The report (:func:`sag_report`): the sag per
controller and damper table, with, as a labelled extension beyond the paper, a remedy
(integral action on the static deflection, :class:`IntegralSagRemedy`) measured against it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.results import write_csv, write_text
from orchestrator.studies.common import keeps_bounds, md_table
from orchestrator.sweep.registry import Study, register_study

#: The study's spec, in :data:`orchestrator.studies.SPEC_DIR` (without ``.json``).
SPEC = "sag"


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
    from orchestrator.reference.controllers import TrueStateController
    from orchestrator.reference.setup import reference_setup
    from orchestrator.reference.simulator import simulate

    out = []
    for gs in gain_sets:
        for scale in scales:
            for k_i in k_i_values:
                sc = load_scenario(f"ideal-{road}", settings={"controller.law": "adaptive-lqr",
                                                              "controller.gain_set": gs, "road.scale": scale})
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
    from orchestrator.report.figures import bound_mark_handle, bound_mark_label, mark_broken, pyplot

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
    from orchestrator.report.figures import save_figure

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
    from orchestrator.datafiles import DESIGN_FILE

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
             "", md_table(show), "", "![sag](figures/sag.png)", "",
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
             "held coupling; `orchestrator.studies.sag.IntegralSagRemedy`, no FMU code changed). k_i = 0 is the "
             "paper's controller.", "", md_table(rem_show), ""]
    files["report"] = write_text(out / "sag.md", "\n".join(lines) + "\n")
    return files


STUDY = register_study(Study("sag", sag_report))
