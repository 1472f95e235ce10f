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
