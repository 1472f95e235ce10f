"""Stability of the scheduled controller (Section IV-B): circle criterion and CQLF.

* :func:`circle_criterion`: condition (23) ``Re G(jω) > -1/(d_c,max - d_c,min)`` for
  ``G(s) = cᵀ (sI - A_reg)⁻¹ b_Fd``, ``A_reg = A_lin(d_c,min) - b kᵀ`` (20)–(21).
* :func:`find_cqlf`: a common quadratic Lyapunov function for the six vertices (25)–(27).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_fmu.errors import InputError
from plant_fmu.parameters import QuarterCarParameters

from .lqr import _gain, design_model


@dataclass(frozen=True)
class CircleResult:
    passed: bool
    margin: float  # min over ω of Re G(jω) + 1/(d_max - d_min), in m/(N·s); > 0 passes
    frequency_hz: float  # where the margin is smallest (inf: as ω → ∞)
    hurwitz: bool  # A_reg asymptotically stable
    sector: tuple[float, float]


def circle_response(k, plant: QuarterCarParameters | None = None, d_min: float | None = None,
                    w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``G(jω) = cᵀ (jωI - A_reg)⁻¹ b_Fd`` of (20)–(21) on ``w`` (rad/s; default 1e-2–1e5, 20 000 points)."""
    plant = plant or QuarterCarParameters()
    k = _gain(k)
    A, b, _, _ = design_model(plant, d_min)
    A_reg = A - np.outer(b, k)
    b_fd = np.array([0.0, -1.0 / plant.m_c, 0.0, 1.0 / plant.m_w])
    c = np.array([0.0, -1.0, 0.0, 1.0])
    w = np.geomspace(1e-2, 1e5, 20000) if w is None else np.asarray(w, dtype=float)
    eye = np.eye(4)
    G = np.array([c @ np.linalg.solve(1j * wi * eye - A_reg, b_fd) for wi in w])
    return w, G


def circle_criterion(k, plant: QuarterCarParameters | None = None,
                     sector: tuple[float, float] | None = None) -> CircleResult:
    """Check (23) for gain ``k`` and the damper sector (default: the table's secant range on ±1.5 m/s)."""
    plant = plant or QuarterCarParameters()
    k = _gain(k)
    d_min, d_max = _sector(plant, sector)
    A, b, _, _ = design_model(plant, d_min)
    hurwitz = bool(np.max(np.linalg.eigvals(A - np.outer(b, k)).real) < 0)
    w, G = circle_response(k, plant, d_min)
    i = int(np.argmin(G.real))
    margin = float(G.real[i] + 1.0 / (d_max - d_min))
    # smallest at the top of the grid: Re G stays >= its limit 0 and the infimum is at ω → ∞
    f = math.inf if i == len(w) - 1 else float(w[i] / (2 * np.pi))
    return CircleResult(hurwitz and margin > 0, margin, f, hurwitz, (d_min, d_max))


# --- common quadratic Lyapunov function (Proposition 1, (24)–(27)) ---------------------------

#: The paper's CQLF matrix (39), rounded to 1e-4 there.
PAPER_P = np.array([
    [5.5024, 0.8632, -5.2069, 0.0128],
    [0.8632, 0.8574, -4.2785, 0.0121],
    [-5.2069, -4.2785, 2060.9480, 0.2039],
    [0.0128, 0.0121, 0.2039, 0.3257],
])


def _sector(plant: QuarterCarParameters, sector) -> tuple[float, float]:
    d_min, d_max = plant.damper.secant_range() if sector is None else (float(sector[0]), float(sector[1]))
    if not (math.isfinite(d_min) and math.isfinite(d_max) and 0 <= d_min < d_max):
        raise InputError(f"sector [{d_min}, {d_max}] N s/m: needs 0 <= d_c,min < d_c,max")
    return d_min, d_max


def _gain_set(gains) -> dict[str, np.ndarray]:
    items = gains.items() if isinstance(gains, dict) else ((f"k{i + 1}", k) for i, k in enumerate(gains))
    out = {str(name): _gain(k) for name, k in items}
    if not out:
        raise InputError("gain set: needs at least one gain vector")
    return out


