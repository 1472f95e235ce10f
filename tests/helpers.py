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
    """Ctrl-C as a terminal gives it: the default action in this process (and, for ``preexec_fn``, in
    a child). A shell that starts pytest in the background starts it with SIGINT ignored, which
    Python then keeps ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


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
