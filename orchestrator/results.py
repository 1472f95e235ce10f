"""Result files: signals as CSV with a JSON sidecar (run metadata, package versions).

Results are data a user keeps, so every file is written whole or not at all:

* :func:`atomic_write` writes into a temporary file in the target folder and renames it
  over the target; a failure (a full disk, an interrupt) leaves the old file as it was;
* :func:`claim` takes a lock file beside a result for the duration of a run, so that a
  second run into the same file is refused instead of mixing two results;
* :func:`check_output` refuses, before a run starts, an output that is one of the run's
  input files, or a folder that cannot be written;
* a failed run writes its partial result under ``<name>.partial.csv`` and never replaces
  a good result (:func:`partial_path`).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from plant_fmu.errors import InputError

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
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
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


def write_csv(path: Path, frame: pd.DataFrame, float_format: str = "%.10g") -> Path:
    return atomic_write(path, lambda p: frame.to_csv(p, index=False, float_format=float_format))


def sidecar_path(path: Path) -> Path:
    return Path(path).with_suffix(".json")


def partial_path(path: Path) -> Path:
    """Where a failed run keeps what it recorded: ``<stem>.partial.csv`` beside ``path``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def write_result(data: pd.DataFrame, path: Path, meta: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write signals as CSV and ``<path>.json`` beside it (meta, versions), each atomically.

    Both are prepared completely before the first rename, so a failure leaves the previous
    pair in place."""
    path = Path(path)
    side = sidecar_path(path)
    text = json.dumps({**meta, "versions": package_versions()}, indent=2, default=_json_default) + "\n"
    write_csv(path, data)
    write_text(side, text)
    return path, side


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def check_output(path: Path, inputs: Iterable[str | Path] = ()) -> Path:
    """Refuse an output that would overwrite an input or cannot be written; before the run."""
    path = Path(path)
    targets = {path.resolve(), sidecar_path(path).resolve(), partial_path(path).resolve(),
               sidecar_path(partial_path(path)).resolve()}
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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def claim(path: Path) -> Iterator[Path]:
    """Hold ``<path>.lock`` while a run writes ``path``; a second claimant is refused.

    A lock left by a process that no longer exists is taken over."""
    lock = Path(path).with_suffix(Path(path).suffix + ".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and _alive(pid):
                raise InputError(f"another run (process {pid}) is writing {path}; wait for it or choose another "
                                 f"--out (lock file {lock})") from None
            lock.unlink(missing_ok=True)  # stale: its process is gone
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        break
    else:
        raise InputError(f"cannot take the lock {lock} for {path}")
    try:
        yield lock
    finally:
        lock.unlink(missing_ok=True)
