"""Documentation inside every FMU: ``documentation/index.html``, its reference-run plot and ``model.png``.

An FMU lands in tools whose users have never seen this repository; FMI 2.0 gives it a
``documentation/`` folder (``index.html`` its entry point) and a ``model.png`` icon. Both are
generated at build time (:func:`add_documentation`, called by
:func:`orchestrator.fmubuild.build.build_one`) from what the model description is generated
from: the slave class and its :class:`~fmu_glue.declarations.Var` declarations, through
the very ``to_xml()`` that pythonfmu writes ``modelDescription.xml`` with (so a parameter
added to a slave appears in its documentation with no edit here). The page says

* what the FMU models: the equations with the paper's numbers (:data:`MODELS`; the numbers
  are the declared start values, which come from the parameter objects);
* every variable with causality, variability, initial, type, unit, start, min/max, the
  plausibility bound an input or output is held to, and its description;
* the step it needs and what bad input gets (the glue's rules, the model's own);
* a reference run: the slave classes stepped directly in this process (a road, the plant,
  the actuator, the controller as Python objects, not FMUs), plotted.

Builds stay reproducible: no dates in the page, the PNGs written with matplotlib's metadata
off. What a PNG's pixels are depends on the matplotlib release; each PNG therefore carries a
digest of the data it plots and of this module (a ``Comment`` text chunk), and
:func:`documentation_problems` (part of :func:`~orchestrator.fmubuild.build.stale_files`)
compares the page byte for byte and the images by that digest.

Generation runs in a fresh interpreter with the sources' root first on ``sys.path``: the
slaves import pythonfmu, which must not meet the FMUs a build process may have loaded.

Over 400 lines because about 150 of them are the pages' text (:data:`MODELS`: each model's
equations and what bad input gets), kept beside the renderer and the reference runs it
describes.
"""

from __future__ import annotations

import hashlib
import html
import io
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Files added to every FMU, by their path inside the FMU.
INDEX = "documentation/index.html"
PLOT = "documentation/reference.png"
ICON = "model.png"
#: Modification time written for the added zip members (no build date in the FMU's documentation).
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
H = 1e-3  # the step of the reference runs: the models' 1 kHz


@dataclass(frozen=True)
class ModelDoc:
    """What the page says about one FMU beyond its variables: HTML fragments whose ``{name}`` fields
    are filled with the declared start values (``{m_c}`` -> 94.38), and its reference run."""

    models: str  # what it models, with the equations
    steps: str  # the step it needs, beyond the rules every FMU of the bundle shares
    bad_input: str  # what bad input gets, beyond the shared rules
    run: Callable[[Any], dict[str, Any]]  # (slave module) -> {"t", "panels", "caption"}


# --- the slaves, stepped in this process --------------------------------------------------

class _Block:
    """One slave class stepped through its FMI methods, as a host would, with named inputs and outputs."""

    def __init__(self, cls, name: str, **parameters):
        self.slave = s = cls(instance_name=name)
        for k, v in parameters.items():
            setattr(s, k, v)
        self.vr = {var.name: vr for vr, var in s._by_vr.items()}
        self.outputs = [v.name for v in s.variables if v.causality == "output" and v.kind == "real"]
        s.setup_experiment(0.0)
        s.enter_initialization_mode()

    def start(self, **inputs) -> dict[str, float]:
        self.set(**inputs)
        self.slave.exit_initialization_mode()
        return self.get()

    def set(self, **inputs) -> None:
        if inputs:
            self.slave.set_real([self.vr[k] for k in inputs], [float(v) for v in inputs.values()])

    def step(self, n: int, **inputs) -> dict[str, float]:
        self.set(**inputs)
        if self.slave.do_step(n * H, H) is not True:
            raise RuntimeError(f"{self.slave.instance_name}: step {n} refused: "
                               f"{'; '.join(m.msg for m in self.slave.log_queue)}")
        return self.get()

    def get(self) -> dict[str, float]:
        return dict(zip(self.outputs, self.slave.get_real([self.vr[o] for o in self.outputs])))


def _record(rows: list[dict[str, float]], names: list[str]) -> dict[str, list[float]]:
    return {n: [r[n] for r in rows] for n in names}


def _road_rows(module_road, seconds: float) -> list[dict[str, float]]:
    road = _Block(module_road.RoadProfile, "road", profile="bump")
    rows = [road.start()]
    rows += [road.step(n) for n in range(round(seconds / H))]
    return rows


