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
    KPI name (the keys of :func:`~orchestrator.analysis.kpis.result_kpis`) -> bounds:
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

This module holds what a file asks, as objects (:class:`ScenarioSpec` and its parts);
:mod:`orchestrator.checks.parse` reads a file into them. The problems of a file are reported
together: one :class:`ScenarioFileError` with a line per problem, each naming the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

#: What names a scenario file for the plugin.
SUFFIX = ".scenario.json"
#: Fields of a scenario file that the plugin reads and removes before :func:`~orchestrator.cosim.scenarios.load_scenario`.
PLUGIN_FIELDS = ("expect", "reference", "build")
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
        The ordinary scenario fields, for :func:`~orchestrator.cosim.scenarios.load_scenario`.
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
