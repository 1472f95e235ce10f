"""FMI glue written once for every slave of the bundle (pythonfmu 0.7).

A slave declares its variables as data (:class:`Var`: name, causality, unit, description,
start). This base class then

* registers them with pythonfmu with explicit variability and initial, so that
  ``fmpy validate`` is content, and writes ``unit`` attributes and ``UnitDefinitions``
  into the model description pythonfmu generates (it cannot write them itself);
* fixes the communication step at the first ``doStep`` and refuses another one;
* refuses NaN or infinite inputs with a message naming the variable (``doStep`` returns
  Discard; an escaping exception would be fmi2Fatal and break the instance);
* turns invalid parameters, found at the end of initialisation, into an error message and
  Discard at the first step, never an exception;
* saves and restores the *whole* internal state (``_state_names``) for get/set FMU state.

Slaves stay thin: they build the model's parameter object from their parameters and call
the model functions in ``do_step``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar
from xml.etree.ElementTree import Element

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu import String as FmiString
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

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
_UNIT_FACTOR = {"km/h": 1 / 3.6}


@dataclass(frozen=True)
class Var:
    """One FMI variable of a slave: ``kind`` is ``real``, ``integer``, ``boolean`` or ``string``."""

    name: str
    causality: str  # parameter, input, output
    description: str
    unit: str = ""
    start: Any = None
    kind: str = "real"
    variability: str | None = None  # default: fixed parameters, continuous reals, discrete others


_KINDS = {"real": Real, "integer": Integer, "boolean": Boolean, "string": FmiString}


class RigSlave(Fmi2Slave):
    """Base of the bundle's slaves: declarative variables, units, checks, full state."""

    #: Variables of the slave, in value-reference order.
    variables: ClassVar[tuple[Var, ...]] = ()
    #: Names of the attributes that make up the internal state (beyond the variables).
    _state_names: ClassVar[tuple[str, ...]] = ()
    author = "adaptive-suspension"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=1e-3)
        self._step_size = None
        self._problem = None  # message of an invalid set-up, reported at the first step
        self._inputs = tuple(v.name for v in self.variables if v.causality == "input")
        for var in self.variables:
            setattr(self, var.name, var.start)
            self.register_variable(self._make(var))

    @staticmethod
    def _make(var: Var):
        causality = getattr(Fmi2Causality, var.causality)
        if var.variability is not None:
            variability = getattr(Fmi2Variability, var.variability)
        elif var.causality == "parameter":
            variability = Fmi2Variability.fixed
        elif var.kind == "real":
            variability = Fmi2Variability.continuous
        else:
            variability = Fmi2Variability.discrete
        initial = Fmi2Initial.exact if var.causality in ("parameter", "output") else None
        return _KINDS[var.kind](var.name, causality=causality, description=var.description,
                                variability=variability, initial=initial)

    # --- model description -------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:  # noqa: B006 - pythonfmu's signature
        root = super().to_xml(model_options)
        units = {v.name: v.unit for v in self.variables if v.unit}
        used = []
        for sv in root.iter("ScalarVariable"):
            unit = units.get(sv.get("name"))
            real = sv.find("Real")
            if unit and real is not None:
                real.set("unit", unit)
                if unit not in used:
                    used.append(unit)
        if used:
            defs = Element("UnitDefinitions")
            for unit in used:
                u = Element("Unit", {"name": unit})
                base = {k: str(e) for k, e in UNIT_DEFINITIONS[unit].items()}
                if unit in _UNIT_FACTOR:
                    base["factor"] = repr(_UNIT_FACTOR[unit])
                u.append(Element("BaseUnit", base))
                defs.append(u)
            # FMI 2 order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
            pos = [i for i, child in enumerate(root) if child.tag == "CoSimulation"][0] + 1
            root.insert(pos, defs)
        return root

    # --- checks ------------------------------------------------------------------------
    def refuse(self, message: str) -> bool:
        """Log ``message`` as an error and return False (doStep answers Discard)."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)
        return False

    def check_step(self, current_time: float, step_size: float) -> bool:
        if self._problem is not None:
            return self.refuse(self._problem)
        if self._step_size is None:
            if not (math.isfinite(step_size) and step_size > 0):
                return self.refuse(f"communication step {step_size!r} s is not a positive number")
            self._step_size = step_size
        elif abs(step_size - self._step_size) > 1e-12 * self._step_size:
            return self.refuse(f"communication step changed from {self._step_size} s to {step_size} s: "
                               f"this model needs a constant step")
        for name in self._inputs:
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                return self.refuse(f"input {name} = {value!r} is not finite (at t = {current_time:.6g} s)")
        return True

    def invalid(self, message: str) -> None:
        """Record an invalid set-up found during initialisation (reported, never raised)."""
        self._problem = message
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

    # --- FMU state -----------------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        state = {v.name: getattr(self, v.name) for v in self.variables}
        for name in ("_step_size", "_problem", *self._state_names):
            state[name] = _plain(getattr(self, name))
        rng = getattr(self, "_rng", None)  # a slave's numpy Generator of measurement noise
        state["_rng_state"] = _plain(rng.bit_generator.state) if rng is not None else None
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            if name != "_rng_state":
                setattr(self, name, _restore(value))
        rng = getattr(self, "_rng", None)
        if rng is not None and state.get("_rng_state") is not None:
            rng.bit_generator.state = _restore(state["_rng_state"])


def parse_floats(text: str, name: str) -> list[float]:
    """Numbers from a String parameter (space or comma separated); errors name the parameter."""
    from plant_fmu.errors import InputError

    try:
        return [float(t) for t in str(text).replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{name}: {text!r} is not a list of numbers") from None


def _plain(value: Any) -> Any:
    """JSON-safe copy of state values (tuples and arrays as lists, tagged)."""
    if isinstance(value, tuple):
        return {"__tuple__": [_plain(v) for v in value]}
    if hasattr(value, "tolist"):
        return {"__array__": value.tolist()}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def _restore(value: Any) -> Any:
    if isinstance(value, dict):
        if "__tuple__" in value:
            return tuple(_restore(v) for v in value["__tuple__"])
        if "__array__" in value:
            import numpy as np

            return np.array(value["__array__"])
        return {k: _restore(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_restore(v) for v in value]
    return value
