"""The container's own documentation: ``documentation/index.html``, the system as a picture
(``documentation/system.svg``) and ``model.png``, written the way the bundle's FMUs carry theirs
(:mod:`orchestrator.fmubuild.documentation`): generated from the data the container is built
from, no date and nothing of the machine in them, the images with matplotlib's metadata off.

The page lists every variable of the container's final model description (name, causality,
variability, type, unit, start, description); draws the FMUs and their connections from the
system; says how the container steps (algorithm, order, the step and which communication steps
it accepts), what a machine needs to run it, and links to each embedded FMU's own page inside the
container (``resources/<NN>/documentation/index.html``, where the toolbox unpacks each FMU).
"""

from __future__ import annotations

import html
import io
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

SYSTEM_SVG = "documentation/system.svg"
INDEX = "documentation/index.html"
ICON = "model.png"

_CSS = ("body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em;line-height:1.4}"
        "table{border-collapse:collapse;font-size:90%}th,td{border:1px solid #bbb;padding:2px 6px;"
        "vertical-align:top}th{background:#eee}pre{background:#f6f6f6;padding:.5em;overflow-x:auto}")


@dataclass(frozen=True)
class Embedded:
    """One FMU inside the container: its instance, file, folder in ``resources/``, model description (fmpy's)
    and whether the export added it (a connection's transformation) rather than the system."""

    instance: str
    file: str
    folder: str
    md: Any
    added: bool = False


def variables(xml: bytes) -> list[dict[str, str]]:
    """Every variable of a container model description (FMI 2.0 or 3.0), in its order."""
    root = ET.fromstring(xml)
    fmi3 = root.get("fmiVersion", "").startswith("3")
    out = []
    for var in root.find("ModelVariables"):
        typed = var if fmi3 else next(iter(var), var)
        start = typed.get("start")
        if start is None and fmi3:
            first = var.find("Start")
            start = first.get("value") if first is not None else None
        out.append({"name": var.get("name", ""), "causality": var.get("causality", "local"),
                    "variability": var.get("variability", ""), "type": var.tag if fmi3 else typed.tag,
                    "unit": typed.get("unit", ""), "start": start if start is not None else "",
                    "description": var.get("description", "")})
    return out


def _crossings(ring: Sequence[str], edges: Sequence[tuple[str, str]]) -> int:
    """How many pairs of ``edges`` cross when the boxes sit on a circle in the order ``ring``."""
    at = {name: k for k, name in enumerate(ring)}
    chords = [tuple(sorted((at[a], at[b]))) for a, b in edges if a != b]
    return sum(1 for i, (a, b) in enumerate(chords) for c, d in chords[i + 1:]
               if len({a, b, c, d}) == 4 and (a < c < b) != (a < d < b))


def _layout(names: Sequence[str], edges: Sequence[tuple[str, str]]) -> dict[str, tuple[float, float]]:
    """Positions on an ellipse, clockwise from the top, in the order of ``names`` with the fewest crossing
    connections (every order tried up to 8 boxes; the first of equals in the system's order)."""
    import itertools

    ring = list(names)
    if 2 < len(names) <= 8:
        ring = [names[0], *min(itertools.permutations(names[1:]),
                               key=lambda rest: _crossings([names[0], *rest], edges))]
    n = len(ring)
    return {name: (1.25 * math.sin(2 * math.pi * k / n), math.cos(2 * math.pi * k / n)) for k, name in enumerate(ring)}


