"""State estimator of Section IV ([43]): two parallel Kalman filters with the damper force
taken out of the model and fed in as a known input.

Each filter runs at the sample time h on the linear quarter car with no damper in A,
``ẋ = A₀ x + b (F_d(v̂_d) + F - F_f2) - b_c F_f1 + b_w ẋ_g``: the known inputs are the damper
force from the filter's own estimate of the damper velocity, the measured actuator force
``100 N/A · i_act``, and the friction forces of the plant model from the estimated
velocities (our addition: Coulomb friction of 115 N is the largest force the linear model
would otherwise miss); the road velocity ẋ_g is process noise. Measurements: ẍ_c, ẍ_w, x_cw.
The *chassis* filter supplies x_cw and ẋ_c, the *wheel* filter x_w - x_g, ẋ_w and F̂_dyn.

The baseline is one Kalman filter on the model linearised at rest (damper slope at the
origin in A, the actuator force the only input).

Both use the steady-state gain (Riccati iteration, plain Python over the small matrices of
:mod:`plant_fmu.matrices`: the same numbers on every machine). One sample, ``step``:
predict with the inputs of the previous sample, then correct with the new measurements.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from plant_fmu import matrices as mx
from plant_fmu.data_files import data_path
from plant_fmu.errors import InputError, ParameterError
from plant_fmu.linear import expm, linear_matrices
from plant_fmu.model import damper_force, friction_forces
from plant_fmu.parameters import P_C_W, P_D_W, QuarterCarParameters

STATES = ("x_cw", "xd_c", "x_wg", "xd_w")


def _probe():
    pass


#: Whether this is the compiled module: the estimator then hands the FMU's port a C entry of its sample
#: (``c_entry``, typed in ``estimator.pxd``).
_COMPILED = type(_probe).__name__ != "function"
MEASUREMENTS = ("xdd_c", "xdd_w", "x_cw")


@dataclass(frozen=True)
class KalmanTuning:
    """Noise covariances of one filter (diagonal): per-step variances.

    Attributes
    ----------
    road_velocity : float
        Variance of the road velocity ẋ_g entering as process noise, (m/s)².
    states : 4 floats
        Extra process-noise variances on the four states (model error).
    measurements : 3 floats
        Measurement-noise variances of ẍ_c, ẍ_w (m²/s⁴) and x_cw (m²).
    """

    road_velocity: float
    states: tuple[float, float, float, float]
    measurements: tuple[float, float, float]

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name, values in (("road_velocity", (self.road_velocity,)), ("states", self.states),
                             ("measurements", self.measurements)):
            for v in values:
                if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                    raise ParameterError(owner, name, f"{list(values)}: variances must be finite and > 0 "
                                                      "(the covariance must be positive definite)")
        if len(self.states) != 4 or len(self.measurements) != 3:
            raise ParameterError(owner, "states", "needs 4 state and 3 measurement variances")

    def as_vector(self) -> tuple[float, ...]:
        """The eight variances in the order of :data:`TUNING_FIELDS`."""
        return (float(self.road_velocity), *(float(v) for v in self.states), *(float(v) for v in self.measurements))

    @classmethod
    def from_vector(cls, v) -> KalmanTuning:
        v = [float(x) for x in v]
        return cls(v[0], tuple(v[1:5]), tuple(v[5:8]))


@dataclass(frozen=True)
class FilterModel:
    """Discrete model and steady-state gain of one filter (all plain tuples, row-major)."""

    phi: tuple  # 4x4
    gamma: tuple  # 4, internal force input u = F_d + F - F_f2 (+ chassis, - wheel); F for the baseline
    gamma_c: tuple  # 4, chassis-only force input -F_f1 (friction of the chassis guides)
    C: tuple  # 3x4
    D: tuple  # 3, for u
    D_c: tuple  # 3, for the chassis-only input
    K: tuple  # 4x3
    damper_input: bool


def solve_riccati(phi, C, Q, R, max_iter: int = 60, rtol: float = 1e-14) -> list[list[float]]:
    """Steady-state prediction covariance of the Kalman filter, by the doubling algorithm.

    Solves ``P = Φ P Φᵀ - Φ P Cᵀ (C P Cᵀ + R)⁻¹ C P Φᵀ + Q`` (matrices as nested sequences; plain
    Python, quadratic convergence: each iteration doubles the horizon of the Riccati recursion).
    Raises :class:`~plant_fmu.matrices.SingularMatrixError` where a matrix to solve with is singular.
    """
    phi, C, Q, R = mx.matrix(phi), mx.matrix(C), mx.matrix(Q), mx.matrix(R)
    n = len(phi)
    A, G, H = mx.transpose(phi), mx.matmul(mx.transpose(C), mx.solve(R, C)), Q
    eye = mx.eye(n)
    for _ in range(max_iter):
        W = mx.solve(mx.add(eye, mx.matmul(G, H)), eye)
        AW = mx.matmul(A, W)
        A_next = mx.matmul(AW, A)
        G = mx.add(G, mx.matmul(mx.matmul(AW, G), mx.transpose(A)))
        H_next = mx.add(H, mx.matmul(mx.matmul(mx.matmul(mx.transpose(A), H), W), A))
        done = mx.max_abs(mx.sub(H_next, H)) <= rtol * mx.max_abs(H_next)
        A, H = A_next, mx.symmetric_part(H_next)
        if done:
            return H
    raise InputError(f"Kalman filter design: the Riccati equation did not converge in {max_iter} doublings")


def design_filter(plant: QuarterCarParameters, tuning: KalmanTuning, h: float, damper_input: bool = True,
                  max_iter: int = 60, rtol: float = 1e-14) -> FilterModel:
    """Discretise the filter model (zero-order hold) and solve the Riccati equation for the gain."""
    d_c = 0.0 if damper_input else plant.damper.slope_at_origin
    A, B, C, D = linear_matrices(plant, d_c)
    # measurements: ẍ_c (row 0 of C), ẍ_w, x_cw
    m_w = plant.m_w
    Cw = [plant.c_c / m_w, d_c / m_w, -plant.c_w / m_w, -(d_c + plant.d_w) / m_w]  # ẍ_w without its ẋ_g term
    Cm = [list(C[0]), Cw, list(C[2])]
    Dm = [D[0][0], -1.0 / m_w, 0.0]
    Dc = [1.0 / plant.m_c, 0.0, 0.0]
    b_c = [0.0, 1.0 / plant.m_c, 0.0, 0.0]
    aug = mx.zeros(7, 7)
    for i in range(4):
        aug[i][:4] = [a * h for a in A[i]]
        aug[i][4] = B[i][0] * h
        aug[i][5] = B[i][1] * h
        aug[i][6] = b_c[i] * h
    E = expm(aug)
    phi = [row[:4] for row in E[:4]]
    gamma, gamma_w, gamma_c = ([E[i][j] for i in range(4)] for j in (4, 5, 6))
    Q = mx.add(mx.scale(mx.outer(gamma_w, gamma_w), tuning.road_velocity), mx.diag(tuning.states))
    R = mx.diag(tuning.measurements)
    P = solve_riccati(phi, Cm, Q, R, max_iter, rtol)
    CmT = mx.transpose(Cm)
    K = mx.matmul(mx.matmul(P, CmT), mx.inverse(mx.add(mx.matmul(mx.matmul(Cm, P), CmT), R)))
    if not damper_input:  # the baseline knows only the actuator force
        gamma_c, Dc = [0.0] * 4, [0.0] * 3
    flat = lambda m: tuple(v for row in m for v in row)  # noqa: E731 - row-major
    return FilterModel(flat(phi), tuple(gamma), tuple(gamma_c), flat(Cm), tuple(Dm), tuple(Dc), flat(K),
                       damper_input)


def known_forces(x, f_meas, use_model, p, v_tab, f_tab):
    """Known inputs from an estimate: (internal force, chassis-only force) in N.

    With ``use_model`` the damper force ``F_d(v̂_d)`` and the friction forces (tanh model of
    the plant) are added to the measured actuator force; the baseline uses the latter only.
    """
    if not use_model:
        return f_meas, 0.0
    f_f1, f_f2 = friction_forces(x[1], x[3], p)
    return f_meas + damper_force(x[3] - x[1], v_tab, f_tab) - f_f2, -f_f1


def filter_step(x, u_prev, y0, y1, y2, f_meas, phi, gam, gamc, C, D, Dc, K, use_model, p, v_tab, f_tab):
    """One sample of one filter. Returns (x̂, u, innovations).

    ``x`` is the previous estimate, ``u_prev`` the known inputs (internal, chassis-only)
    applied since the previous sample.
    """
    ua, ub = u_prev[0], u_prev[1]
    x0 = phi[0] * x[0] + phi[1] * x[1] + phi[2] * x[2] + phi[3] * x[3] + gam[0] * ua + gamc[0] * ub
    x1 = phi[4] * x[0] + phi[5] * x[1] + phi[6] * x[2] + phi[7] * x[3] + gam[1] * ua + gamc[1] * ub
    x2 = phi[8] * x[0] + phi[9] * x[1] + phi[10] * x[2] + phi[11] * x[3] + gam[2] * ua + gamc[2] * ub
    x3 = phi[12] * x[0] + phi[13] * x[1] + phi[14] * x[2] + phi[15] * x[3] + gam[3] * ua + gamc[3] * ub
    ua, ub = known_forces((x0, x1, x2, x3), f_meas, use_model, p, v_tab, f_tab)
    e0 = y0 - (C[0] * x0 + C[1] * x1 + C[2] * x2 + C[3] * x3 + D[0] * ua + Dc[0] * ub)
    e1 = y1 - (C[4] * x0 + C[5] * x1 + C[6] * x2 + C[7] * x3 + D[1] * ua + Dc[1] * ub)
    e2 = y2 - (C[8] * x0 + C[9] * x1 + C[10] * x2 + C[11] * x3 + D[2] * ua + Dc[2] * ub)
    x0 += K[0] * e0 + K[1] * e1 + K[2] * e2
    x1 += K[3] * e0 + K[4] * e1 + K[5] * e2
    x2 += K[6] * e0 + K[7] * e1 + K[8] * e2
    x3 += K[9] * e0 + K[10] * e1 + K[11] * e2
    xn = (x0, x1, x2, x3)
    return xn, known_forces(xn, f_meas, use_model, p, v_tab, f_tab), (e0, e1, e2)


def _load_defaults() -> dict[str, KalmanTuning]:
    """The tuned covariances of ``data/estimator_tuning.json`` (``suspension tune-estimator``).

    A missing or broken file is an error naming it: running on other covariances than the
    tuned ones would change every estimate without a word.
    """
    path = data_path(__package__, "estimator_tuning.json")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return {r: KalmanTuning(data[r]["road_velocity"], tuple(data[r]["states"]), tuple(data[r]["measurements"]))
                for r in ("chassis", "wheel", "single")}
    except OSError as exc:
        raise InputError(f"estimator defaults: cannot read {path} ({exc.strerror or exc}); "
                         "'suspension tune-estimator --write' creates it") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"estimator defaults: {path} is not a tuning result ({type(exc).__name__}: {exc})") from None


_DEFAULTS = _load_defaults()
DEFAULT_CHASSIS, DEFAULT_WHEEL, DEFAULT_SINGLE = _DEFAULTS["chassis"], _DEFAULTS["wheel"], _DEFAULTS["single"]


def _filter_states(value, n: int) -> tuple:
    """``value`` as ``n`` pairs (x̂ of 4 floats, u_prev of 2), or InputError saying what does not fit."""
    try:
        pairs = tuple((tuple(float(v) for v in x), tuple(float(v) for v in u)) for x, u in value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"estimator state {value!r} is not a pair (x_hat, u_prev) per filter ({exc})") from None
    if len(pairs) != n or any(len(x) != 4 or len(u) != 2 for x, u in pairs):
        raise InputError(f"estimator state {value!r} is not {n} pair(s) of x_hat (4 values) and u_prev (2 values)")
    return pairs


class FilterDesignError(InputError):
    """A filter cannot be designed with its covariances (a singular or overflowing Riccati equation).

    Attributes
    ----------
    role : str
        ``chassis``, ``wheel`` or ``single``.
    index : int
        Position (in :meth:`KalmanTuning.as_vector`) of the covariance furthest, in orders of
        magnitude, from the tuned default: the likely culprit.
    """

    def __init__(self, role: str, tuning: KalmanTuning, default: KalmanTuning, cause: str):
        given, tuned = tuning.as_vector(), default.as_vector()
        self.role = role
        distance = [abs(math.log10(g) - math.log10(t)) for g, t in zip(given, tuned)]
        self.index = distance.index(max(distance))
        self.value, self.tuned, self.cause = given[self.index], tuned[self.index], cause
        super().__init__(f"the {role} filter cannot be designed with these covariances ({cause}); "
                         f"{TUNING_FIELDS[self.index]} = {self.value!r} lies furthest from the tuned {self.tuned!r}")


#: The covariances of a :class:`KalmanTuning` in the order of ``as_vector``.
TUNING_FIELDS = ("road_velocity", "states[0]", "states[1]", "states[2]", "states[3]", "measurements[0]",
                 "measurements[1]", "measurements[2]")


def _designed(role: str, plant: QuarterCarParameters, tuning: KalmanTuning, default: KalmanTuning, h: float,
              damper_input: bool = True) -> FilterModel:
    """:func:`design_filter`, its failures (or a gain that is not finite) as :class:`FilterDesignError`."""
    try:
        f = design_filter(plant, tuning, h, damper_input)
    except (mx.SingularMatrixError, InputError, ArithmeticError, ValueError) as exc:
        raise FilterDesignError(role, tuning, default, f"{type(exc).__name__}: {exc}") from None
    if not all(math.isfinite(v) for v in f.K + f.phi):
        raise FilterDesignError(role, tuning, default, "the Kalman gain is not finite")
    return f


#: The estimators the estimator FMU's ``kind`` selects.
ESTIMATOR_KINDS = ("two-filter", "single")


@dataclass(frozen=True)
class EstimatorParameters:
    """The estimator: ``kind`` is ``two-filter`` (the paper's) or ``single`` (baseline)."""

    kind: str = "two-filter"
    chassis: KalmanTuning = DEFAULT_CHASSIS
    wheel: KalmanTuning = DEFAULT_WHEEL
    single: KalmanTuning = DEFAULT_SINGLE
    plant: QuarterCarParameters = field(default_factory=QuarterCarParameters)
    force_per_current: float = 100.0

    def __post_init__(self) -> None:
        if self.kind not in ESTIMATOR_KINDS:
            raise ParameterError(type(self).__name__, "kind", f"{self.kind!r} is not two-filter or single")


@dataclass
class Estimate:
    x: tuple  # x̂ (4)
    F_dyn: float
    v_d: float
    innovations: tuple  # ẍ_c, ẍ_w, x_cw


class SuspensionEstimator:
    """Stateful estimator sampled every ``h``: ``step(ẍ_c, ẍ_w, x_cw, i_act)`` per sample."""

    def __init__(self, params: EstimatorParameters | None = None, h: float = 1e-3,
                 x0: tuple = (0.0, 0.0, 0.0, 0.0)):
        self.params = p = params or EstimatorParameters()
        plant = p.plant
        self._pv = plant.to_vector()
        self._vt, self._ft = plant.damper.velocity, plant.damper.force
        if p.kind == "two-filter":
            self._filters = (_designed("chassis", plant, p.chassis, DEFAULT_CHASSIS, h),
                             _designed("wheel", plant, p.wheel, DEFAULT_WHEEL, h))
        else:
            self._filters = (_designed("single", plant, p.single, DEFAULT_SINGLE, h, damper_input=False),)
        self._two = len(self._filters) == 2
        f0, f1 = self._filters[0], self._filters[-1]  # each filter's matrices as fields: no unpacking per sample
        self._phi0, self._gam0, self._gamc0, self._C0, self._D0, self._Dc0, self._K0, self._model0 = (
            f0.phi, f0.gamma, f0.gamma_c, f0.C, f0.D, f0.D_c, f0.K, f0.damper_input)
        self._phi1, self._gam1, self._gamc1, self._C1, self._D1, self._Dc1, self._K1, self._model1 = (
            f1.phi, f1.gamma, f1.gamma_c, f1.C, f1.D, f1.D_c, f1.K, f1.damper_input)
        self._force_per_current = float(p.force_per_current)
        self._x0 = tuple(float(v) for v in x0)
        self.reset()

    def reset(self) -> None:
        self._xc = self._xw = self._x0
        self._uc = self._uw = (0.0, 0.0)

    # The filters' states are fields of their own (compiled: C fields, no Python object per sample); this is
    # them as one value, for the FMU state and for callers.
    @property
    def state(self) -> tuple:
        """``((x̂, u_prev), …)``: the estimate (4) and the previous known-force input (2) of each filter (the
        chassis filter first)."""
        if self._two:
            return ((self._xc, self._uc), (self._xw, self._uw))
        return ((self._xc, self._uc),)

    @state.setter
    def state(self, value) -> None:
        pairs = _filter_states(value, 2 if self._two else 1)
        self._xc, self._uc = pairs[0]
        if self._two:
            self._xw, self._uw = pairs[1]

    def step(self, xdd_c: float, xdd_w: float, x_cw: float, i_act: float) -> Estimate:
        """One sample; the estimate as an :class:`Estimate`."""
        v = self.step_values(xdd_c, xdd_w, x_cw, i_act)
        return Estimate((v[0], v[1], v[2], v[3]), v[4], v[5], (v[6], v[7], v[8]))

    def step_values(self, xdd_c: float, xdd_w: float, x_cw: float, i_act: float) -> tuple[float, ...]:
        """One sample: ``(x_cw, ẋ_c, x_w - x_g, ẋ_w, F_dyn, v_d, innovations of ẍ_c, ẍ_w, x_cw)``."""
        if not (math.isfinite(xdd_c) and math.isfinite(xdd_w) and math.isfinite(x_cw) and math.isfinite(i_act)):
            for name, v in (("xdd_c", xdd_c), ("xdd_w", xdd_w), ("x_cw", x_cw), ("i_act", i_act)):
                if not math.isfinite(v):
                    raise InputError(f"estimator measurement {name} is not finite ({v!r})")
        f_meas = self._force_per_current * i_act
        pv, vt, ft = self._pv, self._vt, self._ft
        xc, uc, ec = filter_step(self._xc, self._uc, xdd_c, xdd_w, x_cw, f_meas, self._phi0, self._gam0,
                                 self._gamc0, self._C0, self._D0, self._Dc0, self._K0, self._model0, pv, vt, ft)
        if not self._two:  # the single-filter baseline supplies every estimate
            xw, ew = xc, ec
        else:  # the chassis filter supplies x_cw and ẋ_c, the wheel filter x_w - x_g and ẋ_w
            xw, uw, ew = filter_step(self._xw, self._uw, xdd_c, xdd_w, x_cw, f_meas, self._phi1, self._gam1,
                                     self._gamc1, self._C1, self._D1, self._Dc1, self._K1, self._model1, pv, vt, ft)
            self._xw = xw
            self._uw = uw
        self._xc = xc  # after both filters: a failing step leaves the state as it was
        self._uc = uc
        c_w = pv[P_C_W]
        d_w = pv[P_D_W]
        f_dyn = -c_w * xw[2] - d_w * xw[3]  # ẋ_g unknown: taken as 0
        return (xc[0], xc[1], xw[2], xw[3], f_dyn, xw[3] - xc[1], ec[0], ew[1], ec[2])

    def c_entry(self, name):
        """:meth:`step_values` as a C entry for the FMU's port, ``(capsule, 4 inputs, 9 outputs)``
        (``fmu_glue.port``), or None (the plain module)."""
        return _estimator_entry() if _COMPILED and name == "step_values" else None  # noqa: F821 - in the .pxd
