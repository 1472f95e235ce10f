"""One instantiated FMU as the master drives it: fmpy's ``FMU2Slave`` for the lifecycle calls,
the library's raw ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` with preallocated value-reference
and value arrays for the macro steps; an FMI 3 FMU likewise (:class:`Slave3`: ``FMU3Slave``, the raw
``fmi3SetFloat64``/``fmi3DoStep``/``fmi3GetFloat64``). :func:`make_slave` picks by the model description.
"""

from __future__ import annotations

import contextlib
import time as _time
from collections.abc import Callable, Sequence
from ctypes import byref, c_bool, c_double, c_uint
from typing import Any

from .fmi3 import array_size, array_values, is_element, is_fmi3
from .system import InstanceSpec
from .values import fmi_value


class StepRefused(Exception):
    """An FMI call of ``instance`` answered worse than a warning (``status``: 2 discard, 3 error, 4 fatal)."""

    def __init__(self, instance: str, call: str, status: int = 3):
        label = ["ok", "warning", "discard", "error", "fatal"][min(status, 4)]
        super().__init__(f"{instance}: {call} returned {label}")


@contextlib.contextmanager
def refusal_names(instance: str):
    """An FMI call refused inside (fmpy's FMICallException) becomes one that names ``instance``."""
    from fmpy.fmi1 import FMICallException

    try:
        yield
    except FMICallException as exc:
        raise StepRefused(instance, exc.function, exc.status) from None


#: The symbol by which the bundle's runtime (fmu_glue/fmi2_runtime.c) says that the calls of a step
#: take the GIL in the calling thread alone and wait on no other thread.
GIL_REENTRANT_SYMBOL = "suspension_runtime_gil_reentrant"


def gil_reentrant(dll) -> bool:
    """Whether the FMU's binary (a ctypes library) exports :data:`GIL_REENTRANT_SYMBOL`: the compiled
    loop may then call it with the GIL held (:mod:`.cloop`). Any other FMU is called with it released."""
    try:
        getattr(dll, GIL_REENTRANT_SYMBOL)
    except AttributeError:
        return False
    return True


