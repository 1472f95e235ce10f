"""What the recorders of a streamed run do to each block, compiled (``_cloop.c``, beside the master's loop).

* :class:`CsvWriterThread` (a thread in C, POSIX) and :class:`CsvFormatter` (called from the writer's Python
  thread elsewhere): rows of a block as CSV lines written to the file, each double as the shortest decimal
  text that reads back as the same double (Ryu's digits, the digits of Python's ``repr``), laid out as
  Arrow's CSV writer lays them out, so the file is the same byte for byte whichever writes it
  (:class:`orchestrator.results.ResultWriter` falls back to Arrow without the extension);
* :func:`kpi_block`: the sums and extremes of one block of the KPIs' signals, the comfort filter's
  recursion carried on (:class:`orchestrator.analysis.kpis.KpiStream`), as its numpy form computes them,
  bit for bit.

Both are plain C called through ctypes, so they run with the GIL released: a recorder's thread formats
and sums while the stepping thread holds the GIL for its FMU calls. Each returns None where the
extension is not built (or is of another version): the caller then does the same in Python.
"""

from __future__ import annotations

import os
from ctypes import c_double, c_int, c_longlong, c_void_p
from typing import Any

import numpy as np

from . import cloop

#: Most bytes one value of a CSV line takes, its comma included (``CSV_VALUE_BYTES`` of ``_cloop.c``).
VALUE_BYTES = 26
#: The text :meth:`CsvFormatter.write` formats before each write (128 KiB: it stays in the writing core's
#: cache; measured against the whole block's text in one buffer: docs/speed.md).
PIECE_BYTES = 2**17
#: Values per signal that ``suspension_kpi_block`` gives (``KPI_OUT``).
KPI_OUT = 11

_READY: list = []  # [the library with its tables handed over, or None]


def _tables() -> tuple[np.ndarray, np.ndarray]:
    """Ryu's two tables of 125-bit powers of five, as (low, high) 64-bit words: ``floor(2^(bits(5^i) - 1 +
    125) / 5^i) + 1`` for i < 342 (the negative powers) and the top 125 bits of ``5^i`` for i < 326."""
    mask = (1 << 64) - 1
    inv = np.empty((342, 2), dtype=np.uint64)
    pos = np.empty((326, 2), dtype=np.uint64)
    for i in range(342):
        p = 5**i
        v = (1 << (p.bit_length() - 1 + 125)) // p + 1
        inv[i] = (v & mask, v >> 64)
    for i in range(326):
        p = 5**i
        shift = p.bit_length() - 125
        v = p >> shift if shift >= 0 else p << -shift
        pos[i] = (v & mask, v >> 64)
    return inv, pos


def library():
    """The extension with the formatter's tables handed over, or None (not built, another version)."""
    if not _READY:
        lib = cloop._library()
        if lib is not None:
            inv, pos = _tables()
            lib.suspension_format_tables.restype = c_int
            lib.suspension_format_tables.argtypes = [c_void_p, c_void_p]
            if lib.suspension_format_tables(inv.ctypes.data, pos.ctypes.data) != 0:  # copied: the arrays may go
                lib = None  # built without 128-bit integers (not GCC or Clang): Arrow formats, numpy sums
        if lib is not None:
            lib.suspension_csv_write.restype = c_longlong
            lib.suspension_csv_write.argtypes = ([c_void_p] + [c_longlong] * 2 + [c_void_p] + [c_longlong] * 4
                                                 + [c_double, c_int, c_int, c_void_p, c_longlong, c_void_p])
            lib.suspension_writer_new.restype = c_void_p
            lib.suspension_writer_new.argtypes = [c_int, c_void_p, c_longlong, c_longlong, c_double, c_int, c_void_p,
                                                  c_longlong]
            if hasattr(lib, "suspension_writer_put"):  # not on Windows: the writer's Python thread
                lib.suspension_writer_put.restype = c_longlong
                lib.suspension_writer_put.argtypes = [c_void_p, c_void_p] + [c_longlong] * 5
                lib.suspension_writer_done.restype = c_longlong
                lib.suspension_writer_done.argtypes = [c_void_p, c_int, c_void_p]
                lib.suspension_writer_free.restype = None
                lib.suspension_writer_free.argtypes = [c_void_p]
            lib.suspension_format_values.restype = c_longlong
            lib.suspension_format_values.argtypes = [c_void_p, c_longlong, c_void_p, c_longlong]
            lib.suspension_kpi_block.restype = c_int
            lib.suspension_kpi_block.argtypes = ([c_longlong, c_longlong] + [c_void_p] * 3 + [c_int, c_void_p,
                                                 c_longlong] + [c_void_p] * 3)
        _READY.append(lib)
    return _READY[0]


