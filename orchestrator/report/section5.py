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
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis.kpis import F_STAT_DEFAULT, KPIS, gaussian_road, kpi_table
from orchestrator.results import write_csv, write_text
from plant_fmu.errors import InputError

#: The shipped redesign (front, chosen gains); its figure goes into the report.
DESIGN_FILE = Path(__file__).resolve().parents[1] / "data" / "redesign.json"
#: Report road → co-simulation scenario (estimator and sensor noise in the loop).
ROADS = {"bump": "est-bump", "P1": "est-P1", "P2": "est-P2", "P1+25%": "est-P1-plus25"}
#: The same roads with the controller on the plant's true states (no estimator, no sensor noise).
ROADS_TRUE = {"bump": "ideal-bump", "P1": "ideal-P1", "P2": "ideal-P2", "P1+25%": "ideal-P1-plus25"}
#: ``--states``: what the controllers read (ours and yours alike).
STATES = {"estimated": ROADS, "true": ROADS_TRUE}


@dataclass(frozen=True)
class ReportController:
    label: str  # the paper's name
    law: str
    gain_set: str = "paper"


#: Report name → controller. The classical LQR ``k_lqr`` is the same in both gain sets
#: (chosen on this model's front; the paper gives no numbers), so it runs once.
CONTROLLERS = {
    "passive": ReportController("Passive", "passive"),
    "act-skyhook": ReportController("Act.-Skyhook", "skyhook"),
    "sa-skyhook": ReportController("SA-Skyhook", "sa-skyhook"),
    "sa-adaptive": ReportController("SA-Ad.", "sa-adaptive"),
    "lqr": ReportController("classical LQR", "lqr", "redesigned"),
    "adaptive/paper": ReportController("adaptive, gains (36)-(38)", "adaptive-lqr", "paper"),
    "adaptive/redesigned": ReportController("adaptive, redesigned gains", "adaptive-lqr", "redesigned"),
}
BENCHMARKS = ("act-skyhook", "sa-skyhook", "sa-adaptive", "lqr")
ADAPTIVE = ("adaptive/paper", "adaptive/redesigned")
#: Control laws that use the scheduling parameters q_fdyn, q_susp (the others leave them unused).
SCHEDULING_LAWS = ("adaptive-lqr", "sa-adaptive")
#: Signals kept for the bump figure (co-simulation columns → short names).
BUMP_SIGNALS = {"road.x_g": "x_g", "plant.xdd_c": "xdd_c", "plant.F_dyn": "F_dyn", "plant.x_cw": "x_cw",
                "actuator.F": "F", "controller.q_fdyn": "q_fdyn", "controller.q_susp": "q_susp"}
#: The axes of the spider charts (Fig. 13).
SPIDER_KPIS = ("xdd_c_comf_rms", "xdd_c_max_abs", "F_dyn_rms", "F_dyn_min", "x_cw_std", "x_cw_min", "x_cw_max_abs")


def parse_names(spec: str | Sequence[str], known: Sequence[str], what: str) -> list[str]:
    """Names from a comma-separated list (``all`` = every known one); unknown names are refused with the list."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    names = [n for n in names if n]
    if names == ["all"]:
        return list(known)
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise InputError(f"{what}: unknown {', '.join(map(repr, bad)) or 'empty list'}; known: {', '.join(known)}, all")
    return list(dict.fromkeys(names))


def _name(controller) -> str:
    """A report controller's name: ours by name, yours (an OwnController) by its ``name``."""
    return controller if isinstance(controller, str) else controller.name


def scenario_for(road: str, controller, states: str = "estimated"):
    """The co-simulation scenario of one report run.

    ``controller`` is one of :data:`CONTROLLERS` or an
    :class:`~orchestrator.cosim.controller_map.OwnController` (placed by its map);
    ``states`` one of :data:`STATES`.
    """
    from orchestrator.cosim.scenarios import load_scenario, replace_controller

    sc = load_scenario(STATES[states][road])
    if not isinstance(controller, str):
        return replace_controller(sc, controller)
    c = CONTROLLERS[controller]
    sc.system.instances["controller"].parameters.update({"law": c.law, "gain_set": c.gain_set})
    return sc


