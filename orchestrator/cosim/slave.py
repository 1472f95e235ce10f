"""One instantiated FMU as the master drives it: fmpy's ``FMU2Slave`` for the lifecycle calls,
the library's raw ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` with preallocated value-reference
and value arrays for the macro steps.
"""

from __future__ import annotations

import contextlib
import time as _time
from collections.abc import Callable, Sequence
from ctypes import c_double, c_uint
from typing import Any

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


class Slave:
    """One instantiated FMU with preallocated value-reference arrays (raw fmi2 calls)."""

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

    def push(self) -> None:
        """``fmi2SetReal`` of the input array."""
        if self.n_in and self.raw_set(self.fmu.component, self.in_vr, self.n_in, self.in_val) > 1:
            raise StepRefused(self.name, "fmi2SetReal")

    def pull(self) -> None:
        """``fmi2GetReal`` into the output array."""
        if self.n_out and self.raw_get(self.fmu.component, self.out_vr, self.n_out, self.out_val) > 1:
            raise StepRefused(self.name, "fmi2GetReal")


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
