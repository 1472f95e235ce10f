"""LQR design (Section IV-C): the LQR (31) on the minimum-damping model (19).

* :func:`lqr_gain`: weights the performance outputs ``y = [ẍ_c, F_dyn, x_cw]`` with
  ``Q_y = diag(η)`` and ``R``; the feedthrough of u into ẍ_c makes the cost cross terms
  ``N = Cᵀ Q_y D`` explicit.
"""

from __future__ import annotations

import math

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
    A, B, C, D = (np.asarray(m) for m in linear_matrices(plant, d))
    return A, B[:, 0], C, D[:, 0]


def output_lqr(A, B, C, D, Qy, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LQR for a cost on outputs ``y = C x + D u``: ``J = ∫ yᵀ Q_y y + uᵀ R u dt``.

    Expands to ``Q = Cᵀ Q_y C``, cross term ``N = Cᵀ Q_y D``, ``R' = R + Dᵀ Q_y D`` and
    solves the Riccati equation with python-control; returns ``(K, S, E)`` for ``u = -K x``.
    """
    import control

    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    Qy, R = np.atleast_2d(Qy), np.atleast_2d(R)
    Q = C.T @ Qy @ C
    Rt = R + D.T @ Qy @ D
    # symmetric by construction; rounding at large weights breaks exact symmetry
    K, S, E = control.lqr(A, B, (Q + Q.T) / 2, (Rt + Rt.T) / 2, C.T @ Qy @ D)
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
