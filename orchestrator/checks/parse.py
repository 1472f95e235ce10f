"""Read a ``*.scenario.json`` file into what it asks of the plugin (:mod:`orchestrator.checks.spec`).

:func:`parse_spec` checks the plugin's fields (``expect``, ``reference``, ``build``) and reports
every problem of a file at once; :func:`resolve_scenario` finds a scenario a file names (its
``better_than``, or a plugin item's). Running the scenarios is :mod:`orchestrator.checks.runner`'s.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from orchestrator.checks.spec import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    PLUGIN_FIELDS,
    SUFFIX,
    Bound,
    BuildSpec,
    Reference,
    ScenarioFileError,
    ScenarioSpec,
    kpi_units,
    scenario_name,
)
from plant_fmu.errors import InputError

BOUND_KEYS = ("min", "max", "better_than", "margin")
REFERENCE_KEYS = ("file", "signals", "rtol", "atol")
BUILD_KEYS = ("script", "project_files")


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def read_scenario_file(path: Path) -> dict[str, Any]:
    """The JSON object of a scenario file; errors name the file (and the line of a syntax error)."""
    from orchestrator.cosim.master import read_json

    try:
        data = read_json(path)
    except InputError as exc:
        raise ScenarioFileError(str(exc)) from None
    if not isinstance(data, dict):
        raise ScenarioFileError(f"{path}: a scenario is a JSON object, not a {type(data).__name__}")
    return data


def parse_spec(path: Path, data: dict[str, Any] | None = None,
               resolve_other: Callable[[str, Path], str | Path] | None = None) -> ScenarioSpec:
    """Split and check the plugin's fields of the scenario file ``path``.

    Parameters
    ----------
    path : Path
        The scenario file.
    data : dict, optional
        Its JSON object, if read already.
    resolve_other : callable, optional
        ``resolve_other(name, base_dir) -> str | Path`` resolves a ``better_than`` scenario and
        raises InputError if there is none (default :func:`resolve_scenario`).

    Returns
    -------
    ScenarioSpec

    Raises
    ------
    ScenarioFileError
        With every problem of the three fields, one line each naming the file and the field.
    """
    path = Path(path)
    if data is None:
        data = read_scenario_file(path)
    if resolve_other is None:
        resolve_other = resolve_scenario
    where = str(path)
    scenario = {k: v for k, v in data.items() if k not in PLUGIN_FIELDS}
    problems: list[str] = []

    def each(parse, *args, empty):
        try:
            return parse(*args, problems)
        except ScenarioFileError as exc:  # a block so malformed that nothing more can be read from it
            problems.append(str(exc))
            return empty

    bounds = each(_parse_expect, data["expect"], where, path.parent, resolve_other, empty=()) if "expect" in data \
        else ()
    reference = each(_parse_reference, data["reference"], where, path.parent, empty=None) if "reference" in data \
        else None
    builds = each(_parse_build, data["build"], where, path.parent, empty=()) if "build" in data else ()
    if problems:
        raise ScenarioFileError("\n".join(problems))
    return ScenarioSpec(path, scenario_name(path), scenario, bounds, reference, builds)


def _unknown(where: str, field_: str, key: str, known: tuple[str, ...] | list[str], what: str) -> ScenarioFileError:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return ScenarioFileError(f"{where}: {field_}: unknown {what} {key!r}{hint} (known: {', '.join(known)})")


def _parse_expect(block: Any, where: str, base: Path, resolve_other: Callable[[str, Path], str | Path],
                  problems: list[str]) -> tuple[Bound, ...]:
    """The bounds of ``expect``; each problem goes to ``problems`` and its KPI is skipped."""
    units = kpi_units()
    if not isinstance(block, dict) or not block:
        raise ScenarioFileError(f"{where}: expect: must be an object of KPI: {{\"min\"|\"max\"|\"better_than\": ...}}, "
                                f"got {json.dumps(block)}")
    bounds: list[Bound] = []

    def bad(message: str) -> None:
        problems.append(f"{where}: {message}")

    for kpi, spec in block.items():
        if kpi not in units:
            problems.append(str(_unknown(where, f"expect.{kpi}", kpi, list(units), "KPI")))
            continue
        field_ = f"expect.{kpi}"
        if not isinstance(spec, dict) or not spec:
            bad(f"{field_}: must be an object with min, max or better_than, got {json.dumps(spec)}")
            continue
        n_before = len(problems)
        for key in spec:
            if key not in BOUND_KEYS:
                problems.append(str(_unknown(where, f"{field_}.{key}", key, BOUND_KEYS, "key")))
        for key in ("min", "max"):
            if key in spec and not _number(spec[key]):
                bad(f"{field_}.{key}: {json.dumps(spec[key])} is not a finite number")
        if "min" in spec and "max" in spec and _number(spec["min"]) and _number(spec["max"]) \
                and spec["min"] > spec["max"]:
            bad(f"{field_}: min {spec['min']} > max {spec['max']}: no value holds both")
        if "margin" in spec and "better_than" not in spec:
            bad(f"{field_}.margin: a margin needs \"better_than\": \"<scenario>\"")
        ref = None
        if "better_than" in spec:
            other = spec["better_than"]
            margin = spec.get("margin", 0.0)
            if not isinstance(other, str) or not other.strip():
                bad(f"{field_}.better_than: {json.dumps(other)} is not a scenario name or file")
            else:
                try:
                    ref = resolve_other(other, base)
                except InputError as exc:
                    bad(f"{field_}.better_than: {exc}")
            if not _number(margin) or not 0.0 <= margin < 1.0:
                bad(f"{field_}.margin: {json.dumps(margin)} must be a number in [0, 1) (0.3 = at least 30 % better)")
        if len(problems) > n_before:
            continue
        for key in ("min", "max"):
            if key in spec:
                bounds.append(Bound(kpi, key, limit=float(spec[key])))
        if "better_than" in spec:
            bounds.append(Bound(kpi, "better_than", other=spec["better_than"], other_ref=ref,
                                margin=float(spec.get("margin", 0.0))))
    return tuple(bounds)


def _parse_reference(block: Any, where: str, base: Path, problems: list[str]) -> Reference | None:
    """The golden reference; each problem goes to ``problems`` (then None)."""
    if not isinstance(block, dict):
        raise ScenarioFileError(f"{where}: reference: must be an object with file and signals, got {json.dumps(block)}")
    n_before = len(problems)

    def bad(message: str) -> None:
        problems.append(f"{where}: {message}")

    for key in block:
        if key not in REFERENCE_KEYS:
            problems.append(str(_unknown(where, f"reference.{key}", key, REFERENCE_KEYS, "key")))
    file = block.get("file")
    if not isinstance(file, str) or not file.strip():
        bad(f"reference.file: {json.dumps(file)} is not a CSV file name")
    signals = block.get("signals")
    if not (isinstance(signals, list) and signals):
        bad(f"reference.signals: must be a non-empty list of \"instance.variable\", got {json.dumps(signals)}")
        signals = []
    for s in signals:
        inst, sep, var = str(s).partition(".") if isinstance(s, str) else ("", "", "")
        if not (sep and inst and var):
            bad(f"reference.signals: {json.dumps(s)} is not \"instance.variable\"")
    dupes = sorted({s for s in signals if isinstance(s, str) and signals.count(s) > 1})
    if dupes:
        bad(f"reference.signals: {dupes} listed twice")
    rtol = block.get("rtol", DEFAULT_RTOL)
    if not _number(rtol) or rtol < 0:
        bad(f"reference.rtol: {json.dumps(rtol)} must be a number >= 0")
    atol_spec = block.get("atol", DEFAULT_ATOL)
    atol: dict[str, float] = {}
    if isinstance(atol_spec, dict):
        extra = sorted(set(atol_spec) - {s for s in signals if isinstance(s, str)})
        if extra:
            bad(f"reference.atol: {extra} are not among the signals {signals}")
        for k, v in atol_spec.items():
            if not _number(v) or v < 0:
                bad(f"reference.atol.{k}: {json.dumps(v)} must be a number >= 0")
        atol = {s: float(atol_spec.get(s, DEFAULT_ATOL)) for s in signals if isinstance(s, str)
                if _number(atol_spec.get(s, DEFAULT_ATOL))}
    elif _number(atol_spec) and atol_spec >= 0:
        atol = {s: float(atol_spec) for s in signals if isinstance(s, str)}
    else:
        bad(f"reference.atol: {json.dumps(atol_spec)} must be a number >= 0 or an object of signal: number")
    if len(problems) > n_before:
        return None
    return Reference((base / file).resolve(), tuple(signals), float(rtol), atol)


def _parse_build(block: Any, where: str, base: Path, problems: list[str]) -> tuple[BuildSpec, ...]:
    """The slave scripts to build; each problem goes to ``problems`` and its item is skipped."""
    items = block if isinstance(block, list) else [block]
    if not items:
        raise ScenarioFileError(f"{where}: build: an empty list; give slave scripts, e.g. [\"my_slave.py\"]")
    out = []

    def bad(message: str) -> None:
        problems.append(f"{where}: {message}")

    for i, item in enumerate(items):
        field_ = f"build[{i}]" if isinstance(block, list) else "build"
        if isinstance(item, str):
            item = {"script": item}
        if not isinstance(item, dict):
            bad(f"{field_}: {json.dumps(item)} is not a script path or {{\"script\": ..., \"project_files\": [...]}}")
            continue
        n_before = len(problems)
        for key in item:
            if key not in BUILD_KEYS:
                problems.append(str(_unknown(where, f"{field_}.{key}", key, BUILD_KEYS, "key")))
        script = item.get("script")
        path = None
        if not isinstance(script, str) or not script.endswith(".py"):
            bad(f"{field_}.script: {json.dumps(script)} is not a Python slave script (*.py)")
        else:
            path = (base / script).resolve()
            if not path.is_file():
                bad(f"{field_}.script: {path} not found")
        files = item.get("project_files", [])
        resolved: tuple[Path, ...] = ()
        if not (isinstance(files, list) and all(isinstance(f, str) for f in files)):
            bad(f"{field_}.project_files: must be a list of paths")
        else:
            resolved = tuple((base / f).resolve() for f in files)
            for f in resolved:
                if not f.exists():
                    bad(f"{field_}.project_files: {f} not found")
        if len(problems) == n_before and path is not None:
            out.append(BuildSpec(path, resolved))
    return tuple(out)


def resolve_scenario(ref: str | Path, base_dir: Path) -> str | Path:
    """Where the scenario ``ref`` is: a file (relative to ``base_dir`` first) or a bundle scenario name.

    In order: ``base_dir / ref`` if that is a file; for a bare name also
    ``base_dir / "<ref>.scenario.json"``; then a scenario of the bundle (``ref`` or
    ``<ref>.json`` in its scenario folder). An absolute path is taken as it is.

    Raises
    ------
    InputError
        Naming where it looked and the bundle's scenarios.
    """
    from orchestrator.cosim.scenarios import SCENARIO_DIR, scenario_names

    path = Path(ref)
    if path.is_absolute():
        if not path.is_file():
            raise InputError(f"scenario file {path} not found")
        return path
    looked = [base_dir / path]
    if (base_dir / path).is_file():
        return (base_dir / path).resolve()
    if not path.suffix and len(path.parts) == 1:
        local = base_dir / f"{ref}{SUFFIX}"
        looked.append(local)
        if local.is_file():
            return local.resolve()
        if (SCENARIO_DIR / f"{ref}.json").is_file():
            return str(ref)
    elif len(path.parts) == 1 and (SCENARIO_DIR / path.name).is_file():
        return str(path.stem)
    raise InputError(f"scenario {str(ref)!r} not found: looked for {', '.join(str(p) for p in looked)} and among the "
                     f"bundle's scenarios ({', '.join(scenario_names())})")