def format_values(values: Any) -> list[str] | None:
    """Each double of ``values`` as the CSV writer writes it (None without the extension)."""
    lib = library()
    if lib is None:
        return None
    v = np.ascontiguousarray(values, dtype=np.float64).ravel()
    buf = np.empty(len(v) * VALUE_BYTES + 1, dtype=np.uint8)
    n = lib.suspension_format_values(v.ctypes.data, len(v), buf.ctypes.data, len(buf))
    return buf[:n].tobytes().decode("ascii").split("\n")[:-1]


def _piece(n_pick: int) -> np.ndarray:
    """The buffer a block's text is formatted in before each write: :data:`PIECE_BYTES`, or one line."""
    return np.empty(max(PIECE_BYTES, (n_pick + 1) * VALUE_BYTES + 1), dtype=np.uint8)


def _write_error(status: int, err: int) -> BaseException:
    """What ``suspension_csv_write`` (or the writer thread running it) answered: -3 a failed write
    (``err`` its errno), anything else below 0 the formatter's own failure."""
    if status == -3:
        return OSError(err, os.strerror(err))
    return RuntimeError(f"the compiled CSV formatter failed ({status})")


class CsvFormatter:
    """Blocks of rows as CSV lines written to a file descriptor (one formatter per writing thread: its
    buffer is reused)."""

    def __init__(self, lib):
        self._lib = lib
        self._piece = np.empty(0, dtype=np.uint8)  # made at the first write (:func:`_piece`)

    def write(self, fd: int, rows: np.ndarray, pick: np.ndarray, r0: int, every: int, tick0: int, step: float,
              with_time: bool) -> int:
        """Rows ``r0, r0 + every, ...`` of ``rows`` (C-contiguous float64): ``(tick0 + r) * step`` first
        (``with_time``), then the columns ``pick`` (int64 indices), as CSV lines written to the file
        descriptor ``fd``, formatted :data:`PIECE_BYTES` at a time, in one call with the GIL released;
        returns the bytes written. A failed write raises OSError."""
        if len(self._piece) < (len(pick) + 1) * VALUE_BYTES + 1:
            self._piece = _piece(len(pick))
        err = np.zeros(1, dtype=np.int64)
        n_rows, n_cols = rows.shape
        n = self._lib.suspension_csv_write(rows.ctypes.data, n_rows, n_cols, pick.ctypes.data, len(pick), r0, every,
                                           tick0, step, int(with_time), fd, self._piece.ctypes.data, len(self._piece),
                                           err.ctypes.data)
        if n < 0:
            raise _write_error(int(n), int(err[0]))
        return int(n)