def system_svg(title: str, boxes: Sequence[tuple[str, str]], links: Mapping[tuple[str, str], Sequence[str]],
               fmt: str = "svg") -> bytes:
    """The FMUs (``(instance, label)`` each) and their connections (``(source, target) -> [labels]``) as SVG
    (``fmt="png"``: as PNG, to look at)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    pos = _layout([b for b, _ in boxes], list(links))
    with plt.rc_context({"svg.hashsalt": "adaptive-suspension", "svg.fonttype": "none"}):
        fig = plt.figure(figsize=(10, 7.5), dpi=100)
        ax = fig.add_axes((0, 0, 1, 0.94))
        ax.set_xlim(-1.8, 1.8)
        ax.set_ylim(-1.3, 1.3)
        ax.set_aspect("equal")
        ax.axis("off")
        fig.suptitle(title, fontsize=11)
        w, h = 0.66, 0.26
        patches = {}
        for inst, label in boxes:
            x, y = pos[inst]
            patches[inst] = ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.02",
                                                        fc="#e8eef7", ec="#2b4c7e", lw=1.5, zorder=3))
            ax.text(x, y + 0.04, inst, ha="center", va="center", fontsize=10, weight="bold", zorder=4)
            ax.text(x, y - 0.07, label, ha="center", va="center", fontsize=7, color="#333", zorder=4)
        for (src, dst), names in links.items():
            (x0, y0), (x1, y1) = pos[src], pos[dst]
            ax.add_patch(FancyArrowPatch((x0, y0), (x1, y1), connectionstyle="arc3,rad=0.18", arrowstyle="-|>",
                                         mutation_scale=14, lw=1.1, color="#555", patchA=patches[src],
                                         patchB=patches[dst], shrinkA=2, shrinkB=2, zorder=4))
            # the label beside the middle of the arc, on its bulging side
            mx, my = (x0 + x1) / 2, (y0 + y1) / 2
            dx, dy = x1 - x0, y1 - y0
            ox, oy = 0.09 * dy, -0.09 * dx
            ax.text(mx + ox, my + oy, "\n".join(names), ha="center", va="center", fontsize=6.5, color="#1a2f4f",
                    zorder=5, bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 1})
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, metadata={"Date": None, "Creator": None} if fmt == "svg" else {"Software": None})
        plt.close(fig)
    return buf.getvalue()


def icon_png(name: str, n_in: int, n_out: int) -> bytes:
    """``model.png``: a block with the container's name, its inputs left, its outputs right (at most 12 drawn)."""
    from orchestrator.report.icon import block_icon

    return block_icon([name, "(closed loop)"], min(n_in, 12), min(n_out, 12), fontsize=7)


