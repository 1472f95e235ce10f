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

from dataclasses import dataclass
from typing import Any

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

    ``min``/``max`` are the physical range (written to the model description and checked at
    initialisation for parameters); ``min_exclusive`` refuses the bound itself (a mass of 0).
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


#: The model step of every slave (the one declaration; a slave that lists it places it among its
#: parameters, else it comes last): the models are discretised for it, the communication step is a
#: whole multiple of it.
MODEL_STEP = Var("dt", "parameter", "model step: the FMU advances in steps of dt with its inputs held; the "
                 "communication step must be a whole multiple of it", "s", 1e-3, min=0.0, min_exclusive=True)


def parse_floats(text: str, name: str) -> list[float]:
    """Numbers from a String parameter (space or comma separated); errors name the parameter."""
    from plant_fmu.errors import InputError

    try:
        return [float(t) for t in str(text).replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{name}: {text!r} is not a list of numbers") from None
