"""Suite-wide fixtures."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _fmpy_logger_stays_valid():
    """fmpy's native logger proxy keeps one process-wide pointer to the last logger it was
    given; ``simulate_fmu`` leaves it at a logger freed on return. Point it back at the
    master's permanent logger after every test, as the master does for its own runs."""
    yield
    from orchestrator.cosim.master import heal_fmpy_logger

    heal_fmpy_logger()


_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """The suite loads pythonfmu FMUs in this process; in a few per cent of such processes the
    FMU library's teardown at interpreter exit aborts the process (README "Known limits"),
    after every test passed. Leave with the session's status before that teardown."""
    if _EXIT_STATUS and not hasattr(config, "workerinput"):
        from orchestrator.cosim.master import exit_process

        exit_process(_EXIT_STATUS[-1], fmus_loaded=True)  # tests load FMUs through fmpy directly too
