"""The parameters of the bundle's FMUs as the models' parameter objects, without an FMU file.

The FMUs of the bundle declare their parameters in their slave scripts (the start values
generated from the models' defaults); each builds its model's parameter objects from them in
``initialize``. This module does the same from a mapping of those parameters: the plant's
:class:`~plant_fmu.parameters.QuarterCarParameters` (:func:`plant_of`), the actuator's
:class:`~plant_fmu.parameters.ActuatorParameters` (:func:`actuator_of`), the road signal
(:func:`road_of`) and the controller's :class:`~controller_fmu.controller.ControllerParameters`
(:func:`controller_of`), over the start values the FMU declares (:func:`fmu_values`). The
reference engine of the sweeps runs the reference simulator on them; the controller map reads
the actuator's DC gain from them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fmu_glue.declarations import parse_floats
from plant_fmu.errors import InputError

#: Start values by FMU kind, read once.
_DEFAULTS: dict[str, dict[str, Any]] = {}


def declared(kind: str) -> tuple:
    """The parameter declarations of the bundle's FMU ``kind`` (road, plant, actuator, controller), from its slave."""
    if kind == "road":
        from plant_fmu.slaves.road_profile import _PARAMS
    elif kind == "plant":
        from plant_fmu.slaves.quarter_car_plant import _PARAMS
    elif kind == "actuator":
        from plant_fmu.slaves.linear_motor_actuator import _PARAMS
    else:
        from controller_fmu.slaves.adaptive_suspension_controller import _PARAMS
    return _PARAMS


def fmu_defaults(kind: str) -> dict[str, Any]:
    """Start values of the parameters of the FMU ``kind`` (road, plant, actuator, controller), from the model code."""
    if kind not in _DEFAULTS:
        _DEFAULTS[kind] = {v.name: v.start for v in declared(kind)}
    return _DEFAULTS[kind]


def fmu_values(kind: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters ``params`` of an instance of the FMU ``kind`` over that FMU's start values."""
    out = dict(fmu_defaults(kind))
    out.update(params)
    return out




def plant_of(params: Mapping[str, Any]):
    """:class:`QuarterCarParameters` from plant (or controller) FMU parameters, as the FMU builds it."""
    from plant_fmu.damper import DamperTable
    from plant_fmu.parameters import QuarterCarParameters

    names = set(QuarterCarParameters.field_names()) - {"damper"}
    damper = DamperTable(parse_floats(params["damper_velocity"], "damper_velocity"),
                         parse_floats(params["damper_force"], "damper_force"))
    return QuarterCarParameters(**{n: params[n] for n in names if n in params}, damper=damper)


def actuator_of(params: Mapping[str, Any]):
    """:class:`ActuatorParameters` from the actuator FMU's parameters."""
    from plant_fmu.parameters import ActuatorParameters

    p = params
    return ActuatorParameters(A_lm=[[p["a11"], p["a12"]], [p["a21"], p["a22"]]], b_lm=[p["b1"], p["b2"]],
                              c_lm=[p["c1"], p["c2"]], force_per_current=p["force_per_current"])


def actuator_dc_gain(system, mds: Mapping[str, Any], inst: str) -> float:
    """The DC gain (N/V) of actuator instance ``inst`` of ``system``: its FMU's start values (``mds``)
    with the system's parameters over them."""
    values = {v.name: v.start for v in mds[inst].modelVariables if v.causality == "parameter"}
    values.update(system.instances[inst].parameters)
    try:
        return float(actuator_of({k: float(values[k]) for k in
                                  ("a11", "a12", "a21", "a22", "b1", "b2", "c1", "c2", "force_per_current")}).dc_gain)
    except KeyError as exc:
        raise InputError(f"the actuator FMU {system.instances[inst].fmu.name} has no parameter {exc.args[0]}, so its "
                         "DC gain is unknown") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"the actuator's DC gain cannot be computed ({exc})") from None


def road_of(params: Mapping[str, Any]):
    """The :class:`~plant_fmu.roads.RoadSignal` the road FMU builds from these parameters."""
    from plant_fmu.roads import road_from_parameters

    return road_from_parameters(params)


def controller_of(params: Mapping[str, Any]):
    """:class:`ControllerParameters` from the controller FMU's parameters, as its ``initialize`` builds them."""
    from dataclasses import replace

    from controller_fmu.adaptation import deflection_branch, wheel_load_branch
    from controller_fmu.controller import ControllerParameters
    from controller_fmu.gains import GAIN_NAMES, GAIN_SET_NAMES, gain_set
    from plant_fmu.parameters import ActuatorParameters

    p = params
    plant = plant_of(p)
    wheel = replace(wheel_load_branch(plant), dead_zone=p["wheel_dead_zone"], gain_slow=p["wheel_gain_slow"])
    defl = replace(deflection_branch(plant, p["x_bar"]), dead_zone=p["deflection_dead_zone"],
                   gain_slow=p["deflection_gain_slow"])
    given = {n: [float(p[f"{n}_{i}"]) for i in range(1, 5)] for n in GAIN_NAMES}
    name = str(p["gain_set"])
    if name == "custom":
        gains = given
    elif name not in GAIN_SET_NAMES:
        raise InputError(f"controller.gain_set = {name!r}: known: {', '.join(GAIN_SET_NAMES)}, custom")
    else:
        defaults = fmu_defaults("controller")
        changed = [f"{n}_{i + 1}" for n in GAIN_NAMES for i in range(4)
                   if given[n][i] != float(defaults[f"{n}_{i + 1}"])]
        if changed:
            raise InputError(f"{', '.join(changed)} set while gain_set = {name!r}; set gain_set = 'custom' "
                             "to use your own gains")
        gains = gain_set(name)
    return ControllerParameters(law=str(p["law"]), d_cp=p["d_cp"], d_sky=p["d_sky"],
                                friction_compensation=bool(p["friction_compensation"]), plant=plant,
                                actuator=ActuatorParameters(force_limit=p["force_limit"]), wheel_load=wheel,
                                deflection=defl, **gains)
