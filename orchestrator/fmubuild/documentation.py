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
digest of the data it plots, of this module and of the pages' text (a ``Comment`` text chunk), and
:func:`documentation_problems` (part of :func:`~orchestrator.fmubuild.freshness.stale_files`)
compares the page byte for byte and the images by that digest.

Generation runs in a fresh interpreter with the sources' root first on ``sys.path``: the
slaves import pythonfmu, which must not meet the FMUs a build process may have loaded.

The pages' text (each model's equations, the steps it needs, what bad input gets) is the
template ``orchestrator/fmubuild/documentation.html`` beside this module (:data:`TEXT_FILE`).
"""

from __future__ import annotations

import hashlib
import html
import io
import json
import math
import os
import re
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


#: The pages' text, package data beside this module: the rules every FMU shares and, per model, what
#: it models (the equations), the step it needs and what bad input gets (:func:`page_text`).
TEXT_FILE = Path(__file__).with_name("documentation.html")


def page_text(path: Path = TEXT_FILE) -> dict[str, str]:
    """The sections of the pages' text by name (``shared.steps``, ``QuarterCarPlant.models``, ...):
    each from its ``@@ name`` line to the newline before the next one."""
    parts = re.split(r"^@@ (\S+)\n", path.read_text(encoding="utf-8"), flags=re.M)
    return {parts[i]: parts[i + 1][:-1] for i in range(1, len(parts), 2)}


_TEXT = page_text()
_RUNS = {"QuarterCarPlant": _run_plant, "LinearMotorActuator": _run_actuator, "RoadProfile": _run_road,
         "SuspensionEstimator": _run_estimator, "AdaptiveSuspensionController": _run_controller}
#: What each page says beyond its variables, by model: the text of :data:`TEXT_FILE` and the reference run.
MODELS: dict[str, ModelDoc] = {
    name: ModelDoc(_TEXT[f"{name}.models"], _TEXT[f"{name}.steps"], _TEXT[f"{name}.bad_input"], run)
    for name, run in _RUNS.items()}


# --- the page ----------------------------------------------------------------------------

def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _variables(xml) -> list[dict[str, str]]:
    """Every variable of a model description (an Element: pythonfmu's FMI 2 one, or the FMI 3 one of
    :func:`orchestrator.fmubuild.fmi3_description.model_description`), in its order: FMI 2's ScalarVariables, FMI 3's
    typed variables with their dimensions (``11`` for an array of 11, empty for a scalar)."""
    out = []
    if str(xml.get("fmiVersion", "")).startswith("3"):
        for v in xml.find("ModelVariables"):
            start = v.get("start", "")
            if v.tag == "String" and v.find("Start") is not None:
                start = v.find("Start").get("value", "")
            dims = " × ".join(d.get("start", "") for d in v.findall("Dimension"))
            out.append({"name": v.get("name"), "vr": v.get("valueReference"), "causality": v.get("causality"),
                        "variability": v.get("variability") or "", "initial": v.get("initial") or "",
                        "type": v.tag, "dimensions": dims, "unit": v.get("unit", ""), "start": start,
                        "min": v.get("min", ""), "max": v.get("max", ""), "description": v.get("description", "")})
        return out
    for sv in xml.iter("ScalarVariable"):
        typed = next(iter(sv))
        out.append({"name": sv.get("name"), "vr": sv.get("valueReference"), "causality": sv.get("causality"),
                    "variability": sv.get("variability") or "", "initial": sv.get("initial") or "",
                    "type": typed.tag, "unit": typed.get("unit", ""), "start": typed.get("start", ""),
                    "min": typed.get("min", ""), "max": typed.get("max", ""),
                    "description": sv.get("description", "")})
    return out


#: The types a plausibility bound applies to (an input or output of one of them), FMI 2 and FMI 3.
_BOUNDED = ("Real", "Float64")


def _table(variables: list[dict[str, str]], limits: Mapping[str, float], default_limit: float,
           exclusive: frozenset[str] = frozenset()) -> str:
    """The variables' table: FMI 3 variables (they carry ``dimensions``) get a column of their dimensions."""
    arrays = bool(variables) and "dimensions" in variables[0]
    head = ("name", "value reference", "causality", "variability", "initial", "type",
            *(("dimensions",) if arrays else ()), "unit", "start", "min", "max", "plausible |value|", "description")
    rows = ["<tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>"]
    for v in variables:
        bound = ""
        if v["type"] in _BOUNDED and v["causality"] in ("input", "output") and not v.get("dimensions"):
            bound = f"≤ {limits.get(v['unit'], default_limit):g}"
        cells = [f"<code>{html.escape(v['name'])}</code>", (v["vr"],), v["causality"], v["variability"], v["initial"],
                 v["type"], *(((v["dimensions"],),) if arrays else ()), html.escape(v["unit"]),
                 (html.escape(v["start"]),), (f"&gt; {v['min']}" if v["name"] in exclusive and v["min"] else v["min"],),
                 (v["max"],), bound, html.escape(v["description"])]
        rows.append(f'<tr id="{html.escape(v["name"])}">' + "".join(
            f'<td class="n">{c[0]}</td>' if isinstance(c, tuple) else f"<td>{c}</td>" for c in cells) + "</tr>")
    return '<table class="variables">\n' + "\n".join(rows) + "\n</table>"


