"""The FMI 3.0 ``modelDescription.xml`` of a slave class, from its declarations (:func:`fmu_glue.fmi3.layout`):
what :mod:`orchestrator.fmubuild.fmi3` writes into an FMI 3 FMU and what :mod:`.documentation` lists on its
page (a module of its own so that neither imports the other).
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement, indent, tostring

from fmu_glue.declarations import CAPABILITIES, MODEL_STEP, UNIT_DEFINITIONS, UNIT_FACTOR
from fmu_glue.fmi3 import layout

#: The model description's ``generationTool``.
GENERATOR = "adaptive-suspension (orchestrator.fmubuild.fmi3)"


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _start(var) -> str:
    if var.size:
        return " ".join(repr(float(x)) for x in var.start)
    if var.type == "Float64":
        return repr(float(var.start))
    if var.type == "Int32":
        return str(int(var.start))
    if var.type == "Boolean":
        return "true" if var.start else "false"
    return str(var.start)


def model_description(cls, token: str, date: str) -> bytes:
    """The FMI 3.0 ``modelDescription.xml`` of slave class ``cls`` (its declarations), with ``token``
    as instantiationToken and ``date`` as generationDateAndTime."""
    from plant_fmu import __version__

    model = cls.__name__
    variables = layout(cls)
    dt = float(MODEL_STEP.start if all(v.name != "dt" for v in cls.variables)
               else next(v.start for v in cls.variables if v.name == "dt"))
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": model, "instantiationToken": token,
        "description": getattr(cls, "description", "") or "", "author": getattr(cls, "author", "") or "",
        "version": getattr(cls, "version", __version__), "license": getattr(cls, "license", "") or "",
        "generationTool": GENERATOR, "generationDateAndTime": date, "variableNamingConvention": "structured"})
    SubElement(root, "CoSimulation", {
        "modelIdentifier": model, "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": _text(CAPABILITIES["canGetAndSetFMUstate"]),
        "canSerializeFMUState": _text(CAPABILITIES["canSerializeFMUstate"]),
        "providesDirectionalDerivatives": "false", "providesAdjointDerivatives": "false",
        "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": _text(CAPABILITIES["canHandleVariableCommunicationStepSize"]),
        "fixedInternalStepSize": repr(dt), "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    used = list(dict.fromkeys(v.unit for v in variables if v.unit and v.type == "Float64"))
    if used:
        defs = SubElement(root, "UnitDefinitions")
        for unit in used:
            base = {k: str(e) for k, e in UNIT_DEFINITIONS[unit].items()}
            if unit in UNIT_FACTOR:
                base["factor"] = repr(UNIT_FACTOR[unit])
            SubElement(SubElement(defs, "Unit", {"name": unit}), "BaseUnit", base)
    cats = SubElement(root, "LogCategories")
    for name, what in (("logStatusWarning", "warnings"), ("logStatusDiscard", "refused steps"),
                       ("logStatusError", "errors"), ("logStatusFatal", "fatal errors"),
                       ("logAll", "every message")):
        SubElement(cats, "Category", {"name": name, "description": f"Log {what}."})
    SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": repr(dt)})
    mv = SubElement(root, "ModelVariables")
    for v in variables:
        attrs = {"name": v.name, "valueReference": str(v.vr)}
        if v.description:
            attrs["description"] = v.description
        attrs["causality"] = v.causality
        attrs["variability"] = v.variability
        if v.initial:
            attrs["initial"] = v.initial
        if v.type == "Float64" and v.unit:
            attrs["unit"] = v.unit
        for bound in ("min", "max"):
            value = getattr(v, bound)
            if value is not None and v.type in ("Float64", "Int32"):
                attrs[bound] = repr(float(value)) if v.type == "Float64" else str(int(value))
        has_start = v.causality in ("parameter", "input") or v.initial == "exact"
        if has_start and v.type != "String":
            attrs["start"] = _start(v)
        node = SubElement(mv, v.type, attrs)
        if has_start and v.type == "String":
            SubElement(node, "Start", {"value": _start(v)})
        if v.size:
            SubElement(node, "Dimension", {"start": str(v.size)})
    ms = SubElement(root, "ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    for v in outputs:  # no direct feedthrough: outputs change only when the FMU steps
        SubElement(ms, "Output", {"valueReference": str(v.vr), "dependencies": ""})
    knowns = " ".join(str(v.vr) for v in variables if v.causality == "parameter")
    for v in outputs:  # the initial outputs come from the parameters alone (as in FMI 2)
        if v.initial == "calculated":
            SubElement(ms, "InitialUnknown", {"valueReference": str(v.vr), "dependencies": knowns})
    indent(root, "\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"
