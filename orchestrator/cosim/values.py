"""Values and units: what a value typed or written for a variable becomes, how an input is driven
over time, and how a value crosses a connection between two units.

* :func:`fmi_value` and :func:`parse_setting`: a value (from a file) or a text (from the command
  line, ``--set instance.name=TEXT``) as the FMI type of its variable, refusing what would be
  silently changed; :func:`variable_type` reads that type from the instance's FMU;
* :func:`time_function`: an input given as a number (set once) or as a function of time (a
  manipulator the master evaluates every step);
* :func:`unit_conversion` and :func:`coupling`: ``v_target = a * v_source + b`` per connection
  from the FMUs' UnitDefinitions (or the connection's own transformation), with the warnings
  and problems a system's connections give;
* :func:`typed_setting` and :func:`apply_settings`: a setting (``--set``, a check's ``set``, a
  sweep's settings, ``Scenario.set``) checked before anything runs: its name, type, range and,
  for a text parameter of the bundle's FMUs, the values it takes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

from .fmu_lookup import MissingFMUError, fmu_not_found, model_description
from .system import Connection, System

BOOLEAN_WORDS = {"true": True, "false": False, "1": True, "0": False, "yes": True, "no": False, "on": True,
                 "off": False}


def parse_setting(text: str, fmi_type: str, where: str) -> Any:
    """A value typed on the command line (``--set instance.name=TEXT``) as the variable's FMI type."""
    t = text.strip()
    if fmi_type == "Real":
        try:
            value = float(t)
        except ValueError:
            raise InputError(f"{where} = {text!r}: needs a number") from None
        if not math.isfinite(value):
            raise InputError(f"{where} = {text!r}: needs a finite number")
        return value
    if fmi_type == "Integer":
        try:
            value = float(t)
        except ValueError:
            raise InputError(f"{where} = {text!r}: needs a whole number") from None
        return fmi_value("Integer", value, where)
    if fmi_type == "Boolean":
        return fmi_value("Boolean", t, where)
    return fmi_value(fmi_type, text, where)


def setting_variable(system: System, instance: str, name: str, where: str):
    """The model variable (fmpy's ``ScalarVariable``) of the parameter or input ``instance.name`` of
    ``system``, from its FMU's model description.

    Raises :class:`MissingFMUError` (naming the system and the instance, not ``where``) if the FMU
    file is not there; InputError naming ``where`` for an unknown instance, an unknown variable
    (with the close names: "did you mean"), or an output."""
    if instance not in system.instances:
        raise InputError(f"{where}: no instance {instance!r} (instances: {', '.join(system.instances)})")
    fmu = system.instances[instance].fmu
    if not Path(fmu).is_file():
        raise MissingFMUError(fmu_not_found(fmu, system.source, instance))
    try:
        md = model_description(fmu)
    except Exception as exc:  # noqa: BLE001 - fmpy raises several kinds on a broken file
        raise InputError(f"{where}: cannot read {fmu} ({exc})") from None
    v = next((x for x in md.modelVariables if x.name == name), None)
    if v is None:
        import difflib

        close = difflib.get_close_matches(name, [x.name for x in md.modelVariables
                                                 if x.causality in ("parameter", "input")], n=5, cutoff=0.6)
        hint = f"; did you mean {', '.join(close[:5])}?" if close else ""
        raise InputError(f"{where}: {Path(fmu).name} has no variable {name!r}{hint}")
    if v.causality not in ("parameter", "input"):
        raise InputError(f"{where}: {instance}.{name} is an {v.causality}, not a parameter")
    return v


def variable_type(system: System, instance: str, name: str, where: str) -> str:
    """The FMI type of ``instance.name`` in ``system`` (a parameter or an input), read from its FMU
    (:func:`setting_variable` says what is refused)."""
    return setting_variable(system, instance, name, where).type


def fmi_value(fmi_type: str, value: Any, where: str) -> Any:
    """``value`` as the FMI type of a variable; refuses what would be silently changed
    (2.7 for an Integer, "off" for a Boolean, a string for a Real)."""
    if fmi_type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where} = {value!r}: needs a number")
        return float(value)
    if fmi_type == "Integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
            raise InputError(f"{where} = {value!r}: needs a whole number")
        if not -2**31 <= value < 2**31:
            raise InputError(f"{where} = {value!r}: outside the 32-bit integer range")
        return int(value)
    if fmi_type == "Boolean":
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in BOOLEAN_WORDS:
            return BOOLEAN_WORDS[value.strip().lower()]
        raise InputError(f"{where} = {value!r}: needs true or false ({'/'.join(BOOLEAN_WORDS)})")
    if fmi_type == "String":
        if not isinstance(value, str):
            raise InputError(f"{where} = {value!r}: needs a string")
        return value
    raise InputError(f"{where}: variables of type {fmi_type} cannot be set")


