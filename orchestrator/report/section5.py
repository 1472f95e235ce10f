"""The comparison of Section V as one report (``suspension report``).

Every controller on every road runs through the full co-simulation: the five FMUs with
sensor noise and the estimator in the loop (scenarios ``est-<road>``). Runs go to worker
processes in parallel. The report (Markdown with PNG figures) has the bump signals (Fig. 12),
spider charts of the gains (41) per road (Fig. 13), the KPI table with gains and bound
violations, the paper's reported findings beside ours (agrees / differs, with the numbers),
and the comfort filter and damping–isolation figures (Fig. 2). The KPIs (CSV) and the bump
signals (CSV) are kept beside it, so every figure can be redrawn.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis.kpis import F_STAT_DEFAULT, KPIS, gaussian_road
from orchestrator.cosim.fmu_lookup import file_sha256
from orchestrator.datafiles import DESIGN_FILE  # the shipped redesign: its figure goes into the report
from orchestrator.report.findings import Finding, findings, own_findings
from orchestrator.report.runs import (
    ADAPTIVE,
    BENCHMARKS,
    BUMP_SIGNALS,
    CONTROLLERS,
    ROADS,
    ROADS_TRUE,
    STATES,
    ReportController,
    kpi_frame,
    parse_names,
    run_all,
    run_one,
    scenario_for,
)
from orchestrator.results import write_csv, write_text

#: The public names of the report's parts, importable from here (:mod:`orchestrator.report.runs`,
#: :mod:`orchestrator.report.findings`) beside the report's own.
__all__ = ["ADAPTIVE", "BENCHMARKS", "BUMP_SIGNALS", "CONTROLLERS", "DESIGN_FILE", "ROADS", "ROADS_TRUE",
           "SCHEDULING_LAWS", "SPIDER_KPIS", "STATES", "Finding", "ReportController", "comparison_markdown",
           "findings", "kpi_frame", "own_findings", "parse_names", "run_all", "run_one", "scenario_for",
           "write_report"]

#: Control laws that use the scheduling parameters q_fdyn, q_susp (the others leave them unused).
SCHEDULING_LAWS = ("adaptive-lqr", "sa-adaptive")
#: The axes of the spider charts (Fig. 13).
SPIDER_KPIS = ("xdd_c_comf_rms", "xdd_c_max_abs", "F_dyn_rms", "F_dyn_min", "x_cw_std", "x_cw_min", "x_cw_max_abs")


# --- the report -----------------------------------------------------------------------------

def _md_table(frame: pd.DataFrame) -> str:
    def cell(v) -> str:
        return str(v).replace("|", "\\|")  # a KPI symbol such as max|x_cw| must not split the cell

    cols = list(frame.columns)
    lines = ["| " + " | ".join(map(cell, cols)) + " |", "|" + "---|" * len(cols)]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


def _map_name(own: dict) -> str:
    """A controller's map as the report names it: its file name and checksum (no path of the user's machine)."""
    if not own.get("map_file"):
        return "by name" if own.get("map") is None else "given as data"
    path = Path(own["map_file"])
    digest = file_sha256(path)[:16] + "…" if path.is_file() else "not found now"
    return f"`{path.name}` (SHA-256 `{digest}`)"


def agreement_sentence(n_ok: int, n: int) -> str:
    """How many of the paper's checks agree, said only as far as it is true."""
    if n == 0:
        return "No finding of the paper can be checked with these roads and controllers."
    if n_ok == n:
        return f"All {n} checks agree with the paper's trends." if n > 1 else "The one check agrees with the paper."
    differ = n - n_ok
    return (f"{n_ok} of {n} checks agree with the paper's trends; "
            + ("the one that differs says why." if differ == 1 else f"the {differ} that differ say why."))


#: The legend under each road's KPI table.
TABLE_LEGEND = ("⚠: the run breaks the bound of that row. Gains (41) against passive in brackets.")
LIFT_OFF_LEGEND = ("On this road (a Gaussian surrogate) min F_dyn > −F_stat is read as no more lift-off than "
                   "passive: min F_dyn is −F_stat for every run that lifts the tire at all, so its row carries no "
                   "⚠; the lift-off row does.")