def vertices(gains, plant: QuarterCarParameters | None = None,
             sector: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """The closed-loop matrices ``A_lin(d) - b kᵀ`` for every gain and both sector ends (25)–(27).

    ``gains`` is a dict ``{name: k}`` (or a sequence); keys of the result are ``"name@d_min"``
    and ``"name@d_max"``, in the order of the paper (comfort, safety, deflection).
    """
    plant = plant or QuarterCarParameters()
    d_min, d_max = _sector(plant, sector)
    out = {}
    for name, k in _gain_set(gains).items():
        for label, d in (("d_min", d_min), ("d_max", d_max)):
            A, b, _, _ = design_model(plant, d)
            out[f"{name}@{label}"] = A - np.outer(b, k)
    return out


@dataclass(frozen=True)
class LyapunovCheck:
    """How well ``P`` satisfies (24): ``P A⁽ⁱ⁾ + A⁽ⁱ⁾ᵀ P ≤ -εI`` for every vertex, ``P > 0``."""

    passed: bool
    epsilon: float
    worst: dict[str, float]  # per vertex: largest eigenvalue of P A + Aᵀ P (must be ≤ -ε)
    min_eig_P: float

    @property
    def margin(self) -> float:
        """``-ε - max_i λ_max(P A⁽ⁱ⁾ + A⁽ⁱ⁾ᵀ P)``; ≥ 0 passes."""
        return -self.epsilon - max(self.worst.values())


def check_lyapunov(P, gains, plant: QuarterCarParameters | None = None,
                   sector: tuple[float, float] | None = None, epsilon: float = 1.0) -> LyapunovCheck:
    """Check a given ``P`` against (24) for the vertices of ``gains`` (e.g. the paper's P (39))."""
    P = np.asarray(P, dtype=float)
    if P.shape != (4, 4) or not np.all(np.isfinite(P)):
        raise InputError(f"Lyapunov matrix P: need a finite 4×4 matrix, got shape {P.shape}")
    if not np.allclose(P, P.T, rtol=1e-12, atol=0.0):
        raise InputError("Lyapunov matrix P: must be symmetric")
    if not (math.isfinite(epsilon) and epsilon > 0):
        raise InputError(f"epsilon: {epsilon!r} must be finite and > 0")
    worst = {name: float(np.linalg.eigvalsh(P @ A + A.T @ P).max())
             for name, A in vertices(gains, plant, sector).items()}
    min_eig = float(np.linalg.eigvalsh(P).min())
    return LyapunovCheck(min_eig > 0 and max(worst.values()) <= -epsilon, float(epsilon), worst, min_eig)


@dataclass(frozen=True)
class CQLFResult:
    feasible: bool  # a P was found and passes check_lyapunov
    P: np.ndarray | None
    status: str  # the solver's status
    solver: str
    check: LyapunovCheck | None


def find_cqlf(gains, plant: QuarterCarParameters | None = None, sector: tuple[float, float] | None = None,
              epsilon: float = 1.0, solver: str = "CLARABEL") -> CQLFResult:
    """Search a common quadratic Lyapunov function for the vertices (25)–(27) by an SDP.

    Minimises ``trace P`` subject to ``P ⪰ 0`` and ``P A⁽ⁱ⁾ + A⁽ⁱ⁾ᵀ P ⪯ -ε(1 + 10⁻⁴) I`` (the
    small tightening leaves room for the solver's tolerance, so the returned P passes the
    exact check with ``ε``). ε fixes the scale of P, which makes the problem bounded; without
    a P the solver proves infeasibility (``feasible=False``, ``status="infeasible"``).
    """
    try:
        import cvxpy as cp
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("the CQLF search needs cvxpy: pip install 'adaptive-suspension[design]'") from None
    if not (math.isfinite(epsilon) and epsilon > 0):
        raise InputError(f"epsilon: {epsilon!r} must be finite and > 0")
    solvers = {s.upper() for s in cp.installed_solvers()}
    if solver.upper() not in solvers:
        raise InputError(f"SDP solver {solver!r} is not installed; installed: {', '.join(sorted(solvers))}")
    verts = vertices(gains, plant, sector)
    P = cp.Variable((4, 4), symmetric=True)
    tight = epsilon * (1.0 + 1e-4) * np.eye(4)
    cons = [P >> 0] + [P @ A + A.T @ P << -tight for A in verts.values()]
    prob = cp.Problem(cp.Minimize(cp.trace(P)), cons)
    try:
        prob.solve(solver=solver.upper())
    except cp.error.SolverError as exc:
        return CQLFResult(False, None, f"solver error: {exc}", solver, None)
    if P.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        return CQLFResult(False, None, str(prob.status), solver, None)
    Pv = (P.value + P.value.T) / 2
    check = check_lyapunov(Pv, gains, plant, sector, epsilon)
    return CQLFResult(check.passed, Pv, str(prob.status), solver, check)
