"""Optimisation-based LQR design (Section IV-C): NSGA-II over the weights η, then the gain set.

1. :func:`pareto_search`: NSGA-II (pymoo) over ``log10 η`` on a grid of ``resolution``
   decades; every individual is an LQR (:func:`orchestrator.design.lqr.lqr_gain`) simulated
   with the nonlinear rig, the actuator and all nonlinearities on one road (the reference
   simulator's batch mode, one generation per batch). Objectives (33)
   ``[‖ẍ_c,comf‖_rms, ‖F_dyn‖_rms]``, constraint (35) ``max|x_cw| ≤ 0.05 m``.
2. :func:`choose_gains`: k_comf and k_safe at the ends of the comfort-relevant part of the
   front (better comfort than passive, ‖F_dyn‖_rms within F_stat/3), moved towards each
   other until a CQLF exists; k_susp by raising q_xcw of k_safe while the CQLF of the first
   two still holds for it (27); the classical LQR midway in ‖F_dyn‖_rms between passive and
   k_comf (Section V-A).

The result is plain data (:func:`design_gain_set` ↔ JSON), shipped as the redesigned gain set.
The heavy imports (pymoo, the simulator) happen inside the functions.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from orchestrator.design.lqr import lqr_gain
from orchestrator.design.stability import check_lyapunov, circle_criterion, find_cqlf
from plant_fmu.errors import InputError

OBJECTIVES = ("xdd_c_comf_rms", "F_dyn_rms")
WEIGHTS = ("q_xdd_c", "q_F_dyn", "q_x_cw")


@dataclass(frozen=True)
class ParetoSettings:
    """NSGA-II run; bounds are ``log10`` of the weights ``η = [q_ẍc, q_Fdyn, q_xcw]`` (R = 1)."""

    road: str = "P1"
    pop_size: int = 200
    generations: int = 35
    log10_bounds: tuple[tuple[float, float], ...] = ((0.0, 10.0), (-6.0, 6.0), (4.0, 12.0))
    resolution: float = 0.05  # decades per grid step of the logarithmic discretisation
    x_cw_limit: float = 0.05  # (35), m
    seed: int = 1

    def __post_init__(self):
        for name in ("pop_size", "generations", "seed"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (0 if name == "seed" else 1):
                raise InputError(f"Pareto settings: {name} = {v!r} must be a positive integer")
        if self.pop_size < 4:
            raise InputError(f"Pareto settings: pop_size = {self.pop_size} must be at least 4")
        b = np.asarray(self.log10_bounds, dtype=float)
        if b.shape != (3, 2) or not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
            raise InputError(f"Pareto settings: log10_bounds = {self.log10_bounds!r} needs 3 (low, high) "
                             "pairs with low < high")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"Pareto settings: resolution = {self.resolution!r} must be > 0")
        if not (math.isfinite(self.x_cw_limit) and self.x_cw_limit > 0):
            raise InputError(f"Pareto settings: x_cw_limit = {self.x_cw_limit!r} must be > 0")

    def grid_steps(self) -> np.ndarray:
        b = np.asarray(self.log10_bounds, dtype=float)
        return np.round((b[:, 1] - b[:, 0]) / self.resolution).astype(int)

    def log10_eta(self, steps: np.ndarray) -> np.ndarray:
        lo = np.asarray(self.log10_bounds, dtype=float)[:, 0]
        return lo + np.asarray(steps, dtype=float) * self.resolution


def evaluate_weights(log10_eta: np.ndarray, road, plant=None, chunk: int = 32) -> dict[str, np.ndarray]:
    """LQR gains and KPIs on ``road`` for each row of ``log10_eta``; NaN KPIs where no design exists."""
    from orchestrator.reference.simulator import simulate_batch

    log10_eta = np.atleast_2d(np.asarray(log10_eta, dtype=float))
    n = len(log10_eta)
    gains = np.full((n, 4), np.nan)
    for i, le in enumerate(log10_eta):
        try:
            k, _, _ = lqr_gain(10.0 ** le, plant)
        except Exception:  # Riccati without a stabilising solution: the weights give no design
            continue
        if np.all(np.isfinite(k)):
            gains[i] = k
    ok = np.all(np.isfinite(gains), axis=1)
    kpis = {}
    if ok.any():
        table = simulate_batch(road, gains[ok], plants=plant, chunk=chunk)
        for col in table.columns:
            kpis[col] = np.full(n, np.nan)
            kpis[col][ok] = table[col].to_numpy()
    return {"gains": gains, "kpis": kpis}


def _feasible(kpis: dict[str, np.ndarray], limit: float) -> np.ndarray:
    cols = [kpis[c] for c in (*OBJECTIVES, "x_cw_max_abs")]
    finite = np.all(np.isfinite(cols), axis=0)
    return finite & (np.nan_to_num(kpis["x_cw_max_abs"], nan=np.inf) <= limit)


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``F`` (minimisation), sorted by the first column."""
    F = np.asarray(F, dtype=float)
    keep = []
    for i in range(len(F)):
        dominated = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        if not dominated.any():
            keep.append(i)
    keep = np.array(keep, dtype=int)
    # drop exact duplicates (same objectives), keep the first
    _, first = np.unique(F[keep], axis=0, return_index=True)
    keep = keep[np.sort(first)]
    return keep[np.argsort(F[keep, 0], kind="stable")]