def _slave_module(name: str):
    import importlib

    return importlib.import_module(name)


def _run_road(module) -> dict[str, Any]:
    rows = _road_rows(module, 1.0)
    sig = _record(rows, ["x_g", "xd_g"])
    return {"t": [n * H for n in range(len(rows))],
            "panels": [("road displacement x_g (m)", {"x_g": sig["x_g"]}),
                       ("road velocity xd_g (m/s)", {"xd_g": sig["xd_g"]})],
            "caption": "The default road: the bump (5), ĥ = 4.5 cm, L = 0.5 m at 8 km/h, after 0.5 s of flat road."}


def _passive_rig(plant_cls, road_module, seconds: float, noise: bool = False):
    """Road and plant slaves, F = 0 (the passive rig), Gauss-Seidel at 1 ms: the plant's output rows."""
    road = _Block(road_module.RoadProfile, "road", profile="bump")
    plant = _Block(plant_cls, "plant", sensor_noise=noise)
    r = road.start()
    rows = [plant.start(x_g=r["x_g"], xd_g=r["xd_g"], F=0.0)]
    for n in range(round(seconds / H)):
        p = plant.step(n, x_g=r["x_g"], xd_g=r["xd_g"], F=0.0)
        r = road.step(n)
        rows.append(p)
    return rows


def _run_plant(module) -> dict[str, Any]:
    road_module = _slave_module("plant_fmu.slaves.road_profile")
    rows = _passive_rig(module.QuarterCarPlant, road_module, 1.5)
    sig = _record(rows, ["x_cw", "F_dyn", "xdd_c"])
    return {"t": [n * H for n in range(len(rows))],
            "panels": [("deflection x_cw (m)", {"x_cw": sig["x_cw"]}),
                       ("dynamic wheel load F_dyn (N)", {"F_dyn": sig["F_dyn"]}),
                       ("chassis acceleration xdd_c (m/s²)", {"xdd_c": sig["xdd_c"]})],
            "caption": "The passive rig (F = 0, default parameters) on the bump, inputs from the RoadProfile "
                       "slave, 1 ms steps."}


def _run_actuator(module) -> dict[str, Any]:
    act = _Block(module.LinearMotorActuator, "actuator")
    rows = [act.start(u_v=0.0)]
    rows += [act.step(n, u_v=1.0) for n in range(60)]
    sig = _record(rows, ["F", "i_act"])
    return {"t": [n * H for n in range(len(rows))],
            "panels": [("actuator force F (N)", {"F": sig["F"]}),
                       ("current i_act (A)", {"i_act": sig["i_act"]})],
            "caption": "Step response: u_v = 1 V from t = 0, held; the force settles at the DC gain, "
                       "317.815 N per volt."}


def _run_estimator(module) -> dict[str, Any]:
    plant_module = _slave_module("plant_fmu.slaves.quarter_car_plant")
    road_module = _slave_module("plant_fmu.slaves.road_profile")
    truth = _passive_rig(plant_module.QuarterCarPlant, road_module, 1.5, noise=True)
    est = _Block(module.SuspensionEstimator, "estimator")
    meas = ("xdd_c_meas", "xdd_w_meas", "x_cw_meas")
    rows = [est.start(**{k: truth[0][k] for k in meas}, i_act_meas=0.0)]
    for n in range(len(truth) - 1):
        rows.append(est.step(n, **{k: truth[n][k] for k in meas}, i_act_meas=0.0))
    sig = _record(rows, ["x_cw_hat", "F_dyn_hat"])
    true = _record(truth, ["x_cw", "F_dyn"])
    return {"t": [n * H for n in range(len(rows))],
            "panels": [("deflection (m)", {"x_cw (true)": true["x_cw"], "x_cw_hat": sig["x_cw_hat"]}),
                       ("dynamic wheel load (N)", {"F_dyn (true)": true["F_dyn"], "F_dyn_hat": sig["F_dyn_hat"]})],
            "caption": "The two-filter estimator on the passive rig's measurements (sensor noise on, seeded) on "
                       "the bump, against the rig's true states; no actuator current."}


