"""The runs of the Section V report: its roads and controllers, one co-simulation each, in worker processes.

:func:`run_all` runs every (road, controller) pair through the full co-simulation (the
scenarios ``est-<road>``, or ``ideal-<road>`` with the controller on the true states) and
:func:`kpi_frame` tidies their KPIs; :mod:`orchestrator.report.findings` reads the paper's
findings in them and :mod:`orchestrator.report.section5` writes the report.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import pandas as pd

from orchestrator.analysis.kpis import F_STAT_DEFAULT, gaussian_road, kpi_table
from plant_fmu.errors import InputError

#: Report road → co-simulation scenario (estimator and sensor noise in the loop).
ROADS = {"bump": "est-bump", "P1": "est-P1", "P2": "est-P2", "P1+25%": "est-P1-plus25"}
#: The same roads with the controller on the plant's true states (no estimator, no sensor noise).
ROADS_TRUE = {"bump": "ideal-bump", "P1": "ideal-P1", "P2": "ideal-P2", "P1+25%": "ideal-P1-plus25"}
#: ``--states``: what the controllers read (ours and yours alike).
STATES = {"estimated": ROADS, "true": ROADS_TRUE}


@dataclass(frozen=True)
class ReportController:
    label: str  # the paper's name
    law: str
    gain_set: str = "paper"


#: Report name → controller. The classical LQR ``k_lqr`` is the same in both gain sets
#: (chosen on this model's front; the paper gives no numbers), so it runs once.
CONTROLLERS = {
    "passive": ReportController("Passive", "passive"),
    "act-skyhook": ReportController("Act.-Skyhook", "skyhook"),
    "sa-skyhook": ReportController("SA-Skyhook", "sa-skyhook"),
    "sa-adaptive": ReportController("SA-Ad.", "sa-adaptive"),
    "lqr": ReportController("classical LQR", "lqr", "redesigned"),
    "adaptive/paper": ReportController("adaptive, gains (36)-(38)", "adaptive-lqr", "paper"),
    "adaptive/redesigned": ReportController("adaptive, redesigned gains", "adaptive-lqr", "redesigned"),
}
BENCHMARKS = ("act-skyhook", "sa-skyhook", "sa-adaptive", "lqr")
ADAPTIVE = ("adaptive/paper", "adaptive/redesigned")
#: Signals kept for the bump figure (co-simulation columns → short names).
BUMP_SIGNALS = {"road.x_g": "x_g", "plant.xdd_c": "xdd_c", "plant.F_dyn": "F_dyn", "plant.x_cw": "x_cw",
                "actuator.F": "F", "controller.q_fdyn": "q_fdyn", "controller.q_susp": "q_susp"}


def parse_names(spec: str | Sequence[str], known: Sequence[str], what: str) -> list[str]:
    """Names from a comma-separated list (``all`` = every known one); unknown names are refused with the list."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    names = [n for n in names if n]
    if names == ["all"]:
        return list(known)
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise InputError(f"{what}: unknown {', '.join(map(repr, bad)) or 'empty list'}; known: {', '.join(known)}, all")
    return list(dict.fromkeys(names))


def _name(controller) -> str:
    """A report controller's name: ours by name, yours (an OwnController) by its ``name``."""
    return controller if isinstance(controller, str) else controller.name


def scenario_for(road: str, controller, states: str = "estimated"):
    """The co-simulation scenario of one report run.

    ``controller`` is one of :data:`CONTROLLERS` or an
    :class:`~orchestrator.cosim.controller_map.OwnController` (placed by its map);
    ``states`` one of :data:`STATES`.
    """
    from orchestrator.cosim.scenarios import load_scenario

    if not isinstance(controller, str):
        return load_scenario(STATES[states][road], controller=controller)
    c = CONTROLLERS[controller]
    return load_scenario(STATES[states][road], settings={"controller.law": c.law, "controller.gain_set": c.gain_set})


def run_one(road: str, controller, states: str = "estimated") -> dict:
    """One co-simulation; returns its KPIs, wall time and (for the bump) the key signals."""
    from orchestrator.analysis.kpis import lift_off_share, result_kpis
    from orchestrator.cosim.master import CoSimulationError, CoSimulationInterrupted
    from orchestrator.cosim.prepare import prepare

    sc = scenario_for(road, controller, states)
    t0 = time.perf_counter()
    try:
        res = prepare(sc).run()
    except CoSimulationInterrupted:  # the report's, not this run's: run_all stops them all
        raise
    except CoSimulationError as exc:  # say which run of the report it was
        raise type(exc)(f"{road}, {_name(controller)}: {exc}", exc.time, None) from None
    wall = time.perf_counter() - t0
    out = {"road": road, "controller": _name(controller), "wall_time_s": wall, "states": states,
           "kpis": result_kpis(res.data, sc.system.step)}
    if "controller" in res.meta:  # a controller of your own: what ran, for the report
        out["own"] = res.meta["controller"]
    if out["kpis"] is not None and "plant.F_dyn" in res.data:
        out["kpis"]["lift_off_share"] = float(lift_off_share(res.data["plant.F_dyn"].to_numpy()))
    if road == "bump":
        cols = {c: n for c, n in BUMP_SIGNALS.items() if c in res.data.columns}
        out["signals"] = res.data[["time", *cols]].rename(columns=cols)
    return out


