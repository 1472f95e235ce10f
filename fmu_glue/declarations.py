"""What a slave of the bundle declares, as plain data (no FMI library imported): its variables
(:class:`Var`), the model step every slave has (:data:`MODEL_STEP`), the units the bundle uses
with their SI base units (:data:`UNIT_DEFINITIONS`) and plausibility bounds (:data:`INPUT_LIMITS`),
the capability flags every FMU is built with (:data:`CAPABILITIES`), and the FMI 3 arrays made of a
slave's variables (:class:`Array`).

The model packages declare their parameters as FMU variables with these (the plant's in
:data:`plant_fmu.parameters.PLANT_PARAMETERS`), the glue (:mod:`.slave`) turns them into
pythonfmu variables and the model description, and the FMU documentation reads them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from xml.etree.ElementTree import Element

#: SI base-unit exponents of the units the bundle uses (FMI 2 BaseUnit attributes).
UNIT_DEFINITIONS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m3": {"m": 3},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "s/m": {"s": 1, "m": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/A": {"kg": 1, "m": 1, "s": -2, "A": -1},
    "A": {"A": 1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "1/s": {"s": -1},
    "A/V": {"kg": -1, "m": -2, "s": 3, "A": 2},
    "km/h": {"m": 1, "s": -1},  # factor 1/3.6
    "m2": {"m": 2},
    "m2/s2": {"m": 2, "s": -2},
    "m2/s4": {"m": 2, "s": -4},
    "1": {},
}
#: Units whose base unit carries a factor (the SI value is factor x value).
UNIT_FACTOR = {"km/h": 1 / 3.6}


#: Plausibility bound on the magnitude of an input or output, by unit: orders of magnitude beyond anything a
#: quarter-car rig produces (a 100 m road step, 10 000 g, 10 MN), so that only garbage (1e300, a
#: unit mix-up by 1e6) is refused. Inputs of other units: 1e9.
INPUT_LIMITS: dict[str, float] = {"m": 100.0, "m/s": 1e3, "m/s2": 1e5, "N": 1e7, "V": 1e5, "A": 1e5}
DEFAULT_INPUT_LIMIT = 1e9
#: Relative tolerance on a constant communication step.
STEP_RTOL = 1e-9
#: Capability flags of every FMU (pythonfmu's build options): full state get/set and serialisation,
#: constant step only (the glue refuses a step of another size).
CAPABILITIES = {
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
    "canHandleVariableCommunicationStepSize": False,
}


@dataclass(frozen=True)
class Var:
    """One FMI variable of a slave: ``kind`` is ``real``, ``integer``, ``boolean`` or ``string``.

    ``min``/``max`` are the physical range, a hard limit (written to the model description and
    checked at initialisation for parameters); ``min_exclusive`` refuses the bound itself (a mass of
    0). ``plausible`` is ``(low, high)``, a plausibility bound on a parameter within that range: orders
    of magnitude around anything a quarter-car rig has (a mass of 1 g to 100 t), so that only garbage
    (1e308, 1e-320, a unit mix-up by 1e6) is refused; checked at initialisation and by the settings
    check before a run, not written to the model description (a host may set what it likes there,
    the FMU says why it refuses it). None: no bound beyond ``min``/``max``.
    """

    name: str
    causality: str  # parameter, input, output
    description: str
    unit: str = ""
    start: Any = None
    kind: str = "real"
    variability: str | None = None  # default: fixed parameters, continuous reals, discrete others
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    plausible: tuple[float, float] | None = None

    def range_problem(self, value: float) -> str | None:
        """Why the number ``value`` is outside this variable's range or plausibility bound (a
        phrase: "must be > 0", "beyond the plausible 0.001 ... 1e+05"), or None."""
        if self.min is not None and (value < self.min or (self.min_exclusive and value == self.min)):
            return f"must be {'>' if self.min_exclusive else '>='} {self.min:g}"
        if self.max is not None and value > self.max:
            return f"must be <= {self.max:g}"
        if self.plausible is not None:
            low, high = self.plausible
            if not low <= value <= high:
                return f"beyond the plausible {low:g} ... {high:g}{f' {self.unit}' if self.unit else ''}"
        return None


@dataclass(frozen=True)
class Array:
    """An FMI 3 array variable made of variables of a slave (the FMI 2 model description keeps them as
    they are): the Real ``members``, in element order (a gain vector), or the numbers of the one String
    parameter ``numbers_of`` (a column of a table, space separated in FMI 2; the start value gives the
    length). The array takes the value reference of its first member (of ``numbers_of``); ``unit`` is
    its elements' unit ("" where they differ).
    """

    name: str
    description: str
    members: tuple[str, ...] = ()
    numbers_of: str = ""
    unit: str = ""


#: Plausibility bounds of parameters (:attr:`Var.plausible`), by kind, in the declared unit: generous around
#: Table I (SPEC.md) and the actuator (10)-(11), finite, so that a value a thousand times off still runs.
PLAUSIBLE_MASS = (1e-3, 1e5)  # kg: 94.38 and 23.92 in Table I
PLAUSIBLE_STIFFNESS = (0.0, 1e10)  # N/m: 8400 and 152186
PLAUSIBLE_DAMPING = (0.0, 1e7)  # N.s/m: 50 (tire), the skyhook's 2000-ish
PLAUSIBLE_FORCE = (0.0, 1e7)  # N: friction 115 and 20, the force limit 4000 (the 10 MN bound of the inputs)
PLAUSIBLE_FRICTION_SCALING = (0.0, 1e6)  # s/m: 125
PLAUSIBLE_G = (1e-2, 1e3)  # m/s2: 9.81 (a hundred times the Moon's to a hundred g)
PLAUSIBLE_RATE = (-1e6, 1e6)  # 1/s: the actuator's matrix entries (-320, 250), the scheduling gains (1, 1.5)
PLAUSIBLE_GAIN = (-1e6, 1e6)  # 1: the actuator's input and output gains (1.2131, 839.4076)
PLAUSIBLE_FORCE_PER_CURRENT = (1e-3, 1e5)  # N/A: 100
PLAUSIBLE_STEP = (1e-6, 1.0)  # s: the model step, 1 ms
PLAUSIBLE_FEEDBACK = (-1e9, 1e9)  # N/m or N.s/m: the LQR gains (1e4-ish)
PLAUSIBLE_LENGTH = (1e-6, 10.0)  # m: the deflection limit 0.05 m
PLAUSIBLE_PSD = (0.0, 10.0)  # m3: G_d(n0), ISO class H is 0.26


def plausible_around(unit: str) -> tuple[float, float]:
    """A symmetric bound for a signed quantity of ``unit`` (an initial state): the inputs' :data:`INPUT_LIMITS`."""
    limit = INPUT_LIMITS.get(unit, DEFAULT_INPUT_LIMIT)
    return (-limit, limit)