def _base_unit(md, unit: str):
    """(exponents, factor, offset) of ``unit`` from ``md``'s UnitDefinitions, or None."""
    for u in getattr(md, "unitDefinitions", None) or []:
        if u.name == unit and u.baseUnit is not None:
            b = u.baseUnit
            return (b.kg, b.m, b.s, b.A, b.K, b.mol, b.cd, b.rad), float(b.factor), float(b.offset)
    return None


def unit_conversion(src_md, src_var, dst_md, dst_var) -> tuple[float, float] | str:
    """How a value crosses a connection: ``(a, b)`` with ``v_target = a * v_source + b``, or a
    warning (one side has no unit: passed unchanged). Raises InputError for units that do not
    convert (different base units, or a unit without a definition)."""
    su, tu = src_var.unit or "", dst_var.unit or ""
    if su == tu:
        return 1.0, 0.0
    if not su or not tu:
        side = "source" if not su else "target"
        return f"{side} has no unit ({su or 'none'} -> {tu or 'none'}): value passed unchanged"
    s, t = _base_unit(src_md, su), _base_unit(dst_md, tu)
    if s is None or t is None:
        raise InputError(f"units {su} -> {tu} differ and {su if s is None else tu} has no definition in its FMU's "
                         "UnitDefinitions, so they cannot be converted")
    if s[0] != t[0]:
        raise InputError(f"units {su} -> {tu} are incompatible (different base units)")
    (_, fs, os_), (_, ft, ot) = s, t
    return fs / ft, (os_ - ot) / ft


def coupling(system: System, mds: Mapping[str, Any]) -> tuple[list[str], list[str], dict[Connection, tuple]]:
    """Per connection the unit conversion (identity ones left out), the warnings (units on one
    side only, inputs left to their start values) and the problems (incompatible units)."""
    problems: list[str] = []
    warnings: list[str] = []
    conversions: dict[Connection, tuple[float, float]] = {}
    src = system.source
    fed = {c.target for c in system.connections}
    unitless: dict[str, list[str]] = {}  # stated_by -> the variables of its FMU without a unit
    for c in system.connections:
        (si, sv), (ti, tv) = c.source, c.target
        svar = next(v for v in mds[si].modelVariables if v.name == sv)
        tvar = next(v for v in mds[ti].modelVariables if v.name == tv)
        if c.transform is not None:  # stated by the system: it replaces the conversion by units
            a, b = c.transform
            if c.follows_dc_gain is not None:  # a force by the actuator's DC gain, as the parameters are now
                inst, stated = c.follows_dc_gain
                try:
                    dc = actuator_dc_gain(system, mds, inst)
                except InputError as exc:
                    problems.append(f"{src}: connection {c}: {exc}")
                    continue
                if dc != stated:
                    a, b = a * stated / dc, b * stated / dc
            if (a, b) != (1.0, 0.0):
                conversions[c] = (a, b)
            if c.stated_by is None:
                warnings.append(f"{src}: connection {c}: transformed x {a:.10g}"
                                f"{f' + {b:.10g}' if b else ''} "
                                f"({svar.unit or 'no unit'} -> {tvar.unit or 'no unit'}, as the system states)")
            continue
        try:
            conv = unit_conversion(mds[si], svar, mds[ti], tvar)
        except InputError as exc:
            problems.append(f"{src}: connection {c}: {exc}")
            continue
        if isinstance(conv, str):
            if c.stated_by is not None:
                unitless.setdefault(c.stated_by, []).append(sv if not svar.unit else tv)
            else:
                warnings.append(f"{src}: connection {c}: {conv}")
        elif conv != (1.0, 0.0):
            conversions[c] = conv
            if c.stated_by is None:
                warnings.append(f"{src}: connection {c}: converted {svar.unit} -> {tvar.unit} "
                                f"(x {conv[0]:.10g}{f' + {conv[1]:.10g}' if conv[1] else ''})")
    for who, names in unitless.items():  # one line for a controller of one's own, not one per connection
        warnings.append(f"{who}: no unit for {', '.join(dict.fromkeys(names))}: values passed as they are "
                        "(state them in the map's \"units\")")
    for name, md in mds.items():
        for v in md.modelVariables:
            if v.causality == "input" and (name, v.name) not in fed and (name, v.name) not in system.inputs:
                warnings.append(f"{src}: input {name}.{v.name} is neither connected nor given a value: it keeps its "
                                f"start value {v.start if v.start is not None else 'of the FMU'}")
    return problems, warnings, conversions


# --- settings: a value for a parameter or an input, checked before anything runs -------------