_CSS = ("body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em;line-height:1.4}"
        "table{border-collapse:collapse;font-size:90%}th,td{border:1px solid #bbb;padding:2px 6px;"
        "vertical-align:top}th{background:#eee}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}"
        "td.n{text-align:right}")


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
            raise KeyError(f"the documentation of {slave_cls.__name__} ({TEXT_FILE.name}) names {exc}, which "
                           "the slave does not declare") from None
    model = slave_cls.__name__
    fmi3 = str(xml.get("fmiVersion", "")).startswith("3")
    suffix = ".fmi3" if fmi3 else ""
    default_step = float(xml.find("DefaultExperiment").get("stepSize"))
    counts = {c: sum(v["causality"] == c for v in variables) for c in ("parameter", "input", "output")}
    caps = ", ".join(f"{k}={str(v).lower()}" for k, v in options.items())
    platform = "x86_64-linux" if fmi3 else "linux64"
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{html.escape(model)}</title>", f"<style>{_CSS}</style>", "</head>", "<body>",
        f"<h1>{html.escape(model)}</h1>",
        f"<p>{html.escape(xml.get('description', ''))}. FMI {xml.get('fmiVersion')} co-simulation FMU of the "
        f"adaptive-suspension bundle, version {html.escape(version)}, sources digest <code>{html.escape(sources)}"
        f"</code>: the quarter-car test rig of Koch and Kloiber, <em>Driving State Adaptive Control of an Active "
        f"Vehicle Suspension System</em> (IEEE TCST); equation numbers are the paper's. SI units; positions point "
        f"up, from static equilibrium. {counts['parameter']} parameters, {counts['input']} inputs, "
        f"{counts['output']} outputs" + (", the independent variable <code>time</code>" if fmi3 else "") + ".</p>",
        '<p><a href="#models">What it models</a> · <a href="#variables">Variables</a> · '
        '<a href="#steps">Steps</a> · <a href="#bad-input">Bad input</a> · <a href="#reference">Reference run</a> · '
        '<a href="#use">Using it</a></p>',
        '<h2 id="models">What it models</h2>',
        fill(doc.models) if doc else f"<p>{html.escape(slave_cls.__doc__ or '')}</p>",
        '<h2 id="variables">Variables</h2>',
        _TEXT["shared.variables" + suffix],
        _table(variables, limits, default_limit,
               frozenset(v.name for v in getattr(slave_cls, "variables", ()) if v.min_exclusive)),
        '<h2 id="steps">Steps</h2>',
        _TEXT["shared.steps" + suffix].format(step_rtol=step_rtol, default_step=default_step),
        fill(doc.steps) if doc else "",
        '<h2 id="bad-input">What bad input gets</h2>',
        _TEXT["shared.bad_input" + suffix],
        fill(doc.bad_input) if doc else "",
        '<h2 id="reference">Reference run</h2>',
        (f'<p><img src="reference.png" alt="reference run of {html.escape(model)}" width="800"></p>'
         f"<p>{html.escape(caption)} The slave classes stepped directly at build time, 1 ms steps.</p>"
         if has_plot else "<p>None for this FMU.</p>"),
        '<h2 id="use">Using it</h2>',
        f"<p>Capabilities: {html.escape(caps)}. The model code is Python, bundled in <code>resources/</code> under "
        f"names private to this build and run by CPython 3.10 or later, standard library only. The {platform} "
        "binary finds one itself: the interpreter already in the host's process (fmpy, libcosimpy), else the one "
        "named by <code>SUSPENSION_FMU_PYTHON</code> (a <code>python3</code> or a libpython), else the one the FMU "
        "carries (a self-contained FMU, <code>resources/python/</code>), else the first <code>python3</code> "
        "(3.10 or later) on <code>PATH</code> or in the usual places; a C host needs nothing set"
        + ("; <code>documentation/externalDependencies.txt</code> says what the machine needs" if fmi3 else "")
        + ".</p>",
        f"<pre>import fmpy\nresult = fmpy.simulate_fmu(\"{model}.fmu\", stop_time=3.0, "
        f"output_interval={default_step:g})   # without output_interval fmpy picks a coarser step</pre>",
        "</body>", "</html>", ""]
    return "\n".join(parts)


