"""The paper's Section V findings against ours: each statement of the paper, checked on the KPIs.

:func:`findings` takes the tidy KPIs of :func:`orchestrator.report.runs.kpi_frame` and returns
one :class:`Finding` per statement (agrees, differs, or cannot be checked), with the numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from orchestrator.analysis.kpis import F_STAT_DEFAULT, gaussian_road
from orchestrator.report.runs import ADAPTIVE, BENCHMARKS, CONTROLLERS, ROADS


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


def _broken_bounds(t: pd.DataFrame, road: str, run: str) -> dict[str, str]:
    """KPI -> how ``run`` breaks its bound on ``road``, as the findings say it."""
    rows = t[(t["road"] == road) & (t["run"] == run) & t["within"].eq(False) & (t["kpi"] != "lift_off_share")]
    lift = t[(t["road"] == road) & (t["run"] == run) & (t["kpi"] == "lift_off_share")]
    out = {}
    for r in rows.itertuples():
        if r.kpi == "F_dyn_min" and gaussian_road(road) and len(lift) and np.isfinite(lift["bound"].iloc[0]):
            out[r.kpi] = (f"min F_dyn (lift-off {100 * lift['value'].iloc[0]:.2f} % of the time, passive "
                          f"{100 * lift['bound'].iloc[0]:.2f} %)")
        else:
            out[r.kpi] = f"{r.symbol} = {r.value:.4g} {r.unit}"
    return out


def _broken(t: pd.DataFrame, road: str, run: str) -> list[str]:
    return list(_broken_bounds(t, road, run).values())


def _has(t: pd.DataFrame, road: str, *runs: str) -> bool:
    sub = t[t["road"] == road]
    return all((sub["run"] == r).any() for r in runs)


LIFT_OFF = ("the P1/P2 surrogates are ISO 8608 roads calibrated on rms values whose peaks lift the tire even on "
            "the passive rig, so min F_dyn > −F_stat is read there as no more lift-off than passive: this "
            "controller lifts the tire more often than passive")
FRONT = ("on this model no LQR of the Pareto front keeps ‖F_dyn‖_rms ≤ F_stat/3 on P1+25 % with better comfort "
         "than passive (docs/design.md), so the adaptive controller cannot either")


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
            broken_by = _broken_bounds(t, road, run)
            broken = list(broken_by.values())
            gain = f" ({100 * g:+.1f} % against passive)" if np.isfinite(g) else ""
            text = f"{run}: ‖ẍ_c,comf‖_rms {c:.3f} m/s²{gain}; " + (
                f"violates {', '.join(broken)}" if broken else "all bounds kept")
            if rival is None:
                out.append(Finding(road, "the paper's adaptive controller: the one to beat", text, None,
                                   "no controller of the paper ran on this road", verdict="not compared"))
                continue
            rc = _v(t, road, rival, "xdd_c_comf_rms")
            worse = [b for kpi, b in broken_by.items() if kpi not in _broken_bounds(t, road, rival)]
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
        # the reasons, the strongest first: a bound the paper has broken and we keep is a difference in kind
        # (weight 1); a benchmark more comfortable is one of degree, weighed by its lead (10 % weighs as much)
        reasons: list[tuple[float, str]] = []
        if f_sky <= F_STAT_DEFAULT / 3:
            reasons.append((1.0, f"Act.-Skyhook keeps the ‖F_dyn‖_rms bound that the paper has it break "
                                 f"({f_sky:.1f} N ≤ {F_STAT_DEFAULT / 3:.1f} N)"))
        if best != "act-skyhook":
            lead = 1.0 - comfort[best] / comfort["act-skyhook"]
            reasons.append((lead / 0.1, f"{best} is {100 * lead:.1f} % more comfortable than "
                                                   f"Act.-Skyhook ({comfort[best]:.3f} against "
                                                   f"{comfort['act-skyhook']:.3f} m/s²)"))
        out.append(Finding("P1", "Act.-Skyhook: best comfort of the benchmarks, but violates the ‖F_dyn‖_rms bound",
                           f"best benchmark comfort: {best}; Act.-Skyhook ‖F_dyn‖_rms = {f_sky:.1f} N "
                           f"(bound {F_STAT_DEFAULT / 3:.1f} N)", ok,
                           "; ".join(text for _, text in sorted(reasons, key=lambda r: -r[0]))))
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