def run_one(road: str, controller, states: str = "estimated") -> dict:
    """One co-simulation; returns its KPIs, wall time and (for the bump) the key signals."""
    from orchestrator.analysis.kpis import lift_off_share
    from orchestrator.cosim.master import CoSimulationError
    from orchestrator.cosim.scenarios import result_kpis, run_scenario

    sc = scenario_for(road, controller, states)
    t0 = time.perf_counter()
    try:
        res = run_scenario(sc)
    except CoSimulationError as exc:  # say which run of the report it was
        raise type(exc)(f"{road}, {_name(controller)}: {exc}", exc.time, None) from None
    wall = time.perf_counter() - t0
    out = {"road": road, "controller": _name(controller), "wall_time_s": wall, "states": states,
           "kpis": result_kpis(res.data, sc.system.step)}
    if "controller" in res.meta:  # a controller of your own: what ran, for the report
        out["own"] = res.meta["controller"]
    if out["kpis"] is not None and "plant.F_dyn" in res.data:
        out["kpis"]["lift_off_share"] = float(lift_off_share(res.data["plant.F_dyn"].to_numpy()))
    if road == "bump":
        cols = {c: n for c, n in BUMP_SIGNALS.items() if c in res.data.columns}
        out["signals"] = res.data[["time", *cols]].rename(columns=cols)
    return out


def run_all(roads: Sequence[str], controllers: Sequence, jobs: int | None = None,
            progress: Callable[[str], None] | None = None, states: str = "estimated") -> list[dict]:
    """Every (road, controller) run, ``jobs`` worker processes at a time (default: the cores).

    ``controllers`` are names of :data:`CONTROLLERS` and
    :class:`~orchestrator.cosim.controller_map.OwnController` s; ``states`` one of :data:`STATES`.
    """
    tasks = [(r, c, states) for r in roads for c in controllers]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    say = progress or (lambda _m: None)
    results = []
    t0 = time.perf_counter()

    def done(res: dict) -> None:
        results.append(res)
        say(f"[{len(results):>2}/{len(tasks)}] {res['road']:<7} {res['controller']:<20} "
            f"{res['wall_time_s']:6.1f} s  (elapsed {time.perf_counter() - t0:.0f} s)")

    if jobs == 1:
        for t in tasks:
            done(run_one(*t))
    else:
        # spawned workers: fresh interpreters, each loading its own FMU instances. They inherit
        # sys.path, where an FMU loaded in this process may have put its bundled copy of the
        # packages (without the scenarios): this project's root goes first while they start.
        root = str(Path(__file__).resolve().parents[2])
        saved = list(sys.path)
        sys.path[:] = [root, *(p for p in saved if p != root)]
        try:
            left = list(tasks)
            for attempt in range(3):  # a worker process that dies takes its pool down: go on in a new one
                finished: set[tuple] = set()
                try:
                    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
                        # the long runs first, so that the short bump runs fill the cores at the end
                        futures = {pool.submit(run_one, *t): t for t in sorted(left, key=lambda t: t[0] == "bump")}
                        sys.path[:] = saved
                        for f in as_completed(futures):
                            done(f.result())
                            finished.add(futures[f])
                    break
                except BrokenProcessPool:
                    left = [t for t in left if t not in finished]
                    if attempt == 2:
                        raise
                    say(f"a worker process died; running the {len(left)} remaining run(s) in new workers")
                    sys.path[:] = [root, *(p for p in saved if p != root)]
        finally:
            sys.path[:] = saved
    order = {(r, _name(c)): i for i, (r, c, _) in enumerate(tasks)}
    return sorted(results, key=lambda r: order[(r["road"], r["controller"])])


def kpi_frame(results: Sequence[dict], F_stat: float = F_STAT_DEFAULT) -> pd.DataFrame:
    """Tidy KPIs of every run: road, run, kpi, symbol, unit, value, gain (41), bound, within."""
    tables = []
    for road in dict.fromkeys(r["road"] for r in results):
        runs = {r["controller"]: r["kpis"] for r in results if r["road"] == road}
        t = kpi_table(runs, "passive" if "passive" in runs else None, F_stat, lift_off=gaussian_road(road))
        t.insert(0, "road", road)
        tables.append(t)
    return pd.concat(tables, ignore_index=True)


# --- the paper's findings against ours ------------------------------------------------------

