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


class Fmi3Library:
    """An FMI 3 FMU's binary driven through ctypes with the standard's signatures (fmpy's ``fmi3``
    types), for the calls a host may get wrong: ``call(name, *args)`` returns the status, ``messages``
    holds what the FMU logged as ``(status, category, text)``."""

    def __init__(self, folder: Path, model: str):
        import ctypes

        from fmpy import fmi3

        self.ct, self.f3 = ctypes, fmi3
        self.folder = Path(folder)
        self.lib = ctypes.CDLL(str(self.folder / "binaries" / "x86_64-linux" / f"{model}.so"))
        self.model = model
        self.messages: list[tuple[int, str, str]] = []

        def log(env, status, category, message):
            self.messages.append((int(status), (category or b"").decode(), (message or b"").decode()))

        self._log = fmi3.fmi3LogMessageCallback(log)
        f = self.lib.fmi3InstantiateCoSimulation
        f.restype = ctypes.c_void_p
        f.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, fmi3.fmi3Boolean, fmi3.fmi3Boolean,
                      fmi3.fmi3Boolean, fmi3.fmi3Boolean, ctypes.POINTER(fmi3.fmi3ValueReference), ctypes.c_size_t,
                      ctypes.c_void_p, fmi3.fmi3LogMessageCallback, ctypes.c_void_p]

    def instantiate(self, token: str, resources: str | None = "default", event_mode: bool = False,
                    name: str = "probe"):
        """``fmi3InstantiateCoSimulation``: the instance (an int) or None; ``resources`` default: the
        folder's ``resources/`` with its trailing separator."""
        path = str(self.folder / "resources") + "/" if resources == "default" else resources
        return self.lib.fmi3InstantiateCoSimulation(name.encode(), token.encode(),
                                                    None if path is None else path.encode(), False, False,
                                                    event_mode, False, None, 0, None, self._log, None)

    def call(self, name: str, *args) -> int:
        f = getattr(self.lib, name)
        f.restype = self.ct.c_int
        conv = {bool: self.f3.fmi3Boolean, float: self.ct.c_double}  # what ctypes cannot pass as they are
        return int(f(*[conv[type(a)](a) if type(a) in conv else a for a in args]))

    def float64(self, values):
        return (self.ct.c_double * len(values))(*values)

    def vrs(self, values):
        return (self.ct.c_uint32 * len(values))(*values)

    def inst(self, instance):
        return self.ct.c_void_p(instance)

    def do_step(self, instance, t: float, h: float) -> tuple[int, bool, bool, bool, float]:
        """``fmi3DoStep``: (status, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)."""
        b = [self.f3.fmi3Boolean(True) for _ in range(3)]
        last = self.ct.c_double(-1.0)
        f = self.lib.fmi3DoStep
        f.restype = self.ct.c_int
        f.argtypes = [self.ct.c_void_p, self.ct.c_double, self.ct.c_double, self.f3.fmi3Boolean,
                      *[self.ct.POINTER(self.f3.fmi3Boolean)] * 3, self.ct.POINTER(self.ct.c_double)]
        st = f(instance, t, h, True, *[self.ct.byref(x) for x in b], self.ct.byref(last))
        return int(st), b[0].value, b[1].value, b[2].value, last.value

    def errors(self) -> str:
        """The messages of status error or worse, one a line, and forget them."""
        out = "\n".join(m for st, _, m in self.messages if st >= 3)
        self.messages.clear()
        return out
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
