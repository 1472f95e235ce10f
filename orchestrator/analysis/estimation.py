"""Estimator evaluation and tuning against simulated truth (issue: estimator).

Training and validation data come from the reference simulator (true states) with white
sensor noise added at the SPEC's σ (seeded); filters run compiled over whole records;
the normalised rms error ``rms(x̂ - x) / rms(x)`` per state and for F_dyn is the measure.
:func:`tune` searches the log-variances with scipy's differential evolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller_fmu import estimator as est
from controller_fmu.controller import ControllerParameters
from orchestrator.reference import _jit
from orchestrator.reference.controllers import IdealEstimatorController
from orchestrator.reference.simulator import simulate
from plant_fmu.parameters import QuarterCarParameters
from plant_fmu.roads import RoadSignal

#: SPEC's default sensor noise: ẍ_c (m/s²), ẍ_w (m/s²), x_cw (m), i_act (A).
SENSOR_SIGMA = (0.02, 0.2, 5e-5, 0.01)
TARGETS = ("x_cw", "xd_c", "x_wg", "xd_w", "F_dyn")

_E = _jit.compiled(est)
_filter_step = _E.filter_step


@_jit.njit(cache=True)
def _run_filter(meas, phi, gam, gamc, C, D, Dc, K, use_model, p, v_tab, f_tab, out):
    x = (0.0, 0.0, 0.0, 0.0)
    u = (0.0, 0.0)
    for n in range(meas.shape[0]):
        x, u, e = _filter_step(x, u, meas[n, 0], meas[n, 1], meas[n, 2], meas[n, 3], phi, gam, gamc, C, D, Dc, K,
                               use_model, p, v_tab, f_tab)
        out[n, 0] = x[0]
        out[n, 1] = x[1]
        out[n, 2] = x[2]
        out[n, 3] = x[3]


@dataclass
class EstimationData:
    """Noisy measurements (ẍ_c, ẍ_w, x_cw, F_meas = 100 i_act) and the truth of one run."""

    name: str
    meas: np.ndarray  # (N, 4)
    truth: dict[str, np.ndarray]  # x_cw, xd_c, x_wg, xd_w, F_dyn
    h: float


def make_data(road: RoadSignal, law: str = "adaptive-lqr", seed: int = 0,
              sigma: tuple[float, ...] = SENSOR_SIGMA, plant: QuarterCarParameters | None = None) -> EstimationData:
    plant = plant or QuarterCarParameters()
    run = simulate(road, IdealEstimatorController(ControllerParameters(law=law, plant=plant), road.dt), plant)
    d = run.data
    rng = np.random.default_rng(seed)
    n = len(d)
    meas = np.column_stack([d["xdd_c"] + sigma[0] * rng.standard_normal(n),
                            d["xdd_w"] + sigma[1] * rng.standard_normal(n),
                            d["x_cw"] + sigma[2] * rng.standard_normal(n),
                            100.0 * (d["i_act"] + sigma[3] * rng.standard_normal(n))])
    truth = {k: d[k].to_numpy() for k in TARGETS}
    return EstimationData(road.name, np.ascontiguousarray(meas), truth, road.dt)


def run_filter(f: est.FilterModel, data: EstimationData, plant: QuarterCarParameters | None = None) -> np.ndarray:
    plant = plant or QuarterCarParameters()
    out = np.empty((data.meas.shape[0], 4))
    _run_filter(data.meas, np.array(f.phi), np.array(f.gamma), np.array(f.gamma_c), np.array(f.C), np.array(f.D),
                np.array(f.D_c), np.array(f.K), f.damper_input, np.asarray(plant.to_vector()),
                np.asarray(plant.damper.velocity), np.asarray(plant.damper.force), out)
    return out


def nrmse(xhat: np.ndarray, data: EstimationData, plant: QuarterCarParameters | None = None) -> dict[str, float]:
    """Normalised rms error per state and for F̂_dyn = -c_w x̂₃ - d_w x̂₄."""
    plant = plant or QuarterCarParameters()
    est_sig = {k: xhat[:, i] for i, k in enumerate(est.STATES)}
    est_sig["F_dyn"] = -plant.c_w * xhat[:, 2] - plant.d_w * xhat[:, 3]
    out = {}
    for k in TARGETS:
        t = data.truth[k]
        out[k] = float(np.sqrt(np.mean((est_sig[k] - t) ** 2)) / np.sqrt(np.mean(t**2)))
    return out


def evaluate(params: est.EstimatorParameters, data: EstimationData) -> dict[str, float]:
    """NRMSE of an estimator on a record, combining the filters as the estimator does."""
    plant = params.plant
    if params.kind == "single":
        xhat = run_filter(est.design_filter(plant, params.single, data.h, damper_input=False), data, plant)
    else:
        xc = run_filter(est.design_filter(plant, params.chassis, data.h), data, plant)
        xw = run_filter(est.design_filter(plant, params.wheel, data.h), data, plant)
        xhat = np.column_stack([xc[:, 0], xc[:, 1], xw[:, 2], xw[:, 3]])
    return nrmse(xhat, data, plant)


#: What each filter is tuned for (sum of NRMSEs).
OBJECTIVES = {"chassis": ("x_cw", "xd_c"), "wheel": ("x_wg", "xd_w", "F_dyn"),
              "single": ("x_cw", "xd_c", "x_wg", "xd_w", "F_dyn")}


def observer_time_constant(f: est.FilterModel, h: float, damper_slopes: tuple[float, ...] = (0.0,)) -> float:
    """Time constant (s) of the slowest estimation-error mode.

    The damper force is computed from the estimate, so near an operating point with local
    damper slope d the error obeys ``e⁺ = (I - K C_d) Φ_d e`` with ``Φ_d = Φ + d Γ c_vᵀ``,
    ``C_d = C + d D c_vᵀ`` and ``c_vᵀ e = e_ẋw - e_ẋc``; the worst case over ``damper_slopes``
    is returned (``inf`` if a mode does not decay).
    """
    phi, K, C = np.array(f.phi).reshape(4, 4), np.array(f.K).reshape(4, 3), np.array(f.C).reshape(3, 4)
    gam, D = np.array(f.gamma), np.array(f.D)
    cv = np.array([0.0, -1.0, 0.0, 1.0])
    worst = 0.0
    for d in damper_slopes if f.damper_input else (0.0,):
        a = (np.eye(4) - K @ (C + d * np.outer(D, cv))) @ (phi + d * np.outer(gam, cv))
        worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(a)))))
    return math.inf if worst >= 1.0 else -h / math.log(worst)


def damper_slopes(plant: QuarterCarParameters) -> tuple[float, float, float]:
    """0 and the smallest and largest local slope of the damper table (N s/m)."""
    s = np.diff(plant.damper.force) / np.diff(plant.damper.velocity)
    return (0.0, float(s.min()), float(s.max()))


def tune(role: str, data: list[EstimationData], maxiter: int = 30, popsize: int = 12, seed: int = 1,
         bounds: tuple[float, float] = (-12.0, 1.0), max_time_constant: float = 2.0) -> tuple[est.KalmanTuning, float]:
    """Log10 variances minimising the summed NRMSE of ``OBJECTIVES[role]`` over ``data``.

    Candidates whose slowest error mode (:func:`observer_time_constant` over the damper
    table's slopes) is slower than ``max_time_constant`` are penalised,
    so that the tuned estimator forgets a wrong initial state within seconds (a filter that
    trusts its model too much can score well on a record that starts at rest, yet never
    recover from an error).
    """
    from scipy.optimize import differential_evolution

    plant = QuarterCarParameters()
    damper_input = role != "single"
    names = OBJECTIVES[role]
    slopes = damper_slopes(plant)

    def cost(logv: np.ndarray) -> float:
        try:
            f = est.design_filter(plant, est.KalmanTuning.from_vector(10.0 ** logv), data[0].h, damper_input)
        except Exception:  # noqa: BLE001 - a non-converging candidate is just bad
            return 1e3
        tau = observer_time_constant(f, data[0].h, slopes)
        total = 10.0 * max(0.0, tau / max_time_constant - 1.0)
        for d in data:
            e = nrmse(run_filter(f, d, plant), d, plant)
            total += sum(e[k] for k in names)
        return total if np.isfinite(total) else 1e3

    res = differential_evolution(cost, [bounds] * 8, maxiter=maxiter, popsize=popsize, seed=seed, tol=1e-6,
                                 polish=False)
    return est.KalmanTuning.from_vector(10.0 ** res.x), float(res.fun)
