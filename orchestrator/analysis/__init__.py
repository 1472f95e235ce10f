"""Performance measures (KPIs) and studies: integration convergence, coupling error,
road calibration, estimator accuracy."""