#: ``documentation/externalDependencies.txt`` of an FMI 3 FMU (FMI 3.0, 2.5.1: an FMU that depends on
#: external resources to be loaded or simulated documents them there): what the machine needs.
EXTERNAL_DEPENDENCIES = "documentation/externalDependencies.txt"


def external_dependencies(carried: bool) -> bytes:
    """The text of :data:`EXTERNAL_DEPENDENCIES`: a CPython 3.10 or later on the machine, or (``carried``: a
    self-contained FMU) nothing beyond the C library."""
    if carried:
        text = ("This FMU carries its interpreter (resources/python/: a CPython's shared library and the part of\n"
                "its standard library the model imports). On an x86_64 Linux machine it needs nothing beyond the\n"
                "C library (glibc's libc, libm, libpthread, libdl). No tool runs beside it\n"
                "(needsExecutionTool=\"false\"); in a Python host (fmpy) it runs on the host's interpreter.\n")
    else:
        text = ("The model code of this FMU is Python (resources/), run by a CPython 3.10 or later, standard library\n"
                "only, that the binary (binaries/x86_64-linux/) finds and loads itself, in this order: the\n"
                "interpreter already in the host's process (fmpy, libcosimpy); the one named by the environment\n"
                "variable SUSPENSION_FMU_PYTHON (a python3 executable or a libpython3.X.so); python3, python3.14 ...\n"
                "python3.10 on PATH, then in /usr/local/bin, /usr/bin, /opt/*/bin, ~/.pyenv/versions/*/bin. The\n"
                "interpreter must have its shared libpython (Debian: the package libpython3.X). No tool runs beside\n"
                "the FMU and nothing is communicated with (needsExecutionTool=\"false\"). Where no Python is\n"
                "installed, use a self-contained FMU: suspension fmus --fmi 3 --copy DIR --self-contained.\n")
    return text.encode("utf-8")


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
    h = hashlib.sha256(Path(__file__).read_bytes() + TEXT_FILE.read_bytes())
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
    from orchestrator.report.icon import block_icon

    words = "".join(f" {c}" if c.isupper() else c for c in model).split()
    return block_icon(words, n_in, n_out, fontsize=8, comment=_digest("icon", model, n_in, n_out))


# --- build and check ---------------------------------------------------------------------

def _fmi3_options(xml) -> dict[str, str]:
    """The capabilities an FMI 3 page states: the CoSimulation element's attributes but its identifier."""
    cs = xml.find("CoSimulation")
    keep = ("needsExecutionTool", "canHandleVariableCommunicationStepSize", "fixedInternalStepSize",
            "canGetAndSetFMUState", "canSerializeFMUState", "hasEventMode", "providesIntermediateUpdate",
            "mightReturnEarlyFromDoStep", "canBeInstantiatedOnlyOncePerProcess")
    return {k: cs.get(k) for k in keep if cs.get(k) is not None}