def comparison_markdown(t: pd.DataFrame, road: str) -> str:
    """One road's KPI table: a row per KPI, value (gain) per controller, ⚠ where a bound is violated."""
    sub = t[t["road"] == road]
    runs = list(dict.fromkeys(sub["run"]))
    rows = []
    for k in KPIS:
        cells = {"KPI": f"{k.symbol} [{k.unit}]"}
        for r in runs:
            x = sub[(sub["run"] == r) & (sub["kpi"] == k.name)].iloc[0]
            g = "" if not np.isfinite(x["gain"]) or r == "passive" else f" ({100 * x['gain']:+.1f} %)"
            # on a Gaussian road min F_dyn's bound is the lift-off one: its mark goes on the lift-off row
            flag = x["within"] is False and not (k.name == "F_dyn_min" and gaussian_road(road))
            cells[r] = f"{x['value']:.4g}{g}{' ⚠' if flag else ''}"
        b = sub[sub["kpi"] == k.name].iloc[0]
        rel = "≤" if k.name != "F_dyn_min" else ">"
        cells["bound"] = "" if not np.isfinite(b["bound"]) else f"{rel} {b['bound']:.4g}"
        if k.name == "F_dyn_min" and gaussian_road(road):
            cells["bound"] = "read as lift-off ≤ passive (row below)"
        rows.append(cells)
    lift = sub[sub["kpi"] == "lift_off_share"]
    if len(lift):
        cells = {"KPI": "lift-off [% of time]"}
        for r in runs:
            x = lift[lift["run"] == r]
            flag = " ⚠" if len(x) and x["within"].iloc[0] is False else ""
            cells[r] = "" if x.empty else f"{100 * x['value'].iloc[0]:.2f}{flag}"
        cells["bound"] = "≤ passive" if gaussian_road(road) else ""
        rows.append(cells)
    legend = TABLE_LEGEND + (" " + LIFT_OFF_LEGEND if gaussian_road(road) and len(lift) else "")
    return _md_table(pd.DataFrame(rows)) + "\n\n" + legend


