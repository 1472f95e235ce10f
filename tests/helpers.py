"""Helpers the test modules share (``from helpers import ...``: pytest puts ``tests/`` on the path)."""

from __future__ import annotations

import shutil
import signal
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def started_slave(cls, instance_name: str | None = None, **params):
    """A slave class instantiated, its parameters set, set up at t = 0 and initialised: ready to step."""
    s = cls(instance_name=instance_name or cls.__name__)
    for k, v in params.items():
        setattr(s, k, v)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def sigint_as_at_a_terminal() -> None:
    """Ctrl-C and a closed terminal as a terminal gives them: the default actions of SIGINT and
    SIGHUP in this process (and, for ``preexec_fn``, in a child). A shell that starts pytest in the
    background starts it with SIGINT ignored, ``nohup`` with SIGHUP ignored, and a command keeps a
    signal it was started with ignored (Python SIGINT, ours SIGHUP too: ``nohup`` means it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def foreign_build():
    """``tests/foreign/build.py`` (the C host and the C FMUs of other tools), or a skip without a C compiler."""
    sys.path.insert(0, str(TESTS))
    try:
        from foreign import build
    finally:
        sys.path.remove(str(TESTS))
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    return build


#: The run loop's pause for tests (orchestrator/cosim/execution.py, docs/tests.md).
HOLD_ENV = "SUSPENSION_TEST_HOLD"
#: How long a test waits for a state it expects before it calls the run stuck: a bound on a
#: hang, not a guess at how fast anything is (the states it waits for come in seconds).
STUCK_S = 600.0


def hold_env(hold: Path, tick: int, **more: str) -> dict[str, str]:
    """The environment of a command whose first run stops at ``tick`` (or the first stretch past
    it) and waits there until the file ``hold`` is removed or a signal stops the run."""
    import os

    return {**os.environ, HOLD_ENV: f"{tick}:{hold}", **more}


def wait_for(what: str, done, proc=None, poll_s: float = 0.01):
    """Wait until ``done()`` returns something true (an observed state of another process) and
    return it; fail if ``proc`` (a Popen) ends first, or after :data:`STUCK_S`."""
    import time

    deadline = time.monotonic() + STUCK_S
    while True:
        value = done()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the process ended (exit {proc.returncode}) before {what}: {err[-2000:]}")
        if time.monotonic() > deadline:
            pytest.fail(f"nothing after {STUCK_S:g} s: {what}")
        time.sleep(poll_s)


def wait_for_hold(hold: Path, proc=None) -> tuple[int, int]:
    """(pid, tick) of the run held at ``hold`` (:func:`hold_env`), once it is held there."""
    text = wait_for(f"a run is held at {hold}", lambda: hold.is_file() and hold.read_text(), proc)
    pid, tick = text.split()
    return int(pid), int(tick)