def _run_controller(module) -> dict[str, Any]:
    plant_module = _slave_module("plant_fmu.slaves.quarter_car_plant")
    road_module = _slave_module("plant_fmu.slaves.road_profile")
    act_module = _slave_module("plant_fmu.slaves.linear_motor_actuator")
    road = _Block(road_module.RoadProfile, "road", profile="bump")
    plant = _Block(plant_module.QuarterCarPlant, "plant")
    act = _Block(act_module.LinearMotorActuator, "actuator")
    ctrl = _Block(module.AdaptiveSuspensionController, "controller")

    def seen(p):  # the ideal estimator: the plant's true states
        return {"x_cw_hat": p["x_cw"], "xd_c_hat": p["xd_c"], "x_wg_hat": p["x_wg"], "xd_w_hat": p["xd_w"],
                "F_dyn_hat": p["F_dyn"], "v_d_hat": p["v_d"], "x_cw_meas": p["x_cw"]}

    r = road.start()
    a = act.start(u_v=0.0)
    p = plant.start(x_g=r["x_g"], xd_g=r["xd_g"], F=a["F"])
    c = ctrl.start(**seen(p))
    rows = [(p, c)]
    for n in range(1500):  # Gauss-Seidel: controller, plant, actuator, road (docs/timing.md)
        c = ctrl.step(n, **seen(p))
        p = plant.step(n, x_g=r["x_g"], xd_g=r["xd_g"], F=a["F"])
        a = act.step(n, u_v=c["u_v"])
        r = road.step(n)
        rows.append((p, c))
    return {"t": [n * H for n in range(len(rows))],
            "panels": [("actuator voltage u_v (V)", {"u_v": [c["u_v"] for _, c in rows]}),
                       ("scheduling parameters", {"q_fdyn": [c["q_fdyn"] for _, c in rows],
                                                  "q_susp": [c["q_susp"] for _, c in rows]}),
                       ("deflection x_cw (m)", {"x_cw": [p["x_cw"] for p, _ in rows]})],
            "caption": "The adaptive LQR (default law, the paper's gains (36)–(38)) in the closed loop on the "
                       "bump: the RoadProfile, QuarterCarPlant and LinearMotorActuator slaves, true states as "
                       "the estimate, Gauss-Seidel at 1 ms."}


_SHARED_STEPS = """
<p>A co-simulation FMU built for one model step, the parameter <code>dt</code> (default {default_step:g} s, the
paper's 1 kHz; also the default experiment's step). It accepts any constant communication step that is a whole
multiple k of <code>dt</code> (within {step_rtol:g} relative: hosts pass <code>next_time - time</code>, which drifts
by about 1e-12): the first <code>fmi2DoStep</code> fixes k, and each step then advances k model steps with the
inputs held, so the outputs at the communication points equal a run at <code>dt</code> with the same held inputs.
Every <code>fmi2DoStep</code> starts where the previous one ended. Outputs at a communication point come from the
state there and the inputs held over the step just taken; no output depends directly on an input, and no output
at t = 0 depends on an input (the rig at rest before the start), so every host's order of initialisation gives
the same numbers.</p>
"""

_SHARED_BAD_INPUT = """
<ul>
<li>A parameter outside its <em>min</em>/<em>max</em>, not finite, or not of its type is refused by name at
initialisation: <code>fmi2ExitInitializationMode</code> logs the message and answers <code>fmi2Error</code>,
and every <code>fmi2DoStep</code> after it answers <code>fmi2Discard</code> with it. No parameter is replaced by
a default.</li>
<li>An input that is NaN, infinite or beyond its plausibility bound (in the variables' table) makes that step answer
<code>fmi2Discard</code>, naming the input; the next plausible sample runs normally.</li>
<li>An output that leaves the finite or plausible range after a step (a diverged model) refuses the step:
"output … at t = … s: the model diverged".</li>
<li>A call out of order (a step before initialisation, a setter after <code>fmi2Terminate</code>, a fixed
parameter set after initialisation, an unknown value reference or a wrong type) is logged naming the call,
changes nothing and answers <code>fmi2Error</code>; the instance goes on. A NULL or foreign FMU state pointer
answers <code>fmi2Error</code> too.</li>
<li>A communication step that is not a whole multiple of <code>dt</code>, or differs from the first one, is
refused, naming the steps allowed; a <code>fmi2DoStep</code> whose time does not continue from the previous one is
refused, naming the time expected.</li>
<li>An FMU state that is damaged, truncated, of another version or holds non-finite values is refused before use
(<code>fmi2Error</code>); the instance stays as it was.</li>
<li>Any other error inside the model is caught, logged with its type and message, and answered with
<code>fmi2Discard</code>; the instance stays usable. Messages reach the host's logger as data (a <code>%</code>
in any text arrives as typed); errors and warnings reach it even with <code>loggingOn</code> false.</li>
<li>These answers are those of the linux64 binary, the bundle's own FMI runtime. The win64 binary is
pythonfmu's, which can answer only OK, Discard or Fatal: there a refused call other than
<code>fmi2DoStep</code> is logged and answers OK, and every later <code>fmi2DoStep</code> answers
<code>fmi2Discard</code> with its message.</li>
</ul>
"""

