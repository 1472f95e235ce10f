"""The ordering engine: does a rig variant reproduce the paper's Section V ordering? (study 2)

One point is one variant of the rig, expressed through the parameters of the scenario's
system (plant parameters, damper table, actuator matrices, the road's waviness) and the
options ``ordering.*`` (:data:`orchestrator.sweep.spec.ORDERING_OPTIONS`). The controller
knows the rig it runs on: the plant fields of the controller (masses, stiffnesses, friction,
damper table) follow the variant's plant. On the reference simulator with the true states
(the reference engine's semantics, ``coupling="held"``):

1. P1, the scenario's road, is rescaled so that the variant's passive rig gives
   ‖F_dyn‖_rms = 320 N; P2 (``roads.json``) so that it gives ‖x_cw‖_std = 0.25 cm, each
   road's own calibration target; P1+25 % is the rescaled P1 × 1.25;
2. the seven controllers of the Section V report run on the three roads;
3. the paper's Section V findings on P1, P2 and P1+25 %
   (:func:`orchestrator.report.section5.findings`) are checked on these KPIs.

Measures: per road the findings that agree (``agree_P1`` …) and that could be checked
(``checked_P1`` …), the totals, the road scales, the adaptive controllers' comfort gains and
wheel loads on P1+25 %; ``differs`` lists the paper's findings this variant misses.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

from plant_fmu.errors import InputError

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
    from orchestrator.report.section5 import CONTROLLERS, kpi_frame
    from orchestrator.report.section5 import findings as section5_findings
    from orchestrator.sweep.engines import reference_setup, run_reference
    from orchestrator.studies.passive_front import _single_thread, calibrate_scale
    from orchestrator.sweep.spec import ORDERING_OPTIONS
    from plant_fmu.roads import road_spec

    opt = {k: v[1] for k, v in ORDERING_OPTIONS.items()}
    opt.update(options)
    _single_thread()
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
