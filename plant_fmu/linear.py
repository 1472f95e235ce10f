"""Linear quarter-car model (3)–(4) and the quasi-linear design model (19).

Derived from the same parameter object as the nonlinear model; friction is left out and
the damper is linear with coefficient ``d_c`` (for the design model, d_c,min of the table).
Standard library only (matrices as lists of row lists, :mod:`plant_fmu.matrices`), so the FMUs
and the design tools can both use it; the design tools take the matrices with ``numpy.asarray``.
"""

from __future__ import annotations

import math

from . import matrices as mx
from .parameters import ActuatorParameters, QuarterCarParameters


def linear_matrices(params: QuarterCarParameters, d_c: float) -> tuple[list[list[float]], ...]:
    """State-space matrices of (3)–(4) with a linear damper ``d_c`` (N s/m).

    Returns ``A`` (4×4), ``B`` (4×2, columns: u = F, u_d = ẋ_g), ``C`` (3×4) and ``D`` (3×2)
    for the state (1) ``[x_c - x_w, ẋ_c, x_w - x_g, ẋ_w]`` and the performance outputs
    (2) ``[ẍ_c, F_dyn, x_c - x_w]``, each a list of row lists.
    """
    m_c, m_w, c_c, c_w, d_w = params.m_c, params.m_w, params.c_c, params.c_w, params.d_w
    A = [
        [0.0, 1.0, 0.0, -1.0],
        [-c_c / m_c, -d_c / m_c, 0.0, d_c / m_c],
        [0.0, 0.0, 0.0, 1.0],
        [c_c / m_w, d_c / m_w, -c_w / m_w, -(d_c + d_w) / m_w],
    ]
    B = [
        [0.0, 0.0],
        [1.0 / m_c, 0.0],
        [0.0, -1.0],
        [-1.0 / m_w, d_w / m_w],
    ]
    C = [
        [-c_c / m_c, -d_c / m_c, 0.0, d_c / m_c],
        [0.0, 0.0, -c_w, -d_w],
        [1.0, 0.0, 0.0, 0.0],
    ]
    D = [
        [1.0 / m_c, 0.0],
        [0.0, d_w],
        [0.0, 0.0],
    ]
    return A, B, C, D


def natural_frequencies(params: QuarterCarParameters) -> tuple[float, float]:
    """Undamped natural frequencies (f_c, f_w) in Hz of the sprung and unsprung mass.

    Read off the linearised model's stiffness terms: ``f_c = √(c_c/m_c)/2π`` (1.50 Hz) and
    ``f_w = √(c_w/m_w)/2π`` (12.69 Hz), as in Table I.
    """
    A, *_ = linear_matrices(params, d_c=0.0)
    return math.sqrt(-A[1][0]) / (2 * math.pi), math.sqrt(-A[3][2]) / (2 * math.pi)


def expm(M) -> list[list[float]]:
    """Matrix exponential by scaling and squaring of a Taylor series (plain Python, :mod:`.matrices`).

    ``M`` is a square matrix (nested sequence); for the small matrices of the rig, it agrees with
    ``scipy.linalg.expm`` to rounding.
    """
    M = mx.matrix(M)
    n = len(M)
    norm = mx.norm1(M)
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0 else 0
    A = mx.divided(M, 2.0**squarings)
    result = mx.eye(n)
    term = mx.eye(n)
    for k in range(1, 25):  # ||A|| <= 1/2: the remainder is below 1e-30
        term = mx.divided(mx.matmul(term, A), k)
        result = mx.add(result, term)
    for _ in range(squarings):
        result = mx.matmul(result, result)
    return result


def actuator_zoh(actuator: ActuatorParameters, h: float) -> tuple[float, ...]:
    """Zero-order-hold discretisation of the actuator (10) for step ``h`` (s).

    Returns ``(Φ11, Φ12, Φ21, Φ22, Γ1, Γ2)`` with ``Φ = e^{A h}`` and
    ``Γ = ∫₀ʰ e^{A s} ds b``, from the exponential of the augmented matrix ``[[A, b], [0, 0]]``.
    """
    (a11, a12), (a21, a22) = actuator.A_lm
    b1, b2 = actuator.b_lm
    E = expm([[a11 * h, a12 * h, b1 * h], [a21 * h, a22 * h, b2 * h], [0.0, 0.0, 0.0]])
    return (E[0][0], E[0][1], E[1][0], E[1][1], E[0][2], E[1][2])