def bundle_declarations(model_identifier: str) -> dict[str, Any]:
    """The parameter declarations (``fmu_glue.declarations.Var`` by name) of the bundle's FMU with
    this model identifier, from its slave script; empty for any other FMU."""
    from fmu_glue.declarations import MODEL_STEP

    if model_identifier == "RoadProfile":
        from plant_fmu.slaves.road_profile import _PARAMS
    elif model_identifier == "QuarterCarPlant":
        from plant_fmu.slaves.quarter_car_plant import _PARAMS
    elif model_identifier == "LinearMotorActuator":
        from plant_fmu.slaves.linear_motor_actuator import _PARAMS
    elif model_identifier == "SuspensionEstimator":
        from controller_fmu.slaves.suspension_estimator import _PARAMS
    elif model_identifier == "AdaptiveSuspensionController":
        from controller_fmu.slaves.adaptive_suspension_controller import _PARAMS
    else:
        return {}
    return {v.name: v for v in (*_PARAMS, MODEL_STEP)}


def text_choices(model_identifier: str, name: str) -> tuple[str, ...] | None:
    """The values a text parameter of the bundle's FMU ``model_identifier`` takes (the control
    ``law``, the ``gain_set``, the estimator's ``kind``, the road's ``profile`` and ``end``), from
    the model code; None for a parameter free in its text."""
    if model_identifier == "AdaptiveSuspensionController":
        from controller_fmu.controller import LAWS
        from controller_fmu.gains import GAIN_SET_NAMES

        return {"law": tuple(LAWS), "gain_set": (*GAIN_SET_NAMES, "custom")}.get(name)
    if model_identifier == "SuspensionEstimator":
        from controller_fmu.estimator import ESTIMATOR_KINDS

        return {"kind": tuple(ESTIMATOR_KINDS)}.get(name)
    if model_identifier == "RoadProfile":
        from plant_fmu.roads import ROAD_ENDS, road_names

        return {"profile": (*road_names(), "iso8608", "csv"), "end": tuple(ROAD_ENDS)}.get(name)
    return None