@dataclass(frozen=True)
class Finding:
    topic: str
    paper: str
    ours: str
    agrees: bool | None  # None: not checkable with the roads/controllers run
    reason: str = ""
    verdict: str = ""  # a controller of your own against the paper's: what the table says instead of agrees/differs

    @property
    def label(self) -> str:
        """The table's word for it: agrees / differs, or the verdict of a controller of your own."""
        return self.verdict or ("agrees" if self.agrees else "differs")


def _pick(t: pd.DataFrame, road: str, run: str, kpi: str, column: str) -> float:
    row = t[(t["road"] == road) & (t["run"] == run) & (t["kpi"] == kpi)]
    return float(row[column].iloc[0]) if len(row) else float("nan")


def _v(t: pd.DataFrame, road: str, run: str, kpi: str) -> float:
    return _pick(t, road, run, kpi, "value")


def _g(t: pd.DataFrame, road: str, run: str, kpi: str = "xdd_c_comf_rms") -> float:
    return _pick(t, road, run, kpi, "gain")


def _broken(t: pd.DataFrame, road: str, run: str) -> list[str]:
    rows = t[(t["road"] == road) & (t["run"] == run) & t["within"].eq(False) & (t["kpi"] != "lift_off_share")]
    lift = t[(t["road"] == road) & (t["run"] == run) & (t["kpi"] == "lift_off_share")]
    out = []
    for r in rows.itertuples():
        if r.kpi == "F_dyn_min" and gaussian_road(road) and len(lift) and np.isfinite(lift["bound"].iloc[0]):
            out.append(f"min F_dyn (lift-off {100 * lift['value'].iloc[0]:.2f} % of the time, passive "
                       f"{100 * lift['bound'].iloc[0]:.2f} %)")
        else:
            out.append(f"{r.symbol} = {r.value:.4g} {r.unit}")
    return out


def _has(t: pd.DataFrame, road: str, *runs: str) -> bool:
    sub = t[t["road"] == road]
    return all((sub["run"] == r).any() for r in runs)


LIFT_OFF = ("the P1/P2 surrogates are ISO 8608 roads calibrated on rms values whose peaks lift the tire even on "
            "the passive rig, so min F_dyn > −F_stat is read there as no more lift-off than passive: this "
            "controller lifts the tire more often than passive")
FRONT = ("on this model no LQR of the Pareto front keeps ‖F_dyn‖_rms ≤ F_stat/3 on P1+25 % with better comfort "
         "than passive (README, Design tools), so the adaptive controller cannot either")


def own_findings(t: pd.DataFrame, own: Sequence[str]) -> list[Finding]:
    """Each controller of your own (names ``own``) on each road against the paper's adaptive controller.

    It *beats* the paper's controller (``adaptive/paper``; without that run, the most
    comfortable of ours) when it is more comfortable (‖ẍ_c,comf‖_rms) and breaks no bound that
    the paper's controller keeps.
    """
    out: list[Finding] = []
    for road in dict.fromkeys(t["road"]):
        runs = list(dict.fromkeys(t.loc[t["road"] == road, "run"]))
        ours = [r for r in runs if r not in own and r != "passive"]
        for run in (r for r in own if r in runs):
            rival = "adaptive/paper" if "adaptive/paper" in ours else (
                min(ours, key=lambda r: _v(t, road, r, "xdd_c_comf_rms")) if ours else None)
            c = _v(t, road, run, "xdd_c_comf_rms")
            g = _g(t, road, run)
            broken = _broken(t, road, run)
            gain = f" ({100 * g:+.1f} % against passive)" if np.isfinite(g) else ""
            text = f"{run}: ‖ẍ_c,comf‖_rms {c:.3f} m/s²{gain}; " + (
                f"violates {', '.join(broken)}" if broken else "all bounds kept")
            if rival is None:
                out.append(Finding(road, "the paper's adaptive controller: the one to beat", text, None,
                                   "no controller of the paper ran on this road", verdict="not compared"))
                continue
            rc = _v(t, road, rival, "xdd_c_comf_rms")
            kept = {b.split(" = ")[0] for b in _broken(t, road, rival)}
            worse = [b for b in broken if b.split(" = ")[0] not in kept]
            text += f"; {rival} {rc:.3f} m/s² ({100 * _g(t, road, rival):+.1f} %)"
            reason = ([] if c < rc else [f"less comfortable than {rival} ({c:.3f} against {rc:.3f} m/s²)"]) + (
                [f"violates {', '.join(worse)}, which {rival} keeps"] if worse else [])
            out.append(Finding(road, f"{CONTROLLERS[rival].label if rival in CONTROLLERS else rival}: the paper's "
                                     "controller to beat (more comfort, no bound it keeps broken)", text, None,
                               "; ".join(reason), verdict="beats it" if not reason else "does not beat it"))
    return out


