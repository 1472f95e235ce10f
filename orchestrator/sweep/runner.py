"""Run a sweep's points on Dask, write rows as they finish, resume what a folder already holds.

:func:`run_sweep` starts a ``distributed.LocalCluster`` (``n_workers`` processes, one thread
each) or connects a ``Client`` to a running scheduler, submits every point not yet done as
one task (:func:`orchestrator.sweep.point.run_point`), and writes the rows of finished
points into Parquet parts (:mod:`orchestrator.sweep.store`) every few points or seconds. At
the end, or when stopped, it consolidates ``results.parquet`` and writes ``sweep.json``.

Failures: a point whose run fails is a row with its error (the task returns it); a task
whose worker died is rescheduled by Dask on another worker (up to
``distributed.scheduler.allowed-failures`` deaths, then it is a row with the
``KilledWorker`` error). Interrupting (Ctrl-C) keeps every finished row; running the same
command again resumes.

FMUs: workers load them from the bundle's ``fmus/`` by default (a path they share with the
client); with ``upload`` (automatic for a remote scheduler) the client sends them
(:mod:`orchestrator.sweep.upload`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from orchestrator.cosim.workarounds import signals_deferred
from orchestrator.locks import remove_dead_extractions
from orchestrator.sweep import store
from orchestrator.sweep.registry import engine as registered_engine
from orchestrator.sweep.spec import Point, SweepSpec
from orchestrator.sweep.upload import FMUUpload, remove_stale_uploads, upload_payload
from plant_fmu.errors import InputError


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did."""

    out: Path
    results: pd.DataFrame
    points: int
    done_before: int
    ran: int
    failed: int
    wall_time_s: float
    stopped: bool = False
    sidecar: dict[str, Any] = field(default_factory=dict)

    @property
    def left(self) -> int:
        return self.points - len(self.results)


