"""Export a system for other masters: an OSP system structure file beside copies of the FMUs.

``suspension export SCENARIO --dest DIR`` writes ``DIR/OspSystemStructure.xml`` and the
FMUs it names, so that libcosim (``libcosimpy``: ``CosimExecution.from_osp_config_file``)
or any OSP-IS reader runs the scenario without this project. libcosim's fixed-step
algorithm transfers values after every slave has stepped (Jacobi). A connection that the master
converts (by units, or by the connection's own transformation) goes through an OSP
``LinearTransformation`` function with that factor and offset: libcosim converts no units.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from orchestrator.cosim.system import System
from orchestrator.cosim.system_check import check_system
from orchestrator.cosim.values import coupling
from plant_fmu.errors import InputError

OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def _value_element(parent: Element, fmi_type: str, value: Any) -> None:
    if fmi_type == "Real":
        SubElement(parent, "Real", {"value": repr(float(value))})
    elif fmi_type == "Integer":
        SubElement(parent, "Integer", {"value": str(int(value))})
    elif fmi_type == "Boolean":
        SubElement(parent, "Boolean", {"value": "true" if value else "false"})
    else:
        SubElement(parent, "String", {"value": str(value)})


def write_osp_structure(system: System, dest: Path) -> Path:
    """Write ``dest/OspSystemStructure.xml`` and copy the system's FMUs beside it."""
    problems, mds = check_system(system)
    if problems:
        raise InputError("\n".join(problems))
    for (inst, var), value in system.inputs.items():
        if not isinstance(value, (int, float, bool, str)):
            raise InputError(f"{system.source}: inputs.{inst}.{var}: a time function cannot be exported "
                             "(OSP system structures hold initial values only)")
    dest.mkdir(parents=True, exist_ok=True)
    root = Element("OspSystemStructure", {"xmlns": OSP_NS, "version": "0.1"})
    SubElement(root, "StartTime").text = "0.0"
    SubElement(root, "BaseStepSize").text = repr(system.step)
    SubElement(root, "Algorithm").text = "fixedStep"
    sims = SubElement(root, "Simulators")
    for name, inst in system.instances.items():
        shutil.copy2(inst.fmu, dest / inst.fmu.name)
        sim = SubElement(sims, "Simulator", {"name": name, "source": inst.fmu.name, "stepSize": repr(system.step)})
        types = {v.name: v.type for v in mds[name].modelVariables}
        values = dict(inst.parameters)
        values.update({var: v for (i, var), v in system.inputs.items() if i == name})
        if values:
            init = SubElement(sim, "InitialValues")
            for var, value in values.items():
                _value_element(SubElement(init, "InitialValue", {"variable": var}), types[var], value)
    conversions = coupling(system, mds)[2]
    if conversions:  # the schema's order: Simulators, Functions, Connections
        functions = SubElement(root, "Functions")
        for i, c in enumerate(system.connections):
            if c in conversions:
                a, b = conversions[c]
                SubElement(functions, "LinearTransformation", {"name": f"connection{i}", "factor": repr(a),
                                                               "offset": repr(b)})
    conns = SubElement(root, "Connections")
    for i, c in enumerate(system.connections):
        if c in conversions:  # output -> function "in", function "out" -> input
            for end, signal in ((c.source, "in"), (c.target, "out")):
                sc = SubElement(conns, "SignalConnection")
                SubElement(sc, "Variable", {"simulator": end[0], "name": end[1]})
                SubElement(sc, "Signal", {"function": f"connection{i}", "name": signal})
            continue
        vc = SubElement(conns, "VariableConnection")
        SubElement(vc, "Variable", {"simulator": c.source[0], "name": c.source[1]})
        SubElement(vc, "Variable", {"simulator": c.target[0], "name": c.target[1]})
    indent(root)
    path = dest / "OspSystemStructure.xml"
    path.write_bytes(b'<?xml version="1.0" encoding="utf-8"?>\n' + tostring(root, encoding="utf-8") + b"\n")
    return path