MODELS: dict[str, ModelDoc] = {
    "QuarterCarPlant": ModelDoc(
        models="""
<p>The nonlinear quarter car of the test rig (Table I): sprung mass m_c = {m_c:g} kg, unsprung mass
m_w = {m_w:g} kg, primary spring c_c = {c_c:g} N/m, tire c_w = {c_w:g} N/m and d_w = {d_w:g} N s/m, a degressive,
asymmetric damper table F_d(v_d), Coulomb friction and a tire that can lift off. State (1):
x = [x_c − x_w, ẋ_c, x_w − x_g, ẋ_w], positions up from static equilibrium.</p>
<pre>
m_c ẍ_c = −c_c x_cw + F_d(v_d) + F − F̂_f1 tanh(k_f1 ẋ_c) − F̂_f2 tanh(k_f2 (ẋ_c − ẋ_w))
m_w ẍ_w = +c_c x_cw − F_d(v_d) − F + F̂_f2 tanh(k_f2 (ẋ_c − ẋ_w)) + F_tire
F_tire  = max(−F_stat, c_w (x_g − x_w) + d_w (ẋ_g − ẋ_w)),   F_stat = (m_c + m_w) g,  F_dyn = F_tire
v_d = ẋ_w − ẋ_c (compression positive),   x_cw = x_c − x_w,   v_act = ẋ_c − ẋ_w
</pre>
<p>F̂_f1 = {friction_chassis_force:g} N, k_f1 = {friction_chassis_scaling:g} s/m (on the chassis velocity);
F̂_f2 = {friction_relative_force:g} N, k_f2 = {friction_relative_scaling:g} s/m (on the relative velocity),
following the paper's equation; g = {g:g} m/s². The damper table is piecewise linear with linear extrapolation
(<code>damper_velocity</code>, <code>damper_force</code>). Integration: RK4 with <code>n_sub</code> =
{n_sub} sub-steps per model step <code>dt</code>, the road velocity and F held over the step. Optional white
measurement noise (seeded) on the <code>*_meas</code> outputs.</p>
""",
        steps="""<p>The RK4 sub-step must resolve the wheel mode: a model step <code>dt</code> too coarse for
<code>n_sub</code> is refused, naming the <code>n_sub</code> that would do.</p>""",
        bad_input="""<p>The rig is driven by the road velocity <code>xd_g</code>; <code>x_g</code> only places
<code>x_c</code> and <code>x_w</code>. A road fed as <code>x_g</code> alone (it moves while <code>xd_g</code> stays 0)
is warned of once. A damper table that is not strictly increasing, finite, through the origin and of equal
lengths is refused at initialisation.</p>""",
        run=_run_plant),
    "LinearMotorActuator": ModelDoc(
        models="""
<p>The electric linear motor (10)–(11): a second-order current dynamics with a Padé delay stage,</p>
<pre>
ẋ_lm = A_lm x_lm + b_lm u_v,   A_lm = [[{a11:g}, {a12:g}], [{a21:g}, {a22:g}]],   b_lm = [{b1:g}, {b2:g}]
i_act = c_lmᵀ x_lm,   c_lm = [{c1:g}, {c2:g}],   F = {force_per_current:g} N/A · i_act
</pre>
<p>DC gain 317.815 N/V with the defaults. The state advances by the exact zero-order-hold discretisation
of the model step <code>dt</code> (u_v held). Optional white noise (seeded) on <code>i_act_meas</code>.</p>
""",
        steps="<p>The zero-order-hold matrices are computed for the model step <code>dt</code>.</p>",
        bad_input="<p>An A_lm, b_lm, c_lm whose DC gain is zero is refused at initialisation.</p>",
        run=_run_actuator),
    "RoadProfile": ModelDoc(
        models="""
<p>The road excitation, sampled at the communication points: at t_n the outputs are x_g[n] and the velocity
held over the next step, ẋ_g[n] = (x_g[n+1] − x_g[n]) / dt, so that the integrated velocity meets x_g at
every tick. Roads (<code>profile</code>): the bump (5), x_g = h (1 − cos(2π v_b t / L)) with ĥ = 2h = 4.5 cm,
L = 0.5 m, v_b = 8 km/h after 0.5 s of flat road; the surrogate ISO 8608 roads P1, P2, P1+25%;
<code>iso8608</code> (G_d(n) = G_d(n0) (n/n0)^−w, n0 = 0.1 cycles/m, a sum of cosines with seeded phases);
<code>csv</code>, a measured profile (distance,elevation at <code>speed_kmh</code>, or time,x_g),
resampled linearly to <code>dt</code>. The amplitude is multiplied by <code>scale</code> = {scale:g}.</p>
""",
        steps="""<p>The road is sampled at <code>dt</code> = {dt:g} s; at a communication step of k model steps the
outputs are those of the <code>dt</code> sampling at the communication points. A road of finite length ends as
<code>end</code> says: <code>error</code> (the default: the step past the end is refused, naming the road's
length), <code>hold</code> (last position, zero velocity) or <code>repeat</code> (the record loops, continuous in
position).</p>""",
        bad_input="""<p>An unknown road name, a CSV file that cannot be read (a folder, a device), with NaN, text, an
elevation beyond ±100 m, a first column that does not increase or longer than an hour is refused at
initialisation, naming the file and line.</p>""",
        run=_run_road),
    "SuspensionEstimator": ModelDoc(
        models="""
<p>Two Kalman filters in parallel at the model rate on the linear quarter car (19) with the damper
taken out of A: its force F_d(v̂_d) from each filter's own estimate, the measured actuator force
{force_per_current:g} N/A · i_act and the plant's friction forces from the estimated velocities are known
inputs; the road velocity is process noise. Measurements: ẍ_c, ẍ_w, x_cw. The chassis filter supplies x_cw and
ẋ_c, the wheel filter x_w − x_g, ẋ_w and F̂_dyn = −c_w x̂₃ − d_w x̂₄. Gains: steady-state Kalman gains for the
tuned covariances (<code>chassis_*</code>, <code>wheel_*</code>); <code>kind</code> = single is the baseline,
one filter on the model linearised at rest. Plant data: m_c = {m_c:g} kg, m_w = {m_w:g} kg, c_c = {c_c:g} N/m,
c_w = {c_w:g} N/m, d_w = {d_w:g} N s/m.</p>
""",
        steps="<p>A sampled-data block: the filters are designed for the model step <code>dt</code>, one sample "
              "per model step, the inputs held over the communication step.</p>",
        bad_input="<p>A filter design that fails for the parameters given is refused at the first step.</p>",
        run=_run_estimator),
    "AdaptiveSuspensionController": ModelDoc(
        models="""
<p>Every control law of the bundle, selected by <code>law</code> (default {law}); per sample it takes the
estimate x̂ = [x_cw, ẋ_c, x_w − x_g, ẋ_w], F̂_dyn, v̂_d and the measured deflection, saturates the force demand at
±{force_limit:g} N and returns u_v = F_des / 317.815 N/V, held over the step. The adaptive LQR (16)–(17):</p>
<pre>
u = −k_adpᵀ x̂,   k_adp = (1 − q_susp) ((1 − q_fdyn) k_comf + q_fdyn k_safe) + q_susp k_susp
k_comf = [{k_comf_1:g}, {k_comf_2:g}, {k_comf_3:g}, {k_comf_4:g}]
k_safe = [{k_safe_1:g}, {k_safe_2:g}, {k_safe_3:g}, {k_safe_4:g}]
k_susp = [{k_susp_1:g}, {k_susp_2:g}, {k_susp_3:g}, {k_susp_4:g}]
</pre>
<p>(the paper's gains (36)–(38) as <code>gain_set</code> = paper; <code>redesigned</code> or <code>custom</code>
with the <code>k_*</code> parameters). Scheduling (Fig. 7): a fast branch q_f, a low pass of
w(r) = 1 − (1 − s)⁴, s = clip((|r| − Γ)/(1 − Γ), 0, 1), and a slow branch q_s = ∫ g_s (√LP(r²) − 1/3) dt held in
[0, 1] without wind-up; q = min(1, q_s + q_f). Wheel load: r = F̂_dyn/F_stat, Γ = {wheel_dead_zone:g},
g_s = {wheel_gain_slow:g} 1/s; deflection: r = x_cw / {x_bar:g} m, Γ = {deflection_dead_zone:g},
g_s = {deflection_gain_slow:g} 1/s; the time constants follow from the plant data. The benchmarks: skyhook
(d_cp = {d_cp:g}, d_sky = {d_sky:g} N s/m), its semi-active form and its adaptive form, a fixed LQR, passive.</p>
""",
        steps="<p>A sampled-data block: one sample per model step <code>dt</code>, its inputs held over the "
              "communication step; the low passes and the integrator are built for <code>dt</code>.</p>",
        bad_input="""<p>An unknown <code>law</code> or <code>gain_set</code>, and <code>k_*</code> values set beside a
named gain set, are refused at initialisation.</p>""",
        run=_run_controller),
}


