"""What a ``*.scenario.json`` file asks of the plugin: bounds, a golden reference, FMUs to build.

A scenario file for the plugin is an ordinary scenario file (``system``, ``road``,
``stop_time``, ``algorithm``, ``parameters``, ``inputs``, ``description``, ``controller``; see
:mod:`orchestrator.cosim.scenarios`) with up to three more fields::

    {"system": "controlled_rig_ideal.json", "road": "bump",
     "expect": {"F_dyn_rms": {"max": 386.8},
                "x_cw_max_abs": {"max": 0.05},
                "xdd_c_comf_rms": {"better_than": "passive-bump", "margin": 0.3}},
     "reference": {"file": "bump_ref.csv", "signals": ["plant.x_cw", "plant.F_dyn"],
                   "rtol": 1e-6, "atol": 1e-9},
     "build": ["my_controller_slave.py"]}

``expect``
    KPI name (the keys of :func:`~orchestrator.cosim.scenarios.result_kpis`) -> bounds:
    ``"min": a`` holds when ``value >= a``, ``"max": b`` when ``value <= b``;
    ``"better_than": "other"`` with ``"margin": m`` (0 <= m < 1, default 0) holds when
    ``|value| <= (1 - m) * |value of other|``. *Better is smaller, in magnitude*, for every
    KPI: for the non-negative ones (rms, std, peaks) that is plainly the smaller value; for
    ``F_dyn_min`` and ``x_cw_min``, which are negative, it is the one nearer zero (less
    wheel-load drop, less compression). ``margin`` 0.3 means at least 30 % better. ``other``
    is a scenario file relative to this one, a ``<other>.scenario.json`` beside it, or a
    scenario of the bundle (``suspension scenarios``), and must run as long as this one
    (KPIs over different spans do not compare). Each bound is one test.
``reference``
    A golden result: the run's ``signals`` are compared tick by tick with the committed CSV
    ``file`` (relative to the scenario file): ``|run - ref| <= atol + rtol * |ref|``
    (``rtol`` default 1e-6, ``atol`` default 1e-9, a number or signal -> number). One test.
``build``
    pythonfmu slave scripts (relative to the scenario file) to build before the run, each a
    path or ``{"script": path, "project_files": [paths]}``. The FMU built from a script is
    named after its slave class (``class Skyhook(Fmi2Slave)`` gives ``Skyhook.fmu``) and
    replaces, in this run, every instance of the system whose FMU has that file name. A
    ``"controller": {"fmu": "Skyhook.fmu", "map": "skyhook.map.json"}`` may name the FMU a script
    builds: it is built when the file is collected, and its map checked then.

``"controller": {"fmu": ..., "map": ...}`` (an ordinary scenario field,
:mod:`orchestrator.cosim.controller_map`) puts a controller FMU of your own in the place of the
system's controller; with a bundled rig (``controlled_rig_estimated.json``) and
``"better_than": "est-bump"`` a bound checks it against the paper's adaptive controller, which
the bundled scenarios run.

The problems of a file are reported together: one :class:`ScenarioFileError` with a line per
problem, each naming the file and the field.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

#: What names a scenario file for the plugin.
SUFFIX = ".scenario.json"
#: Fields of a scenario file that the plugin reads and removes before :func:`load_scenario`.
PLUGIN_FIELDS = ("expect", "reference", "build")
BOUND_KEYS = ("min", "max", "better_than", "margin")
REFERENCE_KEYS = ("file", "signals", "rtol", "atol")
BUILD_KEYS = ("script", "project_files")
DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-9


class ScenarioFileError(InputError):
    """A malformed scenario file; the message names the file and the field."""


def kpi_units() -> dict[str, str]:
    """KPI name -> unit, for every KPI a bound may name (those of ``compute_kpis``)."""
    from orchestrator.analysis.kpis import KPIS

    return {k.name: k.unit for k in KPIS}


def scenario_name(path: str | Path) -> str:
    """The name of a scenario file: ``bump.scenario.json`` and ``bump.json`` are ``bump``."""
    name = Path(path).name
    return name[: -len(SUFFIX)] if name.endswith(SUFFIX) else Path(name).stem


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


@dataclass(frozen=True)
class Bound:
    """One bound of an ``expect`` block: one test item.

    Attributes
    ----------
    kpi : str
        The KPI it bounds.
    kind : str
        ``"min"``, ``"max"`` or ``"better_than"``.
    limit : float or None
        The bound of ``min`` and ``max``.
    other : str or None
        ``better_than``: the other scenario as written in the file.
    other_ref : str or Path or None
        ``better_than``: the other scenario resolved (a file, or a bundle scenario name).
    margin : float
        ``better_than``: how much better, as a fraction (0.3 = at least 30 %).
    """

    kpi: str
    kind: str
    limit: float | None = None
    other: str | None = None
    other_ref: str | Path | None = None
    margin: float = 0.0

    @property
    def name(self) -> str:
        """The test item's name: ``F_dyn_rms[max]``."""
        return f"{self.kpi}[{self.kind}]"

    def describe(self, unit: str = "") -> str:
        """The bound in words, e.g. ``F_dyn_rms <= 386.8 N``."""
        u = f" {unit}" if unit else ""
        if self.kind == "max":
            return f"{self.kpi} <= {_fmt(self.limit)}{u}"
        if self.kind == "min":
            return f"{self.kpi} >= {_fmt(self.limit)}{u}"
        return f"{self.kpi} at least {self.margin:.0%} better (smaller in magnitude) than in {self.other}"

    def check(self, scenario: str, value: float, unit: str = "", other_value: float | None = None) -> str | None:
        """None if ``value`` holds the bound, else the failure message naming everything.

        Parameters
        ----------
        scenario : str
            The scenario's name, first in the message.
        value : float
            The KPI of the run.
        unit : str
            The KPI's unit, for the message.
        other_value : float, optional
            ``better_than``: the KPI of the other scenario's run.
        """
        u = f" {unit}" if unit else ""
        v = float(value)
        if self.kind in ("min", "max"):
            lim = float(self.limit)
            if self.kind == "max" and not v <= lim:
                return f"{scenario}: {self.kpi} = {_fmt(v)}{u} > max {_fmt(lim)}{u}" + _nan_note(v)
            if self.kind == "min" and not v >= lim:
                return f"{scenario}: {self.kpi} = {_fmt(v)}{u} < min {_fmt(lim)}{u}" + _nan_note(v)
            return None
        o = float(other_value)
        allowed = (1.0 - self.margin) * abs(o)
        if abs(v) <= allowed:
            return None
        gain = (1.0 - abs(v) / abs(o)) if o != 0 else float("nan")
        return (f"{scenario}: {self.kpi} = {_fmt(v)}{u} is not better than {self.other}'s {_fmt(o)}{u} by the margin "
                f"{self.margin:g}: better means smaller in magnitude, |{self.kpi}| <= (1 - {self.margin:g}) x "
                f"|{_fmt(o)}| = {_fmt(allowed)}{u}; the gain is {gain:.1%}, at least {self.margin:.1%} needed"
                + _nan_note(v))


