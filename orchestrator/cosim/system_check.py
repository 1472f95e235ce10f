"""Validation of a system against its FMUs: :func:`check_system` returns every problem at once.

It reads each instance's model description and checks the FMU files, the parameters set, every
connection (an output into an input, Real to Real, each input fed once, units that convert)
and every fixed input, and the stepping order; the caller decides what to do with the list
(the execution refuses to start, the SSP writer refuses to write, a pytest check reports it).
:func:`check` keeps what the checks found (the model descriptions, the coupling of every
connection) for the run that follows, so that nothing is read or computed twice.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .fmu_lookup import fmu_not_found, model_description
from .system import Connection, System
from .values import coupling


@dataclass
class SystemCheck:
    """What :func:`check` found: ``problems`` (empty: the system can run), the model description of
    each instance (``mds``), and the coupling of :func:`~orchestrator.cosim.values.coupling` --
    its ``warnings`` and the unit ``conversions`` per connection."""

    problems: list[str]
    mds: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    conversions: dict[Connection, tuple[float, float]] = field(default_factory=dict)


def check(system: System) -> SystemCheck:
    """Every problem of ``system`` against its FMUs, with the coupling computed once."""
    problems, mds = _problems(system)
    if problems:
        return SystemCheck(problems, mds)
    coupled, warnings, conversions = coupling(system, mds)
    order = _order_problems(system)
    return SystemCheck([*coupled, *order], mds, warnings, conversions)


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def check_system(system: System) -> tuple[list[str], dict]:
    """Every problem of a system (load-time checks), and the model descriptions read."""
    found = check(system)
    return found.problems, found.mds


def _order_problems(system: System) -> list[str]:
    if sorted(system.order) != sorted(system.instances):
        return [f"{system.source}: order {system.order} must list every instance exactly once "
                f"({', '.join(system.instances)})"]
    return []


def _problems(system: System) -> tuple[list[str], dict]:
    """The problems of the FMU files, parameters, connections and fixed inputs (not the coupling)."""
    problems: list[str] = []
    mds = {}
    src = system.source
    for name, inst in system.instances.items():
        if not inst.fmu.is_file():
            problems.append(fmu_not_found(inst.fmu, src, name))
            continue
        try:
            mds[name] = model_description(inst.fmu)
        except Exception as exc:  # fmpy raises several kinds on a broken file
            problems.append(f"{src}: instances.{name}: {inst.fmu} is not a readable FMU ({exc})")
            continue
        if mds[name].coSimulation is None:
            problems.append(f"{src}: instances.{name}: {inst.fmu.name} has no co-simulation interface")
        vars_ = {v.name: v for v in mds[name].modelVariables}
        for pname in inst.parameters:
            v = vars_.get(pname)
            if v is None:
                problems.append(f"{src}: instances.{name}.parameters: {inst.fmu.name} has no variable {pname!r}")
            elif v.causality != "parameter":
                problems.append(f"{src}: instances.{name}.parameters: {pname} is {_article(v.causality)} "
                                f"{v.causality}, not a parameter")
    if problems:
        return problems, mds

    def var(ref: tuple[str, str], where: str):
        inst, name = ref
        if inst not in mds:
            problems.append(f"{src}: {where}: no instance {inst!r} (instances: {', '.join(mds)})")
            return None
        v = next((x for x in mds[inst].modelVariables if x.name == name), None)
        if v is None:
            problems.append(f"{src}: {where}: {system.instances[inst].fmu.name} has no variable {name!r}")
        return v

    fed: dict[tuple[str, str], str] = {}
    for c in system.connections:
        s, t = var(c.source, f"connection {c}"), var(c.target, f"connection {c}")
        if s is None or t is None:
            continue
        if s.causality != "output":
            problems.append(f"{src}: connection {c}: source {'.'.join(c.source)} is a {s.causality}, not an output")
        if t.causality != "input":
            problems.append(f"{src}: connection {c}: target {'.'.join(c.target)} is a {t.causality}, not an input")
        if s.type != t.type or s.type != "Real":
            problems.append(f"{src}: connection {c}: types {s.type} -> {t.type} (only Real to Real is coupled)")
        if c.target in fed:
            problems.append(f"{src}: connection {c}: input {'.'.join(c.target)} is already fed by {fed[c.target]}")
        fed[c.target] = str(c)
    for ref in system.inputs:
        v = var(ref, f"inputs.{'.'.join(ref)}")
        if v is not None and v.causality != "input":
            problems.append(f"{src}: inputs.{'.'.join(ref)}: is a {v.causality}, not an input")
        if ref in fed:
            problems.append(f"{src}: inputs.{'.'.join(ref)}: is connected already ({fed[ref]})")
    if problems:
        problems.extend(_order_problems(system))
    return problems, mds