# --- the page ----------------------------------------------------------------------------

def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _variables(xml) -> list[dict[str, str]]:
    """Every ScalarVariable of a model description (the Element pythonfmu writes), in its order."""
    out = []
    for sv in xml.iter("ScalarVariable"):
        typed = next(iter(sv))
        out.append({"name": sv.get("name"), "vr": sv.get("valueReference"), "causality": sv.get("causality"),
                    "variability": sv.get("variability") or "", "initial": sv.get("initial") or "",
                    "type": typed.tag, "unit": typed.get("unit", ""), "start": typed.get("start", ""),
                    "min": typed.get("min", ""), "max": typed.get("max", ""),
                    "description": sv.get("description", "")})
    return out


def _table(variables: list[dict[str, str]], limits: Mapping[str, float], default_limit: float,
           exclusive: frozenset[str] = frozenset()) -> str:
    head = ("name", "causality", "variability", "initial", "type", "unit", "start", "min", "max",
            "plausible |value|", "description")
    rows = ["<tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>"]
    for v in variables:
        bound = ""
        if v["type"] == "Real" and v["causality"] in ("input", "output"):
            bound = f"≤ {limits.get(v['unit'], default_limit):g}"
        cells = [f"<code>{html.escape(v['name'])}</code>", v["causality"], v["variability"], v["initial"], v["type"],
                 html.escape(v["unit"]), html.escape(v["start"]),
                 f"&gt; {v['min']}" if v["name"] in exclusive and v["min"] else v["min"], v["max"], bound,
                 html.escape(v["description"])]
        rows.append(f'<tr id="{html.escape(v["name"])}">' + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return '<table class="variables">\n' + "\n".join(rows) + "\n</table>"


_CSS = ("body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em;line-height:1.4}"
        "table{border-collapse:collapse;font-size:90%}th,td{border:1px solid #bbb;padding:2px 6px;"
        "vertical-align:top}th{background:#eee}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}"
        "td:nth-child(7),td:nth-child(8),td:nth-child(9){text-align:right}")


def render_page(slave_cls, xml, version: str, sources: str, doc: ModelDoc | None, has_plot: bool,
                options: Mapping[str, Any], limits: Mapping[str, float], default_limit: float, step_rtol: float,
                caption: str = "") -> str:
    """The text of ``index.html`` for one FMU (deterministic: no dates, nothing of the machine)."""
    variables = _variables(xml)
    starts = {v.name: v.start for v in getattr(slave_cls, "variables", ())}

    def fill(text: str) -> str:
        try:
            return text.format(**starts)
        except KeyError as exc:  # the text names a parameter the slave no longer declares
            raise KeyError(f"the documentation of {slave_cls.__name__} (orchestrator/fmubuild/documentation.py MODELS) "
                           f"names {exc}, which the slave does not declare") from None
    model = slave_cls.__name__
    default_step = float(xml.find("DefaultExperiment").get("stepSize"))
    counts = {c: sum(v["causality"] == c for v in variables) for c in ("parameter", "input", "output")}
    caps = ", ".join(f"{k}={str(v).lower()}" for k, v in options.items())
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{html.escape(model)}</title>", f"<style>{_CSS}</style>", "</head>", "<body>",
        f"<h1>{html.escape(model)}</h1>",
        f"<p>{html.escape(xml.get('description', ''))}. FMI {xml.get('fmiVersion')} co-simulation FMU of the "
        f"adaptive-suspension bundle, version {html.escape(version)}, sources digest <code>{html.escape(sources)}"
        f"</code>: the quarter-car test rig of Koch and Kloiber, <em>Driving State Adaptive Control of an Active "
        f"Vehicle Suspension System</em> (IEEE TCST); equation numbers are the paper's. SI units; positions point "
        f"up, from static equilibrium. {counts['parameter']} parameters, {counts['input']} inputs, "
        f"{counts['output']} outputs.</p>",
        '<p><a href="#models">What it models</a> · <a href="#variables">Variables</a> · '
        '<a href="#steps">Steps</a> · <a href="#bad-input">Bad input</a> · <a href="#reference">Reference run</a> · '
        '<a href="#use">Using it</a></p>',
        '<h2 id="models">What it models</h2>',
        fill(doc.models) if doc else f"<p>{html.escape(slave_cls.__doc__ or '')}</p>",
        '<h2 id="variables">Variables</h2>',
        "<p>In the order of <code>modelDescription.xml</code>. <em>min</em> &gt; x: the bound itself is refused "
        "too. <em>plausible |value|</em>: an input beyond it is refused for the step, an output beyond it stops the "
        "run (a diverged model).</p>",
        _table(variables, limits, default_limit,
               frozenset(v.name for v in getattr(slave_cls, "variables", ()) if v.min_exclusive)),
        '<h2 id="steps">Steps</h2>',
        _SHARED_STEPS.format(step_rtol=step_rtol, default_step=default_step),
        fill(doc.steps) if doc else "",
        '<h2 id="bad-input">What bad input gets</h2>',
        _SHARED_BAD_INPUT,
        fill(doc.bad_input) if doc else "",
        '<h2 id="reference">Reference run</h2>',
        (f'<p><img src="reference.png" alt="reference run of {html.escape(model)}" width="800"></p>'
         f"<p>{html.escape(caption)} The slave classes stepped directly at build time, 1 ms steps.</p>"
         if has_plot else "<p>None for this FMU.</p>"),
        '<h2 id="use">Using it</h2>',
        f"<p>Capabilities: {html.escape(caps)}. The model code is Python, bundled in <code>resources/</code> under "
        "names private to this build and run by CPython 3.10 or later, standard library only. The linux64 binary "
        "finds one "
        "itself: the interpreter already in the host's process (fmpy, libcosimpy), else the one named by "
        "<code>SUSPENSION_FMU_PYTHON</code> (a <code>python3</code> or a libpython), else the one that built the FMU, "
        "else the first <code>python3</code> on <code>PATH</code> with numpy; a C host needs nothing set.</p>",
        f"<pre>import fmpy\nresult = fmpy.simulate_fmu(\"{model}.fmu\", stop_time=3.0, "
        f"output_interval={default_step:g})   # without output_interval fmpy picks a coarser step</pre>",
        "</body>", "</html>", ""]
    return "\n".join(parts)


