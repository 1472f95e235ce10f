"""``LinearTransformation.fmu``: a connection that converts its value, ``v_target = a * v_source + b``,
as an FMU of its own for a container (:mod:`.container`), whose links only copy values.

Our master applies such a connection itself (a placed controller's force into the actuator's
voltage by the actuator's DC gain, a unit conversion). A container has no transformation on a
link, so the export puts this FMU between the connection's two ends: ``u`` from the source,
``y = k * u + b`` to the target, ``y`` following ``u`` at once (direct feedthrough). Stepped in
the Gauss-Seidel order right before the target, the target gets exactly what our master gives
it: ``a * v + b`` of the source's newest value, the same double (C, no fused multiply-add; ``k``
and ``b`` compiled in as exact hexadecimal literals and declared as exact start values). Each
connection gets its own file (its units, its ``k`` and ``b``); the C source is
``linear_transformation.c``, compiled at export time (:mod:`.container_native`), linux64 only.

In Jacobi the container steps every FMU with the values of ``t_n``: a separate FMU between two
others would delay the value by a step, so a converting connection is refused there
(:func:`~.container.container_problems`).
"""

from __future__ import annotations

import hashlib
import html
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from .container_description import unit_element
from .container_native import compiled_fmu_library

SOURCE = Path(__file__).resolve().parent / "linear_transformation.c"
MODEL = "LinearTransformation"
#: Value references of the C source.
VR = {"k": 0, "b": 1, "u": 2, "y": 3}
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def _unit_element(md, unit: str) -> ET.Element | None:
    """``<Unit>`` of ``unit`` as ``md`` (fmpy's model description) defines it, or None."""
    found = next((u for u in getattr(md, "unitDefinitions", None) or [] if u.name == unit), None)
    return None if found is None else unit_element(found)


def model_description(guid: str, k: float, b: float, ends: tuple[tuple[Any, Any], tuple[Any, Any]],
                      what: str) -> bytes:
    """The FMI 2.0 model description: ``u`` in the unit of the source ``ends[0]`` ((md, variable) as fmpy reads
    them), ``y`` in the target's, their UnitDefinitions copied, ``k`` and ``b`` with their exact start values."""
    (smd, sv), (tmd, tv) = ends
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL, "guid": guid, "generationTool": "adaptive-suspension",
        "description": f"y = k * u + b: {what}", "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL, "canHandleVariableCommunicationStepSize": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false", "providesDirectionalDerivative": "false"})
    units = ET.SubElement(root, "UnitDefinitions")
    seen = set()
    for md, v in ends:
        if v.unit and v.unit not in seen:
            e = _unit_element(md, v.unit)
            if e is not None:
                units.append(e)
                seen.add(v.unit)
    if not len(units):
        root.remove(units)
    ET.SubElement(ET.SubElement(root, "LogCategories"), "Category", {"name": "logStatusError"})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0"})
    mv = ET.SubElement(root, "ModelVariables")

    def var(name: str, causality: str, variability: str, description: str, start: float | None,
            unit: str | None, initial: str | None = None) -> None:
        attrs = {"name": name, "valueReference": str(VR[name]), "causality": causality, "variability": variability,
                 "description": description}
        if initial:
            attrs["initial"] = initial
        sv_ = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {} if start is None else {"start": repr(float(start))}
        if unit:
            real["unit"] = unit
        ET.SubElement(sv_, "Real", real)

    var("k", "parameter", "fixed", "factor: y = k * u + b", k, None, "exact")
    var("b", "parameter", "fixed", "offset: y = k * u + b", b, tv.unit or None, "exact")
    var("u", "input", "continuous", f"the value of {sv.name} ({what})", 0.0, sv.unit or None)
    var("y", "output", "continuous", f"k * u + b, into {tv.name}", None, tv.unit or None, "calculated")
    ms = ET.SubElement(root, "ModelStructure")
    ET.SubElement(ET.SubElement(ms, "Outputs"), "Unknown", {"index": "4", "dependencies": "3",
                                                            "dependenciesKind": "fixed"})
    ET.SubElement(ET.SubElement(ms, "InitialUnknowns"), "Unknown", {"index": "4", "dependencies": "1 2 3"})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def page(k: float, b: float, ends, what: str) -> str:
    """``documentation/index.html`` of one transformation FMU."""
    (_, sv), (_, tv) = ends
    esc = html.escape
    rows = "".join(f"<tr><td><code>{n}</code></td><td>{c}</td><td>{esc(u or '')}</td><td>{s}</td><td>{esc(d)}</td></tr>"
                   for n, c, u, s, d in (("k", "parameter", "", repr(k), "factor"),
                                          ("b", "parameter", tv.unit, repr(b), "offset"),
                                          ("u", "input", sv.unit, "0.0", f"from {sv.name}"),
                                          ("y", "output", tv.unit, "", f"k * u + b, into {tv.name}")))
    return ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>LinearTransformation</title></head>'
            f"<body>\n<h1>LinearTransformation</h1>\n<p>{esc(what)}: <code>y = k * u + b</code>, the output following "
            "the input at once (direct feedthrough), computed in C as our master computes a converting connection "
            "(no fused multiply-add), so that the value equals the master's bit for bit. Any communication step. "
            "Written by the adaptive-suspension bundle's container export (linux64 only).</p>\n"
            f"<table><tr><th>name</th><th>causality</th><th>unit</th><th>start</th><th>description</th></tr>{rows}"
            "</table>\n</body></html>\n")


def write_linear_transformation(dest: Path, k: float, b: float, ends, what: str) -> Path:
    """``dest`` (a ``.fmu``): the transformation ``y = k * u + b`` between ``ends`` ((md, variable) of the source
    output and of the target input, as fmpy reads them); ``what`` says which connection, for its description."""
    digest = hashlib.sha256(SOURCE.read_bytes() + repr((k, b, what)).encode()).hexdigest()
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"adaptive-suspension:{MODEL}:{digest}")) + "}"
    library = compiled_fmu_library(MODEL, SOURCE, (f'LT_GUID="{guid}"', f"LT_K={float(k).hex()}",
                                                   f"LT_B={float(b).hex()}"))
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in (("modelDescription.xml", model_description(guid, k, b, ends, what)),
                           (f"binaries/linux64/{MODEL}.so", library),
                           ("documentation/index.html", page(k, b, ends, what).encode("utf-8"))):
            info = zipfile.ZipInfo(name, ZIP_TIME)
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            z.writestr(info, data, zipfile.ZIP_DEFLATED)
    return dest
