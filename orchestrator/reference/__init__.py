"""The monolithic reference simulator: the rig in one loop, compiled with numba, with the
co-simulation master's sampling and hold semantics (docs/timing.md)."""

from orchestrator.reference.controllers import EstimatedController, IdealEstimatorController, SensorNoise
from orchestrator.reference.simulator import (
    DEFAULT_SUBSTEPS,
    SIGNALS,
    STEP,
    Passive,
    SimulationResult,
    StateFeedback,
    simulate,
    simulate_batch,
)

__all__ = [
    "DEFAULT_SUBSTEPS",
    "SIGNALS",
    "STEP",
    "EstimatedController",
    "IdealEstimatorController",
    "Passive",
    "SensorNoise",
    "SimulationResult",
    "StateFeedback",
    "simulate",
    "simulate_batch",
]