# --- the images --------------------------------------------------------------------------

def _png(fig, digest: str) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None, "Comment": digest})
    return buf.getvalue()


def png_comment(data: bytes) -> str | None:
    """The ``Comment`` text chunk of a PNG (the digest :func:`_png` writes), or None."""
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        return None
    pos = 8
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + length]
        if kind == b"tEXt" and chunk.startswith(b"Comment\0"):
            return chunk[len(b"Comment\0"):].decode("latin-1")
        if kind == b"zTXt" and chunk.startswith(b"Comment\0"):
            return zlib.decompress(chunk[len(b"Comment\0") + 1:]).decode("latin-1")
        pos += 12 + length
    return None


def _digest(*parts: Any) -> str:
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(json.dumps(parts, sort_keys=True, default=repr).encode())
    return f"sha256:{h.hexdigest()}"


def plot_run(model: str, run: Mapping[str, Any]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = run["panels"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 * len(panels)), dpi=100, sharex=True, squeeze=False)
    for ax, (label, series) in zip(axes[:, 0], panels):
        for name, values in series.items():
            ax.plot(run["t"], values, lw=1.2, label=name)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time t (s)")
    axes[0, 0].set_title(f"{model}: reference run", fontsize=10)
    fig.tight_layout()
    data = _png(fig, _digest(model, run["t"], panels))
    plt.close(fig)
    return data


