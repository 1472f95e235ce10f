"""A system of the bundle's FMUs as a run of the reference simulator: one builder for every caller.

:func:`reference_setup` turns the road, plant, actuator, estimator and controller instances of a
system into the simulator's road signal, parameter objects and controller callback, from every
parameter the FMUs declare (their start values, :func:`fmu_values`, with the system's values over
them), through the functions the slaves call themselves
(:func:`~plant_fmu.parameters.plant_parameters_of`,
:func:`~plant_fmu.parameters.actuator_parameters_of`,
:func:`~controller_fmu.controller.controller_parameters_of`,
:func:`~plant_fmu.roads.road_from_parameters`), so the reference cannot drift from the FMUs.
:func:`reference_run` runs a scenario on it with the master's semantics (docs/timing.md); the
sweeps' reference engine and the studies build on :func:`reference_setup`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

from plant_fmu.errors import InputError

#: The model identifier of the bundle's FMU behind each instance name the reference simulator knows.
MODELS = {"road": "RoadProfile", "plant": "QuarterCarPlant", "actuator": "LinearMotorActuator",
          "estimator": "SuspensionEstimator", "controller": "AdaptiveSuspensionController"}

#: Start values by instance name, read once.
_DEFAULTS: dict[str, dict[str, Any]] = {}


def declared(kind: str) -> dict[str, Any]:
    """The parameter declarations of the bundle's FMU behind instance ``kind`` (one of :data:`MODELS`)."""
    from orchestrator.cosim.values import bundle_declarations

    return bundle_declarations(MODELS[kind])


def fmu_defaults(kind: str) -> dict[str, Any]:
    """Start values of the parameters of the FMU behind ``kind``, from the model code."""
    if kind not in _DEFAULTS:
        _DEFAULTS[kind] = {v.name: v.start for v in declared(kind).values() if v.causality == "parameter"}
    return _DEFAULTS[kind]


def fmu_values(kind: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters ``params`` of an instance of the FMU behind ``kind`` over that FMU's start values."""
    out = dict(fmu_defaults(kind))
    out.update(params)
    return out


class ReferenceSetup(NamedTuple):
    """What :func:`~orchestrator.reference.simulator.simulate` takes for one system."""

    road: Any  # plant_fmu.roads.RoadSignal, played for the run's length
    controller: Callable[[float, Any], float]
    plant: Any  # QuarterCarParameters
    actuator: Any  # ActuatorParameters
    n_sub: int


#: The estimator parameters the reference simulator honours (its other parameters have no counterpart there).
ESTIMATOR_PARAMETERS = ("kind",)


def reference_setup(system, stop_time: float) -> ReferenceSetup:
    """Road, controller callback, plant, actuator and sub-steps for
    :func:`~orchestrator.reference.simulator.simulate` of ``system`` over ``stop_time`` s.

    The controller (if the system has one) runs the controller FMU's code on the plant's true
    states, or, with an ``estimator`` instance, on the estimator's estimates from the measurements
    (with the sensor noise the plant and actuator FMUs draw, same seeds); its voltage drives the
    actuator as set (the callback returns ``u_v`` times the actuator's DC gain, which the simulator
    turns back into ``u_v``). Without a controller the actuator voltage is the system's input
    ``actuator.u_v`` (a constant or a time function)."""
    from orchestrator.cosim.values import time_function
    from orchestrator.reference.controllers import EstimatedController, SensorNoise, TrueStateController
    from plant_fmu.parameters import QuarterCarParameters, actuator_parameters_of, plant_parameters_of
    from plant_fmu.roads import road_from_parameters

    inst = system.instances
    for name in ("road", "plant", "actuator"):
        if name not in inst:
            raise InputError(f"{system.source}: the reference simulator needs an instance {name!r}")
    road_p = fmu_values("road", inst["road"].parameters)
    plant_p = fmu_values("plant", inst["plant"].parameters)
    act_p = fmu_values("actuator", inst["actuator"].parameters)
    if abs(float(road_p["dt"]) - system.step) > 1e-12:
        raise InputError(f"road.dt = {road_p['dt']} differs from the communication step {system.step} s")
    plant = plant_parameters_of(plant_p, tuple(n for n in QuarterCarParameters.field_names() if n != "damper"))
    actuator = actuator_parameters_of(act_p)
    road = road_from_parameters(road_p)
    n = round(stop_time / system.step)
    if n != road.n_steps:  # as the road FMU plays it: shorter, or past its end as its parameter end says
        road = road.played(n, str(road_p["end"]))
    if "controller" in inst:
        from controller_fmu.controller import controller_parameters_of

        params = controller_parameters_of(fmu_values("controller", inst["controller"].parameters))
        if "estimator" not in inst:
            ctrl: Callable = TrueStateController(params, system.step, actuator.dc_gain)
        else:
            from controller_fmu.estimator import EstimatorParameters

            est_p = inst["estimator"].parameters
            extra = sorted(set(est_p) - set(ESTIMATOR_PARAMETERS))
            if extra:
                raise InputError(f"{system.source}: estimator.{extra[0]} has no counterpart in the reference "
                                 f"simulator (it takes the estimator's {', '.join(ESTIMATOR_PARAMETERS)})")
            if bool(plant_p["sensor_noise"]) != bool(act_p["sensor_noise"]):
                raise InputError(f"{system.source}: the reference simulator needs sensor noise on both plant and "
                                 "actuator, or on neither")
            noise = (SensorNoise((float(plant_p["sigma_xdd_c"]), float(plant_p["sigma_xdd_w"]),
                                  float(plant_p["sigma_x_cw"]), float(act_p["sigma_i_act"])),
                                 plant_seed=int(plant_p["noise_seed"]), actuator_seed=int(act_p["noise_seed"]))
                     if plant_p["sensor_noise"] else None)
            kind = str(fmu_values("estimator", est_p)["kind"])
            ctrl = EstimatedController(params, EstimatorParameters(kind=kind, plant=plant), system.step, noise,
                                       dc_gain=actuator.dc_gain)
    else:
        u = system.inputs.get(("actuator", "u_v"), 0.0)
        fn = time_function(u, "actuator.u_v")
        gain = actuator.dc_gain
        value = 0.0 if fn is not None else float(u) * gain

        def ctrl(t: float, s, fn=fn, value=value) -> float:
            return fn(t) * gain if fn is not None else value

    return ReferenceSetup(road, ctrl, plant, actuator, int(plant_p["n_sub"]))


def reference_run(scenario, coupling: str = "held"):
    """``scenario`` (a :class:`~orchestrator.cosim.scenarios.Scenario`) in the reference simulator
    with the master's semantics (docs/timing.md), every parameter of its road, plant, actuator and
    controller as the FMUs read it (:func:`reference_setup`); a
    :class:`~orchestrator.reference.simulator.SimulationResult`."""
    from orchestrator.reference.simulator import simulate

    road, ctrl, plant, actuator, n_sub = reference_setup(scenario.system, scenario.stop_time)
    return simulate(road, ctrl, plant, actuator, n_sub=n_sub, coupling=coupling)
