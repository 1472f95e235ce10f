"""Suite-wide fixtures."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _fmpy_logger_stays_valid():
    """fmpy's native logger proxy keeps one process-wide pointer to the last logger it was
    given; ``simulate_fmu`` leaves it at a logger freed on return. Point it back at the
    master's permanent logger after every test, as the master does for its own runs."""
    yield
    from orchestrator.cosim.workarounds import heal_fmpy_logger

    heal_fmpy_logger()


_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Some tests load FMUs with pythonfmu's own binary in this process (the two runtimes compared,
    the benchmark's trivial FMUs); in a few per cent of such processes that library's teardown at
    interpreter exit aborts the process (docs/hosts.md, "Which runtime"), after every test passed. Then
    leave with the session's status before that teardown; otherwise exit as usual."""
    if _EXIT_STATUS and not hasattr(config, "workerinput"):
        from orchestrator.cosim.workarounds import exit_process, pythonfmu_binaries_loaded

        if pythonfmu_binaries_loaded():
            exit_process(_EXIT_STATUS[-1])