def write_report(results: Sequence[dict], out: Path, wall_time: float, F_stat: float = F_STAT_DEFAULT) -> dict:
    """Write ``report.md``, the figures, ``kpis.csv`` and ``bump_signals.csv`` into ``out``.

    The report is written whole into a temporary folder inside ``out`` (named for this process,
    :func:`~orchestrator.results.writer_tag`), then moved into place file by file, ``report.md``
    last, with signals held until the move is done: a failure or a signal while it is written
    leaves ``out`` as it was, the previous report with it. Files of a previous report that this
    one does not write (the figures of a road not run now) stay. Returns name → path in ``out``.
    """
    import secrets
    import shutil

    from orchestrator.cosim.workarounds import signals_deferred
    from orchestrator.results import writer_tag

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = out / f".report.{writer_tag()}.{secrets.token_hex(4)}.tmp"
    try:
        files = _write_report(results, stage, wall_time, F_stat)
        with signals_deferred():
            written = sorted((p for p in stage.rglob("*") if p.is_file()), key=lambda p: p.name == "report.md")
            for p in written:
                target = out / p.relative_to(stage)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(p, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return {k: out / Path(v).relative_to(stage) for k, v in files.items()}


def _write_report(results: Sequence[dict], out: Path, wall_time: float, F_stat: float) -> dict:
    """:func:`write_report`'s files, written into the folder ``out``."""
    from orchestrator.report.paper_figures import (
        plot_bump_signals,
        plot_comfort_filter_bode,
        plot_damping_conflict,
        plot_spider,
    )

    out = Path(out)
    fig = out / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    t = kpi_frame(results, F_stat)
    write_csv(out / "kpis.csv", t, "%.10g")
    files = {"kpis": out / "kpis.csv"}
    roads = list(dict.fromkeys(t["road"]))
    own = {r["controller"]: r["own"] for r in results if "own" in r}
    rig = ("Five FMUs per run (road, plant and actuator with sensor noise, two-filter estimator, controller)"
           if all(r.get("states", "estimated") == "estimated" for r in results) else
           "Four FMUs per run (road, plant, actuator, controller on the plant's true states: no estimator, no "
           "sensor noise)")
    lines = ["# Section V reproduced: every controller through the full co-simulation", "",
             f"{rig} at "
             f"1 ms, Gauss-Seidel. {len(results)} runs in {wall_time:.0f} s. Gains (41) against passive in "
             "brackets; ⚠ marks a violated bound in the tables, ✗ in the figures; on the Gaussian surrogate roads "
             f"({', '.join(r for r in roads if gaussian_road(r)) or 'none here'}) min F_dyn > −F_stat reads: no "
             "more lift-off than passive. KPIs: `kpis.csv`; bump signals: `bump_signals.csv`.", "",
             "Controllers: " + "; ".join([f"`{n}` = {c.label} (law `{c.law}`, gain set `{c.gain_set}`)"
                                          for n, c in CONTROLLERS.items() if n in set(t["run"])]
                                         + [f"`{n}` = yours, `{Path(o['fmu']).name}`" for n, o in own.items()])
             + ".", ""]
    if own:
        lines += ["## Controllers of your own", "",
                  "Each FMU ran in the controller's place of the same rig, wired by its map; its run is the one "
                  "`suspension run` makes of it with the same `--controller` and `--map`.", ""]
        for n, o in own.items():
            feeds = ", ".join(f"`{i}` ← `{ref}`" for i, ref in o["inputs"].items()) or "none"
            drive = (f"`{o['output']}` [N] → `actuator.u_v` through the actuator's DC gain "
                     f"{o['dc_gain_N_per_V']:.3f} N/V" if o["output_as"] == "force"
                     else f"`{o['output']}` → `actuator.u_v`")
            lines += [f"- `{n}`: `{Path(o['fmu']).name}` (SHA-256 `{(o['fmu_sha256'] or '')[:16]}…`), map "
                      f"{_map_name(o)}; inputs {feeds}; output {drive}"
                      + (f"; parameters {json.dumps(o['map'].get('parameters'))}" if o["map"] and
                         o["map"].get("parameters") else "") + "."]
            lines += [f"  - note: {note}" for note in dict.fromkeys(o["notes"])]
        lines += [""]
    bump = {r["controller"]: r["signals"] for r in results if r["road"] == "bump" and "signals" in r}
    if bump:
        long = pd.concat([df.assign(run=name) for name, df in bump.items()], ignore_index=True)
        write_csv(out / "bump_signals.csv", long, "%.8g")
        files["bump_signals"] = out / "bump_signals.csv"
        show = {n: bump[n] for n in ("passive", *ADAPTIVE, *own) if n in bump} or bump
        scheduled = [n for n in show if n in CONTROLLERS and CONTROLLERS[n].law in SCHEDULING_LAWS]
        on_bump = t[(t["road"] == "bump") & t["within"].eq(False)]
        files["bump_figure"] = plot_bump_signals(show, fig / "bump_signals.png", F_stat,
                                                 title="Bump: passive against adaptive (Fig. 12)",
                                                 scheduled=scheduled,
                                                 broken={n: list(on_bump.loc[on_bump["run"] == n, "kpi"])
                                                         for n in show})
        lines += ["## Bump signals (Fig. 12)", "", "![bump](figures/bump_signals.png)", ""]
    found = findings(t, list(own))
    checks = [f for f in found if not f.verdict]
    n_ok = sum(1 for f in checks if f.agrees)
    lines += ["## The paper's findings and ours", "",
              agreement_sentence(n_ok, len(checks))
              + (" Each controller of your own is set against the paper's adaptive controller on every road."
                 if own else ""), "",
              _md_table(pd.DataFrame([{"road": f.topic, "paper": f.paper, "ours": f.ours,
                                       "": f.label, "why it differs": f.reason}
                                      for f in found])), ""]
    for road in roads:
        stem = road.replace("+", "plus").replace("%", "pct")
        sub = t[t["road"] == road]
        lines += [f"## Road {road}", "", comparison_markdown(t, road), ""]
        if (sub["run"] != "passive").any() and sub["gain"].notna().any():
            files[f"spider_{stem}"] = plot_spider(sub, fig / f"spider_{stem}.png",
                                                  title=f"Gains (41) against passive, {road} (Fig. 13)",
                                                  kpis=SPIDER_KPIS, F_stat=F_stat, lift_off=gaussian_road(road))
            lines += [f"![spider {road}](figures/spider_{stem}.png)", ""]
    files["bode"] = plot_comfort_filter_bode(fig / "comfort_filter_bode.png")
    files["conflict"] = plot_damping_conflict(fig / "damping_conflict.png")
    lines += ["## The linear model (Fig. 2)", "", "![comfort filter](figures/comfort_filter_bode.png)", "",
              "![damping-isolation conflict](figures/damping_conflict.png)", ""]
    if DESIGN_FILE.exists():  # the redesign behind the 'redesigned' gains, and why P1+25 % is out of reach
        from orchestrator.cosim.master import read_json
        from orchestrator.design.plots import plot_pareto

        files["pareto"] = plot_pareto(read_json(DESIGN_FILE), fig / "pareto.png")
        lines += ["## The redesigned gains (Fig. 10)", "",
                  "The Pareto front of the LQR weights on P1 with the chosen gains (left), and the same gains "
                  "on P1+25 % (right): none of them keeps ‖F_dyn‖_rms ≤ F_stat/3 there with better comfort "
                  "than passive.", "", "![Pareto front](figures/pareto.png)", ""]
    write_text(out / "report.md", "\n".join(lines))
    files["report"] = out / "report.md"
    return files
