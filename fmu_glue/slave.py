"""FMI glue written once for every slave of the bundle (pythonfmu 0.7): :class:`RigSlave`.

A slave declares its variables as data (:class:`~fmu_glue.declarations.Var`: name, causality,
unit, description, start, physical range). This base class then

* registers them with pythonfmu with explicit variability and initial, and writes what
  pythonfmu cannot: ``unit``, ``min``/``max`` and ``UnitDefinitions``, ``initial="calculated"``
  for the outputs a slave computes at initialisation, and ``ModelStructure`` dependencies
  (none on an input: an output changes only in ``doStep`` and ``exitInitializationMode``,
  never when an input is set, and the outputs at t = 0 come from the parameters and the
  initial state alone, the inputs at their start values: one initialisation for every host,
  whatever order it initialises the FMUs in);
* guards every FMI entry point. No Python exception ever leaves a slave method (pythonfmu
  turns one into fmi2Fatal and the instance, and after a few the process, breaks). pythonfmu's
  binary can answer only OK, Discard (``doStep`` returning False) or Fatal, so there a refused
  call other than ``doStep`` logs an fmi2Error message naming the call, changes nothing, and
  the next ``doStep`` answers Discard with the same message. The bundle's own runtime
  (``fmu_glue/fmi2_runtime.c``) says so when it makes the slave (keyword
  ``native_runtime=1``): it answers fmi2Error for a call during which the slave logged an error,
  so a refused call is only logged, and only a failed initialisation still refuses every step; a
  refused ``doStep`` answers fmi2Error there too (a Discard is retried for ever by fmpy and fmusim);
* escapes ``%`` in every logged message under pythonfmu's binary, which hands the text to the
  host's logger as a printf format (the native runtime passes it as data);
* checks the lifecycle (doStep before initialisation, setters after terminate, a fixed
  parameter set after initialisation), every parameter against its declared range (finite,
  within ``min``/``max``), every input against NaN, infinity and a plausibility bound per
  unit (:data:`INPUT_LIMITS`), and every Real output after each step (a diverged state
  stops the run with the time it happened);
* declares the model step ``dt`` (:data:`MODEL_STEP`, 1 ms) of every slave: the models are
  built for it, and a communication step must be a whole multiple ``k dt`` of it (relative
  1e-9), constant within a relative 1e-9 (hosts pass ``next_time - time``, which drifts by
  about 1e-12); the slave then advances ``k`` model steps with its inputs held, so the values
  at the communication points are those of a run at ``dt`` with the same held inputs;
* refuses a step that does not start where the previous one ended (or, the first one, at the
  start time of ``fmi2SetupExperiment``), naming the time it expected;
* saves and restores the *whole* internal state (``_state_names``) for get/set FMU state,
  as a versioned blob that is checked (model, version, fields, finite values) before use
  (:mod:`.state_blob`).

The three calls of every communication step (fmi2SetReal, fmi2DoStep, fmi2GetReal) go to the
slave's :class:`~fmu_glue.port.Port` (compiled where the build could): on the common
path it does in C what the guarded methods here would do, over the slave's own attributes (called
from C, over C arrays that it stores into the attributes before any Python code reads them), and
hands every other case to them (``_set_real``, ``_do_step``, ``_get_real``).

Slaves stay thin: they build the model's parameter object from their parameters in
``initialize()``, attach their step function to the port (a model object's method:
``fn(*inputs) -> outputs``; a compiled model object also hands the port a C entry of it,
``c_entry(name)``) and call ``self._port.advance()`` in ``step(t, h)``; ``fast_ok``
says when the port may call the step function without ``step``, ``capture``/``restored``
move the step function's internal state in and out of the FMU state.

Longer than 400 lines because it is one class: every FMI entry point of every slave with the
guards above, which share the lifecycle, the pending refusal and the state they check; the
declarations it reads are in :mod:`.declarations`, the per-step path in :mod:`.port`.
"""

from __future__ import annotations

import math
import weakref
from operator import attrgetter, mul
from typing import Any, ClassVar
from xml.etree.ElementTree import Element

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu import String as FmiString
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from plant_fmu import __version__