def render_page(*, name: str, system, source_name: str, embedded: Sequence[Embedded], variables_: list[dict],
                connections: Sequence[tuple[str, str, str]], values: Mapping[str, Any], stop_time: float | None,
                fmi_version: int, hidden: Sequence[str]) -> str:
    """The text of the container's ``documentation/index.html``.

    ``connections``: (source, target, how the value crosses) per link; ``values``: the start values
    the export set inside (``instance.variable`` -> value); ``hidden``: what is set inside but not
    exposed (text values)."""
    esc = html.escape
    step = system.step
    schedule = (f"Gauss-Seidel, in the order {', '.join(system.order)}: per FMU its inputs set from the "
                "newest outputs, then its step, then its outputs read"
                if system.algorithm == "gauss-seidel" else
                "Jacobi: every input set from the outputs at t<sub>n</sub>, then every FMU steps, then every output "
                "is read")
    counts = {c: sum(v["causality"] == c for v in variables_) for c in ("parameter", "input", "output", "local")}
    fmu_rows = "".join(
        f"<tr><td><code>{esc(e.instance)}</code></td><td>{esc(e.file)}</td><td>{esc(e.md.version or '')}</td>"
        f"<td>{esc(e.md.description or '')}{' (added by the export: a converting connection)' if e.added else ''}"
        f'</td><td><a href="../resources/{esc(e.folder)}/documentation/index.html">its page</a></td></tr>'
        for e in embedded)
    link_rows = "".join(f"<tr><td><code>{esc(s)}</code></td><td><code>{esc(t)}</code></td><td>{esc(how)}</td></tr>"
                        for s, t, how in connections)
    var_rows = "".join(
        f'<tr id="{esc(v["name"])}"><td><code>{esc(v["name"])}</code></td><td>{esc(v["causality"])}</td>'
        f'<td>{esc(v["variability"])}</td><td>{esc(v["type"])}</td><td>{esc(v["unit"])}</td>'
        f'<td>{esc(v["start"])}</td><td>{esc(v["description"])}</td></tr>' for v in variables_)
    value_rows = "".join(f"<li><code>{esc(k)}</code> = {esc(repr(v))}</li>" for k, v in values.items())
    hidden_text = (f"<p>Set inside and not exposed (text values, which the toolbox 2.0 would write into the model "
                   f"description with a leading newline): {', '.join(f'<code>{esc(h)}</code>' for h in hidden)}.</p>"
                   if hidden else "")
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">', f"<title>{esc(name)}</title>",
        f"<style>{_CSS}</style>", "</head>", "<body>",
        f"<h1>{esc(name)}</h1>",
        f"<p>The system <code>{esc(system.name)}</code> ({esc(source_name)}) of the adaptive-suspension bundle as one "
        f"FMI {fmi_version}.0 co-simulation FMU: a container of the FMU Manipulation Toolbox 2.0 holding the "
        f"{len(embedded)} FMUs below, unchanged, stepping them as the bundle's master does; its results equal the "
        f"master's run of the same scenario. {counts['parameter']} parameters, {counts['input']} inputs, "
        f"{counts['output']} outputs, {counts['local']} local variables (the connections).</p>",
        '<p><a href="#system">System</a> · <a href="#steps">Algorithm and step</a> · <a href="#variables">Variables'
        '</a> · <a href="#machine">What a machine needs</a> · <a href="#use">Using it</a></p>',
        '<h2 id="system">System</h2>',
        f'<p><img src="system.svg" alt="the FMUs of {esc(name)} and their connections" width="800"></p>',
        "<table><tr><th>instance</th><th>FMU</th><th>version</th><th>what</th><th>documentation</th></tr>"
        f"{fmu_rows}</table>",
        "<h3>Connections</h3>",
        f"<table><tr><th>from</th><th>to</th><th>the value</th></tr>{link_rows}</table>",
        "<h3>Values set at export</h3>",
        "<p>The scenario's values (and <code>--set</code>), as start values of the container's parameters and "
        "inputs: a host that sets nothing runs the scenario as it is.</p>",
        f"<ul>{value_rows}</ul>", hidden_text,
        '<h2 id="steps">Algorithm and step</h2>',
        f"<p>{schedule}. The container steps its FMUs {step:g} s at a time (the system's step, the "
        f"<code>DefaultExperiment</code> <code>stepSize</code>); stop time "
        f"{'-' if stop_time is None else f'{stop_time:g}'} s (the scenario's). A communication step must be a whole "
        f"multiple of {step:g} s ({step:g}, {2 * step:g}, {3 * step:g} s, ...), starting where the previous one "
        f"ended: the container then does that many steps of {step:g} s and its outputs are those of the master's run "
        f"at the same points. Any other step is refused (fmi{fmi_version}DoStep answers fmi{fmi_version}Error, "
        "nothing is computed) with a message naming the steps allowed. The host's tolerance goes to the FMUs "
        "unchanged; it plays no part in the container's times.</p>",
        '<h2 id="variables">Variables</h2>',
        "<p>In the order of <code>modelDescription.xml</code>. Each carries the unit, bounds and description of the "
        "embedded variable it stands for: <code>&lt;instance&gt;.&lt;variable&gt;</code> for the outputs, "
        "parameters and unconnected inputs; <code>&lt;fmu&gt;.&lt;output&gt;</code> (local) for the value a "
        "connection carries.</p>",
        '<table class="variables"><tr><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th>'
        f"<th>start</th><th>description</th></tr>{var_rows}</table>",
        '<h2 id="machine">What a machine needs</h2>',
        "<p><b>linux64</b>: the container's runtime (<code>binaries/linux64</code>, in FMI 3.0 "
        "<code>binaries/x86_64-linux</code>) is the toolbox's 2.0 runtime "
        "built from its sources with the bundle's patch; it needs the C library only. The embedded FMUs need what "
        "their own pages say (section <em>Using it</em>): the bundle's FMUs run their model code in Python. "
        "<b>win64</b>: <code>binaries/win64</code> (<code>x86_64-windows</code>) is the toolbox's own runtime, "
        "unpatched and not run by the "
        "bundle (there a communication step off the grid is answered with the outputs of the last grid point); "
        "a converting connection's LinearTransformation FMU has no win64 binary.</p>",
        '<h2 id="use">Using it</h2>',
        f"<pre>import fmpy\nresult = fmpy.simulate_fmu(\"{esc(name)}.fmu\", stop_time="
        f"{stop_time if stop_time is not None else 3.0:g}, output_interval={step:g})</pre>",
        f"<p>Without <code>output_interval</code> fmpy starts from the default experiment's step ({step:g} s) and "
        "doubles it until the run has at most 1000 output points (3 s: every 4 ms); the container still steps "
        f"{step:g} s inside. The FMI Compliance Checker: <code>fmuCheck.linux64 -h {step:g} -s "
        f"{stop_time if stop_time is not None else 3.0:g} {esc(name)}.fmu</code>.</p>",
        "</body>", "</html>", ""]
    return "\n".join(p for p in parts if p)