def plot_icon(model: str, n_in: int, n_out: int) -> bytes:
    """``model.png``: a block with the model's name, its inputs left and its outputs right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(1.6, 1.6), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.add_patch(plt.Rectangle((0.18, 0.12), 0.64, 0.76, fc="#e8eef7", ec="#2b4c7e", lw=2))
    for side, n in ((0.18, n_in), (0.82, n_out)):
        for k in range(n):
            y = 0.12 + 0.76 * (k + 1) / (n + 1)
            x0 = side - 0.14 if side < 0.5 else side
            ax.plot([x0, x0 + 0.14], [y, y], color="#2b4c7e", lw=1)
    words = "".join(f" {c}" if c.isupper() else c for c in model).split()
    ax.text(0.5, 0.5, "\n".join(words), ha="center", va="center", fontsize=8, color="#1a2f4f")
    data = _png(fig, _digest("icon", model, n_in, n_out))
    plt.close(fig)
    return data


# --- build and check ---------------------------------------------------------------------

def generate(module_name: str, class_name: str, sources: str) -> dict[str, bytes]:
    """The documentation files of one FMU, by path inside the FMU (runs in the generating interpreter)."""
    import importlib

    from fmu_glue.declarations import CAPABILITIES, DEFAULT_INPUT_LIMIT, INPUT_LIMITS, STEP_RTOL
    from plant_fmu import __version__

    module = importlib.import_module(module_name)
    cls = getattr(module, class_name)
    xml = cls(instance_name="documentation").to_xml()
    doc = MODELS.get(class_name)
    run = doc.run(module) if doc else None
    if run is not None:
        for _, series in run["panels"]:
            assert all(math.isfinite(x) for values in series.values() for x in values), class_name
    page = render_page(cls, xml, __version__, sources, doc, run is not None, CAPABILITIES, INPUT_LIMITS,
                       DEFAULT_INPUT_LIMIT, STEP_RTOL, run["caption"] if run else "")
    counts = [sum(1 for sv in xml.iter("ScalarVariable") if sv.get("causality") == c) for c in ("input", "output")]
    files = {INDEX: page.encode("utf-8"), ICON: plot_icon(class_name, *counts)}
    if run is not None:
        files[PLOT] = plot_run(class_name, run)
    return files


class DocumentationError(RuntimeError):
    """The documentation of an FMU could not be generated (the generating interpreter's error follows)."""


_GENERATE = """
import json, sys
root, module, cls, sources, out = sys.argv[1:6]
sys.path.insert(0, root)
from pathlib import Path
from orchestrator.fmubuild import documentation
for rel, data in documentation.generate(module, cls, sources).items():
    target = Path(out) / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(data)
"""


def documentation_files(script: str, model: str, root: Path, sources: str) -> dict[str, bytes]:
    """The documentation of the slave ``script`` (path from ``root``), class ``model``, generated from the
    sources under ``root`` in a fresh interpreter; ``sources`` is the bundle's digest."""
    module = ".".join(Path(script).with_suffix("").parts)
    with tempfile.TemporaryDirectory(prefix="suspension-doc-") as tmp:
        proc = subprocess.run([sys.executable, "-I", "-c", _GENERATE, str(root), module, model, sources, tmp],
                              capture_output=True, text=True, cwd=tmp, env={**os.environ, "MPLBACKEND": "Agg"})
        if proc.returncode != 0:
            raise DocumentationError(f"documentation of {model} failed:\n{proc.stderr.strip()[-2000:]}")
        return {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(Path(tmp).rglob("*")) if p.is_file()}


def add_documentation(fmu: Path, script: str, model: str, root: Path, sources: str) -> None:
    """Append ``documentation/`` and ``model.png`` to the built ``fmu`` (a zip pythonfmu wrote)."""
    files = documentation_files(script, model, root, sources)
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for rel, data in files.items():
            z.writestr(zipfile.ZipInfo(rel, ZIP_TIME), data, zipfile.ZIP_DEFLATED)


def documentation_problems(fmu: Path, script: str, model: str, root: Path, sources: str) -> list[str]:
    """How the documentation inside ``fmu`` differs from what the sources under ``root`` generate:
    the page byte for byte, the images by the digest of what they show."""
    expected = documentation_files(script, model, root, sources)
    with zipfile.ZipFile(fmu) as z:
        have = {n: z.read(n) for n in z.namelist() if n in expected or n.startswith("documentation/")}
    problems = []
    for rel, data in expected.items():
        if rel not in have:
            problems.append(f"{rel}: missing in {Path(fmu).name}")
        elif rel.endswith(".png"):
            if have[rel] != data and png_comment(have[rel]) != png_comment(data):
                problems.append(f"{rel}: shows other data than the sources give")
        elif have[rel] != data:
            problems.append(f"{rel}: differs from what the sources generate")
    problems += [f"{rel}: in {Path(fmu).name} but not generated by the sources"
                 for rel in sorted(set(have) - set(expected))]
    return problems
