"""Validation of a system against its FMUs: :func:`check_system` returns every problem at once.

It reads each instance's model description and checks the FMU files, the parameters set, every
connection (an output into an input, Real to Real, each input fed once, units that convert)
and every fixed input, and the stepping order; the caller decides what to do with the list
(the execution refuses to start, the SSP writer refuses to write, a pytest check reports it).
:func:`check` keeps what the checks found (the model descriptions, the coupling of every
connection) for the run that follows, so that nothing is read or computed twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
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
    return SystemCheck([*coupled, *order, *_step_problems(system, mds)], mds, warnings, conversions)


#: Relative tolerance of a system step that is a whole multiple of an FMU's model step (the FMUs' own, STEP_RTOL).
STEP_RTOL = 1e-9
#: Most model steps of an FMU in one system step (the FMUs' own bound, fmu_glue.slave.MAX_MODEL_STEPS).
MAX_MODEL_STEPS = 100_000


def model_step(md, parameters: dict[str, Any]) -> tuple[float, str] | None:
    """The model step (s) an FMU takes inside every communication step, and where it is said: the
    parameter ``dt`` of the bundle's FMUs (as the system sets it, else its start value), the
    ``fixedInternalStepSize`` of an FMI 3 FMU; None where the FMU declares none."""
    from .values import bundle_declarations

    ident = md.coSimulation.modelIdentifier if md.coSimulation is not None else ""
    if "dt" in bundle_declarations(ident):
        if "dt" in parameters:
            value, where = parameters["dt"], "its parameter dt as set"
        else:
            value = next((v.start for v in md.modelVariables if v.name == "dt"), None)
            where = "its parameter dt (the FMU's start value)"
        try:
            dt = float(value)
        except (TypeError, ValueError):
            return None  # refused by the settings' or the FMU's own check, naming it
        return (dt, where) if math.isfinite(dt) and dt > 0 else None
    fixed = getattr(md.coSimulation, "fixedInternalStepSize", None) if md.coSimulation is not None else None
    if fixed:
        return float(fixed), "its fixedInternalStepSize"
    return None


def _step_problems(system: System, mds: dict[str, Any]) -> list[str]:
    """The instances whose model step the system's step is not a whole multiple of (the FMU would refuse
    the first step), known from the model descriptions before anything runs."""
    problems = []
    h = system.step
    for name, inst in system.instances.items():
        found = model_step(mds[name], inst.parameters)
        if found is None:
            continue
        dt, where = found
        ratio = h / dt
        k = round(ratio) if math.isfinite(ratio) else 0
        if k < 1 or not abs(k * dt - h) <= STEP_RTOL * h:
            problems.append(f"{system.source}: step {h!r} s is not a whole multiple of the model step of {name} "
                            f"({inst.fmu.name}: {where}, dt = {dt!r} s); use a step of k * {dt:g} s ({dt:g}, "
                            f"{2 * dt:g}, {3 * dt:g}, ... s) or set {name}.dt")
        elif k > MAX_MODEL_STEPS:
            problems.append(f"{system.source}: step {h!r} s is {k} model steps of {name} (dt = {dt!r} s); an FMU "
                            f"takes at most {MAX_MODEL_STEPS} in one step: use a larger {name}.dt or a smaller step")
    return problems


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def check_system(system: System) -> tuple[list[str], dict]:
    """Every problem of a system (load-time checks), and the model descriptions read."""
    found = check(system)
    return found.problems, found.mds


def binary_problem(fmu: Path, md) -> str | None:
    """Why the FMU file ``fmu`` cannot be loaded on this machine: it has no binary of its model
    identifier for this platform (``binaries/linux64/<id>.so``; FMI 3 ``binaries/x86_64-linux/``),
    or its archive cannot be listed; None where it has one. Read from the archive's listing alone."""
    import zipfile

    from fmpy import platform, platform_tuple, sharedLibraryExtension

    fmi3 = str(md.fmiVersion).startswith("3")
    folder = platform_tuple if fmi3 else platform
    member = f"binaries/{folder}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    try:
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        return f"{fmu}: broken zip archive ({exc})"
    if member in names:
        return None
    have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                   and n.split("/")[1]})
    return (f"{fmu} has no binary for this machine ({member} is not in it; binaries for: "
            f"{', '.join(have) if have else 'none'}): build or export the FMU for {folder}")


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
            continue
        binary = binary_problem(inst.fmu, mds[name])
        if binary:
            problems.append(f"{src}: instances.{name}: {binary}")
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
