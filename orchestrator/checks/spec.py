"""What a ``*.scenario.json`` file asks of the plugin: bounds, a golden reference, FMUs to build.

A scenario file for the plugin is an ordinary scenario file
(:mod:`orchestrator.cosim.scenarios`) with up to three more fields: ``expect`` (KPI bounds:
``min``, ``max``, ``better_than`` another scenario by a ``margin``; better is smaller in
magnitude for every KPI; each bound one test), ``reference`` (a golden CSV compared tick by tick
within ``atol + rtol * |ref|``; one test) and ``build`` (pythonfmu slave scripts built before the
run, each replacing the instances whose FMU has its file name). docs/pytest-plugin.md says what
each field takes, with examples.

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
#: Fields of a scenario file that the plugin reads and removes before loading the scenario.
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