def pareto_search(settings: ParetoSettings | None = None, plant=None,
                  progress: Callable[[dict], None] | None = None) -> dict:
    """Run NSGA-II; returns the archive of every evaluated individual and the Pareto front.

    ``progress`` gets one dict per generation (generation, evaluations, front size, best
    objectives, elapsed seconds).
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM
    from pymoo.operators.repair.rounding import RoundingRepair
    from pymoo.operators.sampling.rnd import IntegerRandomSampling
    from pymoo.optimize import minimize

    from orchestrator.reference.simulator import simulate_batch
    from plant_fmu.roads import load_road

    s = settings or ParetoSettings()
    road = load_road(s.road)
    archive: list[dict] = []
    t0 = time.perf_counter()

    class WeightProblem(Problem):
        def __init__(self):
            super().__init__(n_var=3, n_obj=2, n_ieq_constr=1, xl=np.zeros(3), xu=s.grid_steps(), vtype=int)

        def _evaluate(self, X, out, *args, **kwargs):
            le = s.log10_eta(np.round(X))
            ev = evaluate_weights(le, road, plant)
            kp = ev["kpis"]
            n = len(X)
            F = np.full((n, 2), 1e9)  # no design / diverged: dominated by everything
            G = np.full((n, 1), 1e9)
            if kp:
                obj = np.column_stack([kp[c] for c in OBJECTIVES])
                good = np.all(np.isfinite(obj), axis=1) & np.isfinite(kp["x_cw_max_abs"])
                F[good] = obj[good]
                G[good, 0] = kp["x_cw_max_abs"][good] - s.x_cw_limit
            out["F"], out["G"] = F, G
            for i in range(n):
                row = {"log10_eta": le[i].tolist(), "k": ev["gains"][i].tolist()}
                row.update({c: float(v[i]) for c, v in kp.items()})
                archive.append(row)

    class Progress(Callback):
        def notify(self, algorithm):
            if progress is None:
                return
            opt = algorithm.opt
            feas = opt[opt.get("feas")] if len(opt) else opt
            Fo = feas.get("F") if len(feas) else np.full((1, 2), np.nan)
            progress({"generation": algorithm.n_gen, "generations": s.generations,
                      "evaluations": algorithm.evaluator.n_eval, "front": len(feas),
                      "best_comfort": float(np.min(Fo[:, 0])), "best_F_dyn": float(np.min(Fo[:, 1])),
                      "elapsed": time.perf_counter() - t0})

    algorithm = NSGA2(pop_size=s.pop_size, sampling=IntegerRandomSampling(),
                      crossover=SBX(prob=0.9, eta=15, vtype=float, repair=RoundingRepair()),
                      mutation=PM(eta=20, vtype=float, repair=RoundingRepair()),
                      eliminate_duplicates=True)
    minimize(WeightProblem(), algorithm, ("n_gen", s.generations), seed=s.seed, callback=Progress(),
             verbose=False)
    wall = time.perf_counter() - t0
    passive = simulate_batch(road, np.zeros((1, 4)), plants=plant).iloc[0].to_dict()
    kpis = {c: np.array([r.get(c, np.nan) for r in archive]) for c in archive[0] if c not in ("log10_eta", "k")}
    feasible = _feasible(kpis, s.x_cw_limit)
    idx = np.flatnonzero(feasible)
    F = np.column_stack([kpis[c][idx] for c in OBJECTIVES])
    front = [archive[i] for i in idx[non_dominated(F)]]
    return {"settings": asdict(s), "wall_time_s": wall, "evaluations": len(archive),
            "simulations_per_s": len(archive) / wall, "passive": passive, "front": front,
            "archive": archive}


# --- choosing the gain set ------------------------------------------------------------------

@dataclass
class ChosenGain:
    name: str
    log10_eta: list[float]
    k: list[float]
    kpis: dict[str, float] = field(default_factory=dict)
    circle_margin: float = float("nan")
    circle_passed: bool = False


def _chosen(name: str, row: dict, plant) -> ChosenGain:
    k = np.asarray(row["k"], dtype=float)
    circ = circle_criterion(k, plant)
    kp = {c: float(v) for c, v in row.items() if c not in ("log10_eta", "k")}
    return ChosenGain(name, list(map(float, row["log10_eta"])), k.tolist(), kp, circ.margin, circ.passed)


def comfort_relevant(front: list[dict], passive: dict, F_stat: float) -> list[dict]:
    """The part of the front a suspension designer uses: comfort better than passive and
    ‖F_dyn‖_rms within F_stat/3, sorted from the comfort end (lowest ‖ẍ_c,comf‖_rms)."""
    part = [r for r in front if r["xdd_c_comf_rms"] < passive["xdd_c_comf_rms"]
            and r["F_dyn_rms"] <= F_stat / 3.0]
    return sorted(part, key=lambda r: r["xdd_c_comf_rms"])


def choose_gains(search: dict, plant=None, step: float = 0.05, max_decades: float = 4.0,
                 progress: Callable[[str], None] | None = None) -> dict:
    """k_comf, k_safe, k_susp, the classical LQR and the CQLF P from a :func:`pareto_search` result."""
    from orchestrator.reference.simulator import simulate_batch
    from plant_fmu.parameters import QuarterCarParameters
    from plant_fmu.roads import load_road

    plant = plant or QuarterCarParameters()
    say = progress or (lambda _msg: None)
    F_stat = plant.F_stat
    part = comfort_relevant(search["front"], search["passive"], F_stat)
    if len(part) < 2:
        raise InputError(f"the front has {len(part)} point(s) with better comfort than passive and "
                         f"‖F_dyn‖_rms ≤ {F_stat / 3:.1f} N: no comfort/safety pair to choose")
    # ends of the comfort-relevant part; move k_safe towards k_comf until a CQLF exists
    i_comf, cqlf, i_safe = 0, None, len(part) - 1
    while i_safe > i_comf:
        pair = {"k_comf": part[i_comf]["k"], "k_safe": part[i_safe]["k"]}
        circles = [circle_criterion(k, plant).passed for k in pair.values()]
        cqlf = find_cqlf(pair, plant) if all(circles) else None
        if cqlf is not None and cqlf.feasible:
            break
        say(f"no CQLF for k_comf #{i_comf} and k_safe #{i_safe}: moving k_safe towards k_comf")
        i_safe -= 1
    else:
        raise InputError("no pair on the comfort-relevant front has a common Lyapunov function")
    P = cqlf.P
    comf, safe = part[i_comf], part[i_safe]
    say(f"k_comf: comfort {comf['xdd_c_comf_rms']:.3f} m/s², F_dyn {comf['F_dyn_rms']:.1f} N; "
        f"k_safe: comfort {safe['xdd_c_comf_rms']:.3f} m/s², F_dyn {safe['F_dyn_rms']:.1f} N; CQLF found")

    # k_susp: raise q_xcw of the safety weights while a CQLF for all six vertices (25)–(27) exists
    road = load_road(search["settings"]["road"])
    base = np.asarray(safe["log10_eta"], dtype=float)
    best, stopped = None, f"the search limit of {max_decades} decades"
    for j in range(1, int(round(max_decades / step)) + 1):
        le = base + np.array([0.0, 0.0, j * step])
        try:
            k, _, _ = lqr_gain(10.0 ** le, plant)
        except Exception:
            stopped = "the LQR design failed"
            break
        trial = find_cqlf({"k_comf": comf["k"], "k_safe": safe["k"], "k_susp": k}, plant)
        if not (trial.feasible and circle_criterion(k, plant).passed):
            stopped = "the LMI (27) failed"
            break
        best, P = (le, k), trial.P
    if best is None:
        raise InputError("k_susp: already the first increase of q_xcw leaves no CQLF for the six vertices")
    le, k = best
    row = {"log10_eta": le.tolist(), "k": k.tolist()}
    row.update(simulate_batch(road, k.reshape(1, 4), plants=plant).iloc[0].to_dict())
    say(f"k_susp: q_xcw raised by {le[2] - base[2]:.2f} decades (stopped at {stopped})")

    # classical LQR: ‖F_dyn‖_rms midway between passive and k_comf (Section V-A)
    target = 0.5 * (search["passive"]["F_dyn_rms"] + comf["F_dyn_rms"])
    lqr = min(search["front"], key=lambda r: abs(r["F_dyn_rms"] - target))

    chosen = {"k_comf": _chosen("k_comf", comf, plant), "k_safe": _chosen("k_safe", safe, plant),
              "k_susp": _chosen("k_susp", row, plant), "k_lqr": _chosen("k_lqr", lqr, plant)}
    full = check_lyapunov(P, {n: chosen[n].k for n in ("k_comf", "k_safe", "k_susp")}, plant)
    return {"gains": {n: asdict(c) for n, c in chosen.items()}, "P": P.tolist(),
            "lyapunov": {"passed": full.passed, "margin": full.margin, "worst": full.worst},
            "k_susp_stop": stopped, "classical_lqr_target_F_dyn_rms": target,
            "comfort_relevant": len(part)}


def progress_line(d: dict) -> str:
    """One line for a generation of :func:`pareto_search`."""
    return (f"generation {d['generation']:>3}/{d['generations']}: {d['evaluations']} simulations, "
            f"best comfort {d['best_comfort']:.4f} m/s², best F_dyn {d['best_F_dyn']:.1f} N, {d['elapsed']:.0f} s")


def design_gain_set(settings: ParetoSettings | None = None, search: dict | None = None, plant=None,
                    progress: Callable[[str], None] | None = None) -> dict:
    """The whole procedure: the front (or a previous ``search``), the chosen gains and P.

    The result is JSON-ready; without the archive of every evaluation (kept in ``search``).
    """
    from plant_fmu.parameters import QuarterCarParameters

    plant = plant or QuarterCarParameters()
    say = progress or (lambda _msg: None)
    if search is None:
        search = pareto_search(settings, plant, progress=lambda d: say(progress_line(d)))
    chosen = choose_gains(search, plant, progress=say)
    keep = ("settings", "wall_time_s", "evaluations", "simulations_per_s", "passive")
    return {"_about": "Redesigned gain set: the paper's procedure (Section IV-C) on this model. "
                      "'suspension design --write' recomputes it; gains use the sign convention of (16).",
            **{k: search[k] for k in keep}, "front": front_columns(search["front"]),
            "F_stat": plant.F_stat, **chosen}


def front_columns(front: list[dict], digits: int = 7) -> dict[str, list[float]]:
    """The front as columns (``log10_q_*``, ``k1..k4``, KPIs), to ``digits`` significant digits."""
    def r(v: float) -> float:
        return float(f"{v:.{digits}g}")

    cols: dict[str, list[float]] = {}
    for i, name in enumerate(WEIGHTS):
        cols[f"log10_{name}"] = [r(row["log10_eta"][i]) for row in front]
    for i in range(4):
        cols[f"k{i + 1}"] = [r(row["k"][i]) for row in front]
    for key in front[0] if front else ():
        if key not in ("log10_eta", "k"):
            cols[key] = [r(row[key]) for row in front]
    return cols


def shipped_gains(design: dict) -> dict:
    """The part of a design result the controller needs (and the FMUs carry): the gains with
    their weights, KPIs and certificates, P, and where they came from."""
    keep = ("gains", "P", "lyapunov", "k_susp_stop", "classical_lqr_target_F_dyn_rms", "settings",
            "wall_time_s", "evaluations")
    return {"_about": design.get("_about", ""), **{k: design[k] for k in keep if k in design}}


def front_on_road(front: dict[str, list[float]], road: str, plant=None, max_points: int = 300,
                  gains: dict[str, list[float]] | None = None) -> dict:
    """The front's gains (at most ``max_points``, evenly along ‖F_dyn‖_rms) and passive on another road.

    Answers whether any LQR of the front keeps ‖F_dyn‖_rms ≤ F_stat/3 on ``road`` with better
    comfort than passive (``best_within_bound`` is None if none keeps the bound). ``gains``
    (name → k, the chosen ones) are simulated there too: their KPIs are under ``gains``.
    """
    from orchestrator.reference.simulator import simulate_batch
    from plant_fmu.parameters import QuarterCarParameters
    from plant_fmu.roads import load_road

    plant = plant or QuarterCarParameters()
    F_stat = plant.F_stat
    K = np.column_stack([front[f"k{i + 1}"] for i in range(4)])
    order = np.argsort(front["F_dyn_rms"])
    pick = order[np.unique(np.linspace(0, len(order) - 1, min(max_points, len(order))).round().astype(int))]
    rd = load_road(road)
    kp = simulate_batch(rd, K[pick], plants=plant)
    passive = simulate_batch(rd, np.zeros((1, 4)), plants=plant).iloc[0].to_dict()
    within = kp[kp["F_dyn_rms"] <= F_stat / 3.0]
    best = None if within.empty else within.loc[within["xdd_c_comf_rms"].idxmin()].to_dict()
    out = {"road": road, "passive": passive, "best_within_bound": best,
           "front": {c: kp[c].round(7).tolist() for c in ("xdd_c_comf_rms", "F_dyn_rms", "x_cw_max_abs")},
           "design_F_dyn_rms": [float(front["F_dyn_rms"][i]) for i in pick]}
    if gains:
        chosen = simulate_batch(rd, np.array([list(k) for k in gains.values()], dtype=float), plants=plant)
        out["gains"] = {name: {c: float(v) for c, v in row.items()}
                        for name, (_, row) in zip(gains, chosen.iterrows())}
    return out