def terminal_columns(stream) -> int:
    """Width of the terminal ``stream`` writes to, in columns (``$COLUMNS`` or 80 when it cannot tell)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, ValueError, OSError):
        try:
            return int(os.environ.get("COLUMNS", "80"))
        except ValueError:
            return 80


class Progress:
    """Runs done, failed and left: a tqdm bar on a terminal, else a line every few seconds.

    The bar is drawn once per finished point, with that point counted (done, failed, left);
    on a stream that is not a terminal, or a terminal without width (zero columns, where a
    bar shows nothing), progress is a line every 5 s and at the end.
    """

    def __init__(self, total: int, done_before: int, enabled: bool | None = None, stream=None):
        self.stream = stream or sys.stderr
        self.total, self.done, self.failed = total, done_before, 0
        self.enabled = True if enabled is None else enabled
        self.bar = None
        self._last = 0.0
        if self.enabled and self.stream.isatty() and terminal_columns(self.stream) > 0:
            with contextlib.suppress(ImportError):
                from tqdm import tqdm

                # mininterval 0: a point takes far longer than a redraw, and each one is shown with its counts
                self.bar = tqdm(total=total, initial=done_before, unit="run", file=self.stream, dynamic_ncols=True,
                                mininterval=0, postfix=self._postfix())
        if self.bar is None:
            self._show(force=True)

    def _postfix(self) -> str:
        return f"failed {self.failed}, left {self.total - self.done}"

    def _text(self) -> str:
        return f"{self.done}/{self.total} runs done, {self.failed} failed, {self.total - self.done} left"

    def _show(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if force or now - self._last >= 5.0:
            print(f"  sweep: {self._text()}", file=self.stream, flush=True)
            self._last = now

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if self.bar is not None:
            self.bar.set_postfix_str(self._postfix(), refresh=False)  # drawn by the update, with the new counts
            self.bar.update(1)
        else:
            self._show(force=self.done == self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _task(spec: SweepSpec, p: Point, upload: str | None) -> dict[str, Any]:
    return {"engine": spec.engine, "scenario": spec.scenario, "stop_time": spec.stop_time, "settings": p.settings,
            "coords": p.coords, "point_id": p.point_id, "index": p.index, "upload": upload}


def _error_row(task: dict[str, Any], exc: BaseException | None) -> dict[str, Any]:
    return {"point_id": task["point_id"], "index": task["index"], **task["coords"], "wall_time_s": float("nan"),
            "worker": None, "error": f"{type(exc).__name__}: {exc}" if exc is not None else "task lost",
            "settings": json.dumps(task["settings"], sort_keys=True)}


@contextlib.contextmanager
def dask_client(workers: int = 2, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: on a new ``LocalCluster`` of ``workers`` processes, or on ``scheduler``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("sweeps run on Dask: pip install 'adaptive-suspension[sweep]'") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    if workers < 1:
        raise InputError(f"--workers {workers}: needs at least 1")
    # spawned workers inherit sys.path, where an FMU run in this process may have put its
    # bundled copy of the packages: this project's root goes first while they start
    root = str(Path(__file__).resolve().parents[2])
    saved = list(sys.path)
    sys.path[:] = [root, *(p for p in saved if p != root)]
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
    finally:
        sys.path[:] = saved
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _versions() -> dict[str, str]:
    from importlib import metadata

    from orchestrator.results import package_versions

    out = package_versions()
    for name in ("dask", "distributed", "pyarrow"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def run_sweep(spec: SweepSpec, out: str | Path, *, workers: int = 2, scheduler: str | None = None,
              upload: bool | None = None, client: Any = None, retry_failed: bool = False,
              stop_after: int | None = None, progress: bool | None = None, flush_every: int | None = None,
              flush_seconds: float = 10.0, command: list[str] | None = None,
              on_row: Callable[[dict[str, Any]], None] | None = None) -> SweepOutcome:
    """Run every point of ``spec`` not yet done in ``out``; returns counts and the consolidated rows.

    Parameters
    ----------
    spec : SweepSpec
        A checked spec (:func:`orchestrator.sweep.spec.load_spec`).
    out : path
        The sweep folder (created); what it holds already is kept and skipped.
    workers : int
        Worker processes of the LocalCluster started when neither ``scheduler`` nor
        ``client`` is given.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); implies ``upload``.
    upload : bool, optional
        Send the scenario, its system and the FMUs to the workers (default: only for a
        remote scheduler).
    client : distributed.Client, optional
        Use this client (tests, notebooks); it is left open.
    retry_failed : bool
        Run again the points whose row has an error (the new row replaces it).
    stop_after : int, optional
        Stop after this many points have finished (a test hook for resuming).
    progress : bool, optional
        Show progress on stderr (default: yes).
    flush_every, flush_seconds
        Write a part after this many rows or seconds (default: about 5 % of the points).
    on_row : callable, optional
        Called with every finished row (in the client process).
    """
    out = Path(out)
    t_start = time.perf_counter()
    t_wall = time.time()
    out.mkdir(parents=True, exist_ok=True)
    points = spec.points()
    by_id = {p.point_id: p for p in points}
    if len(by_id) != len(points):
        raise InputError(f"{spec.source}: two points have the same settings (check the grid and cases)")
    from orchestrator.results import claim

    with claim(out / store.RESULTS):
        rows_before = store.read_parts(out)
        done = store.done_ids(rows_before, retry_failed) & set(by_id)
        pending = [p for p in points if p.point_id not in done]
        foreign = 0 if rows_before.empty else int((~rows_before["point_id"].astype(str).isin(by_id)).sum())
        previous = _read_sidecar(out)
        stopped = False
        ran = failed = 0
        n_flush = flush_every or max(1, min(50, len(points) // 20))
        bar = Progress(len(points), len(done), progress)
        upload_flag = bool(scheduler) if upload is None else upload
        try:
            if pending:
                with contextlib.ExitStack() as stack:
                    c = client if client is not None else stack.enter_context(dask_client(workers, scheduler))
                    digest = None
                    if upload_flag:
                        plugin = FMUUpload(upload_payload(spec.scenario), started=t_wall)
                        c.register_plugin(plugin)
                        stack.callback(_unregister, c, plugin.name)
                        digest = plugin.digest
                    ran, failed, stopped = _submit_and_collect(c, spec, pending, digest, out, bar, n_flush,
                                                               flush_seconds, stop_after, on_row)
                if upload_flag and not scheduler:
                    remove_stale_uploads()  # local workers share this machine: what a killed one left
                if not scheduler:  # what local workers killed in a run left (their extraction folders)
                    remove_dead_extractions()
        except KeyboardInterrupt:
            if pending and not scheduler:  # the local workers are gone, killed in the runs they were in
                remove_dead_extractions()
            bar.close()
            results = store.consolidate(out, [p.point_id for p in points], _columns(spec))
            _write_sidecar(out, spec, points, results, previous, t_start, workers, scheduler, upload_flag,
                           command, interrupted=True, foreign=foreign)
            raise
        bar.close()
        results = store.consolidate(out, [p.point_id for p in points], _columns(spec))
        side = _write_sidecar(out, spec, points, results, previous, t_start, workers, scheduler, upload_flag,
                              command, interrupted=stopped, foreign=foreign)
    return SweepOutcome(out, results, len(points), len(done), ran, failed, time.perf_counter() - t_start, stopped,
                        side)


def _unregister(client, name: str) -> None:
    """Remove the upload plugin from the workers (each tears its folder down); a closing cluster may refuse."""
    with contextlib.suppress(Exception):
        client.unregister_worker_plugin(name)


def _submit_and_collect(client, spec: SweepSpec, pending: list[Point], digest: str | None, out: Path,
                        bar: Progress, n_flush: int, flush_seconds: float, stop_after: int | None,
                        on_row) -> tuple[int, int, bool]:
    import uuid

    from distributed import as_completed

    from orchestrator.sweep.point import run_point

    engine = registered_engine(spec.engine)  # sent with each task: the worker imports its module
    tag = uuid.uuid4().hex[:8]
    tasks = {}
    futures = []
    for p in pending:
        task = _task(spec, p, digest)
        f = client.submit(run_point, task, engine, key=f"sweep-{tag}-{p.index:06d}-{p.point_id}", pure=False)
        tasks[f.key] = task
        futures.append(f)
    buffer: list[dict[str, Any]] = []
    last_flush = time.monotonic()
    ran = failed = 0
    stopped = False
    try:
        for fut in as_completed(futures):
            task = tasks[fut.key]
            if fut.status == "finished":
                row = fut.result()
            else:
                try:
                    exc = fut.exception()
                except BaseException as e:  # noqa: BLE001 - cancelled or lost: the error is the row
                    exc = e
                row = _error_row(task, exc)
            buffer.append(row)
            ran += 1
            ok = row.get("error") is None
            failed += 0 if ok else 1
            bar.update(ok)
            if on_row is not None:
                on_row(row)
            fut.release()
            if len(buffer) >= n_flush or time.monotonic() - last_flush >= flush_seconds:
                with signals_deferred():  # the part written and its rows off the buffer together: never twice
                    store.write_part(out, buffer)
                    buffer = []
                last_flush = time.monotonic()
            if stop_after is not None and ran >= stop_after:
                stopped = True
                break
    finally:
        store.write_part(out, buffer)
        left = [f for f in futures if not f.done()]
        if left:
            client.cancel(left)
    return ran, failed, stopped


def _columns(spec: SweepSpec) -> list[str]:
    return ["point_id", "index", *spec.axes]


def _read_sidecar(out: Path) -> dict[str, Any]:
    p = out / store.SIDECAR
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _write_sidecar(out: Path, spec: SweepSpec, points: list[Point], results: pd.DataFrame, previous: dict,
                   t_start: float, workers: int, scheduler: str | None, upload: bool, command, *,
                   interrupted: bool, foreign: int) -> dict[str, Any]:
    from orchestrator.results import write_json

    wall = time.perf_counter() - t_start
    n_failed = int(results["error"].notna().sum()) if "error" in results else 0
    side = {
        "spec_file": spec.source, "spec": spec.raw, "scenario": spec.scenario, "engine": spec.engine,
        "stop_time": spec.stop_time, "axes": spec.axes, "seed_parameter": spec.seed_parameter if spec.seeds else None,
        "counts": {"points": len(points), "done": len(results), "ok": len(results) - n_failed, "failed": n_failed,
                   "left": len(points) - len(results), "rows_of_other_specs_in_parts": foreign},
        "complete": len(results) == len(points), "interrupted": interrupted,
        "wall_time_s": wall, "wall_time_total_s": float(previous.get("wall_time_total_s", 0.0)) + wall,
        "workers": None if scheduler else workers, "scheduler": scheduler, "upload": upload,
        "results": store.RESULTS, "parts": store.PARTS, "versions": _versions(),
        "command": command or ["suspension", *sys.argv[1:]],
    }
    write_json(out / store.SIDECAR, side)
    return side
