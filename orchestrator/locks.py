"""Who writes where: a result's lock and the record of its writer.

:func:`claim` takes a lock file beside a result for the duration of a run, so that a second run
into the same file is refused instead of mixing two results; the lock is a kernel lock (``flock``)
on that file, so it ends with its process whatever kills it, and the file records who holds it
(:func:`writer_record`: host, boot, process and its start). A lock whose holder is gone is taken
over with a message, and what that writer left (its temporary files, named for it by
:func:`writer_tag`, and its extraction folder) is removed (:func:`remove_dead_extractions`).
:mod:`orchestrator.results` writes the files themselves and names these functions too.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# --- who writes: the writer's tag and record, locks ---------------------------------------------

def process_start(pid: int) -> int | None:
    """When process ``pid`` started, in clock ticks after boot (``/proc/PID/stat``, field 22); None
    for a process that is gone or has ended (a zombie), or where there is no ``/proc``.

    A PID is reused after its process ends; the PID with its start time names one process."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
        fields = text[text.rindex(")") + 2:].split()  # after "(comm)", which may hold spaces
        if fields[0] in ("Z", "X"):  # ended, not yet reaped
            return None
        return int(fields[19])
    except (OSError, ValueError, IndexError):
        return None


def writer_tag(pid: int | None = None) -> str:
    """``w<pid>-<start>``: the name of a process in the names of what it writes (temporary files,
    its extraction folder), so that a later run can tell whose they are (:func:`process_start`)."""
    pid = os.getpid() if pid is None else pid
    return f"w{pid}-{process_start(pid) or 0}"


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text(encoding="ascii").strip()
    except OSError:
        return ""


def writer_record() -> dict[str, Any]:
    """What a lock file says of its holder: PID, start time, host, boot, temporary folder, command."""
    import socket
    import sys

    return {"pid": os.getpid(), "start": process_start(os.getpid()), "host": socket.gethostname(),
            "boot": _boot_id(), "tmpdir": tempfile.gettempdir(), "command": sys.argv[:8]}


def _read_record(text: str) -> dict[str, Any] | None:
    """A lock file's record: this version's JSON, an older version's bare PID (``{"pid": N}``), or
    None for anything else (empty, garbage, a PID that is not a positive number)."""
    text = text.strip()
    try:
        data = json.loads(text) if text.startswith("{") else {"pid": int(text)}
    except ValueError:
        return None
    pid = data.get("pid") if isinstance(data, dict) else None
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return None
    return data


def holder_alive(record: Mapping[str, Any] | None) -> bool:
    """Whether the writer a lock record names still runs: on this machine (same host and boot),
    the process of that PID with that start time; an older version's bare PID, a live process
    whose command line is this program's (PID 1, the init process, is nobody's writer). A
    record of another machine is taken as alive: it cannot be looked at from here."""
    import socket

    if record is None:
        return False
    pid = record["pid"]
    if "host" in record:
        if record.get("host") != socket.gethostname():
            return True
        if record.get("boot") and record.get("boot") != _boot_id():
            return False  # written before this machine started
        start = process_start(pid)
        return start is not None and start == record.get("start")
    if pid == 1 or not _alive(pid) or process_start(pid) is None:
        return False
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
    except OSError:
        return True  # not readable: it may be ours
    return b"suspension" in cmdline or b"orchestrator" in cmdline


def _left_by(record: Mapping[str, Any], folder: Path) -> list[Path]:
    """What a writer that is gone left: its temporary files (and report folders) in ``folder``,
    its co-simulation extraction folders in its temporary folder. Only what is named for it
    (:func:`writer_tag`), only of a writer of this machine that is no longer running."""
    if "host" not in record or "start" not in record or holder_alive(record):
        return []
    tag = f"w{record['pid']}-{record.get('start') or 0}"
    left = [p for p in folder.glob(f".*.{tag}.*") if p.name.endswith(".tmp")]
    tmpdir = record.get("tmpdir")
    if isinstance(tmpdir, str) and tmpdir:
        left += list(Path(tmpdir).glob(f"suspension-cosim-{tag}-*"))
    return left


