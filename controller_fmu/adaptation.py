"""Driving-state adaptation logic (Section IV-A, Fig. 7): the scheduling parameters.

Two branches of the same structure, one on the dynamic wheel load ``F̂_dyn / F_stat``
(→ q_fdyn) and one on the deflection ``x_cw / x̄_cw`` (→ q_susp):

* fast: ``e_f = w(r)`` (dead zone Γ and a fourth-order polynomial), low pass τ_f → ``q_f``;
* slow: ``σ² = LP_τs(r²)``, ``e_s = √σ² - 1/3`` (the 3σ bound), ``q_s = ∫ g_s e_s dt``
  with its output held in [0, 1] by stopping the integration at the limits (no wind-up);
* ``q = min(1, q_s + q_f)``.

Discretised at the controller's sample time h: both low passes keep the continuous pole
exactly (``a = e^{-h/τ}``) and take the current sample, ``y[n] = a y[n-1] + (1-a) u[n]``;
the integrator is ``q_s[n] = clip(q_s[n-1] + h g_s e_s[n], 0, 1)``. Plain scalar Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_fmu.errors import ParameterError
from plant_fmu.parameters import QuarterCarParameters


@dataclass(frozen=True)
class BranchParameters:
    """One adaptation branch.

    Attributes
    ----------
    scale : float
        Normalisation of the input signal (F_stat in N, or x̄_cw in m).
    dead_zone : float
        Γ of the scaling function w, in (0, 1).
    tau_fast, tau_slow : float
        Time constants of the fast low pass and of the variance low pass, s.
    gain_slow : float
        g_s of the slow integrator, 1/s.
    rms_bound : float
        Normalised rms bound of the slow branch (1/3, the 3σ rule).
    """

    scale: float
    dead_zone: float
    tau_fast: float
    tau_slow: float
    gain_slow: float
    rms_bound: float = 1.0 / 3.0

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in ("scale", "tau_fast", "tau_slow", "gain_slow", "rms_bound"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(owner, name, f"{v!r}: must be a finite number > 0")
        if not (0.0 <= self.dead_zone < 1.0):
            raise ParameterError(owner, "dead_zone", f"{self.dead_zone!r}: must lie in [0, 1)")

    def discretised(self, h: float) -> tuple[float, ...]:
        """Coefficients for :func:`branch_step`: (scale, Γ, a_f, a_s, h·g_s, bound)."""
        return (self.scale, self.dead_zone, math.exp(-h / self.tau_fast), math.exp(-h / self.tau_slow),
                h * self.gain_slow, self.rms_bound)


def wheel_load_branch(plant: QuarterCarParameters | None = None) -> BranchParameters:
    """q_fdyn: Γ = 0.8, τ_f = ½√(m_w/(c_c+c_w)) ≈ 6.1 ms, τ_s = ½√(m_c/c_c) ≈ 53 ms, g_s = 1."""
    p = plant or QuarterCarParameters()
    return BranchParameters(scale=p.F_stat, dead_zone=0.8, tau_fast=0.5 * math.sqrt(p.m_w / (p.c_c + p.c_w)),
                            tau_slow=0.5 * math.sqrt(p.m_c / p.c_c), gain_slow=1.0)


def deflection_branch(plant: QuarterCarParameters | None = None, x_bar: float = 0.05) -> BranchParameters:
    """q_susp: Γ = 0.6, τ_f = ⅓√(m_w/(c_c+c_w)) ≈ 4.1 ms, τ_s = √(m_c/c_c) ≈ 106 ms, g_s = 1.5."""
    p = plant or QuarterCarParameters()
    return BranchParameters(scale=x_bar, dead_zone=0.6, tau_fast=math.sqrt(p.m_w / (p.c_c + p.c_w)) / 3.0,
                            tau_slow=math.sqrt(p.m_c / p.c_c), gain_slow=1.5)


def scaling(r, dead_zone):
    """w(r) = 1 - (1 - s)⁴ with s = clip((|r| - Γ)/(1 - Γ), 0, 1): 0 in the dead zone, 1 at |r| ≥ 1."""
    s = (abs(r) - dead_zone) / (1.0 - dead_zone)
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    c = 1.0 - s
    return 1.0 - c * c * c * c


#: Initial state of a branch: (q_f, σ², q_s).
BRANCH_REST = (0.0, 0.0, 0.0)


def branch_step(state, signal, d):
    """One sample of a branch. ``state = (q_f, σ², q_s)``, ``d`` from ``discretised(h)``.

    Returns ``(new_state, q, e_s)`` with ``q = min(1, q_s + q_f)``.
    """
    scale, gamma, a_f, a_s, hg, bound = d[0], d[1], d[2], d[3], d[4], d[5]
    r = signal / scale
    q_f = a_f * state[0] + (1.0 - a_f) * scaling(r, gamma)
    sigma2 = a_s * state[1] + (1.0 - a_s) * r * r
    e_s = math.sqrt(sigma2) - bound
    q_s = state[2] + hg * e_s
    if q_s < 0.0:
        q_s = 0.0
    elif q_s > 1.0:
        q_s = 1.0
    q = q_s + q_f
    return (q_f, sigma2, q_s), (q if q < 1.0 else 1.0), e_s
