"""Observers of a run: the recording buffer (:class:`Blocks`) and what a streamed run hands its
blocks to (:class:`Recorder`); a run held in memory becomes a DataFrame (:func:`frame`).

The loops write one row per tick into the buffer; nothing that records lives in the algorithm
beyond that row. A buffer holds ``size`` ticks: the whole run, or for a streamed run
:data:`BLOCK_TICKS` at a time, each full block handed to the recorders as the run goes (a copy
of it, theirs to keep). The recorders of the bundle do their work on a block in a thread of
their own (:class:`BlockThread`), so the stepping thread only hands blocks over.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

#: Ticks per recording block of a streamed run: the master holds this many rows of the recorded
#: signals (2**12 x 8 B per signal: 1.3 MB for the 41 outputs of est-P1) and hands each full
#: block to its recorders, so memory stays flat in the run length; small enough that a result
#: file is written while the run goes on (a block every 4.1 s simulated at 1 ms), large enough
#: that handing over costs nothing (bench/bench_results.py).
BLOCK_TICKS = 2**12


class Recorder:
    """What a streamed run hands its recorded signals to (:meth:`~orchestrator.cosim.execution.Execution.run`,
    ``recorders``).

    :meth:`open` is called once before tick 0 with the column names (``instance.variable``)
    and the step (s); :meth:`block` with consecutive blocks of ticks, ``rows[k]`` being tick
    ``first + k`` (one value per column; the recorder may keep the array, and must not change
    it: every recorder of the run is handed the same one); then, where the recorder has it,
    :meth:`flush` once, inside the run's wall time. :meth:`block` runs in the stepping thread:
    a recorder with work to do on a block hands it to a thread of its own (:class:`BlockThread`).
    """

    def open(self, columns: Sequence[str], step: float) -> None:  # pragma: no cover - interface
        pass

    def block(self, first: int, rows: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def flush(self) -> None:  # pragma: no cover - interface
        """After the last block: return when everything handed over is done with (optional)."""


class Blocks:
    """The recording buffer: ``size`` ticks of the recorded signals, tick ``m`` in row ``m - first``.

    Held whole (a run in memory: one block for the run) or handed to ``sinks`` block by block.
    ``col_src`` gives each column's source: ``(output buffer, index)`` of a slave; ``done`` is
    the last tick recorded (-1 before tick 0)."""

    def __init__(self, size: int, col_src: list, sinks: Sequence[Recorder]):
        self.rows = np.full((size, len(col_src)), np.nan)
        self.first = 0
        self.done = -1
        self.col_src = col_src
        self.copies = None  # (column offset, source array, bytes) per slave, see block_copies
        self.sinks = list(sinks)

    @property
    def last(self) -> int:
        """The last tick that fits in the buffer."""
        return self.first + len(self.rows) - 1

    def record(self, n: int) -> None:
        """Tick ``n``: every column's value, read from its source now."""
        row = self.rows[n - self.first]
        for k, (buf, j) in enumerate(self.col_src):
            row[k] = buf[j]
        self.done = n

    def hand_over(self, upto: int) -> None:
        """Give ticks ``first .. upto`` to the sinks (one copy for them all, theirs to keep); the buffer
        then starts at ``upto + 1``."""
        k = upto - self.first + 1
        if k > 0 and self.sinks:
            block = self.rows[:k].copy()
            block.flags.writeable = False  # shared by every sink
            for sink in self.sinks:
                sink.block(self.first, block)
            self.first = upto + 1

    def finish(self, upto: int) -> None:
        """The last ticks handed over, then each sink's ``flush`` where it has one: the run is
        done when every recorder is done with what it was given (a result file written)."""
        self.hand_over(upto)
        for sink in self.sinks:
            if callable(getattr(sink, "flush", None)):
                sink.flush()


class BlockThread:
    """A recorder's own thread: ``work(first, rows)`` on each block handed over, in order, while the
    run goes on. At most ``depth`` blocks wait for it (then :meth:`put` waits: memory stays flat).

    A failure in ``work`` is raised in the run's thread at the next :meth:`put` (:meth:`raise_failed`;
    the blocks after it are dropped); :meth:`drain` returns when every block handed over is done
    with. ``busy_s`` is the wall time the thread spent in ``work`` (s).
    """

    def __init__(self, work, name: str, depth: int = 2):
        self._work, self._name, self._depth = work, name, depth
        self._queue = self._thread = None
        self.error: BaseException | None = None
        self.busy_s = 0.0

    def put(self, first: int, rows: np.ndarray) -> None:
        """Hand one block over (the thread is started with the first)."""
        self.raise_failed()
        if self._thread is None:
            import queue
            import threading

            self._queue = queue.Queue(maxsize=self._depth)
            self._thread = threading.Thread(target=self._serve, name=self._name, daemon=True)
            self._thread.start()
        self._queue.put((first, rows))

    def _serve(self) -> None:
        import time

        while (item := self._queue.get()) is not None:
            if self.error is not None:
                continue
            t0 = time.perf_counter()
            try:
                self._work(*item)
            except BaseException as exc:  # noqa: BLE001 - raised in the run's thread
                self.error = exc
            self.busy_s += time.perf_counter() - t0

    @property
    def running(self) -> bool:
        """Whether its thread runs (from the first :meth:`put` to :meth:`drain`)."""
        return self._thread is not None

    def drain(self) -> None:
        """Wait until every block handed over is done with (the thread then ends; a later :meth:`put`
        starts another)."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = self._queue = None

    def raise_failed(self) -> None:
        """Raise the failure of ``work`` (the exception it raised), if it failed."""
        if self.error is not None:
            raise self.error


def block_copies(slaves: Mapping[str, Any], columns: list[tuple[str, str]], rows: np.ndarray):
    """(column offset, source array, bytes) per slave when each slave's recorded columns are
    its first outputs in buffer order (every output recorded), else None (copy one by one)."""
    blocks, k = [], 0
    for name, s in slaves.items():
        mine = [v for i, v in columns if i == name]
        if not mine:
            continue
        if columns[k:k + len(mine)] != [(name, v) for v in mine] or s.outputs[:len(mine)] != mine:
            return None
        blocks.append((8 * k, s.out_val, 8 * len(mine)))
        k += len(mine)
    return blocks if k == len(columns) and rows.flags.c_contiguous else None


def frame(rows: np.ndarray, h: float, columns: list[tuple[str, str]]) -> pd.DataFrame:
    """The recorded ticks as a DataFrame: ``time`` (tick x ``h``, s) and one ``instance.variable`` column each."""
    import pandas as pd

    df = pd.DataFrame(rows, columns=[f"{i}.{v}" for i, v in columns])
    df.insert(0, "time", np.arange(len(df)) * h)
    return df
