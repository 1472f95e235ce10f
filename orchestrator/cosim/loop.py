"""The macro-step loop's data and its Python form.

:class:`StepRecord` is what the loop needs of one slave, resolved before the first step: its
component, its three per-step FMI functions (FMI 2 or FMI 3), its value arrays, where each of its inputs comes
from (a copy of a source output, a unit conversion ``a * v + b`` of one, or a time function)
and its name for messages. The same records feed both loops: the compiled one
(:mod:`.cloop`, ``_cloop.c``) and :class:`PythonLoop` here, which do the same copies, FMI
calls and recording in the same order with the same arithmetic (results equal bit for bit).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from ctypes import memmove
from dataclasses import dataclass
from typing import Any

from .recording import Blocks


@dataclass(slots=True)
class StepRecord:
    """One slave as the macro-step loop drives it (one per slave, in stepping order)."""

    name: str
    component: Any  # the fmi2Component
    set_real: Callable  # fmi2SetReal(component, vr, n, values) -> status (maybe wrapped in a clock)
    do_step: Callable  # fmi2DoStep(component, t, h, noSetFMUStatePriorToCurrentPoint) -> status
    get_real: Callable  # fmi2GetReal(component, vr, n, values) -> status
    in_vr: Any  # c_uint array of the inputs set every step
    n_in: int
    in_val: Any  # c_double array of their values
    out_vr: Any  # c_uint array of the outputs read every step
    n_out: int
    out_val: Any  # c_double array of their values (what inputs and columns read from)
    #: (input slot, source output array, index in it): v_in = v_out
    copies: Sequence[tuple[int, Any, int]] = ()
    #: (input slot, source output array, index in it, a, b): v_in = a * v_out + b
    conversions: Sequence[tuple[int, Any, int, float, float]] = ()
    #: (input slot, time function): v_in = fn(t_n)
    manipulators: Sequence[tuple[int, Callable[[float], float]]] = ()
    #: the FMI version of the calls; an FMI 3 slave's three callables above take the FMI 2 arguments
    #: (:class:`~orchestrator.cosim.slave.Slave3`), ``c_calls`` are its raw fmi3 functions for the compiled loop
    fmi: int = 2
    c_calls: tuple | None = None
    #: the names of the three calls, for messages
    calls: tuple[str, str, str] = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
    #: its calls may be made with the GIL held (the bundle's runtime says so: :func:`.slave.gil_reentrant`)
    gil_reentrant: bool = False


class PythonLoop:
    """The macro steps in Python over ``records`` (the compiled loop does the same, :mod:`.cloop`)."""

    def __init__(self, records: Sequence[StepRecord], rec: Blocks, h: float, jacobi: bool):
        self.records, self.rec, self.h, self.jacobi = list(records), rec, h, jacobi

    def run(self, n0: int, n1: int, row0: int = 0) -> tuple[int, tuple[str, str, int] | None]:
        """Macro steps n0 .. n1-1, tick m recorded in row m - row0 (``rec.done`` follows every tick):
        (n1, None), or (the failed step, (instance, call, status)) as :meth:`.cloop.CompiledPlan.run`."""
        rec, h, jacobi, records = self.rec, self.h, self.jacobi, self.records
        rows, blocks, col_src = rec.rows, rec.copies, rec.col_src
        base, stride = rows.ctypes.data, rows.strides[0]
        for n in range(n0, n1):
            t = n * h
            for r in records:
                in_val, comp = r.in_val, r.component
                for k, src, j in r.copies:
                    in_val[k] = src[j]
                for k, src, j, a, b in r.conversions:
                    in_val[k] = a * src[j] + b
                for k, fn in r.manipulators:
                    in_val[k] = fn(t)
                if r.n_in and (status := r.set_real(comp, r.in_vr, r.n_in, in_val)) > 1:
                    return n, (r.name, r.calls[0], status)
                if not jacobi:
                    status = r.do_step(comp, t, h, 1)
                    if status > 1:
                        return n, (r.name, r.calls[1], status)
                    if r.n_out and (status := r.get_real(comp, r.out_vr, r.n_out, r.out_val)) > 1:
                        return n, (r.name, r.calls[2], status)
            if jacobi:
                for r in records:
                    status = r.do_step(r.component, t, h, 1)
                    if status > 1:
                        return n, (r.name, r.calls[1], status)
                for r in records:
                    if r.n_out and (status := r.get_real(r.component, r.out_vr, r.n_out, r.out_val)) > 1:
                        return n, (r.name, r.calls[2], status)
            i = n + 1 - row0
            if blocks is not None:
                row = base + i * stride
                for offset, src, size in blocks:
                    memmove(row + offset, src, size)
            else:
                row = rows[i]
                for k, (src, j) in enumerate(col_src):
                    row[k] = src[j]
            rec.done = n + 1
        return n1, None