def check_declared(model_identifier: str, name: str, value: Any, where: str, *, unit: str = "",
                   lower: float | None = None, upper: float | None = None) -> None:
    """InputError naming ``where`` if the typed ``value`` of ``name`` is outside its range (``lower``,
    ``upper``: the model description's; the bundle's declarations add whether the bound itself is
    refused, and the plausibility bound :attr:`fmu_glue.declarations.Var.plausible` its FMU refuses
    at initialisation) or, for a text parameter of the bundle, not one of :func:`text_choices`."""
    decl = bundle_declarations(model_identifier).get(name)
    if isinstance(value, str):
        choices = text_choices(model_identifier, name)
        if choices is not None and value not in choices:
            import difflib

            close = difflib.get_close_matches(value, choices, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InputError(f"{where} = {value!r}: is not one of {', '.join(choices)}{hint}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    if decl is not None:
        lower = decl.min if lower is None else lower
        upper = decl.max if upper is None else upper
    exclusive = bool(decl is not None and decl.min_exclusive and decl.min == lower)
    u = f" {unit}" if unit else ""
    if lower is not None and (value < lower or (exclusive and value == lower)):
        raise InputError(f"{where} = {value!r}: must be {'>' if exclusive else '>='} {lower:g}{u}")
    if upper is not None and value > upper:
        raise InputError(f"{where} = {value!r}: must be <= {upper:g}{u}")
    if decl is not None and decl.plausible is not None and not decl.plausible[0] <= value <= decl.plausible[1]:
        low, high = decl.plausible
        raise InputError(f"{where} = {value!r}: beyond the plausible {low:g} ... {high:g}{u} (a wrong unit or a "
                         "typing slip?)")


def _bound(text: Any) -> float | None:
    try:
        return None if text is None else float(text)
    except (TypeError, ValueError):
        return None


def typed_setting(system: System, instance: str, name: str, value: Any, where: str) -> tuple[Any, str]:
    """``value`` for the parameter or input ``instance.name`` of ``system``, checked as everything
    that sets one checks it (``--set``, :meth:`~orchestrator.cosim.scenarios.Scenario.set`, a
    check's ``set``, a sweep's settings); returns ``(typed value, causality)``.

    A string is read as the command line reads ``--set`` values (``"100"`` for a Real, ``"true"``
    for a Boolean); any other value must be of the type already (an int for an Integer, not 2.5).
    An input may be a time function (``{"kind": "step"|"sine", ...}``). Refused, naming ``where``:
    an unknown instance or variable (with "did you mean"), an output, a value of the wrong type,
    out of the variable's range (with its unit) or, for a text parameter of the bundle's FMUs
    (``law``, ``gain_set``, ``kind``, ``profile``, ``end``), not one of the values it takes."""
    var = setting_variable(system, instance, name, where)
    if hasattr(value, "item") and not isinstance(value, (str, bytes, Mapping)):
        value = value.item()  # a numpy scalar
    if var.causality == "input" and isinstance(value, Mapping):
        time_function(dict(value), where)
        return dict(value), var.causality
    typed = parse_setting(value, var.type, where) if isinstance(value, str) else fmi_value(var.type, value, where)
    md = model_description(system.instances[instance].fmu)
    ident = md.coSimulation.modelIdentifier if md.coSimulation is not None else ""
    check_declared(ident, name, typed, where, unit=var.unit or "", lower=_bound(var.min), upper=_bound(var.max))
    return typed, var.causality


def apply_settings(system: System, settings: Mapping[str, Any], where: str = "--set") -> dict[str, Any]:
    """Set ``{"instance.variable": value}`` on ``system``, each checked by :func:`typed_setting`; the
    typed values by ``"instance.variable"``.

    A parameter becomes a start value of its instance; an input no connection feeds a fixed value
    or a time function (the system's ``inputs``); a connected input is refused, naming its
    connection. Nothing is set unless every setting is good."""
    if not isinstance(settings, Mapping):
        raise InputError(f"{where}: must be a dict of \"instance.variable\": value, got {type(settings).__name__}")
    typed: dict[tuple[str, str], tuple[Any, str]] = {}
    for ref, value in settings.items():
        inst, sep, var = str(ref).partition(".")
        if not (sep and inst and var):
            raise InputError(f"{where} {ref!r}: is not instance.variable, e.g. plant.m_c")
        w = f"{where} {inst}.{var}"
        typed[(inst, var)] = v, causality = typed_setting(system, inst, var, value, w)
        if causality == "input":
            feed = next((c for c in system.connections if c.target == (inst, var)), None)
            if feed is not None:
                raise InputError(f"{w}: {inst}.{var} is an input fed by the connection {feed} of {system.source}, "
                                 f"not a parameter; settings take parameters and unconnected inputs")
    for (inst, var), (v, causality) in typed.items():
        if causality == "input":
            system.inputs[(inst, var)] = v
        else:
            system.instances[inst].parameters[var] = v
    return {f"{inst}.{var}": v for (inst, var), (v, _) in typed.items()}


def actuator_dc_gain(system: System, mds: Mapping[str, Any], inst: str) -> float:
    """The DC gain (N/V) of actuator instance ``inst`` of ``system``: its FMU's start values (``mds``)
    with the system's parameters over them, as the actuator's own parameter object
    (:func:`plant_fmu.parameters.actuator_parameters_of`) computes it."""
    from plant_fmu.parameters import ACTUATOR_FIELDS, actuator_parameters_of

    values = {v.name: v.start for v in mds[inst].modelVariables if v.causality == "parameter"}
    values.update(system.instances[inst].parameters)
    try:
        return float(actuator_parameters_of({k: float(values[k]) for k in ACTUATOR_FIELDS}).dc_gain)
    except KeyError as exc:
        raise InputError(f"the actuator FMU {system.instances[inst].fmu.name} has no parameter {exc.args[0]}, so its "
                         "DC gain is unknown") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"the actuator's DC gain cannot be computed ({exc})") from None


# --- time functions (manipulators of inputs) ------------------------------------------

def time_function(spec: Any, where: str) -> Callable[[float], float] | None:
    """A fixed value (None returned, set once) or a time function for an input.

    Forms: a number; ``{"kind": "step", "value": v, "time": t0}``;
    ``{"kind": "sine", "amplitude": a, "frequency": f, "start": t0, "offset": c}``.
    """
    if isinstance(spec, (int, float, bool, str)):
        return None
    if not isinstance(spec, dict) or spec.get("kind") not in ("step", "sine"):
        raise InputError(f"{where}: expected a number or {{\"kind\": \"step\"|\"sine\", ...}}, got {spec!r}")
    try:
        if spec["kind"] == "step":
            v, t0, before = float(spec["value"]), float(spec.get("time", 0.0)), float(spec.get("before", 0.0))
            return lambda t: v if t >= t0 - 1e-12 else before
        a, f = float(spec["amplitude"]), float(spec["frequency"])
        t0, c = float(spec.get("start", 0.0)), float(spec.get("offset", 0.0))
        return lambda t: c + (a * math.sin(2 * math.pi * f * (t - t0)) if t >= t0 else 0.0)
    except KeyError as exc:
        raise InputError(f"{where}: time function {spec['kind']!r} needs field {exc.args[0]!r}") from None
    except (TypeError, ValueError):
        raise InputError(f"{where}: time function fields must be numbers, got {spec!r}") from None