def _as_interrupt(exc: BaseException) -> BaseException:
    """A run stopped by a signal (CoSimulationInterrupted, here or in a worker) as the report's own
    interrupt: KeyboardInterrupt for Ctrl-C, :class:`~orchestrator.cosim.workarounds.Terminated`
    for SIGTERM and SIGHUP; anything else as it is."""
    from orchestrator.cosim.master import CoSimulationInterrupted, Terminated

    if not isinstance(exc, CoSimulationInterrupted):
        return exc
    return KeyboardInterrupt() if exc.signum == 2 else Terminated(exc.signum)


def _result(future) -> dict:
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - only an interrupted run is changed
        raise _as_interrupt(exc) from None


def _leave_signals_to_the_report() -> None:
    """A worker's start: Ctrl-C, SIGTERM and SIGHUP (of a terminal's process group) are the report
    process's to act on. While a run lasts it takes SIGINT as its stop (the run's own handler:
    it stops after its stretch, its extraction folder removed); :func:`_stop_workers` sends it."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)


def _tracker_ignoring_sighup() -> None:
    """Start multiprocessing's resource tracker (a process of the report's group, which ignores
    SIGINT and SIGTERM) with SIGHUP ignored as well: a closed terminal would end it, and the
    workers' semaphores would then be reported as leaked, with a traceback of the tracker's."""
    import signal
    from multiprocessing import resource_tracker

    # blocked while the tracker starts: it keeps the mask across exec (and unblocks only SIGINT and
    # SIGTERM, which it ignores); here a SIGHUP meanwhile waits and is taken after, not lost
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGHUP})
    try:
        resource_tracker.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _stop_workers(futures) -> None:
    """The report was interrupted: cancel the runs not started, stop those running (SIGINT to
    every worker, again until each is done: one between two runs ignores it) and wait for them."""
    import multiprocessing
    import signal

    for f in futures:
        f.cancel()
    pending = [f for f in futures if not f.done()]
    while pending:
        for child in multiprocessing.active_children():
            try:
                os.kill(child.pid, signal.SIGINT)
            except (ProcessLookupError, TypeError):
                pass
        _, pending = wait(pending, timeout=0.2)


def run_all(roads: Sequence[str], controllers: Sequence, jobs: int | None = None,
            progress: Callable[[str], None] | None = None, states: str = "estimated") -> list[dict]:
    """Every (road, controller) run, ``jobs`` worker processes at a time (default: the cores).

    ``controllers`` are names of :data:`CONTROLLERS` and
    :class:`~orchestrator.cosim.controller_map.OwnController` s; ``states`` one of :data:`STATES`.
    A signal (Ctrl-C, SIGTERM, SIGHUP) stops every run, in this process and in the workers, and
    is raised as KeyboardInterrupt (:class:`~orchestrator.cosim.workarounds.Terminated` for
    SIGTERM and SIGHUP) once they have stopped.
    """
    tasks = [(r, c, states) for r in roads for c in controllers]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    say = progress or (lambda _m: None)
    results = []
    t0 = time.perf_counter()

    def done(res: dict) -> None:
        results.append(res)
        say(f"[{len(results):>2}/{len(tasks)}] {res['road']:<7} {res['controller']:<20} "
            f"{res['wall_time_s']:6.1f} s  (elapsed {time.perf_counter() - t0:.0f} s)")

    if jobs == 1:
        for t in tasks:
            try:
                res = run_one(*t)
            except Exception as exc:  # noqa: BLE001 - only an interrupted run is changed
                raise _as_interrupt(exc) from None
            done(res)
    else:
        # spawned workers: fresh interpreters, each loading its own FMU instances. They inherit
        # sys.path, where an FMU loaded in this process may have put its bundled copy of the
        # packages (without the scenarios): this project's root goes first while they start.
        root = str(Path(__file__).resolve().parents[2])
        saved = list(sys.path)
        sys.path[:] = [root, *(p for p in saved if p != root)]
        try:
            _tracker_ignoring_sighup()
            left = list(tasks)
            for attempt in range(3):  # a worker process that dies takes its pool down: go on in a new one
                finished: set[tuple] = set()
                try:
                    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn"),
                                             initializer=_leave_signals_to_the_report) as pool:
                        # the long runs first, so that the short bump runs fill the cores at the end
                        futures = {pool.submit(run_one, *t): t for t in sorted(left, key=lambda t: t[0] == "bump")}
                        sys.path[:] = saved
                        try:
                            for f in as_completed(futures):
                                done(_result(f))
                                finished.add(futures[f])
                        except BaseException as exc:
                            if not isinstance(exc, BrokenProcessPool):
                                _stop_workers(futures)
                            raise
                    break
                except BrokenProcessPool:
                    left = [t for t in left if t not in finished]
                    if attempt == 2:
                        raise
                    say(f"a worker process died; running the {len(left)} remaining run(s) in new workers")
                    sys.path[:] = [root, *(p for p in saved if p != root)]
        finally:
            sys.path[:] = saved
    order = {(r, _name(c)): i for i, (r, c, _) in enumerate(tasks)}
    return sorted(results, key=lambda r: order[(r["road"], r["controller"])])


def kpi_frame(results: Sequence[dict], F_stat: float = F_STAT_DEFAULT) -> pd.DataFrame:
    """Tidy KPIs of every run: road, run, kpi, symbol, unit, value, gain (41), bound, within."""
    tables = []
    for road in dict.fromkeys(r["road"] for r in results):
        runs = {r["controller"]: r["kpis"] for r in results if r["road"] == road}
        t = kpi_table(runs, "passive" if "passive" in runs else None, F_stat, lift_off=gaussian_road(road))
        t.insert(0, "road", road)
        tables.append(t)
    return pd.concat(tables, ignore_index=True)
