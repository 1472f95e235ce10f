"""The monolithic reference simulator: the rig in one loop, compiled with numba, with the
co-simulation master's sampling and hold semantics (docs/timing.md); a system of the bundle's
FMUs as one of its runs (:mod:`orchestrator.reference.setup`)."""

from orchestrator.reference.controllers import (
    EstimatedController,
    IdealEstimatorController,
    SensorNoise,
    TrueStateController,
)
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
    "TrueStateController",
    "simulate",
    "simulate_batch",
]
