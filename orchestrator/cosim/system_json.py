"""The loader of systems written as JSON (``orchestrator/data/systems/*.json``, a user's own).

The form: ``{"name", "instances": {name: {"fmu", "parameters"}}, "connections": [["i.out",
"j.in"] or with a third element {"factor": a, "offset": b}], "inputs": {"i.in": value or time
function}, "algorithm", "order", "step"}``. :func:`system_from_dict` reports every problem of
the file at once; relative FMU names are looked for beside the file, then in
:func:`~orchestrator.cosim.fmu_lookup.fmu_dirs`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from orchestrator.datafiles import read_json
from plant_fmu.errors import InputError

from . import fmu_lookup
from .system import Connection, InstanceSpec, System, split_ref


def _transform(spec: Mapping[str, Any], where: str) -> tuple[float, float]:
    """``(factor, offset)`` of a connection's ``{"factor": a, "offset": b}`` (offset 0 by default)."""
    unknown = sorted(set(spec) - {"factor", "offset"})
    if unknown:
        raise InputError(f"{where}: unknown key(s) {unknown} of the transformation (known: factor, offset)")
    if "factor" not in spec:
        raise InputError(f"{where}: the transformation needs a 'factor' (v_in = factor * v_out + offset)")
    values = []
    for key in ("factor", "offset"):
        v = spec.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: transformation {key} {v!r} is not a finite number")
        values.append(float(v))
    return values[0], values[1]


def system_from_dict(data: Mapping[str, Any], source: str = "<system>", base: Path | None = None) -> System:
    """Build a :class:`System` from its JSON form; every problem is reported at once."""
    if not isinstance(data, Mapping):
        raise InputError(f"{source}: a system is a JSON object, not a {type(data).__name__}")
    problems: list[str] = []

    def need(key, kind):
        if key not in data:
            problems.append(f"{source}: missing field '{key}'")
            return kind()
        if not isinstance(data[key], kind):
            problems.append(f"{source}: field '{key}' must be a {kind.__name__}")
            return kind()
        return data[key]

    base = base or (fmu_lookup.FMU_DIR if fmu_lookup.fmi_version() == 2 else fmu_lookup.bundled_fmu_dir())
    instances = {}
    for name, spec in need("instances", dict).items():
        if not isinstance(spec, dict) or "fmu" not in spec:
            problems.append(f"{source}: instances.{name}: needs a field 'fmu'")
            continue
        if not isinstance(spec["fmu"], str) or not spec["fmu"]:
            problems.append(f"{source}: instances.{name}.fmu: {spec['fmu']!r} is not a file name")
            continue
        if not isinstance(spec.get("parameters", {}), dict):
            problems.append(f"{source}: instances.{name}.parameters: must be an object of name: value")
            continue
        if "." in name or not name:
            problems.append(f"{source}: instances: {name!r} is not a valid instance name (no dots)")
        fmu = Path(spec["fmu"])
        if not fmu.is_absolute():
            found = [d / fmu for d in (base, *fmu_lookup.fmu_dirs()) if (d / fmu).exists()]
            fmu = found[0] if found else base / fmu
        instances[name] = InstanceSpec(name, fmu, dict(spec.get("parameters", {})))
    connections = []
    for i, item in enumerate(need("connections", list)):
        where = f"{source}: connections[{i}]"
        try:
            if not (isinstance(item, list) and len(item) in (2, 3) and all(isinstance(x, str) for x in item[:2])
                    and (len(item) == 2 or isinstance(item[2], dict))):
                raise InputError(f"{where}: expected [\"instance.output\", \"instance.input\"] or with a third "
                                 f"element {{\"factor\": a, \"offset\": b}}, got {item!r}")
            transform = _transform(item[2], where) if len(item) == 3 else None
            connections.append(Connection(split_ref(item[0], where), split_ref(item[1], where), transform))
        except InputError as exc:
            problems.append(str(exc))
    inputs = {}
    if not isinstance(data.get("inputs", {}), dict):
        problems.append(f"{source}: field 'inputs' must be an object of instance.input: value")
        data = {**data, "inputs": {}}
    for ref, value in data.get("inputs", {}).items():
        try:
            inputs[split_ref(ref, f"{source}: inputs")] = value
        except InputError as exc:
            problems.append(str(exc))
    algorithm = data.get("algorithm", "gauss-seidel")
    if algorithm not in ("gauss-seidel", "jacobi"):
        problems.append(f"{source}: algorithm {algorithm!r} is not gauss-seidel or jacobi")
    order = data.get("order", list(instances))
    if not (isinstance(order, list) and all(isinstance(o, str) for o in order)):
        problems.append(f"{source}: field 'order' must be a list of instance names")
        order = list(instances)
    step = data.get("step", 1e-3)
    if isinstance(step, bool) or not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        problems.append(f"{source}: step {step!r} must be a positive number of seconds")
    if problems:
        raise InputError("\n".join(problems))
    system = System(str(data.get("name", Path(source).stem)), instances, connections, inputs, algorithm, order,
                    float(step), source)
    return system


def load_json_system(path: str | Path) -> System:
    """A system from its JSON file (relative FMU names looked for beside it first)."""
    path = Path(path)
    return system_from_dict(read_json(path), str(path), path.parent)
