"""Study 2, the combination search: does a rig variant reproduce the paper's Section V ordering?

The spec (``orchestrator/data/sweeps/ordering.json``, :data:`SPEC`, run by ``suspension study
passive-front``) combines plausible rig variants. The ordering engine (``"engine":
"ordering"``, :func:`run_ordering`): one point is one variant of the rig, expressed through
the parameters of the scenario's system (plant parameters, damper table, actuator matrices,
the road's waviness) and the options ``ordering.*`` (:data:`ORDERING_OPTIONS`). The controller
knows the rig it runs on: the plant fields of the controller (masses, stiffnesses, friction,
damper table) follow the variant's plant. On the reference simulator with the true states
(the reference engine's semantics, ``coupling="held"``):

1. P1, the scenario's road, is rescaled so that the variant's passive rig gives
   ‖F_dyn‖_rms = 320 N; P2 (``roads.json``) so that it gives ‖x_cw‖_std = 0.25 cm, each
   road's own calibration target; P1+25 % is the rescaled P1 × 1.25;
2. the seven controllers of the Section V report run on the three roads;
3. the paper's Section V findings on P1, P2 and P1+25 %
   (:func:`orchestrator.report.findings.findings`) are checked on these KPIs.

Measures: per road the findings that agree (``agree_P1`` …) and that could be checked
(``checked_P1`` …), the totals, the road scales, the adaptive controllers' comfort gains and
wheel loads on P1+25 %; ``differs`` lists the paper's findings this variant misses. The
report (:func:`ordering_report`): the variants ranked by the findings they reproduce, a chart.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.reference.setup import reference_setup
from orchestrator.results import write_csv, write_text
from orchestrator.studies.common import md_table
from orchestrator.studies.passive_front import calibrate_scale, single_thread
from orchestrator.sweep.engines import reference_engine_problems, reference_type, run_reference
from orchestrator.sweep.registry import Engine, Option, Study, register_engine, register_study
from plant_fmu.errors import InputError

#: The study's spec, in :data:`orchestrator.studies.SPEC_DIR` (without ``.json``).
SPEC = "ordering"
#: Options of the ordering engine (pseudo-instance ``ordering``).
ORDERING_OPTIONS: dict[str, Option] = {
    "friction_compensation": Option(bool, False, "every controller adds the estimated friction forces to its demand"),
}
#: The roads of the ordering, with the report's names.
ROADS = ("P1", "P2", "P1+25%")
#: Measures of an ordering row (besides ``differs``, a string).
ORDERING_MEASURES = ("agree_P1", "checked_P1", "agree_P2", "checked_P2", "agree_P1+25%", "checked_P1+25%", "agree",
                     "checked", "p1_scale", "p2_scale", "passive_F_dyn_rms_P1+25%",
                     "adaptive/paper_gain_P1+25%", "adaptive/redesigned_gain_P1+25%",
                     "adaptive/paper_F_dyn_rms_P1+25%", "adaptive/redesigned_F_dyn_rms_P1+25%", "F_stat")
#: Plant fields the controller FMU has too (the controller's model of the rig).
_SHARED = ("m_c", "m_w", "c_c", "c_w", "friction_chassis_force", "friction_chassis_scaling", "friction_relative_force",
           "friction_relative_scaling", "g", "damper_velocity", "damper_force")


def run_ordering(system, stop_time: float, options: Mapping[str, Any]) -> dict[str, Any]:
    """The measures of one variant (:data:`ORDERING_MEASURES` and ``differs``); see the module docstring."""
    from orchestrator.report.findings import findings as section5_findings
    from orchestrator.report.runs import CONTROLLERS, kpi_frame
    from plant_fmu.roads import road_spec

    opt = ORDERING.option_values(options)
    single_thread()
    if "controller" not in system.instances:
        raise InputError("ordering: the scenario needs a controller instance (e.g. ideal-P1)")
    base = copy.deepcopy(system)
    plant_params = base.instances["plant"].parameters
    ctrl_params = base.instances["controller"].parameters
    ctrl_params.update({k: plant_params[k] for k in _SHARED if k in plant_params})
    ctrl_params["friction_compensation"] = bool(opt["friction_compensation"])

    # the three roads, each calibrated on this variant's passive rig
    p1 = copy.deepcopy(base)
    p1.instances["controller"].parameters["law"] = "passive"
    road1, _, plant, actuator, _ = reference_setup(p1, stop_time)
    cal1 = road_spec("P1").get("calibration", {"kpi": "F_dyn_rms", "target": 320.0})
    s1 = calibrate_scale(road1, plant, actuator, float(cal1["target"]), kpi=cal1["kpi"])
    p2 = copy.deepcopy(p1)
    road_p = p2.instances["road"].parameters
    road_p.clear()
    road_p["profile"] = "P2"
    road2, _, _, _, _ = reference_setup(p2, stop_time)
    cal2 = road_spec("P2").get("calibration", {"kpi": "x_cw_std", "target": 0.0025})
    s2 = calibrate_scale(road2, plant, actuator, float(cal2["target"]), kpi=cal2["kpi"])
    roads = {"P1": (dict(base.instances["road"].parameters), s1), "P2": ({"profile": "P2"}, s2),
             "P1+25%": (dict(base.instances["road"].parameters), s1 * 1.25)}

    results = []
    F_stat = plant.F_stat
    for road, (params, scale) in roads.items():
        for name, c in CONTROLLERS.items():
            run = copy.deepcopy(base)
            run.instances["road"].parameters.clear()
            run.instances["road"].parameters.update({**params, "scale": float(params.get("scale", 1.0)) * scale})
            run.instances["controller"].parameters.update({"law": c.law, "gain_set": c.gain_set})
            kpis, F_stat = run_reference(run, stop_time)
            results.append({"road": road, "controller": name, "kpis": kpis})
    t = kpi_frame(results, F_stat)
    found = [f for f in section5_findings(t) if f.topic in ROADS]
    out: dict[str, Any] = {}
    for road in ROADS:
        mine = [f for f in found if f.topic == road and f.agrees is not None]
        out[f"agree_{road}"] = float(sum(bool(f.agrees) for f in mine))
        out[f"checked_{road}"] = float(len(mine))
    out["agree"] = sum(out[f"agree_{r}"] for r in ROADS)
    out["checked"] = sum(out[f"checked_{r}"] for r in ROADS)
    out["p1_scale"], out["p2_scale"] = s1, s2

    def pick(run: str, kpi: str, column: str) -> float:
        row = t[(t["road"] == "P1+25%") & (t["run"] == run) & (t["kpi"] == kpi)]
        return float(row[column].iloc[0]) if len(row) else math.nan

    out["passive_F_dyn_rms_P1+25%"] = pick("passive", "F_dyn_rms", "value")
    for run in ("adaptive/paper", "adaptive/redesigned"):
        out[f"{run}_gain_P1+25%"] = pick(run, "xdd_c_comf_rms", "gain")
        out[f"{run}_F_dyn_rms_P1+25%"] = pick(run, "F_dyn_rms", "value")
    out["F_stat"] = F_stat
    out["differs"] = " | ".join(f"{f.topic}: {f.paper}" for f in found if f.agrees is False)
    return out


def _run(prepared, options: Mapping[str, Any]) -> tuple[dict[str, Any], None]:
    # a row of findings: no bound flags of its own
    return run_ordering(prepared.system, prepared.stop_time, options), None


def ordering_problems(system, refs) -> list[tuple[str, str]]:
    """Why the ordering engine cannot run ``system`` with the settings ``refs``: (spec field, message) each."""
    out = []
    if "controller" not in system.instances:
        out.append(("scenario", "the ordering engine runs the Section V controllers; give a scenario with a "
                                "controller on the true states (e.g. ideal-P1)"))
    return out + reference_engine_problems(system, refs)


ORDERING = register_engine(Engine("ordering", _run, options=ORDERING_OPTIONS, variable_type=reference_type,
                                  problems=ordering_problems))


# --- the report ---------------------------------------------------------------------------------

#: The variant axes of an ordering sweep: every coordinate of a row that is not a measure.
_ORDERING_NOT_AXES = {"point_id", "index", "wall_time_s", "worker", "error", "settings", "differs", "F_stat"}


def ordering_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per variant, the most findings reproduced first (ties: the adaptive gain on P1+25 %)."""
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
    from orchestrator.report.figures import pyplot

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
    from orchestrator.report.figures import save_figure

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
             md_table(show), "",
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


STUDY = register_study(Study("ordering", ordering_report))