#: The model step of every slave (the one declaration; a slave that lists it places it among its
#: parameters, else it comes last): the models are discretised for it, the communication step is a
#: whole multiple of it.
MODEL_STEP = Var("dt", "parameter", "model step: the FMU advances in steps of dt with its inputs held; the "
                 "communication step must be a whole multiple of it", "s", 1e-3, min=0.0, min_exclusive=True,
                 plausible=PLAUSIBLE_STEP)


def parse_floats(text: str, name: str) -> list[float]:
    """Numbers from a String parameter (space or comma separated); errors name the parameter."""
    from plant_fmu.errors import InputError

    try:
        return [float(t) for t in str(text).replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{name}: {text!r} is not a list of numbers") from None


def complete_description(root: Element, variables: Sequence[Var], is_calculated: Callable[[Var], bool]) -> Element:
    """Write into pythonfmu's model description ``root`` what pythonfmu cannot: each variable's ``unit`` and
    ``min``/``max``, the ``UnitDefinitions``, and a ``ModelStructure`` whose outputs depend on no input (they
    change only when the FMU steps) and whose initial unknowns (``is_calculated``) depend on the parameters
    alone. Returns ``root``."""
    from xml.etree.ElementTree import Element, SubElement

    spec = {v.name: v for v in variables}
    used = []
    index = {}
    for i, sv in enumerate(root.iter("ScalarVariable"), start=1):
        var = spec[sv.get("name")]
        index[var.name] = i
        typed = sv.find(var.kind.capitalize()) if var.kind != "real" else sv.find("Real")
        if typed is None:
            continue
        if var.unit and var.kind == "real":
            typed.set("unit", var.unit)
            if var.unit not in used:
                used.append(var.unit)
        for bound in ("min", "max"):
            value = getattr(var, bound)
            if value is not None and var.kind in ("real", "integer"):
                typed.set(bound, repr(float(value)) if var.kind == "real" else str(int(value)))
    if used:
        defs = Element("UnitDefinitions")
        for unit in used:
            u = Element("Unit", {"name": unit})
            base = {k: str(e) for k, e in UNIT_DEFINITIONS[unit].items()}
            if unit in UNIT_FACTOR:
                base["factor"] = repr(UNIT_FACTOR[unit])
            u.append(Element("BaseUnit", base))
            defs.append(u)
        # FMI 2 order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
        pos = [i for i, child in enumerate(root) if child.tag == "CoSimulation"][0] + 1
        root.insert(pos, defs)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        node = SubElement(structure, "Outputs")
        for v in outputs:  # no direct feedthrough: outputs change only when the FMU steps
            SubElement(node, "Unknown", {"index": str(index[v.name]), "dependencies": ""})
    calculated = [v for v in outputs if is_calculated(v)]
    if calculated:
        node = SubElement(structure, "InitialUnknowns")
        # computed at initialisation from the parameters alone: no output at t = 0 depends on an input, so
        # the order in which a host initialises the FMUs (and passes values between them) changes nothing
        knowns = " ".join(str(index[v.name]) for v in variables if v.causality == "parameter")
        for v in calculated:
            SubElement(node, "Unknown", {"index": str(index[v.name]), "dependencies": knowns})
    return root