def findings(t: pd.DataFrame, own: Sequence[str] = ()) -> list[Finding]:
    """The paper's reported results (SPEC, last section) checked against the table ``t``.

    The runs named in ``own`` (controllers of your own) take no part in those checks; each
    gets a line per road against the paper's adaptive controller (:func:`own_findings`).
    """
    if own:
        paper = findings(t[~t["run"].isin(list(own))])
        mine = own_findings(t, own)
        order = list(ROADS)
        return sorted(paper + mine, key=lambda f: order.index(f.topic))
    out: list[Finding] = []
    pct = (lambda g: f"{100 * g:+.1f} %")  # noqa: E731

    def adaptive(road: str) -> list[str]:
        return [r for r in ADAPTIVE if _has(t, road, r)] if _has(t, road, "passive") else []

    if adaptive("bump"):
        for run in adaptive("bump"):
            g, broken = _g(t, "bump", run), _broken(t, "bump", run)
            ok = g >= 0.25 and not broken  # "about 35 %": as much or more
            out.append(Finding("bump", "adaptive: ‖ẍ_c,comf‖_rms about 35 % better than passive, F_dyn and x_cw "
                               "within the limits", f"{run}: {pct(g)}" + (f"; violates {', '.join(broken)}"
                                                                         if broken else ", all bounds kept"),
                               ok, "" if ok else ("gain below 25 %" if not broken else "bound violated")))
    if _has(t, "P1", *BENCHMARKS):
        comfort = {b: _v(t, "P1", b, "xdd_c_comf_rms") for b in BENCHMARKS}
        best = min(comfort, key=comfort.get)
        f_sky = _v(t, "P1", "act-skyhook", "F_dyn_rms")
        ok = best == "act-skyhook" and f_sky > F_STAT_DEFAULT / 3
        out.append(Finding("P1", "Act.-Skyhook: best comfort of the benchmarks, but violates the ‖F_dyn‖_rms bound",
                           f"best benchmark comfort: {best}; Act.-Skyhook ‖F_dyn‖_rms = {f_sky:.1f} N "
                           f"(bound {F_STAT_DEFAULT / 3:.1f} N)", ok,
                           "" if ok else (f"{best} is more comfortable" if best != "act-skyhook"
                                          else "Act.-Skyhook keeps the rms bound")))
        power = {r: _v(t, "P1", r, "P_plus_rms") for r in (*BENCHMARKS, *ADAPTIVE) if _has(t, "P1", r)}
        most = max(power, key=power.get)
        out.append(Finding("P1", "‖P⁺‖_rms: Act.-Skyhook 46.9 W (the most), LQR 17 W, adaptive 24.8 W",
                           ", ".join(f"{r} {p:.1f} W" for r, p in power.items()), most == "act-skyhook",
                           "" if most == "act-skyhook" else f"{most} uses the most power"))
    for road in ("bump", "P1", "P2", "P1+25%"):
        runs = set(t.loc[t["road"] == road, "run"])
        if not adaptive(road) or not runs - set(ADAPTIVE):
            continue
        comfort = {r: _v(t, road, r, "xdd_c_comf_rms") for r in runs}
        for run in adaptive(road):
            others = {r: c for r, c in comfort.items() if r not in ADAPTIVE}
            best_other = min(others, key=others.get)
            broken = _broken(t, road, run)
            best = comfort[run] < others[best_other]
            reason = []
            if not best:
                reason.append(f"{best_other} is more comfortable ({others[best_other]:.3f} against "
                              f"{comfort[run]:.3f} m/s²)")
            if broken:
                reason.append(f"violates {', '.join(broken)}")
                if any("min F_dyn" in b for b in broken) and road != "bump":
                    reason.append(LIFT_OFF)
            out.append(Finding(road, "adaptive: by far the best comfort, within all limits",
                               f"{run}: ‖ẍ_c,comf‖_rms {comfort[run]:.3f} m/s² ({pct(_g(t, road, run))}), best other "
                               f"{best_other} {others[best_other]:.3f}", best and not broken, "; ".join(reason)))
    if _has(t, "P1+25%", "passive"):
        for run in adaptive("P1+25%"):
            g, broken = _g(t, "P1+25%", run), _broken(t, "P1+25%", run)
            ok = g > 0.2 and not broken
            reason = [] if ok else ([f"comfort {pct(g)}"] if g <= 0.2 else []) + (
                [f"violates {', '.join(broken)}"] if broken else [])
            if not ok and any("F_dyn‖_rms" in b for b in broken):
                reason.append(FRONT)
            out.append(Finding("P1+25%", "adaptive: comfort +31.41 %, all limits kept", f"{run}: {pct(g)}", ok,
                               "; ".join(reason)))
        bench = [r for r in ("passive", *BENCHMARKS) if _has(t, "P1+25%", r)]
        viol = {r: [b for b in _broken(t, "P1+25%", r) if "F_dyn‖_rms" in b or "x_cw" in b] for r in bench}
        ok = all(viol.values())
        out.append(Finding("P1+25%", "every benchmark, passive included, violates the F_dyn and/or deflection limits",
                           "; ".join(f"{r}: {', '.join(v) if v else 'keeps them'}" for r, v in viol.items()), ok,
                           "" if ok else "some benchmarks keep the F_dyn rms and deflection limits"))
    if _has(t, "P2", "passive"):
        std, mn = _v(t, "P2", "passive", "x_cw_std"), _v(t, "P2", "passive", "x_cw_min")
        out.append(Finding("P2", "passive: ‖x_cw‖_std = 0.25 cm, min x_cw = −1.1 cm",
                           f"‖x_cw‖_std = {100 * std:.3f} cm, min x_cw = {100 * mn:.2f} cm",
                           abs(std - 0.0025) < 0.0001 and abs(mn + 0.011) < 0.003,
                           "" if abs(mn + 0.011) < 0.003 else
                           "the surrogate P2 is calibrated on ‖x_cw‖_std only; its peaks differ from the "
                           "measured road"))
        sky = [r for r in ("act-skyhook", "sa-skyhook", "sa-adaptive") if _has(t, "P2", r)]
        if sky:
            gains = {r: _g(t, "P2", r) for r in sky}
            ok = all(abs(g) < 0.15 for g in gains.values())
            out.append(Finding("P2", "skyhook variants gain little",
                               ", ".join(f"{r} {pct(g)}" for r, g in gains.items()), ok,
                               "" if ok else "a skyhook variant changes comfort by 15 % or more"))
    order = list(ROADS)
    return sorted(out, key=lambda f: order.index(f.topic))  # stable: the paper's order within a road


