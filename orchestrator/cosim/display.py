"""Short displays of scenarios and results, for a console and a notebook.

A :class:`~orchestrator.cosim.scenarios.Scenario` and a :class:`~orchestrator.cosim.execution.RunResult`
show as a few lines (``repr``) or a small HTML table (``_repr_html_``, what Jupyter shows): the name,
the road and stop time, the control law, the FMUs by file name (never their paths), the settings,
and for a result its ticks x signals and KPIs with their units. Everything else is in the object
(``scenario.system``, ``result.meta``).
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: Longest settings text shown in a display (characters); the rest is "…" (all of it is in ``settings``).
MAX_SETTINGS_TEXT = 160


def fmu_names(system) -> dict[str, str]:
    """Instance → the file name of its FMU (no folder)."""
    return {name: Path(inst.fmu).name for name, inst in system.instances.items()}


def law_of(system) -> str | None:
    """The control law a system's ``controller`` runs: its ``law`` setting, else its FMU's start value;
    None without a controller instance or a ``law`` parameter."""
    inst = system.instances.get("controller")
    if inst is None:
        return None
    if "law" in inst.parameters:
        return str(inst.parameters["law"])
    try:
        from .fmu_lookup import model_description

        md = model_description(inst.fmu)
    except Exception:  # noqa: BLE001 - a display names what it can
        return None
    start = next((v.start for v in md.modelVariables if v.name == "law" and v.causality == "parameter"), None)
    return None if start is None else str(start)


def road_of(system, named: str | None) -> str | None:
    """The road a system runs: its road instance's ``profile`` (as set), else the scenario's named road."""
    inst = system.instances.get("road")
    profile = inst.parameters.get("profile") if inst is not None else None
    return str(profile) if isinstance(profile, str) and profile else named


def _settings_text(settings: Mapping[str, Any]) -> str:
    text = ", ".join(f"{k}={v!r}" if isinstance(v, str) else f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in settings.items())
    return text if len(text) <= MAX_SETTINGS_TEXT else text[:MAX_SETTINGS_TEXT - 1] + "…"


def _fmus_text(names: Mapping[str, str]) -> str:
    return ", ".join(f"{Path(f).stem} ({i})" for i, f in names.items())


def _step_text(step: float) -> str:
    return f"{step * 1e3:g} ms" if step < 1 else f"{step:g} s"


def scenario_lines(sc) -> list[str]:
    """The lines of a scenario's display."""
    system = sc.system
    law, road = law_of(system), road_of(system, sc.road)
    head = f"Scenario {sc.name!r}: " + ", ".join(x for x in (
        f"road {road}" if road else "", f"stop time {sc.stop_time:g} s", f"law {law}" if law else "",
        f"{system.algorithm} at {_step_text(system.step)}") if x)
    lines = [head, f"  FMUs: {_fmus_text(fmu_names(system))}"]
    if sc.controller is not None:
        own = sc.controller[0]
        lines.append(f"  own controller: {getattr(own, 'name', '?')} ({Path(str(getattr(own, 'fmu', '?'))).name})")
    if sc.settings:
        lines.append(f"  settings: {_settings_text(sc.settings)}")
    return lines


def scenario_text(sc) -> str:
    return "\n".join(scenario_lines(sc))


def result_lines(res) -> list[str]:
    """The lines of a co-simulation result's display."""
    meta = res.meta
    if res.data is not None:
        ticks, signals = len(res.data), len([c for c in res.data.columns if c != "time"])
        where = "in memory (.data)"
    else:
        ticks, signals = meta.get("ticks", 0), len([c for c in meta.get("units", {}) if c != "time"])
        where = "streamed to its recorders"
    name = meta.get("scenario") or meta.get("system", "?")
    road = meta.get("parameters", {}).get("road.profile") or meta.get("road")
    bits = [f"road {road}" if road else "", f"stop time {meta.get('stop_time', 0):g} s",
            f"law {meta['law']}" if meta.get("law") else "",
            f"{ticks} ticks x {signals} signals at {_step_text(meta.get('step', 0.001))}", where]
    lines = [f"RunResult {name!r}: " + ", ".join(b for b in bits if b)]
    fmus = {i: Path(str(f.get("file", ""))).name for i, f in meta.get("fmus", {}).items()}
    if fmus:
        lines.append(f"  FMUs: {_fmus_text(fmus)}")
    if meta.get("settings"):
        lines.append(f"  settings: {_settings_text(meta['settings'])}")
    if res.kpis is not None:
        lines.append(f"  KPIs: {res.kpis.text()}")
    else:
        lines.append("  KPIs: none (the run lacks the plant/actuator signals)")
    return lines


def result_text(res) -> str:
    return "\n".join(result_lines(res))


def _html_rows(rows: list[tuple[str, str]]) -> str:
    return "".join(f"<tr><th style=\"text-align:left\">{html.escape(k)}</th><td style=\"text-align:left\">"
                   f"{html.escape(v)}</td></tr>" for k, v in rows)


def html_card(title: str, rows: list[tuple[str, str]], kpis=None) -> str:
    """A title, a table of ``(field, text)`` rows and the KPIs' own table, as well-formed HTML."""
    body = f"<div><strong>{html.escape(title)}</strong><table>{_html_rows(rows)}</table>"
    if kpis is not None:
        body += kpis._repr_html_()
    return body + "</div>"


def scenario_html(sc) -> str:
    system = sc.system
    rows = [("road", str(road_of(system, sc.road) or "-")), ("stop time", f"{sc.stop_time:g} s"),
            ("law", str(law_of(system) or "-")),
            ("algorithm", f"{system.algorithm} at {_step_text(system.step)}"),
            ("FMUs", _fmus_text(fmu_names(system)))]
    if sc.settings:
        rows.append(("settings", _settings_text(sc.settings)))
    return html_card(f"Scenario {sc.name!r}", rows)


def result_html(res) -> str:
    head, *rest = result_lines(res)
    title, _, summary = head.partition(": ")
    rows = [("run", summary)]
    for line in rest:
        key, _, text = line.strip().partition(": ")
        if key != "KPIs" or res.kpis is None:
            rows.append((key, text))
    return html_card(title, rows, res.kpis)
