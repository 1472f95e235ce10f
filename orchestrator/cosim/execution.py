"""The execution: one run of a system, with Gauss-Seidel (in a stated order) or Jacobi at integer
ticks of a fixed step, in four phases: instantiate, initialise, step, finish.

Semantics of one macro step n → n+1 (docs/timing.md): every slave's outputs at ``t_n``
are what its last ``doStep`` (or initialisation) left. *Jacobi*: all inputs are set from
the outputs at ``t_n``, then every slave steps. *Gauss-Seidel*: slaves step one after the
other in ``order``; before its step a slave's inputs are set from the newest outputs, which
are already at ``t_{n+1}`` for the slaves earlier in the order. With the order
``controller, plant, actuator, road`` this is exactly the reference simulator's ``held``
coupling: the controller's demand acts over the step in which it was computed, the plant
feels the actuator force and the road sampled at ``t_n``.

Observers record (:mod:`.recording`); manipulators drive inputs (time functions,
:func:`~orchestrator.cosim.values.time_function`); the algorithm (:mod:`.loop`, :mod:`.cloop`)
does neither. The process-wide work-arounds a run needs of fmpy and pythonfmu are in
:mod:`.workarounds`.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import sys
import tempfile
import time as _time
from collections.abc import Callable, Sequence
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from plant_fmu.errors import InputError

from . import cloop
from .fmu_lookup import file_sha256, fmu_origin
from .loop import PythonLoop, StepRecord
from .recording import BLOCK_TICKS, Blocks, Recorder, block_copies, frame
from .slave import Slave, StepRefused, make_slave, refusal_names, timed
from .system import Connection, System, split_ref
from .system_check import SystemCheck, check
from .values import time_function
from .workarounds import (
    STOP_SIGNALS,
    Terminated,
    forget_stale_modules,
    process_logger,
    release_at_exit,
    route_log,
    sigint_as_flag,
    stop_routing,
)

if TYPE_CHECKING:  # a run streamed to recorders makes no table: pandas is imported where one is made
    import pandas as pd

#: Largest table of recorded signals a run held in memory may allocate (bytes); longer runs are
#: refused up front (a run streamed to recorders holds one block, whatever its length).
MAX_RESULT_BYTES = int(float(os.environ.get("SUSPENSION_MAX_RESULT_GB", "4")) * 2**30)


#: A slave's message that says when it failed ("... at t = 0.002 s: the model diverged").
_NAMES_A_TIME = re.compile(r"\bat t = [-+0-9.eE]+ s\b")


class CoSimulationError(RuntimeError):
    """A slave refused a call (Discard, Error, Fatal): the run stopped at ``time``.

    ``result`` holds the signals recorded up to the last completed tick (a run held in memory;
    None for a run streamed to recorders, which received those ticks); ``ticks`` counts them.
    """

    def __init__(self, message: str, time: float, result: pd.DataFrame | None, ticks: int = 0):
        super().__init__(message)
        self.time = time
        self.result = result
        self.ticks = ticks if result is None else len(result)

    def __reduce__(self):  # picklable from a worker process (the partial result stays there)
        return type(self), (str(self), self.time, None)


class CoSimulationInterrupted(CoSimulationError):
    """Ctrl-C (or SIGTERM, SIGHUP: ``signum``) during a run: ``result`` holds the ticks completed so far."""

    def __init__(self, message: str, time: float, result: pd.DataFrame | None, ticks: int = 0, signum: int = 2):
        super().__init__(message, time, result, ticks)
        self.signum = signum

    def __reduce__(self):  # from a worker process with its signal
        return type(self), (str(self), self.time, None, self.ticks, self.signum)


#: For tests only (docs/tests.md): ``SUSPENSION_TEST_HOLD=TICK:FILE`` makes the first run, of any
#: process, whose stretch of ticks ends at or past TICK write ``<pid> <tick>`` into FILE and wait
#: there until FILE is removed or a signal asks the run to stop; a run that finds FILE written by
#: another goes on. Read once per run, looked at once per stretch: never inside the steps.
TEST_HOLD_ENV = "SUSPENSION_TEST_HOLD"


def _test_hold() -> tuple[int, Path] | None:
    """(tick, file) of :data:`TEST_HOLD_ENV`, or None (not set, or not ``TICK:FILE``)."""
    tick, sep, file = os.environ.get(TEST_HOLD_ENV, "").partition(":")
    try:
        return (int(tick), Path(file)) if sep and file else None
    except ValueError:
        return None


def _hold_at(n: int, file: Path, stop_requested: list[int]) -> None:
    """Tick ``n`` reached: announce it in ``file`` (created whole, or not at all if another run has it)
    and wait until ``file`` is removed or ``stop_requested`` is set (a signal)."""
    tmp = file.with_name(f".{file.name}.{os.getpid()}")
    try:
        tmp.write_text(f"{os.getpid()} {n}\n", encoding="ascii")
        os.link(tmp, file)  # whole, and only the first run's
    except FileExistsError:
        return
    finally:
        tmp.unlink(missing_ok=True)
    while file.exists() and not stop_requested:
        _time.sleep(0.005)


def _needed_to_run(name: str) -> bool:
    """Whether an FMU's member is extracted for a run: all but its documentation, its sources and the binaries of
    other platforms (fewer files to write and, at the end, to remove: each folder removed costs milliseconds on
    some file systems)."""
    import fmpy

    top, _, rest = name.partition("/")
    if top in ("documentation", "sources"):
        return False
    return top != "binaries" or rest.partition("/")[0] in (fmpy.platform, fmpy.platform_tuple)


def _extract(extract: Callable[..., str], fmu: Path, folder: Path) -> str:
    """``fmu`` extracted into ``folder`` by fmpy's ``extract`` (what a run needs of it: :func:`_needed_to_run`);
    a damaged archive (a corrupt deflate stream, a wrong CRC, a truncated member) is an InputError naming the
    file, not an internal error."""
    import zipfile
    import zlib

    try:
        return extract(str(fmu), unzipdir=str(folder), include=_needed_to_run)
    except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise InputError(f"{fmu}: broken zip archive ({exc}); the FMU file is damaged: copy it, or build or "
                         "export it, again") from None


@dataclass(repr=False)
class RunResult:
    """``data``: the signals (``time`` and one column per recorded output) of a run held in memory,
    None for a run streamed to recorders; ``meta``: what the sidecar records; ``kpis``: every KPI of
    the run with its unit (:class:`~orchestrator.analysis.kpis.KpiValues`, computed block by
    block as the run goes, the numbers ``suspension run`` writes), None if the run lacks the
    plant/actuator signals. The units of the columns: :attr:`units` (also ``data.attrs["units"]``)."""

    data: pd.DataFrame | None
    meta: dict
    kpis: Any = None

    @property
    def units(self) -> dict[str, str]:
        """Column → unit (``time``: ``s``), from the FMUs' model descriptions (``""`` where none is declared)."""
        return dict(self.meta.get("units", {}))

    def __repr__(self) -> str:
        from .display import result_text

        return result_text(self)

    def _repr_html_(self) -> str:
        from .display import result_html

        return result_html(self)