class Slave:
    """One instantiated FMU with preallocated value-reference arrays (raw fmi2 calls)."""

    #: The FMI version of its calls (the loops call FMI 3 functions with their own arguments).
    fmi = 2
    #: The names of its three per-step calls, for messages.
    calls = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")

    def __init__(self, spec: InstanceSpec, md, unzip_dir: str, callbacks):
        from fmpy.fmi2 import FMU2Slave

        self.name = spec.name
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec.name)
        try:
            self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        except Exception:  # fmpy raises a bare Exception; the slave's log says why
            raise StepRefused(self.name, "fmi2Instantiate") from None
        self.in_vr = self.in_val = self.out_vr = self.out_val = None
        # fmpy wraps every call in Python for logging; the loop calls the library directly
        dll = self.fmu.dll
        self.raw_set, self.raw_get, self.raw_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
        self.gil_reentrant = gil_reentrant(dll)

    def prepare(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """The value-reference and value arrays of the Real ``inputs`` set and ``outputs`` read every step."""
        self.inputs, self.outputs = list(inputs), list(outputs)
        self.in_vr = (c_uint * len(inputs))(*[self.vars[n].valueReference for n in inputs])
        self.in_val = (c_double * len(inputs))()
        self.out_vr = (c_uint * len(outputs))(*[self.vars[n].valueReference for n in outputs])
        self.out_val = (c_double * len(outputs))()
        self.n_in, self.n_out = len(inputs), len(outputs)

    def set_parameter(self, name: str, value: Any, where: str) -> None:
        """Set a parameter (or a fixed input) of any FMI type, checked by :func:`.values.fmi_value`."""
        var = self.vars[name]
        vr = [var.valueReference]
        converted = fmi_value(var.type, value, f"{where}: {self.name}.{name}")
        {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
         "String": self.fmu.setString}[var.type](vr, [converted])

    def begin_initialisation(self, start_time: float = 0.0) -> None:
        """``fmi2SetupExperiment`` at ``start_time`` and ``fmi2EnterInitializationMode``."""
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()

    def push(self) -> None:
        """``fmi2SetReal`` of the input array."""
        if self.n_in and self.raw_set(self.fmu.component, self.in_vr, self.n_in, self.in_val) > 1:
            raise StepRefused(self.name, "fmi2SetReal")

    def pull(self) -> None:
        """``fmi2GetReal`` into the output array."""
        if self.n_out and self.raw_get(self.fmu.component, self.out_vr, self.n_out, self.out_val) > 1:
            raise StepRefused(self.name, "fmi2GetReal")


class Slave3(Slave):
    """One instantiated FMI 3 co-simulation FMU: fmpy's ``FMU3Slave`` for the lifecycle calls, the raw
    ``fmi3SetFloat64``/``fmi3DoStep``/``fmi3GetFloat64`` for the macro steps. Its messages go to
    ``log(instance, status, category, message)`` (bytes, as the FMI 2 logger hands them on)."""

    fmi = 3
    calls = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")

    def __init__(self, spec: InstanceSpec, md, unzip_dir: str, log: Callable):
        from fmpy.fmi3 import FMU3Slave

        self.name = spec.name
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec.name)
        name = spec.name.encode("utf-8")

        def message(env, status, category, text):  # FMI 3 hands no instance name: this slave's own
            log(name, status, category, text)

        try:
            self.fmu.instantiate(loggingOn=True, logMessage=message)
        except Exception:  # fmpy raises a bare Exception; the slave's log says why
            raise StepRefused(self.name, "fmi3InstantiateCoSimulation") from None
        self.in_vr = self.in_val = self.out_vr = self.out_val = None
        dll = self.fmu.dll
        self.raw_set, self.raw_get, self.raw_step = dll.fmi3SetFloat64, dll.fmi3GetFloat64, dll.fmi3DoStep
        self.gil_reentrant = gil_reentrant(dll)
        self._flags = (c_bool * 3)()  # fmi3DoStep's eventHandlingNeeded, terminateSimulation, earlyReturn
        self._last = c_double()  # and lastSuccessfulTime
        self._out_args = (byref(self._flags, 0), byref(self._flags, 1), byref(self._flags, 2), byref(self._last))

    def begin_initialisation(self, start_time: float = 0.0) -> None:
        """``fmi3EnterInitializationMode`` at ``start_time``."""
        self.fmu.enterInitializationMode(startTime=start_time)

    def set_parameter(self, name: str, value: Any, where: str) -> None:
        """Set a parameter (or a fixed input): a scalar of any FMI 3 type the master sets, a whole Float64
        array (a list, or numbers in a string), or one element of one by its FMI 2 name (``k_lqr_1``)."""
        var = self.vars[name]
        label = f"{where}: {self.name}.{name}"
        if is_element(var):
            size = var.size
            values = list(self.fmu.getFloat64([var.valueReference], nValues=size))
            values[var.index] = fmi_value("Real", value, label)
            self.fmu.setFloat64([var.valueReference], values)
            return
        size = array_size(var)
        if size is not None:
            self.fmu.setFloat64([var.valueReference], array_values(value, size, label))
            return
        converted = fmi_value(var.type, value, label)
        {"Real": self.fmu.setFloat64, "Integer": self.fmu.setInt32, "Boolean": self.fmu.setBoolean,
         "String": self.fmu.setString}[var.type]([var.valueReference], [converted])

    def set_real3(self, component, vr, n, values) -> int:
        """``fmi3SetFloat64`` in the FMI 2 form ``(component, vr, n, values)`` (the Python loop's)."""
        return self.raw_set(component, vr, n, values, n)

    def get_real3(self, component, vr, n, values) -> int:
        """``fmi3GetFloat64`` in the FMI 2 form (the Python loop's)."""
        return self.raw_get(component, vr, n, values, n)

    def do_step3(self, component, t, h, no_set_prior) -> int:
        """``fmi3DoStep`` in the FMI 2 form ``(component, t, h, noSetFMUStatePriorToCurrentPoint)``."""
        return self.raw_step(component, t, h, no_set_prior, *self._out_args)

    def push(self) -> None:
        """``fmi3SetFloat64`` of the input array."""
        if self.n_in and self.raw_set(self.fmu.component, self.in_vr, self.n_in, self.in_val, self.n_in) > 1:
            raise StepRefused(self.name, "fmi3SetFloat64")

    def pull(self) -> None:
        """``fmi3GetFloat64`` into the output array."""
        if self.n_out and self.raw_get(self.fmu.component, self.out_vr, self.n_out, self.out_val, self.n_out) > 1:
            raise StepRefused(self.name, "fmi3GetFloat64")


def make_slave(spec: InstanceSpec, md, unzip_dir: str, callbacks, log: Callable) -> Slave:
    """The slave of an FMU by its model description's FMI version: :class:`Slave` (FMI 2, ``callbacks``)
    or :class:`Slave3` (FMI 3, ``log``)."""
    if is_fmi3(md):
        return Slave3(spec, md, unzip_dir, log)
    return Slave(spec, md, unzip_dir, callbacks)


def timed(slave: Any, fn: Callable) -> Callable:
    """``fn`` with the wall time inside it added to ``slave.time_in_fmu`` (and the calls counted)."""
    clock = _time.perf_counter
    slave.time_in_fmu = getattr(slave, "time_in_fmu", 0.0)
    slave.fmi_calls = getattr(slave, "fmi_calls", 0)

    def call(*args):
        t0 = clock()
        status = fn(*args)
        slave.time_in_fmu += clock() - t0
        slave.fmi_calls += 1
        return status

    return call