def remove_dead_extractions(tmpdir: str | Path | None = None) -> list[Path]:
    """Remove the co-simulation extraction folders (``suspension-cosim-w<pid>-<start>-*`` in
    ``tmpdir``, default the temporary folder) whose process is gone: what a killed run, or a
    sweep's worker killed with its cluster, left. Folders of live processes, and those not
    named for a process, are left. Returns the folders removed."""
    import re
    import shutil

    removed = []
    for folder in Path(tmpdir or tempfile.gettempdir()).glob("suspension-cosim-w*-*-*"):
        m = re.fullmatch(r"suspension-cosim-w(\d+)-(\d+)-.+", folder.name)
        if m is None or not folder.is_dir():
            continue
        pid, start = int(m[1]), int(m[2])
        if start and process_start(pid) != start:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _take_over(lock: Path, old: str, say: Callable[[str], None]) -> None:
    """Say that the lock ``lock`` (its former text ``old``) was taken over, and remove what its writer left."""
    import shutil

    record = _read_record(old)
    if record is None:
        say(f"took over the lock {lock}, which names no writer ({old.strip()[:40]!r})")
        return
    left = _left_by(record, lock.parent)
    for p in left:
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    if "host" not in record:  # an older version's bare PID
        say(f"took over the lock {lock}: it names process {record['pid']}, which is not a run of this program")
        return
    removed = f"; removed what it left: {', '.join(p.name for p in left)}" if left else ""
    say(f"took over the lock {lock} of process {record['pid']}, which has ended{removed}")


def _note(message: str) -> None:
    import sys

    print(f"suspension: note: {message}", file=sys.stderr)


def _refused(path: Path, lock: Path, record: Mapping[str, Any] | None) -> InputError:
    import socket

    who = "another run"
    if record is not None:
        where = f" on {record['host']}" if record.get("host") not in (None, socket.gethostname()) else ""
        who = f"another run (process {record['pid']}{where})"
    return InputError(f"{who} is writing {path}; wait for it or choose another --out (lock file {lock})")


@contextlib.contextmanager
def claim(path: Path, say: Callable[[str], None] = _note) -> Iterator[Path]:
    """Hold ``<path>.lock`` while a run writes ``path``; a second claimant is refused.

    The lock is an exclusive ``flock`` on that file, held for as long as the run lasts: the
    kernel lets go of it when the process ends, however it ends. The file records the holder
    (:func:`writer_record`) for the message a second claimant gets. A lock file nobody holds is
    taken over, with a message (``say``), and what its writer left is removed (:func:`_left_by`);
    a lock file of an older version (a bare PID) whose process is still this program is refused.
    Where the file system has no ``flock``, the record alone decides (:func:`holder_alive`)."""
    import fcntl

    lock = Path(path).with_suffix(Path(path).suffix + ".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd, held, created = None, False, False
    try:  # a signal anywhere in here leaves no lock of ours behind
        for _ in range(20):
            try:
                fd, created = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644), True
            except FileExistsError:
                try:
                    fd = os.open(lock, os.O_RDWR)
                except FileNotFoundError:  # its holder just removed it
                    continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                flocked = True
            except BlockingIOError:
                created = False  # another claimant's now, even if this one made the file
                raise _refused(path, lock, _read_record(_read_text(lock))) from None
            except OSError:  # no flock on this file system
                flocked = False
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(lock))
            except FileNotFoundError:
                same = False
            if not same:  # removed by the holder that just let go of it: try the new one
                os.close(fd)
                fd, created = None, False
                continue
            old = os.pread(fd, 65536, 0).decode("utf-8", "replace")
            record = _read_record(old)
            if old.strip() and (not flocked or "host" not in (record or {})) and holder_alive(record):
                # an older version's lock (a bare PID) of a live run, or no flock to go by
                created = False
                raise _refused(path, lock, record)
            held = True
            if old.strip():
                _take_over(lock, old, say)
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(writer_record()) + "\n").encode("utf-8"), 0)
            break
        else:
            raise InputError(f"cannot take the lock {lock} for {path}")
        yield lock
    finally:
        if held or created:
            lock.unlink(missing_ok=True)  # before letting go: a claimant waiting on this file tries again
        if fd is not None:
            os.close(fd)


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
