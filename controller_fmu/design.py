"""Controller design tools (Section IV-B, IV-C): LQR on the minimum-damping model and the
circle criterion for the damper sector.

* :func:`lqr_gain`: the LQR (31) for the linear model (19) with ``d_c = d_c,min``, weighting
  the performance outputs ``y = [ẍ_c, F_dyn, x_cw]`` with ``Q_y = diag(η)`` and ``R``; the
  feedthrough of u into ẍ_c makes the cost cross terms ``N = Cᵀ Q_y D`` explicit.
* :func:`circle_criterion`: condition (23) ``Re G(jω) > -1/(d_c,max - d_c,min)`` for
  ``G(s) = cᵀ (sI - A_reg)⁻¹ b_Fd``, ``A_reg = A_lin(d_c,min) - b kᵀ`` (20)–(21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_fmu.errors import InputError
from plant_fmu.linear import linear_matrices
from plant_fmu.parameters import QuarterCarParameters


def _weights(eta) -> np.ndarray:
    try:
        w = np.array(eta, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"LQR weights η: {eta!r} is not a vector of numbers") from None
    if w.shape != (3,):
        raise InputError(f"LQR weights η: need 3 weights (ẍ_c, F_dyn, x_cw), got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError(f"LQR weights η: {w.tolist()} must be finite and > 0 (Q_y positive definite)")
    return w


def _gain(k) -> np.ndarray:
    try:
        g = np.array(k, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"gain k: {k!r} is not a vector of numbers") from None
    if g.shape != (4,) or not np.all(np.isfinite(g)):
        raise InputError(f"gain k: need 4 finite gains (x_cw, ẋ_c, x_w - x_g, ẋ_w), got {np.shape(g)}")
    return g


def design_model(plant: QuarterCarParameters | None = None, d_c: float | None = None):
    """A, b (force input) and the output matrices of (19) with ``d_c`` (default d_c,min of the table)."""
    plant = plant or QuarterCarParameters()
    d = plant.damper.secant_range()[0] if d_c is None else float(d_c)
    A, B, C, D = linear_matrices(plant, d)
    return A, B[:, 0], C, D[:, 0]


def output_lqr(A, B, C, D, Qy, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LQR for a cost on outputs ``y = C x + D u``: ``J = ∫ yᵀ Q_y y + uᵀ R u dt``.

    Expands to ``Q = Cᵀ Q_y C``, cross term ``N = Cᵀ Q_y D``, ``R' = R + Dᵀ Q_y D`` and
    solves the Riccati equation with python-control; returns ``(K, S, E)`` for ``u = -K x``.
    """
    import control

    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    Qy, R = np.atleast_2d(Qy), np.atleast_2d(R)
    K, S, E = control.lqr(A, B, C.T @ Qy @ C, R + D.T @ Qy @ D, C.T @ Qy @ D)
    return np.asarray(K), np.asarray(S), np.asarray(E)


def lqr_gain(eta, plant: QuarterCarParameters | None = None, R: float = 1.0,
             d_c: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LQR gain k (``u = -kᵀ x``, (16)) minimising (31); returns ``(k, S, closed-loop poles)``.

    ``J = ∫ yᵀ Q_y y + R u² dt`` with ``y = C x + D u`` is ``∫ xᵀ Q x + 2 xᵀ N u + R' u²`` with
    ``Q = Cᵀ Q_y C``, ``N = Cᵀ Q_y D``, ``R' = R + Dᵀ Q_y D``; python-control solves the
    Riccati equation with the cross term.
    """
    w = _weights(eta)
    if not (math.isfinite(R) and R > 0):
        raise InputError(f"LQR weight R: {R!r} must be finite and > 0")
    A, b, C, D = design_model(plant, d_c)
    K, S, E = output_lqr(A, b.reshape(4, 1), C, D.reshape(3, 1), np.diag(w), [[R]])
    return K.ravel(), S, E


@dataclass(frozen=True)
class CircleResult:
    passed: bool
    margin: float  # min over ω of Re G(jω) + 1/(d_max - d_min), in m/(N·s); > 0 passes
    frequency_hz: float  # where the margin is smallest
    hurwitz: bool  # A_reg asymptotically stable
    sector: tuple[float, float]


def circle_criterion(k, plant: QuarterCarParameters | None = None,
                     sector: tuple[float, float] | None = None) -> CircleResult:
    """Check (23) for gain ``k`` and the damper sector (default: the table's secant range on ±1.5 m/s)."""
    plant = plant or QuarterCarParameters()
    k = _gain(k)
    d_min, d_max = plant.damper.secant_range() if sector is None else (float(sector[0]), float(sector[1]))
    if not (math.isfinite(d_min) and math.isfinite(d_max) and 0 <= d_min < d_max):
        raise InputError(f"sector [{d_min}, {d_max}] N s/m: needs 0 <= d_c,min < d_c,max")
    A, b, _, _ = design_model(plant, d_min)
    A_reg = A - np.outer(b, k)
    hurwitz = bool(np.max(np.linalg.eigvals(A_reg).real) < 0)
    b_fd = np.array([0.0, -1.0 / plant.m_c, 0.0, 1.0 / plant.m_w])
    c = np.array([0.0, -1.0, 0.0, 1.0])
    w = np.geomspace(1e-2, 1e5, 20000)
    eye = np.eye(4)
    re = np.array([np.real(c @ np.linalg.solve(1j * wi * eye - A_reg, b_fd)) for wi in w])
    i = int(np.argmin(re))
    margin = float(re[i] + 1.0 / (d_max - d_min))
    return CircleResult(hurwitz and margin > 0, margin, float(w[i] / (2 * np.pi)), hurwitz, (d_min, d_max))
