"""The master's macro-step loop, compiled (``_cloop.c``), and when it serves.

``pip install`` builds ``orchestrator/cosim/_cloop.c`` as an optional extension. The master
then hands whole stretches of macro steps to it: the same copies, FMI calls and recording as
its Python loop, in the same order and with the same arithmetic (results equal bit for bit),
without the interpreter's and ctypes' cost per call, which is most of the master's share of
a step. The Python loop runs instead

* without the extension (no C compiler at install time; one that is there and cannot be used says so),
* with ``SUSPENSION_PYTHON_LOOP=1`` in the environment,
* when an input is a function of time (it is evaluated in Python every step),
* in the timing mode of the benchmarks (every FMI call wrapped in a clock), and
* for FMI functions that are not C functions (wrappers).

The GIL. The bundle's FMUs run their slaves in the master's own interpreter and take its GIL
for each call; their runtime says (:func:`.slave.gil_reentrant`) that it takes it in the calling
thread alone and waits on no other thread. When one FMU of a plan says so, the loop is called
holding the GIL (``ctypes.PyDLL``) and keeps it through the stretch for those FMUs: their calls
then only count the GIL, where taking and dropping it for every call (15 per est-P1 step) was about
7 % of the stepping thread's time in the GIL's mutex alone (measured, docs/speed.md). Every
other FMU's calls (set, step, get of one FMU together) are made with the GIL released, as the
Python loop's ctypes calls are: an FMU of another tool that waits on a thread of its own which
logs through the master's Python callback cannot deadlock. A plan of such FMUs alone is called
without the GIL (``ctypes.CDLL``). The loop lets the GIL go once per macro step, where a thread
that asked for it takes it; the CSV writer's thread in C never needs it. Ctrl-C is taken between
stretches, which end at every progress tick (1 % of the run) and after at most :data:`STRETCH` steps.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
from collections.abc import Sequence
from ctypes import addressof, c_double, c_int, c_longlong, c_void_p
from typing import Any

import numpy as np

from .loop import StepRecord

#: Environment variable that makes the master run its Python loop.
PYTHON_LOOP_ENV = "SUSPENSION_PYTHON_LOOP"
#: The version of ``_cloop.c`` this module calls (``suspension_cloop_version()``).
VERSION = 5
#: Most macro steps the C loop runs before the master looks at Ctrl-C again (about 40 ms of est-P1).
STRETCH = 1000

_LIB: list = []  # [the compiled extension as a ctypes library, or None], loaded once per process
_FN: list = []  # [(the C loop called without the GIL, the same called holding it) or None], resolved once


def _library():
    """The compiled extension (``_cloop.c``) as a ctypes library, or None: not built, or built from
    another version of ``_cloop.c`` (an editable install not rebuilt), which is not to be called.

    An extension that is there but cannot be used says so once per process (a RuntimeWarning naming
    the file and why): the master then runs its Python loop, with the same results, several times
    slower, which nobody should find out from the sidecar's ``master_loop`` alone."""
    if not _LIB:
        lib, origin, why = None, None, None
        try:
            spec = importlib.util.find_spec("orchestrator.cosim._cloop")
            if spec is not None and spec.origin and spec.origin.endswith((".so", ".pyd", ".dylib")):
                origin = spec.origin
                lib = ctypes.CDLL(origin)
                lib.suspension_cloop_version.restype = c_int
                built = lib.suspension_cloop_version()
                if built != VERSION:
                    lib, why = None, f"built from version {built} of _cloop.c, this code calls version {VERSION}"
        except (OSError, AttributeError, ImportError) as exc:
            lib, why = None, str(exc) or type(exc).__name__
        if why is not None:
            import warnings

            warnings.warn(f"{origin or 'orchestrator.cosim._cloop'}: the master's compiled loop cannot be used ({why}); "
                          "it runs its Python loop instead (the same results, several times slower). Rebuild "
                          "the extension: pip install . again (pip install -e . for a checkout)",
                          RuntimeWarning, stacklevel=2)
        _LIB.append(lib)
    return _LIB[0]


def _loop_functions():
    """(the C loop called with the GIL released, the same called holding it), or None."""
    if not _FN:
        lib = _library()
        fns = None
        if lib is not None:
            fns = (lib.suspension_steps, ctypes.PyDLL(lib._name).suspension_steps)
            for fn in fns:
                fn.restype = c_longlong
                fn.argtypes = ([c_longlong, c_longlong, c_double, c_int, c_int, c_longlong] + [c_void_p] * 21
                               + [c_longlong, c_longlong, c_void_p, c_void_p])
        _FN.append(fns)
    return _FN[0]


def steps_function():
    """The C loop (a ctypes function, called with the GIL released), or None when it is not built or
    is switched off."""
    if os.environ.get(PYTHON_LOOP_ENV, "").strip() not in ("", "0"):
        return None
    fns = _loop_functions()
    return fns[0] if fns else None


def available() -> bool:
    return steps_function() is not None


def _function_address(fn: Any) -> int | None:
    try:
        return ctypes.cast(fn, c_void_p).value
    except (ctypes.ArgumentError, TypeError):
        return None