def recorded(mds: dict[str, Any], record: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """``(instance, variable)`` of every signal a run of the instances ``mds`` (model descriptions by
    instance) records: ``record``, or every Real output, in the order of the result's columns."""
    if record is not None:
        return [split_ref(r, "record") for r in record]
    return [(name, v.name) for name, md in mds.items() for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]


class Execution:
    """Slaves, one algorithm, observers: ``Execution(system).run(stop_time)``.

    :meth:`run` goes through the phases :meth:`_instantiate` (the FMUs extracted and
    instantiated, their inputs wired), :meth:`_initialise` (parameters and fixed inputs, the
    initialisation left in dependency order, tick 0 recorded), :meth:`_step` (the macro steps,
    compiled where it can) and :meth:`_finish` (every slave terminated and freed, whatever
    happened before).

    ``checked`` is what :func:`~orchestrator.cosim.system_check.check` found for ``system`` (a
    prepared run, :mod:`.prepare`, hands it on); without it the system is checked here.
    """

    def __init__(self, system: System, record: Sequence[str] | None = None,
                 progress: Callable[[float, float], None] | None = None, timing: bool = False,
                 block_ticks: int = BLOCK_TICKS, checked: SystemCheck | None = None):
        found = checked if checked is not None else check(system)
        if found.problems:
            raise InputError("\n".join(found.problems))
        self._mds, self.warnings, self._conversions = found.mds, list(found.warnings), found.conversions
        self.system = system
        self.record = record
        self.progress = progress
        self.timing = timing  # accumulate wall time inside each slave's FMI calls (benchmarks)
        self.loop_kind: str | None = None  # "compiled" or "python": which macro-step loop ran
        self.log: list[tuple[str, int, str]] = []
        self.block_ticks = int(block_ticks)
        self._slaves: dict[str, Slave] = {}
        self._rec: Blocks | None = None

    # the process-wide logger hands this the messages of this run's FMUs
    def _logger(self, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.log.append((instance.decode("utf-8", "replace") if instance else "?", int(status), text))

    def units(self) -> dict[str, str]:
        """``time`` and every recorded signal → its unit, as the FMUs' model descriptions declare it
        (a variable's own ``unit``, else its type's; ``""`` where none is declared)."""
        out = {"time": "s"}
        for inst, var in self._recorded():
            v = next((x for x in self._mds[inst].modelVariables if x.name == var), None)
            unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit", None)
            out[f"{inst}.{var}"] = unit or ""
        return out

    def columns(self) -> list[str]:
        """The recorded signals' names (``instance.variable``), in the order of the result's columns."""
        return [f"{i}.{v}" for i, v in self._recorded()]

    def run(self, stop_time: float, recorders: Sequence[Recorder] = ()) -> RunResult:
        """Co-simulate from 0 to ``stop_time`` (s).

        Without ``recorders`` the signals are held in memory and returned as ``data`` (a short
        run). With them, the run is streamed: the signals go to the recorders in blocks of
        ``block_ticks`` ticks as the run goes (memory flat in the run length) and ``data`` is None.
        Either way the KPIs are computed from those blocks as the run goes (a
        :class:`~orchestrator.analysis.kpis.KpiRecorder` among ``recorders`` is the one used):
        the result's ``kpis``, the same numbers in memory and streamed.
        """
        from fmpy.fmi1 import FMICallException

        from orchestrator.analysis.kpis import KpiRecorder, comfort_filter_valid

        n_steps = self._ticks(stop_time)
        streamed = bool(recorders)
        if not streamed:
            self._check_memory(stop_time, n_steps)
        kpis = next((r for r in recorders if isinstance(r, KpiRecorder)), None)
        self._watchers: list[Recorder] = []  # see the blocks of a run held in memory, as a streamed run's recorders
        if kpis is None:
            kpis = KpiRecorder(comfort=comfort_filter_valid(self.system.step))
            if streamed:
                recorders = [*recorders, kpis]
            else:
                self._watchers.append(kpis)
        self._watched = 0  # the first tick the watchers have not seen
        self._stop_time = stop_time
        self._slaves, self._rec, self._records = {}, None, {}
        self._log_key = self._tmp = None
        stop_requested: list[int] = []
        restore_signals = sigint_as_flag(stop_requested)
        t_wall = _time.perf_counter()
        try:
            self._instantiate()
            self._initialise(n_steps, recorders)
            self._step(n_steps, stop_requested)
            self._watch(n_steps, last=True)
            self._rec.finish(n_steps)
        except KeyboardInterrupt as exc:
            signum = exc.signum if isinstance(exc, Terminated) else (stop_requested[-1] if stop_requested else 2)
            raise self._interrupted(signum) from None
        except (FMICallException, StepRefused) as exc:
            # the message of a slave, once: our FMUs name their instance themselves (for any host's log)
            msgs = "; ".join(dict.fromkeys(m if m.startswith(f"{i}: ") else f"{i}: {m}"
                                           for i, st, m in self.log if st >= 2))
            msgs = msgs or "no message from the slave"
            if "interrupted (KeyboardInterrupt)" in msgs:  # the signal landed inside a slave
                raise self._interrupted(stop_requested[-1] if stop_requested else 2) from None
            t_fail, (partial, ticks) = self._t_done(), self._partial()
            # one time in the message: the slave's own where it names the time it failed at
            when = "" if _NAMES_A_TIME.search(msgs) else f" at t = {t_fail:.6g} s"
            who = f"{str(exc).partition(':')[0]}: "
            if msgs.startswith(who) and msgs.count(who) == 1:  # the refusing slave's own message: named once
                msgs = msgs[len(who):]
            raise CoSimulationError(f"co-simulation stopped{when}: {exc} ({msgs})", t_fail,
                                    partial, ticks) from None
        finally:
            restore_signals()
            self._finish()
        meta = self._meta(stop_time, n_steps, streamed, _time.perf_counter() - t_wall)
        data = None if streamed else frame(self._rec.rows, self.system.step, self._recorded())
        if data is not None:
            data.attrs["units"] = dict(meta["units"])
        values = kpis.kpis  # KpiValues, or None without the plant/actuator signals
        if values is not None and all(math.isfinite(v) for v in values.values()):
            meta["kpis"] = dict(values)  # what a sidecar records (a diverged run's are on the result only)
        return RunResult(data, meta, values)

    # --- the phases ------------------------------------------------------------------------

    def _instantiate(self) -> None:
        """Every FMU extracted once and instantiated with this run's callbacks; the inputs each
        slave sets every step wired to their sources (:class:`~orchestrator.cosim.loop.StepRecord`)."""
        from fmpy import calloc, extract, free
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions
        from fmpy.logging import addLoggerProxy

        system = self.system
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = process_logger()
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._log_key = route_log(self._logger)
        callbacks.componentEnvironment = self._log_key  # routes this run's messages to self._logger
        addLoggerProxy(byref(callbacks))
        self._callbacks = callbacks  # keep alive while the slaves live
        from orchestrator.results import writer_tag  # named for this process: a later run removes it if it is killed

        self._tmp = Path(tempfile.mkdtemp(prefix=f"suspension-cosim-{writer_tag()}-"))
        self.log.extend(("master", 1, w) for w in self.warnings)
        unzipped: dict[Path, str] = {}
        for name, spec in system.instances.items():
            if spec.fmu not in unzipped:
                unzipped[spec.fmu] = _extract(extract, spec.fmu, self._tmp / f"{len(unzipped)}")
                forget_stale_modules(Path(unzipped[spec.fmu]))
            release_at_exit()
            self._slaves[name] = make_slave(spec, self._mds[name], unzipped[spec.fmu], callbacks, self._logger)
        self._wire()

    def _wire(self) -> None:
        """Which inputs each slave sets every step (connected ones, then time functions) and which
        outputs it reads (recorded or connected); where each input comes from."""
        system, slaves = self.system, self._slaves
        self._feeds: dict[str, list[tuple[str, Connection]]] = {n: [] for n in slaves}
        for c in system.connections:
            self._feeds[c.target[0]].append((c.target[1], c))
        manip: dict[str, list[tuple[str, Callable[[float], float]]]] = {n: [] for n in slaves}
        self._fixed: dict[str, list[tuple[str, Any]]] = {n: [] for n in slaves}
        for (inst, var), value in system.inputs.items():
            fn = time_function(value, f"{system.source}: inputs.{inst}.{var}")
            (manip[inst].append((var, fn)) if fn else self._fixed[inst].append((var, value)))
        columns = self._recorded()
        for name, s in slaves.items():
            ins = [v for v, _ in self._feeds[name]] + [v for v, _ in manip[name]]
            outs = [c[1] for c in columns if c[0] == name]
            outs += dict.fromkeys(c.source[1] for c in system.connections if c.source[0] == name  # each once
                                  and c.source[1] not in outs)
            s.prepare(ins, outs)
        self._records: dict[str, StepRecord] = {}
        for name, s in slaves.items():
            # per fed input: (input slot, source output array, index in it), and for connections whose
            # units convert also (a, b) of v_in = a * v_out + b
            copies, conversions = [], []
            for k, (_, c) in enumerate(self._feeds[name]):
                src = slaves[c.source[0]]
                hop = (k, src.out_val, src.outputs.index(c.source[1]))
                if c in self._conversions:
                    conversions.append((*hop, *self._conversions[c]))
                else:
                    copies.append(hop)
            first = len(self._feeds[name])  # time functions come after the connected inputs
            raw = (s.raw_set, s.raw_step, s.raw_get)
            own = (s.set_real3, s.do_step3, s.get_real3) if s.fmi == 3 else raw  # FMI 3 in the FMI 2 form
            calls = tuple(timed(s, f) for f in own) if self.timing else own  # with timing, each call in a clock
            self._records[name] = StepRecord(
                name, s.fmu.component, calls[0], calls[1], calls[2], s.in_vr, s.n_in, s.in_val, s.out_vr, s.n_out,
                s.out_val, tuple(copies), tuple(conversions),
                tuple((first + k, fn) for k, (_, fn) in enumerate(manip[name])), s.fmi,
                raw if s.fmi == 3 else None, s.calls, s.gil_reentrant)

    def _initialise(self, n_steps: int, recorders: Sequence[Recorder]) -> None:
        """The recording buffer (recorders opened); parameters and fixed inputs set in initialisation
        mode; initialisation left in dependency order, each slave's inputs set from its sources
        first; the inputs at t_0 set as every slave sees them; tick 0 recorded."""
        system, slaves, h = self.system, self._slaves, self.system.step
        columns = self._recorded()
        col_src = [(slaves[i].out_val, slaves[i].outputs.index(v)) for i, v in columns]
        size = min(max(self.block_ticks, 2), n_steps + 1) if recorders else n_steps + 1
        rec = self._rec = Blocks(size, col_src, recorders)
        rec.copies = block_copies(slaves, columns, rec.rows)
        for r in [*recorders, *self._watchers]:
            r.open([f"{i}.{v}" for i, v in columns], h)
        self._watch_ticks = min(max(self.block_ticks, 2), n_steps + 1)  # a streamed run's block
        for name, s in slaves.items():
            with refusal_names(name):
                s.begin_initialisation(0.0)
                for pname, value in system.instances[name].parameters.items():
                    s.set_parameter(pname, value, f"{system.source}: parameters")
                for var, value in self._fixed[name]:
                    s.set_parameter(var, value, f"{system.source}: inputs")
        for name in self._init_order():
            self._set_inputs(name, 0.0)
            with refusal_names(name):
                slaves[name].fmu.exitInitializationMode()
            slaves[name].pull()
        for name in slaves:  # inputs at t_0 as every slave sees them
            self._set_inputs(name, 0.0)
        rec.record(0)

    def _step(self, n_steps: int, stop_requested: list[int]) -> None:
        """The macro steps 1 … n_steps (docs/timing.md). The compiled loop
        (:mod:`orchestrator.cosim.cloop`) runs them where it can, else the Python loop
        (:class:`~orchestrator.cosim.loop.PythonLoop`; the results are the same), both from the
        same records, in stretches that end at every progress tick, when the recording block is
        full (it is handed to the recorders) and after at most ``cloop.STRETCH`` steps (Ctrl-C
        and SIGTERM are taken between them)."""
        rec, h, jacobi = self._rec, self.system.step, self.system.algorithm == "jacobi"
        records = [self._records[n] for n in self.system.order]
        compiled = None if self.timing else cloop.compile_plan(records, rec.rows, rec.col_src, h, jacobi)
        self.loop_kind = "compiled" if compiled is not None else "python"
        loop = compiled or PythonLoop(records, rec, h, jacobi)
        progress, report_every = self.progress, max(1, n_steps // 100)
        hold = _test_hold()
        n = 0
        while n < n_steps:
            end = min(n_steps, (n // report_every + 1) * report_every, n + cloop.STRETCH, rec.last)
            n, refused = loop.run(n, end, rec.first)
            rec.done = n
            if self._watchers:
                self._watch(n)
            if refused is not None:
                name, call, status = refused
                raise StepRefused(name, call, status) if call.endswith("DoStep") else StepRefused(name, call)
            if n == rec.last and n < n_steps:
                rec.hand_over(n)
            if hold is not None and n >= hold[0]:
                _hold_at(n, hold[1], stop_requested)
                hold = None
            if stop_requested:  # Ctrl-C, SIGTERM or SIGHUP, taken between stretches (see workarounds.sigint_as_flag)
                raise KeyboardInterrupt if stop_requested[0] == 2 else Terminated(stop_requested[0])
            if progress is not None and n % report_every == 0:
                progress(n * h, self._stop_time)

    def _watch(self, upto: int, last: bool = False) -> None:
        """The watchers of a run held in memory get ticks ``0 .. upto`` in the blocks a streamed run
        hands its recorders (whole blocks only, but for the ``last`` one), so that they compute what
        they would compute beside the same run streamed."""
        rows, size = self._rec.rows, self._watch_ticks
        while self._watchers and (self._watched + size - 1 <= upto or (last and self._watched <= upto)):
            stop = min(self._watched + size, upto + 1)
            for w in self._watchers:
                w.block(self._watched, rows[self._watched:stop])
            self._watched = stop

    def _finish(self) -> None:
        """Every slave terminated and freed (each tried, whatever the others did); the run's
        messages no longer routed to it; the extracted FMUs removed, from ``sys.path`` too."""
        for s in self._slaves.values():
            try:
                s.fmu.terminate()
            except Exception:  # noqa: BLE001 - freeing must go on for every slave
                pass
            try:
                s.fmu.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        stop_routing(self._log_key)  # after freeing: what an FMU logs then is this run's, not stdout's
        if self._tmp is not None:  # the runtime puts each FMU's resources on sys.path: a process runs many
            shutil.rmtree(self._tmp, ignore_errors=True)
            sys.path[:] = [p for p in sys.path if not p.startswith(str(self._tmp))]

    # --- helpers of the phases ---------------------------------------------------------------

    def _ticks(self, stop_time: float) -> int:
        """The number of macro steps to ``stop_time``; InputError for a stop time that is not a
        whole number of steps, or a run held in memory that would not fit."""
        h = self.system.step
        if isinstance(stop_time, bool) or not isinstance(stop_time, (int, float)) or not math.isfinite(stop_time):
            raise InputError(f"stop time {stop_time!r} s is not a finite number")
        n_steps = round(stop_time / h)
        if not stop_time > 0 or abs(n_steps * h - stop_time) > 1e-9 * stop_time or n_steps < 1:
            raise InputError(f"stop time {stop_time!r} s is not a positive whole number of {h} s steps")
        return n_steps

    def _check_memory(self, stop_time: float, n_steps: int) -> None:
        """InputError for a run held in memory whose table would exceed :data:`MAX_RESULT_BYTES`."""
        n_cols = len(self._recorded())
        need = (n_steps + 1) * max(n_cols, 1) * 8
        if need > MAX_RESULT_BYTES:
            raise InputError(f"stop time {stop_time:g} s: {n_steps + 1} ticks x {n_cols} recorded signals need "
                             f"{need / 2**30:.1f} GiB, more than the {MAX_RESULT_BYTES / 2**30:.1f} GiB allowed "
                             "(SUSPENSION_MAX_RESULT_GB); record fewer signals, run shorter or stream the run to "
                             "a file ('suspension run' does)")

    def _set_inputs(self, name: str, t: float) -> None:
        """A slave's inputs from their sources (and time functions at ``t``), set by ``fmi2SetReal``."""
        r = self._records[name]
        for k, src, j in r.copies:
            r.in_val[k] = src[j]
        for k, src, j, a, b in r.conversions:
            r.in_val[k] = a * src[j] + b
        for k, fn in r.manipulators:
            r.in_val[k] = fn(t)
        self._slaves[name].push()

    def _init_order(self) -> list[str]:
        """Sources first; a cycle is broken in the order the instances are listed."""
        deps = {n: {c.source[0] for _, c in f} - {n} for n, f in self._feeds.items()}
        done: list[str] = []
        remaining = list(self.system.instances)
        while remaining:
            ready = [n for n in remaining if deps[n] <= set(done)] or remaining[:1]
            done.append(ready[0])
            remaining.remove(ready[0])
        return done

    def _recorded(self) -> list[tuple[str, str]]:
        return recorded(self._mds, self.record)

    def _t_done(self) -> float:
        """The time of the last tick completed (0 before tick 0)."""
        done = -1 if self._rec is None else self._rec.done
        return max(done, 0) * self.system.step

    def _partial(self) -> tuple[pd.DataFrame | None, int]:
        """After a failure: (the ticks 0 .. done as a frame, or None once they went to the recorders; their count)."""
        rec = self._rec
        if rec is None or rec.done < 0:
            return None, 0
        if rec.sinks:
            rec.hand_over(rec.done)
            return None, rec.done + 1
        return frame(rec.rows[: rec.done + 1], self.system.step, self._recorded()), rec.done + 1

    def _interrupted(self, signum: int) -> CoSimulationInterrupted:
        t_fail, (partial, ticks) = self._t_done(), self._partial()
        what = {2: "interrupted", 15: "terminated"}.get(signum, f"terminated ({STOP_SIGNALS.get(signum, signum)})")
        return CoSimulationInterrupted(f"{what} at t = {t_fail:.6g} s", t_fail, partial, ticks, signum)

    def _meta(self, stop_time: float, n_steps: int, streamed: bool, wall: float) -> dict:
        """What the sidecar records of a completed run."""
        system = self.system
        meta = {"system": system.name, "algorithm": system.algorithm, "order": system.order, "step": system.step,
                "stop_time": stop_time, "wall_time_s": wall, "realtime_factor": stop_time / wall if wall else None,
                "fmus": {n: {"file": str(s.fmu), "sha256": file_sha256(s.fmu), "guid": self._mds[n].guid,
                             "fmi_version": str(self._mds[n].fmiVersion),
                             "found_in": fmu_origin(s.fmu)} for n, s in system.instances.items()},
                "master_loop": self.loop_kind, "warnings": list(self.warnings), "log": [list(x) for x in self.log],
                "ticks": n_steps + 1, "recording": {"streamed": streamed, "block_ticks": len(self._rec.rows)},
                "units": self.units()}
        if self.timing:
            meta["time_in_fmus_s"] = {n: s.time_in_fmu for n, s in self._slaves.items()}
            meta["fmi_calls"] = {n: s.fmi_calls for n, s in self._slaves.items()}
        return meta