from . import fmi3, state_blob
from .declarations import (
    DEFAULT_INPUT_LIMIT,
    INPUT_LIMITS,
    MODEL_STEP,
    STEP_RTOL,
    Array,
    Var,
    complete_description,
)
from .port import Port
from .state_blob import STATE_VERSION
from .state_blob import plain as _plain
from .state_blob import restore as _restore

#: Most model steps in one communication step (a dt far too small for the step would hang the host).
MAX_MODEL_STEPS = 100_000


_KINDS = {"real": Real, "integer": Integer, "boolean": Boolean, "string": FmiString}
_CALLS = {"real": "fmi2SetReal", "integer": "fmi2SetInteger", "boolean": "fmi2SetBoolean", "string": "fmi2SetString"}


def _escape(text: str) -> str:
    return str(text).replace("%", "%%")


class RigSlave(Fmi2Slave):
    """Base of the bundle's slaves: declarative variables, units, guarded FMI calls, full state."""

    #: Variables of the slave, in value-reference order.
    variables: ClassVar[tuple[Var, ...]] = ()
    #: Variables that the FMI 3 model description shows as one array each (:mod:`.fmi3`).
    arrays: ClassVar[tuple[Array, ...]] = ()
    #: Names of the attributes that make up the internal state (beyond the variables).
    _state_names: ClassVar[tuple[str, ...]] = ()
    #: Outputs that ``initialize`` computes (``initial="calculated"``); None: every output.
    calculated_outputs: ClassVar[tuple[str, ...] | None] = None
    author = "adaptive-suspension"
    license = "MIT"
    version = __version__  # the bundle's version, in every model description
    #: while ``initialize()`` runs: what it refuses leaves the instance unable to step
    _lasting = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.variables and MODEL_STEP.name not in {v.name for v in cls.variables}:
            cls.variables = (*cls.variables, MODEL_STEP)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        #: driven by the bundle's native runtime (a refused call answers fmi2Error there, messages go as data)
        self._native = kwargs.get("native_runtime", 0) >= 1
        if not self._native:
            _leave_sys_path(kwargs.get("resources"))
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=1e-3)
        self._step_size = None
        self._problem = None  # message of an invalid set-up or refused call, reported at the next step
        self._phase = "instantiated"  # -> initialization -> stepping -> terminated
        self._by_vr: dict[int, Var] = {}
        for var in self.variables:
            setattr(self, var.name, var.start)
            sv = self._make(var)
            self.register_variable(sv)
            self._by_vr[sv.value_reference] = var
        self._inputs = tuple((v.name, INPUT_LIMITS.get(v.unit, DEFAULT_INPUT_LIMIT)) for v in self.variables
                             if v.causality == "input" and v.kind == "real")
        self._real_outputs = tuple((v.name, INPUT_LIMITS.get(v.unit, DEFAULT_INPUT_LIMIT)) for v in self.variables
                                   if v.causality == "output" and v.kind == "real")
        # fast paths: sum(|v| / limit) <= 1 proves every value finite and within its limit at once
        self._in_values, self._in_scale = _values_of(self._inputs)
        self._out_values, self._out_scale = _values_of(self._real_outputs)
        n_vr = max(self._by_vr, default=-1) + 1
        by_vr = [self._by_vr.get(vr) for vr in range(n_vr)]
        self._port = Port(self, [v.name if v is not None and v.kind == "real" and v.causality == "input" else None
                                 for v in by_vr],
                          [v.name if v is not None and v.kind == "real" else None for v in by_vr],
                          [n for n, _ in self._inputs], self._in_scale, [n for n, _ in self._real_outputs],
                          self._out_scale, STEP_RTOL)
        # the per-step FMI calls go to the port (pythonfmu looks them up on the instance)
        self.set_real, self.get_real, self.do_step = self._port.set_real, self._port.get_real, self._port.do_step

    @classmethod
    def _is_calculated(cls, var: Var) -> bool:
        return var.causality == "output" and (cls.calculated_outputs is None or var.name in cls.calculated_outputs)

    def _make(self, var: Var):
        causality = getattr(Fmi2Causality, var.causality)
        if var.variability is not None:
            variability = getattr(Fmi2Variability, var.variability)
        elif var.causality == "parameter":
            variability = Fmi2Variability.fixed
        elif var.kind == "real":
            variability = Fmi2Variability.continuous
        else:
            variability = Fmi2Variability.discrete
        if var.causality == "parameter":
            initial = Fmi2Initial.exact
        elif var.causality == "output":
            initial = Fmi2Initial.calculated if self._is_calculated(var) else Fmi2Initial.exact
        else:
            initial = None
        # getter and setter through a weak reference: pythonfmu's own close over the slave, a cycle that keeps a
        # freed instance (a road's samples: megabytes) until the garbage collector's next full pass
        ref, name = weakref.ref(self), var.name
        return _KINDS[var.kind](var.name, causality=causality, description=var.description,
                                variability=variability, initial=initial, getter=lambda: getattr(ref(), name),
                                setter=lambda value: setattr(ref(), name, value))

    # --- model description -------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:  # noqa: B006 - pythonfmu's signature
        return complete_description(super().to_xml(model_options), self.variables, self._is_calculated)

    # --- logging -----------------------------------------------------------------------
    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None, debug=None):
        super().log(msg if self._native else _escape(msg), status, category)

    def refuse(self, message: str) -> bool:
        """Log ``message`` as an error and return False (doStep answers fmi2Error under the bundle's
        runtime, Discard under pythonfmu's binary)."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)
        return False

    def invalid(self, message: str, lasting: bool = False) -> None:
        """Record an invalid set-up or a refused call: logged now as an error, and a refused next
        doStep under pythonfmu's binary, or every doStep when ``lasting`` (the instance cannot step)."""
        if self._problem is None and (lasting or self._lasting or not self._native):
            self._problem = message
        self._port.fast = False
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

    # --- hooks for the slaves ----------------------------------------------------------
    def initialize(self) -> None:
        """Build the model from the parameters (at the end of initialisation)."""

    def step(self, current_time: float, step_size: float) -> bool | None:
        """Advance by one communication step; False refuses it (:meth:`refuse`). The usual body is
        ``self._port.advance()``, the step function the slave attached."""
        raise NotImplementedError

    def model_steps(self, k: int) -> int:
        """Hook: a communication step is ``k`` model steps; returns how many times the port calls the
        step function per communication step (``k``: once per model step)."""
        return k

    def fast_ok(self) -> bool:
        """Whether the next steps may skip :meth:`step` and call the attached step function
        directly (the slave has nothing else to do or watch per step)."""
        return True

    def capture(self) -> None:
        """Hook: copy the step function's internal state into ``_state_names`` (for FMU state)."""

    # --- lifecycle (guarded) -----------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if self._phase != "instantiated":
            self.invalid(f"fmi2SetupExperiment: called in the {self._phase} phase (only after instantiation)")
            return
        try:
            start = float(start_time)
        except (TypeError, ValueError):
            self.invalid(f"fmi2SetupExperiment: start time {start_time!r} is not a number")
            return
        if not math.isfinite(start):  # every step would be refused as not starting where expected
            self.invalid(f"fmi2SetupExperiment: start time {start_time!r} s is not a finite number")
            return
        if stop_time is not None and not (isinstance(stop_time, (int, float)) and stop_time >= start):
            self.invalid(f"fmi2SetupExperiment: stop time {stop_time!r} is not a number >= the start time "
                         f"{start!r}; the call is ignored")
            return
        self._port.t_next = start  # where the first step must start

    def enter_initialization_mode(self):
        if self._phase != "instantiated":
            self.invalid(f"fmi2EnterInitializationMode: called in the {self._phase} phase")
            return
        self._phase = "initialization"

    def exit_initialization_mode(self):
        if self._phase != "initialization":
            self.invalid(f"fmi2ExitInitializationMode: called in the {self._phase} phase "
                         "(needs fmi2EnterInitializationMode first)")
            return
        self._phase = "stepping"
        try:
            problem = self._check_parameters()
            if problem is not None:
                self.invalid(f"invalid parameter: {problem}", lasting=True)
                return
            self._lasting = True
            try:
                self.initialize()
            finally:
                self._lasting = False
            code = model_code()
            if code:
                self.log(f"{self.instance_name}: model code: {code}")
        except BaseException as exc:  # noqa: BLE001 - nothing may escape into pythonfmu
            self.invalid(f"fmi2ExitInitializationMode: {_describe(exc)}", lasting=True)

    def terminate(self):
        self._phase = "terminated"
        self._port.fast = self._port.settable = False

    def do_step(self, current_time, step_size):
        return self._port.do_step(current_time, step_size)

    def _do_step(self, current_time, step_size):
        """fmi2DoStep, guarded; the port's fast path hands every case but the common one here."""
        try:
            if self._phase != "stepping":
                return self.refuse(f"fmi2DoStep at t = {current_time!r} s: called in the {self._phase} phase "
                                   "(needs fmi2ExitInitializationMode first)" if self._phase != "terminated" else
                                   f"fmi2DoStep at t = {current_time!r} s: called after fmi2Terminate")
            if not self.check_step(current_time, step_size):
                return False
            if self.step(current_time, self._step_size) is False:
                return False
            if not self._check_outputs(current_time, step_size):
                return False
            port = self._port
            port.h = self._step_size
            port.t_next = current_time + step_size
            port.fast = self._phase == "stepping" and self._problem is None and port.fn is not None and self.fast_ok()
            return True
        except BaseException as exc:  # noqa: BLE001
            return self._step_failed(current_time, exc)

    def _step_failed(self, current_time: float, exc: BaseException) -> bool:
        from plant_fmu.errors import InputError

        if isinstance(exc, KeyboardInterrupt):
            return self.refuse(f"interrupted (KeyboardInterrupt) in fmi2DoStep at t = {current_time:.6g} s")
        if isinstance(exc, InputError):  # the model's own words: what the user can change
            return self.refuse(f"fmi2DoStep at t = {current_time:.6g} s: {exc}")
        return self.refuse(f"fmi2DoStep at t = {current_time:.6g} s failed: {_describe(exc)}")

    def _check_outputs(self, current_time: float, step_size: float) -> bool:
        """True when every Real output is finite and within its plausibility bound, else refuse."""
        if self._real_outputs and sum(map(mul, map(abs, self._out_values(self)), self._out_scale)) <= 1.0:
            return True
        for name, limit in self._real_outputs:
            value = getattr(self, name)
            if not abs(value) <= limit:  # NaN fails too
                how = ("no longer finite" if not math.isfinite(value) else
                       f"beyond the plausible |value| <= {limit:g}")
                return self.refuse(f"output {name} = {value!r} at t = {current_time + step_size:.6g} s: the "
                                   f"model diverged (state {how}); a smaller communication step or more sub-steps "
                                   "may help")
        return True

    # --- checks ------------------------------------------------------------------------
    def check_step(self, current_time: float, step_size: float) -> bool:
        if self._problem is not None:
            return self.refuse(self._problem)
        if not math.isfinite(current_time):
            return self.refuse(f"fmi2DoStep at t = {current_time!r} s: the time is not a finite number")
        if not (math.isfinite(step_size) and step_size > 0):  # before the time check, which a NaN step fools
            return self.refuse(f"fmi2DoStep at t = {current_time:.12g} s: communication step {step_size!r} s is not "
                               "a positive number")
        expected = self._port.t_next
        if not (math.isnan(expected) or abs(current_time - expected) <= STEP_RTOL * abs(step_size)
                + 1e-14 * abs(current_time)):
            how = "goes back" if current_time < expected else "skips ahead"
            return self.refuse(f"fmi2DoStep at t = {current_time:.12g} s: expected t = {expected:.12g} s, where the "
                               f"previous step ended (or the start time); a step that {how} is refused "
                               "(FMI currentCommunicationPoint)")
        if self._step_size is None:
            dt = float(self.dt)
            k = round(step_size / dt)
            if k < 1 or not abs(k * dt - step_size) <= STEP_RTOL * step_size:
                return self.refuse(f"communication step {step_size!r} s is not a whole multiple of the model step "
                                   f"dt = {dt!r} s: use k * {dt:g} s ({dt:g}, {2 * dt:g}, {3 * dt:g}, ... s; "
                                   f"relative tolerance {STEP_RTOL:g}), or set dt")
            if k > MAX_MODEL_STEPS:
                return self.refuse(f"communication step {step_size!r} s is {k} model steps of dt = {dt!r} s; at most "
                                   f"{MAX_MODEL_STEPS} per step: use a larger dt or a smaller step")
            self._step_size = step_size
            self._port.k = self.model_steps(k)
        elif not abs(step_size - self._step_size) <= STEP_RTOL * self._step_size:
            return self.refuse(f"communication step changed from {self._step_size!r} s to {step_size!r} s at "
                               f"t = {current_time:.6g} s: this model needs a constant step (relative tolerance "
                               f"{STEP_RTOL:g})")
        if self._inputs and sum(map(mul, map(abs, self._in_values(self)), self._in_scale)) <= 1.0:
            return True
        for name, limit in self._inputs:
            value = getattr(self, name)
            if not math.isfinite(value):
                return self.refuse(f"input {name} = {value!r} is not finite (at t = {current_time:.6g} s)")
            if abs(value) > limit:
                return self.refuse(f"input {name} = {value!r} is beyond the plausible |value| <= {limit:g} "
                                   f"(at t = {current_time:.6g} s)")
        return True

    def _check_parameters(self) -> str | None:
        """The first parameter outside its declared type or range, as a message, or None."""
        for v in self.variables:
            if v.causality != "parameter":
                continue
            value = getattr(self, v.name)
            if v.kind == "real":
                if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                    return f"{v.name} = {value!r} is not a finite number"
            elif v.kind == "integer":
                if not isinstance(value, int) or isinstance(value, bool):
                    return f"{v.name} = {value!r} is not an integer"
            else:
                continue
            problem = v.range_problem(value)
            if problem is not None:
                return f"{v.name} = {value!r} {v.unit}".rstrip() + f": {problem}"
        return None

    # --- getters and setters (guarded) -------------------------------------------------
    def _setter(self, kind: str, vrs, values) -> None:
        call = _CALLS[kind]
        try:
            for vr, value in zip(vrs, values):
                var = self._by_vr.get(vr)
                if var is None:
                    self.invalid(f"{call}: no variable with value reference {vr}")
                elif var.kind != kind:
                    self.invalid(f"{call}: {var.name} is a {var.kind.capitalize()}, not a {kind.capitalize()}")
                elif self._phase == "terminated":
                    self.invalid(f"{call}: {var.name} set after fmi2Terminate")
                elif var.causality == "output":
                    self.invalid(f"{call}: {var.name} is an output and cannot be set")
                elif (var.causality == "parameter" and self._phase == "stepping"
                      and (var.variability or "fixed") == "fixed"):
                    self.invalid(f"{call}: {var.name} is a fixed parameter and cannot change after "
                                 f"initialisation (value {value!r} ignored)")
                else:
                    setattr(self, var.name, value)
        except BaseException as exc:  # noqa: BLE001
            self.invalid(f"{call}: {_describe(exc)}")

    def set_real(self, vrs, values):
        return self._port.set_real(vrs, values)

    def _set_real(self, vrs, values):
        """fmi2SetReal, guarded (the port's fast path sets inputs only)."""
        self._setter("real", vrs, values)

    def set_integer(self, vrs, values):
        self._setter("integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._setter("boolean", vrs, values)

    def set_string(self, vrs, values):
        self._setter("string", vrs, values)

    def _getter(self, kind: str, vrs, convert, missing):
        out = []
        for vr in vrs:
            var = self._by_vr.get(vr)
            try:
                if var is None or var.kind != kind:
                    raise LookupError(f"no {kind.capitalize()} variable with value reference {vr}")
                out.append(convert(getattr(self, var.name)))
            except BaseException as exc:  # noqa: BLE001
                self.invalid(f"fmi2Get{kind.capitalize()}: {_describe(exc)}")
                out.append(missing)
        return out

    def get_real(self, vrs):
        return self._port.get_real(vrs)

    def _get_real(self, vrs):
        """fmi2GetReal, guarded."""
        return self._getter("real", vrs, float, math.nan)

    def get_integer(self, vrs):
        return self._getter("integer", vrs, int, 0)

    def get_boolean(self, vrs):
        return self._getter("boolean", vrs, bool, False)

    def get_string(self, vrs):
        return self._getter("string", vrs, str, "")

    # --- the FMI 3 face of the runtime (fmu_glue/fmi3_runtime.c) -------------------------
    def _fmi3_table(self) -> list:
        """The FMI 3 variables as the runtime checks calls against them (:func:`.fmi3.table`)."""
        return fmi3.table(type(self))

    def _fmi3_set_array(self, vr: int, values) -> None:
        try:
            fmi3.set_array(self, vr, values)
        except BaseException as exc:  # noqa: BLE001
            self.invalid(f"fmi3SetFloat64: {_describe(exc)}")

    def _fmi3_get_array(self, vr: int) -> list:
        try:
            return fmi3.get_array(self, vr)
        except BaseException as exc:  # noqa: BLE001
            self.invalid(f"fmi3GetFloat64: {_describe(exc)}")
            return []

    # --- FMU state -----------------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            self.capture()
            state = {"__model__": type(self).__name__, "__version__": STATE_VERSION}
            state.update({v.name: getattr(self, v.name) for v in self.variables})
            for name in ("_step_size", "_problem", "_phase", *self._state_names):
                state[name] = _plain(getattr(self, name))
            t_next = self._port.t_next
            state["_t_next"] = None if math.isnan(t_next) else t_next
            noise = getattr(self, "_noise", None)  # a slave's measurement noise
            state["_rng_state"] = _plain(noise.get_state()) if noise is not None else None
            return state
        except BaseException as exc:  # noqa: BLE001
            self.invalid(f"fmi2GetFMUstate: {_describe(exc)}")
            return {"__invalid__": f"fmi2GetFMUstate failed: {_describe(exc)}"}

    def _state_problem(self, state: Any) -> str | None:
        return state_blob.problem(self, state)

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            problem = self._state_problem(state)
            if problem is not None:
                self.invalid(f"fmi2SetFMUstate: refused, {problem}; the instance is unchanged")
                return
            for name, value in state.items():
                if name not in ("_rng_state", "__model__", "__version__", "_t_next"):
                    setattr(self, name, _restore(value))
            self._port.t_next = math.nan if state["_t_next"] is None else float(state["_t_next"])
            if self._step_size is not None:
                self._port.k = self.model_steps(round(self._step_size / float(self.dt)))
            noise = getattr(self, "_noise", None)
            if noise is not None and state.get("_rng_state") is not None:
                noise.set_state(_restore(state["_rng_state"]))
            self._port.fast = False  # the next step goes the guarded way, and decides again
            self._port.settable = self._phase != "terminated"
            self.restored()
        except BaseException as exc:  # noqa: BLE001
            self.invalid(f"fmi2SetFMUstate: {_describe(exc)}")

    def restored(self) -> None:
        """Hook: push restored internal state into the model objects."""

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return state_blob.to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        return state_blob.from_bytes(data)


def _leave_sys_path(resources: Any) -> None:
    """Under pythonfmu's binary: take out the ``resources`` folder it put first on ``sys.path`` to
    import the slave module (it never takes it out: a host that instantiates many FMUs would
    keep every deleted extraction folder there). The slave's packages are imported by then and
    find their modules by their own ``__path__``; the native runtime leaves ``sys.path`` alone itself."""
    import os
    import sys

    if not resources or not os.path.isfile(os.path.join(str(resources), "slavemodule.txt")):
        return  # not an FMU's resources folder (pythonfmu's builder, which takes its folder out itself)
    if sys.path and os.path.normpath(str(sys.path[0])) == os.path.normpath(str(resources)):
        del sys.path[0]


def model_code() -> str:
    """What the FMU's compiled model modules became ("plant_fmu.model compiled", or why plain
    Python), from the loader in the FMU's private package; "" outside an FMU."""
    import sys

    native = getattr(sys.modules.get(__name__.split(".")[0]), "NATIVE", None)
    if not isinstance(native, dict):
        return ""
    return "; ".join(f"{name} {how}" for name, how in sorted(native.items()))


def _values_of(named_limits) -> tuple[Any, tuple[float, ...]]:
    """A function returning the values of the named attributes as a tuple, and 1/limit per name."""
    names = tuple(n for n, _ in named_limits)
    if len(names) == 1:
        name = names[0]

        def one(obj):
            return (getattr(obj, name),)

        getter = one
    else:
        getter = attrgetter(*names) if names else (lambda obj: ())
    return getter, tuple(1.0 / limit for _, limit in named_limits)


def _describe(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (KeyboardInterrupt)"
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
