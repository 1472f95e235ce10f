"""The system as data: which FMUs (:class:`InstanceSpec`), which connections (:class:`Connection`),
which fixed inputs or time functions, which algorithm, order and step (:class:`System`).

Nothing here reads a file or an FMU: the loaders (:mod:`.system_json`, :mod:`.exchange.ssp.reader`,
chosen by :func:`~orchestrator.cosim.loaders.load_system`) build a :class:`System`, and
:func:`~orchestrator.cosim.system_check.check_system` lists every problem of one against its
FMUs' model descriptions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError


@dataclass(frozen=True)
class Connection:
    """``source`` output feeds ``target`` input, converted by their units; or, with ``transform``
    ``(a, b)``, as ``v_target = a * v_source + b`` and nothing else (SSP's ``ssc:LinearTransformation``
    with ``suppressUnitConversion="true"``: the transformation is the whole conversion, e.g. a force in
    N into an actuator voltage in V)."""

    source: tuple[str, str]  # (instance, output)
    target: tuple[str, str]  # (instance, input)
    transform: tuple[float, float] | None = None
    #: ``(actuator instance, DC gain in N/V the transform was stated with)``: the transform follows
    #: that actuator's DC gain as the system's parameters set it when a run or export starts (a
    #: placed controller's force output, :func:`~orchestrator.cosim.controller_map.place_controller`);
    #: not part of the connection's identity (an exported SSP states the factor, read back equal)
    follows_dc_gain: tuple[str, float] | None = field(default=None, compare=False)
    #: Who stated this connection's conversion, for its warnings: a controller map (``"Mine.fmu (map
    #: mine.map.json)"``, :func:`~orchestrator.cosim.controller_map.place_controller`). The coupling then says
    #: nothing per connection; the variables without a unit are named once for all that it stated.
    stated_by: str | None = field(default=None, compare=False)

    def __str__(self) -> str:
        return f"{'.'.join(self.source)} -> {'.'.join(self.target)}"


@dataclass
class InstanceSpec:
    """One instance of an FMU: its name in the system, the FMU file and the parameter values set."""

    name: str
    fmu: Path
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass
class System:
    """Which FMUs, which instances, which connections, which fixed inputs; how to step.

    ``inputs`` maps ``(instance, input)`` to a fixed value or a time function's JSON form
    (:func:`~orchestrator.cosim.values.time_function`); ``step`` is the macro step in s;
    ``source`` names the file the system came from, for messages.
    """

    name: str
    instances: dict[str, InstanceSpec]
    connections: list[Connection]
    inputs: dict[tuple[str, str], Any] = field(default_factory=dict)  # fixed values or time functions
    algorithm: str = "gauss-seidel"
    order: list[str] = field(default_factory=list)
    step: float = 1e-3
    source: str = "<system>"


def split_ref(ref: str, where: str) -> tuple[str, str]:
    """``(instance, variable)`` of a reference ``"instance.variable"``; InputError naming ``where`` if it is not one."""
    inst, sep, var = str(ref).partition(".")
    if not sep or not inst or not var:
        raise InputError(f"{where}: {ref!r} is not of the form instance.variable")
    return inst, var