# --- the report -----------------------------------------------------------------------------

def _md_table(frame: pd.DataFrame) -> str:
    def cell(v) -> str:
        return str(v).replace("|", "\\|")  # a KPI symbol such as max|x_cw| must not split the cell

    cols = list(frame.columns)
    lines = ["| " + " | ".join(map(cell, cols)) + " |", "|" + "---|" * len(cols)]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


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
            cells[r] = f"{x['value']:.4g}{g}{' ⚠' if x['within'] is False else ''}"
        b = sub[sub["kpi"] == k.name].iloc[0]
        rel = "≤" if k.name != "F_dyn_min" else ">"
        cells["bound"] = "" if not np.isfinite(b["bound"]) else f"{rel} {b['bound']:.4g}"
        if k.name == "F_dyn_min" and gaussian_road(road):
            cells["bound"] = "lift-off ≤ passive"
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
    return _md_table(pd.DataFrame(rows))


def write_report(results: Sequence[dict], out: Path, wall_time: float, F_stat: float = F_STAT_DEFAULT) -> dict:
    """Write ``report.md``, the figures, ``kpis.csv`` and ``bump_signals.csv`` into ``out``."""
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
            lines += [f"- `{n}`: `{o['fmu']}` (SHA-256 `{(o['fmu_sha256'] or '')[:16]}…`), map "
                      f"`{o['map_file'] or 'by name'}`; inputs {feeds}; output {drive}"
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
              f"{n_ok} of {len(checks)} checks agree with the paper's trends; the others say why they differ."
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