def _pointer(obj: Any) -> int:
    if obj is None:
        return 0
    if isinstance(obj, int):
        return obj
    if isinstance(obj, c_void_p):
        return obj.value or 0
    return addressof(obj)


class CompiledPlan:
    """The loop's records (:class:`~orchestrator.cosim.loop.StepRecord`, one per FMU, in stepping
    order) as the C loop's arrays."""

    def __init__(self, fn, records: Sequence[StepRecord], rows: np.ndarray, col_src, h: float, jacobi: bool):
        self._fn = fn
        self.names = [r.name for r in records]
        self.calls = [r.calls for r in records]
        ptrs = lambda xs: np.array(xs, dtype=np.uintp)  # noqa: E731
        ints = lambda xs: np.array(xs, dtype=np.int64)  # noqa: E731
        held = any(r.gil_reentrant for r in records)
        if held:  # the GIL kept through the stretch, let go around the others' calls
            self._fn = _loop_functions()[1]
        release = [int(held and not r.gil_reentrant) for r in records]
        self.holds_gil = held
        comps, sets, steps, gets, kinds = [], [], [], [], []
        in_vr, n_in, in_val, out_vr, n_out, out_val = [], [], [], [], [], []
        cp_start, cp_dst, cp_src = [0], [], []
        cv_start, cv_dst, cv_src, cv_a, cv_b = [0], [], [], [], []
        for r in records:
            if r.manipulators:
                raise ValueError("an input is a function of time")
            addrs = [_function_address(f) for f in (r.c_calls or (r.set_real, r.do_step, r.get_real))]
            if None in addrs or r.fmi not in (2, 3):
                raise ValueError("an FMI function is not a C function")
            kinds.append(r.fmi)
            ni, no = r.n_in, r.n_out
            sets.append(addrs[0])
            steps.append(addrs[1])
            gets.append(addrs[2])
            comps.append(_pointer(r.component))
            in_vr.append(_pointer(r.in_vr) if ni else 0)
            n_in.append(ni)
            in_val.append(_pointer(r.in_val) if ni else 0)
            out_vr.append(_pointer(r.out_vr) if no else 0)
            n_out.append(no)
            out_val.append(_pointer(r.out_val) if no else 0)
            base = _pointer(r.in_val) if ni else 0
            for k, src, j in r.copies:
                cp_dst.append(base + 8 * k)
                cp_src.append(addressof(src) + 8 * j)
            cp_start.append(len(cp_dst))
            for k, src, j, a, b in r.conversions:
                cv_dst.append(base + 8 * k)
                cv_src.append(addressof(src) + 8 * j)
                cv_a.append(float(a))
                cv_b.append(float(b))
            cv_start.append(len(cv_dst))
        if not (rows.flags.c_contiguous and rows.dtype == np.float64):
            raise ValueError("the result table is not a C-contiguous float64 array")
        self._rows = rows
        self._arrays = [ptrs(comps), ints(kinds), ints(release), ptrs(sets), ptrs(steps), ptrs(gets), ptrs(in_vr),
                        ints(n_in), ptrs(in_val), ptrs(out_vr), ints(n_out), ptrs(out_val), ints(cp_start),
                        ptrs(cp_dst), ptrs(cp_src), ints(cv_start), ptrs(cv_dst), ptrs(cv_src),
                        np.array(cv_a, dtype=np.float64), np.array(cv_b, dtype=np.float64)]
        self._cols = ptrs([addressof(buf) + 8 * j for buf, j in col_src])
        self._fail = np.zeros(3, dtype=np.int64)
        self._args = (float(h), int(bool(jacobi)), int(held), len(records), *(a.ctypes.data for a in self._arrays),
                      rows.ctypes.data)
        self._tail = (rows.shape[1], self._cols.ctypes.data, self._fail.ctypes.data)

    def run(self, n0: int, n1: int, row0: int = 0) -> tuple[int, tuple[str, str, int] | None]:
        """Macro steps n0 .. n1-1, tick m recorded in row m - row0 of the table (ticks n0+1 .. n1 must
        fit in it, unless it has no columns): (steps done, None) or (the failed step, (instance, call, status))."""
        if self._rows.shape[1] and not (0 <= n0 + 1 - row0 and n1 - row0 < self._rows.shape[0]):
            raise ValueError(f"ticks {n0 + 1} .. {n1} do not fit in the table from tick {row0}")
        done = self._fn(n0, n1, *self._args, row0, *self._tail)
        if done < n1:
            i, call, status = (int(v) for v in self._fail)
            return int(done), (self.names[i], self.calls[i][call], status)
        return int(done), None


def compile_plan(records: Sequence[StepRecord], rows: np.ndarray, col_src, h: float,
                 jacobi: bool) -> CompiledPlan | None:
    """The records for the C loop, or None where the Python loop must run them (see the module)."""
    fn = steps_function()
    if fn is None:
        return None
    try:
        return CompiledPlan(fn, records, rows, col_src, h, jacobi)
    except ValueError:
        return None