class CsvWriterThread:
    """A CSV writer's thread in C (``suspension_writer_*``): blocks formatted and written to a file
    descriptor while the run goes on, never taking the GIL, so the stepping thread, which holds it through
    its steps, never waits to hand it over (docs/speed.md). The interface of
    :class:`~orchestrator.cosim.recording.BlockThread` (``put``, ``drain``, ``raise_failed``, ``error``,
    ``busy_s``); at most ``depth`` blocks wait for it. :func:`csv_writer_thread` gives None where it
    cannot run (Windows, no extension): the writer then keeps its Python thread."""

    def __init__(self, lib, fd: int, pick: np.ndarray, every: int, step: float, with_time: bool, depth: int = 2):
        self._lib, self._fd, self._depth = lib, fd, depth
        self._pick = np.ascontiguousarray(pick, dtype=np.int64)
        self._every, self._step, self._with_time = int(every), float(step), bool(with_time)
        self._piece = _piece(len(self._pick))
        self._state = np.zeros(3, dtype=np.int64)
        self._handle = None
        self._pid = 0
        self._held: list = []  # (blocks queued when it was put, its rows): alive until written
        self.error: BaseException | None = None
        self.busy_s = 0.0

    def _start(self) -> None:
        h = self._lib.suspension_writer_new(self._fd, self._pick.ctypes.data, len(self._pick), self._every,
                                            self._step, int(self._with_time), self._piece.ctypes.data,
                                            len(self._piece))
        if not h:
            raise OSError("cannot start the CSV writer's thread")
        self._handle, self._pid = h, os.getpid()

    def _poll(self, wait: bool) -> None:
        done = self._lib.suspension_writer_done(self._handle, int(wait), self._state.ctypes.data)
        self._held = [(n, rows) for n, rows in self._held if n > done]
        status, err, busy_ns = (int(v) for v in self._state)
        self.busy_s = busy_ns * 1e-9
        if status and self.error is None:
            self.error = _write_error(status, err)

    def put(self, first: int, rows: np.ndarray) -> None:
        """Queue one block (the thread is started with the first); waits while ``depth`` blocks wait."""
        self.raise_failed()
        if self._handle is None:
            self._start()
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        n = self._lib.suspension_writer_put(self._handle, rows.ctypes.data, rows.shape[0], rows.shape[1],
                                            (-first) % self._every, first, self._depth)
        if n < 0:
            raise MemoryError("the CSV writer's queue")
        self._held.append((n, rows))
        self._poll(False)

    @property
    def running(self) -> bool:
        """Whether its thread runs (from the first :meth:`put` to :meth:`drain`)."""
        return self._handle is not None

    def drain(self) -> None:
        """Wait until every block queued is written (the thread then ends; a later :meth:`put` starts another)."""
        if self._handle is not None and self._pid != os.getpid():  # a forked child: the thread is the parent's
            self._handle = None
            self._held.clear()
        if self._handle is not None:
            self._poll(True)
            self._lib.suspension_writer_free(self._handle)
            self._handle = None
            self._held.clear()

    def raise_failed(self) -> None:
        if self.error is not None:
            raise self.error

    def __del__(self):  # a writer dropped without drain: its thread stopped before its buffers go
        if getattr(self, "_handle", None) is not None:
            self.drain()


def csv_writer_thread(fd: int, pick: np.ndarray, every: int, step: float, with_time: bool) -> CsvWriterThread | None:
    """A :class:`CsvWriterThread` for ``fd``, or None where the extension or its thread is not there."""
    lib = library()
    if lib is None or not hasattr(lib, "suspension_writer_put"):
        return None
    return CsvWriterThread(lib, fd, pick, every, step, with_time)


def csv_formatter() -> CsvFormatter | None:
    """A :class:`CsvFormatter`, or None without the extension."""
    lib = library()
    return None if lib is None else CsvFormatter(lib)


def kpi_block(lib, signals: list[np.ndarray], comfort: bool, sos: np.ndarray | None, zi: np.ndarray | None,
              work: np.ndarray) -> np.ndarray:
    """The KPIs' sums and extremes of one block (``suspension_kpi_block``): ``signals`` are xdd_c, F_dyn,
    x_cw, F, v_act as float64 arrays of one shape (n signals, m samples; any strides); ``zi`` the comfort
    filter's state (n, sections, 2), carried on in place; ``work`` at least 2 m doubles. Returns (n, 11)."""
    n, m = signals[0].shape
    ptrs = (c_void_p * 5)(*(s.ctypes.data for s in signals))
    sig_stride = (c_longlong * 5)(*(s.strides[0] // 8 for s in signals))
    sample_stride = (c_longlong * 5)(*(s.strides[1] // 8 for s in signals))
    out = np.empty((n, KPI_OUT))
    sections = 0 if sos is None else len(sos)
    lib.suspension_kpi_block(m, n, ptrs, sig_stride, sample_stride, int(comfort),
                             None if sos is None else sos.ctypes.data, sections,
                             None if zi is None else zi.ctypes.data, work.ctypes.data, out.ctypes.data)
    return out


def usable(arrays: list[np.ndarray]) -> bool:
    """Whether float64 arrays can go to the compiled block functions as they are (strides whole values)."""
    return all(a.dtype == np.float64 and all(s % 8 == 0 for s in a.strides) for a in arrays)


__all__ = ["CsvFormatter", "CsvWriterThread", "csv_formatter", "csv_writer_thread", "format_values", "kpi_block",
           "library", "usable"]
