"""Result files: signals as CSV or Parquet with a JSON sidecar (run metadata, package versions).

Results are data a user keeps, so every file is written whole or not at all:

* :func:`atomic_write` writes into a temporary file in the target folder and renames it
  over the target; a failure (a full disk, an interrupt) leaves the old file as it was;
* :class:`ResultWriter` streams a run's signals into such a temporary file block by block as
  the run goes (memory flat in the run length), then renames it; values are written at full
  precision (CSV: the shortest text that reads back as the same double; Parquet: float64,
  one row group per block, the sidecar in the file's key-value metadata under ``suspension``);
* :func:`writing` checks an output before the run (:func:`check_output`: not an input, a folder
  that can be written) and holds its lock (:func:`orchestrator.locks.claim`) while the run goes;
* a failed run writes its partial result under ``<name>.partial.csv`` (``.partial.parquet``)
  and never replaces a good result (:func:`partial_path`).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from orchestrator.locks import _note, claim, writer_tag
from orchestrator.recorded import check_every, select_columns
from plant_fmu.errors import InputError

if TYPE_CHECKING:  # pandas only where a table is read or written whole: a run does not import it
    import pandas as pd

_PACKAGES = ("numpy", "scipy", "pandas", "control", "numba", "fmpy", "pythonfmu", "adaptive-suspension")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def new_file_mode() -> int:
    """The permission bits a new file gets from the user's umask (``0o666 & ~umask``), as ``open`` gives them.

    :func:`tempfile.mkstemp` creates its file private (0600); a result renamed from it takes
    this mode instead, so a shared results folder stays readable as the user set it up.
    """
    try:  # Linux: read it, without changing the process's umask under other threads
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The file gets the mode of a new file under the user's umask (:func:`new_file_mode`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.{writer_tag()}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, new_file_mode())
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:  # on disk before the rename, so a crash cannot leave it empty
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(path: Path, data: Any, indent: int | None = 1) -> Path:
    return write_text(path, json.dumps(data, indent=indent, default=_json_default) + "\n")


def write_csv(path: Path, frame: pd.DataFrame, float_format: str | None = "%.10g") -> Path:
    """A table as CSV (atomically), numbers formatted with ``float_format``; a table of signals
    that must read back exactly goes through :func:`write_result` instead."""
    return atomic_write(path, lambda p: frame.to_csv(p, index=False, float_format=float_format))


#: Result file formats by name (``--format``) and their file suffix.
FORMATS = {"csv": ".csv", "parquet": ".parquet"}
#: Key of the sidecar's JSON in a Parquet result's key-value metadata.
PARQUET_META_KEY = "suspension"


def result_format(path: Path) -> str:
    """The format of a result file by its suffix: ``parquet`` for ``.parquet``, else ``csv``."""
    return "parquet" if Path(path).suffix.lower() == ".parquet" else "csv"


#: Bytes per value of a result file, as measured on est-P1 (docs/results.md), for the space check.
BYTES_PER_VALUE = {"csv": 19, "parquet": 8}


def check_space(path: Path, ticks: int, columns: int, fmt: str) -> None:
    """Refuse, before the run, a result that would not fit on the disk of ``path``'s folder
    (``ticks`` rows of ``columns`` values, :data:`BYTES_PER_VALUE` each: an estimate)."""
    import shutil

    need = ticks * (columns + 1) * BYTES_PER_VALUE[fmt]
    try:
        free = shutil.disk_usage(Path(path).parent).free
    except OSError:
        return
    if need > free:
        raise InputError(f"{path}: {ticks} ticks x {columns + 1} columns of {fmt} make about {need / 2**30:.3g} GiB, "
                         f"more than the {free / 2**30:.1f} GiB free on {Path(path).parent}; run shorter, record "
                         "fewer signals (--record) or fewer ticks (--every)"
                         f"{' or write --format parquet' if fmt == 'csv' else ''}")


def _temp_beside(path: Path) -> Path:
    """A new empty temporary file beside ``path``, named for this process (:func:`writer_tag`; its
    mode as the umask makes it, like any new file)."""
    import secrets

    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{writer_tag()}.{secrets.token_hex(4)}.tmp"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            return tmp
        except FileExistsError:
            continue
    raise OSError(f"cannot create a temporary file beside {path}")


class ResultWriter:
    """A run's signals streamed into ``path`` (CSV or Parquet by ``fmt``, default by suffix).

    A recorder of :meth:`orchestrator.cosim.master.Execution.run`: :meth:`open` with the column
    names and the step, then :meth:`block` per block of ticks, into a temporary file beside
    ``path``. :meth:`commit` renames it to ``path`` and writes the sidecar; :meth:`keep_partial`
    renames it to :func:`partial_path` instead (a failed or interrupted run); :meth:`discard`
    removes it. Used as a context manager, an exception discards whatever was not committed.

    CSV values are the shortest decimal text that reads back as the same double (the master's
    compiled extension formats them, :class:`orchestrator.cosim.cblocks.CsvFormatter`; without it Arrow's
    formatter, the same text byte for byte; ``pandas.read_csv`` reads them back bit for bit),
    ``time`` as ``tick * step``.

    ``record``: glob patterns over the column names (:func:`select_columns`): only the columns
    they match are written (``time`` always); ``every``: only every N-th tick, from tick 0
    (ticks 0, N, 2N, ...; ``time`` still ``tick * step``). The other recorders of the run (the
    KPIs) see every tick and column all the same. The sidecar's ``recorded`` says what was
    written: the signals, ``every`` and the interval in s.
    Parquet holds float64 columns, one row group per block, and the sidecar's JSON in the
    file's key-value metadata (:data:`PARQUET_META_KEY`).

    The blocks are picked (columns, ticks), formatted and written by a thread of the writer's own
    (:class:`~orchestrator.cosim.recording.BlockThread`), while the run goes on: :meth:`block` only
    hands the block over (for Arrow, CSV without the compiled formatter and Parquet, as a table made
    in the run's thread: that part is Python work), and the formatter and the file writes let go of
    the GIL (the compiled CSV writer's thread, in C, never takes it), so the stepping thread is not
    held up by its file; at most two blocks wait for it. A failed write is raised at
    the next :meth:`block` or at :meth:`commit`; :meth:`commit`, :meth:`keep_partial` and
    :meth:`discard` wait for every block handed over before they touch the file.
    """

    def __init__(self, path: Path, fmt: str | None = None, record: Sequence[str] | str | None = None,
                 every: int = 1):
        self.path = Path(path)
        self.format = fmt or result_format(self.path)
        if self.format not in FORMATS:
            raise InputError(f"format {self.format!r} is not one of {', '.join(FORMATS)}")
        self.record = record
        self.every = check_every(every)
        self._pick: list[int] | None = None  # indices of the columns of a block that are written (None: all)
        self.tmp: Path | None = None
        self.ticks = 0
        self.write_time_s = 0.0  # wall time spent formatting and writing (s)
        self.columns: list[str] = []
        self.step = 0.0
        self._file = None
        self._writer = None
        self._has_time = False
        from orchestrator.cosim.recording import BlockThread

        self._worker = BlockThread(self._write_block, f"write {self.path.name}")  # formats and writes the blocks
        self._csv = None  # the compiled CSV formatter (None: Arrow's)
        self._picks = None  # _pick as an int64 array, every column's index when _pick is None
        self._schema = None

    # --- the recorder ------------------------------------------------------------------
    def open(self, columns: Sequence[str], step: float | None = None) -> None:
        """Start the file: ``columns`` of the blocks to come; with ``step`` (s) a ``time`` column
        ``tick * step`` goes first (the blocks then hold the other columns only)."""
        columns = list(columns)
        keep = [c for c in columns if c != "time"]
        if self.record:
            keep = select_columns(keep, self.record)
        if step is None and "time" in columns:
            keep.insert(0, "time")
        self._pick = None if keep == columns else [columns.index(c) for c in keep]
        self.tmp = _temp_beside(self.path)
        self._has_time = step is not None
        self.step = float(step) if step is not None else self.step
        self.columns = (["time"] if self._has_time else []) + keep
        self._picks = np.asarray(range(len(columns)) if self._pick is None else self._pick, dtype=np.int64)
        if self.format == "csv":
            import csv
            import io

            from orchestrator.cosim.cblocks import csv_formatter

            self._csv = csv_formatter()
            self._file = open(self.tmp, "wb")  # noqa: SIM115 - closed in _close
            head = io.StringIO()
            csv.writer(head, lineterminator="\n").writerow(self.columns)
            self._file.write(head.getvalue().encode("utf-8"))
            self._file.flush()  # the blocks go to its descriptor (CsvFormatter.write)
            if self._csv is not None:  # the blocks written by a thread in C, where it runs (not Windows)
                from orchestrator.cosim.cblocks import csv_writer_thread

                native = csv_writer_thread(self._file.fileno(), self._picks, self.every, self.step, self._has_time)
                if native is not None:
                    self._worker = native
        else:
            import pyarrow.parquet as pq

            # dictionary encoding costs ten times the rest on float signals and saves nothing: off
            self._writer = pq.ParquetWriter(str(self.tmp), self._arrow_schema(), compression="snappy",
                                            use_dictionary=False)

    def block(self, first: int, rows: np.ndarray) -> None:
        """Ticks ``first .. first + len(rows) - 1``: one row each (the columns given to :meth:`open`).

        ``rows`` is the writer's to keep until it is written (it is not changed): the writer's thread
        picks, formats and writes it while the run goes on."""
        import time

        t0 = time.perf_counter()
        self._raise_failed()
        rows = np.asarray(rows, dtype=np.float64)
        skip = (-first) % self.every  # ticks 0, N, 2N, ... of the run
        if skip < len(rows):
            # Arrow's table is made here, in the run's thread (43 columns of a block: about 0.4 ms, Python
            # work that would otherwise hand the GIL to and fro); its thread only writes it, without the GIL
            self._worker.put(first, rows if self._csv is not None else self._arrow_table(first, rows))
            self.ticks += len(range(skip, len(rows), self.every))
        self.write_time_s += time.perf_counter() - t0

    def flush(self) -> None:
        """Return when every block handed over is in the file (a failed write raised here)."""
        self._drain()
        self._raise_failed()

    @property
    def _thread_time_s(self) -> float:
        """The write thread's share of the write time (s)."""
        return self._worker.busy_s

    def _arrow_schema(self):
        import pyarrow as pa

        if self._schema is None:
            self._schema = pa.schema([(c, pa.float64()) for c in self.columns])
        return self._schema

    def _arrow_table(self, first: int, rows: np.ndarray):
        """One block's ticks 0, N, 2N, ... of the run and recorded columns as an Arrow table (its own copy)."""
        import pyarrow as pa

        skip = (-first) % self.every
        ticks = np.arange(first, first + len(rows))[skip::self.every]
        rows = rows[skip::self.every]
        arrays = [np.ascontiguousarray(rows[:, k]) for k in self._picks]
        if self._has_time:
            arrays.insert(0, ticks * self.step)
        # each column's bytes as they are (pa.array would import pandas, 0.3 s, to look for its types)
        return pa.Table.from_arrays([pa.Array.from_buffers(pa.float64(), len(a), [None, pa.py_buffer(a)])
                                     for a in arrays], schema=self._arrow_schema())

    def _write_block(self, first: int, block) -> None:
        """The write thread: one block written. The compiled formatter gets the block's rows (it picks ticks
        and columns itself) and writes CSV; otherwise ``block`` is :meth:`_arrow_table`'s table, written as
        CSV or Parquet by Arrow."""
        if self._csv is not None:  # to the file's descriptor (its header flushed at open)
            self._csv.write(self._file.fileno(), np.ascontiguousarray(block), self._picks, (-first) % self.every,
                            self.every, first, self.step, self._has_time)
        elif self.format == "csv":
            import pyarrow.csv as pcsv

            pcsv.write_csv(block, self._file, pcsv.WriteOptions(include_header=False, quoting_style="none"))
        else:
            self._writer.write_table(block, row_group_size=max(block.num_rows, 1))

    def _raise_failed(self) -> None:
        if self._worker.error is not None:
            exc = self._worker.error
            raise OSError(f"{self.path}: writing the result failed: {exc}") from exc

    def _drain(self) -> None:
        """Wait until every block handed over is written (or the write thread failed)."""
        self._worker.drain()

    def write_frame(self, frame: pd.DataFrame, block_ticks: int = 2**15) -> None:
        """A whole table (numeric columns, ``time`` among them, row ``m`` being tick ``m``) written in blocks."""
        values = frame.to_numpy(dtype=np.float64)
        if "time" in frame.columns and len(frame) > 1:  # the interval the sidecar names
            t = frame["time"].to_numpy(dtype=np.float64)
            self.step = float(t[1] - t[0])
        self.open([str(c) for c in frame.columns])
        for i in range(0, len(values), block_ticks):
            self.block(i, values[i:i + block_ticks])

    # --- the end -----------------------------------------------------------------------
    def _close(self, meta: Mapping[str, Any] | None) -> None:
        self._drain()
        self._raise_failed()
        if self._writer is not None:
            if meta is not None:
                self._writer.add_key_value_metadata({PARQUET_META_KEY: _sidecar_text(meta)})
            self._writer.close()
            self._writer = None
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None
        elif self.tmp is not None and self.tmp.exists():
            with open(self.tmp, "rb+") as f:  # on disk before the rename, so a crash cannot leave it empty
                os.fsync(f.fileno())

    def _publish(self, target: Path, meta: Mapping[str, Any], say: Callable[[str], None] | None
                 ) -> tuple[Path, Path]:
        if self.tmp is None:
            self.open([])
        self._drain()
        # write_time_s: the blocks' conversion in the run's thread and their writing in the writer's
        signals = [c for c in self.columns if c != "time"]
        meta = {**meta, "versions": package_versions(), "format": self.format, "ticks": self.ticks,
                "recorded": {"signals": signals, "patterns": _pattern_list(self.record), "every": self.every,
                             "interval_s": self.every * self.step if self.step else None},
                "write_time_s": self.write_time_s + self._thread_time_s, "written": _now()}
        text = _sidecar_text(meta)
        self._close(meta)
        before = replaced_result(target)  # what the file held, read before it goes
        os.replace(self.tmp, target)
        self.tmp = None
        side = write_text(sidecar_path(target), text)
        legacy = legacy_sidecar_path(target)
        if legacy != side and _describes(legacy, target):  # the older name of the description just replaced
            legacy.unlink(missing_ok=True)
        if before is not None and say is not None:
            say(before)
        return target, side

    def commit(self, meta: Mapping[str, Any], say: Callable[[str], None] | bool | None = None) -> tuple[Path, Path]:
        """The file as ``path`` and its sidecar ``<path>.json`` (:func:`sidecar_path`: meta and package
        versions). A result that was there is replaced, and ``say`` (default: a note on stderr) is told
        which, with what ran before (:func:`replaced_result`); ``say=False``: nothing is said."""
        return self._publish(self.path, meta, _sayer(say))

    def keep_partial(self, meta: Mapping[str, Any], say: Callable[[str], None] | bool | None = None
                     ) -> tuple[Path, Path]:
        """The ticks written so far as :func:`partial_path` with its sidecar (``partial``: true)."""
        return self._publish(partial_path(self.path), {**meta, "partial": True}, _sayer(say))

    def discard(self) -> None:
        """Remove the temporary file (nothing is renamed)."""
        self._drain()
        with contextlib.suppress(Exception):
            if self._writer is not None:
                self._writer.close()
        with contextlib.suppress(Exception):
            if self._file is not None:
                self._file.close()
        self._writer = self._file = None
        if self.tmp is not None:
            self.tmp.unlink(missing_ok=True)
            self.tmp = None

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.discard()


def _pattern_list(record: Sequence[str] | str | None) -> list[str] | None:
    if not record:
        return None
    return [p.strip() for p in (record.split(",") if isinstance(record, str) else record) if p.strip()]


def read_result(path: Path, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """A result file (CSV or Parquet) as a table, every double as written; ``columns``: only those."""
    import pandas as pd

    path = Path(path)
    if result_format(path) == "parquet":
        return pd.read_parquet(path, columns=list(columns) if columns is not None else None)
    return pd.read_csv(path, usecols=list(columns) if columns is not None else None)


def iter_result_blocks(path: Path, columns: Sequence[str], block_ticks: int = 2**15) -> Iterator[pd.DataFrame]:
    """The ``columns`` of a result file, block by block (memory of one block, whatever the file's length)."""
    import pandas as pd

    path = Path(path)
    if result_format(path) == "parquet":
        import pyarrow.parquet as pq

        f = pq.ParquetFile(path)
        for batch in f.iter_batches(batch_size=block_ticks, columns=list(columns)):
            yield batch.to_pandas()
        return
    yield from pd.read_csv(path, usecols=list(columns), chunksize=block_ticks)


def read_result_meta(path: Path) -> dict[str, Any]:
    """The sidecar of a result: ``<path>.json`` (``run.csv.json``), the older name ``<stem>.json``
    where it describes this file (its ``format`` is the file's), or for Parquet the copy in the file's
    metadata."""
    path = Path(path)
    side = sidecar_path(path)
    if side.is_file():
        return json.loads(side.read_text(encoding="utf-8"))
    legacy = legacy_sidecar_path(path)
    if _describes(legacy, path):
        return json.loads(legacy.read_text(encoding="utf-8"))
    if result_format(path) == "parquet":
        import pyarrow.parquet as pq

        kv = pq.ParquetFile(path).metadata.metadata or {}
        text = kv.get(PARQUET_META_KEY.encode())
        if text is not None:
            return json.loads(text)
    raise InputError(f"{path}: no sidecar {side.name}")


def _sidecar_text(meta: Mapping[str, Any]) -> str:
    return json.dumps(dict(meta), indent=2, default=_json_default) + "\n"


def sidecar_path(path: Path) -> Path:
    """The sidecar of the result file ``path``: its whole name and ``.json`` (``est-P1.csv.json``,
    ``est-P1.parquet.json``), so that a CSV and a Parquet result of one name each keep their own."""
    path = Path(path)
    return path.with_name(f"{path.name}.json")


def legacy_sidecar_path(path: Path) -> Path:
    """Where earlier versions put the sidecar of ``path``: ``<stem>.json`` (one for a CSV and a Parquet
    result of one name; still read, where it describes the file: :func:`read_result_meta`)."""
    return Path(path).with_suffix(".json")


def _describes(side: Path, path: Path) -> bool:
    """Whether the JSON file ``side`` is a result's sidecar whose format is that of the result file ``path``."""
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and "versions" in meta and meta.get("format", "csv") == result_format(path)


def _now() -> str:
    """The time now, UTC, to the second, as ISO 8601 (the sidecar's ``written``)."""
    import datetime

    return datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()


def replaced_result(path: Path) -> str | None:
    """What is said when the result file ``path`` is replaced: the file and what ran before, from its
    sidecar (the command and its settings, when it was written), or None where there is no file."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        meta = read_result_meta(path)
    except (InputError, OSError, ValueError):
        meta = {}
    command = meta.get("command") if isinstance(meta, dict) else None
    settings = meta.get("set") if isinstance(meta, dict) else None
    if isinstance(command, list) and command:
        what = "`" + " ".join(str(c) for c in command) + "`"
    elif isinstance(meta, dict) and meta.get("scenario"):
        what = f"scenario {meta['scenario']}"
    else:
        what = "a result without a sidecar"
    if isinstance(settings, dict):
        what += f", settings {', '.join(f'{k}={v}' for k, v in settings.items()) or 'none'}"
    when = meta.get("written") if isinstance(meta, dict) else None
    return f"replaced {path} (it held {what}{f', written {when}' if when else ''})"


def _sayer(say: Callable[[str], None] | bool | None) -> Callable[[str], None] | None:
    if say is False:
        return None
    return _note if say is None or say is True else say


def partial_path(path: Path) -> Path:
    """Where a failed run keeps what it recorded: ``<stem>.partial.csv`` beside ``path``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def write_result(data: pd.DataFrame, path: Path, meta: Mapping[str, Any], record: Sequence[str] | str | None = None,
                 every: int = 1, say: Callable[[str], None] | bool | None = None) -> tuple[Path, Path]:
    """Write signals (CSV, or Parquet for a ``.parquet`` path) at full precision and ``<path>.json``
    beside it (meta, versions), each atomically (:class:`ResultWriter`).

    Both are prepared completely before the first rename, so a failure leaves the previous
    pair in place. ``record``, ``every``: the columns and ticks written (:class:`ResultWriter`);
    ``say``: who is told of a result replaced (:meth:`ResultWriter.commit`)."""
    with ResultWriter(path, record=record, every=every) as w:
        w.write_frame(data)
        return w.commit(meta, say)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def check_output(path: Path, inputs: Iterable[str | Path] = ()) -> Path:
    """Refuse an output that would overwrite an input or cannot be written; before the run."""
    path = Path(path)
    targets = {q.resolve() for p in (path, partial_path(path)) for q in (p, sidecar_path(p))}
    for item in inputs:
        if item and Path(item).resolve() in targets:
            raise InputError(f"output {path} would overwrite the input file {item}; choose another --out")
    if path.is_dir():
        raise InputError(f"output {path} is a folder; give a file name")
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"cannot write results to {folder} ({exc.strerror or exc})") from None
    return path


@contextlib.contextmanager
def writing(out: Path, main: str, inputs: Iterable[str | Path] = ()) -> Iterator[Path]:
    """For a command that writes into the folder ``out``: check before any work that it can be
    written (:func:`check_output` on ``out/main``) and hold the lock of its main file ``out/main``
    (:func:`claim`) while the command runs, so that two commands into one folder cannot lose
    each other's files. Yields ``out``."""
    target = check_output(Path(out) / main, inputs)
    with claim(target):
        yield Path(out)