def _nan_note(v: float) -> str:
    return "" if math.isfinite(v) else " (not a finite number: did the run diverge?)"


@dataclass(frozen=True)
class Reference:
    """A golden reference: ``signals`` of the run against the CSV ``file``.

    Attributes
    ----------
    file : Path
        The committed CSV (``time`` and one column per signal), resolved.
    signals : tuple of str
        ``instance.variable`` columns compared.
    rtol : float
        Relative tolerance.
    atol : dict
        Absolute tolerance per signal.
    """

    file: Path
    signals: tuple[str, ...]
    rtol: float = DEFAULT_RTOL
    atol: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class BuildSpec:
    """A pythonfmu slave script to build before the run.

    Attributes
    ----------
    script : Path
        The slave script, resolved.
    project_files : tuple of Path
        Further files or folders the FMU carries (pythonfmu's ``project_files``).
    """

    script: Path
    project_files: tuple[Path, ...] = ()


@dataclass(frozen=True)
class ScenarioSpec:
    """A scenario file split into the ordinary scenario and the plugin's fields.

    Attributes
    ----------
    path : Path
        The scenario file.
    name : str
        Its scenario name (:func:`scenario_name`).
    scenario : dict
        The ordinary scenario fields, for :func:`load_scenario`.
    bounds : tuple of Bound
        From ``expect``.
    reference : Reference or None
        From ``reference``.
    builds : tuple of BuildSpec
        From ``build``.
    """

    path: Path
    name: str
    scenario: dict[str, Any]
    bounds: tuple[Bound, ...] = ()
    reference: Reference | None = None
    builds: tuple[BuildSpec, ...] = ()

    @property
    def has_checks(self) -> bool:
        """Whether the file asks for any test (bounds or a reference)."""
        return bool(self.bounds) or self.reference is not None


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
        raises InputError if there is none (default :func:`orchestrator.checks.runner.resolve_scenario`).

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
        from orchestrator.checks.runner import resolve_scenario as resolve_other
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