def generate(module_name: str, class_name: str, sources: str, fmi: int = 2) -> dict[str, bytes]:
    """The documentation files of one FMU of FMI version ``fmi`` (2 or 3), by path inside the FMU (runs in the
    generating interpreter). The FMI 3 page lists the FMI 3 variables
    (:func:`orchestrator.fmubuild.fmi3_description.model_description`); the plot and the icon are the FMI 2
    FMU's, and :data:`EXTERNAL_DEPENDENCIES` is added."""
    import importlib
    from xml.etree.ElementTree import fromstring

    from fmu_glue.declarations import CAPABILITIES, DEFAULT_INPUT_LIMIT, INPUT_LIMITS, STEP_RTOL
    from plant_fmu import __version__

    module = importlib.import_module(module_name)
    cls = getattr(module, class_name)
    if fmi == 3:
        from orchestrator.fmubuild.fmi3_description import model_description

        xml = fromstring(model_description(cls, "", ""))
        options: Mapping[str, Any] = _fmi3_options(xml)
    else:
        xml = cls(instance_name="documentation").to_xml()
        options = CAPABILITIES
    doc = MODELS.get(class_name)
    run = doc.run(module) if doc else None
    if run is not None:
        for _, series in run["panels"]:
            assert all(math.isfinite(x) for values in series.values() for x in values), class_name
    page = render_page(cls, xml, __version__, sources, doc, run is not None, options, INPUT_LIMITS,
                       DEFAULT_INPUT_LIMIT, STEP_RTOL, run["caption"] if run else "")
    variables = _variables(xml)
    counts = [sum(1 for v in variables if v["causality"] == c) for c in ("input", "output")]
    files = {INDEX: page.encode("utf-8"), ICON: plot_icon(class_name, *counts)}
    if run is not None:
        files[PLOT] = plot_run(class_name, run)
    if fmi == 3:
        files[EXTERNAL_DEPENDENCIES] = external_dependencies(False)
    return files


class DocumentationError(RuntimeError):
    """The documentation of an FMU could not be generated (the generating interpreter's error follows)."""


_GENERATE = """
import json, sys
root, module, cls, sources, fmi, out = sys.argv[1:7]
sys.path.insert(0, root)
from pathlib import Path
from orchestrator.fmubuild import documentation
for rel, data in documentation.generate(module, cls, sources, int(fmi)).items():
    target = Path(out) / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(data)
"""


def documentation_files(script: str, model: str, root: Path, sources: str, fmi: int = 2) -> dict[str, bytes]:
    """The documentation of the slave ``script`` (path from ``root``), class ``model``, for its FMI ``fmi`` (2 or 3)
    FMU, generated from the sources under ``root`` in a fresh interpreter; ``sources`` is the bundle's digest."""
    module = ".".join(Path(script).with_suffix("").parts)
    with tempfile.TemporaryDirectory(prefix="suspension-doc-") as tmp:
        proc = subprocess.run([sys.executable, "-I", "-c", _GENERATE, str(root), module, model, sources, str(fmi),
                               tmp], capture_output=True, text=True, cwd=tmp, env={**os.environ, "MPLBACKEND": "Agg"})
        if proc.returncode != 0:
            raise DocumentationError(f"documentation of {model} failed:\n{proc.stderr.strip()[-2000:]}")
        return {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(Path(tmp).rglob("*")) if p.is_file()}


def add_documentation(fmu: Path, script: str, model: str, root: Path, sources: str) -> None:
    """Append ``documentation/`` and ``model.png`` to the built ``fmu`` (a zip pythonfmu wrote)."""
    files = documentation_files(script, model, root, sources)
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for rel, data in files.items():
            z.writestr(zipfile.ZipInfo(rel, ZIP_TIME), data, zipfile.ZIP_DEFLATED)


def _fmi_of(z: zipfile.ZipFile) -> int:
    return 3 if b'fmiVersion="3.0"' in z.read("modelDescription.xml")[:400] else 2


def _carries_python(z: zipfile.ZipFile) -> bool:
    from .runtime import RECORD

    try:
        record = z.read(f"resources/{RECORD}").decode("utf-8", "replace")
    except KeyError:
        return False
    return any(line.startswith("carried=") for line in record.splitlines())


def documentation_problems(fmu: Path, script: str, model: str, root: Path, sources: str) -> list[str]:
    """How the documentation inside ``fmu`` (FMI 2 or 3, as its model description says) differs from what the
    sources under ``root`` generate: the page and the external dependencies byte for byte (a self-contained FMU's
    those of a carried interpreter), the images by the digest of what they show."""
    with zipfile.ZipFile(fmu) as z:
        fmi, carried = _fmi_of(z), _carries_python(z)
    expected = documentation_files(script, model, root, sources, fmi)
    if EXTERNAL_DEPENDENCIES in expected:
        expected[EXTERNAL_DEPENDENCIES] = external_dependencies(carried)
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
