"""Offline controller and estimator design (Section IV): LQR, circle criterion, CQLF,
NSGA-II Pareto design, interpolation study, estimator tuning. Never bundled in an FMU."""
