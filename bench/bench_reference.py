"""Speed of the reference simulator (a benchmark, not a test: these machines are noisy).

    python bench/bench_reference.py [--repeat 5] [--batch 200]

Prints simulated seconds per wall second for 60 s of P1 (passive, single run), the wall
time of a batch of gain sets on 60 s of P1, and, measured in the same run, the ratios
against the same model functions run as plain Python (the FMUs' code path) and against
solve_ivp. Targets (issue): >= 500x real time single, 200 x 60 s in <= 30 s on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def plain_python_seconds(road, seconds: float) -> float:
    """Wall time of the uncompiled model functions over ``seconds`` of ``road``."""
    from orchestrator.reference.simulator import DEFAULT_SUBSTEPS
    from plant_fmu import model
    from plant_fmu.parameters import ActuatorParameters, QuarterCarParameters

    plant = QuarterCarParameters()
    # tuples of Python floats, as an FMU slave holds them
    p, a = plant.to_vector(), ActuatorParameters().to_vector()
    v, f = plant.damper.velocity, plant.damper.force
    xdg = list(road.xd_g)
    n = int(seconds / road.dt)
    t0 = time.perf_counter()
    x = (0.0,) * 6
    for k in range(n):
        model.plant_outputs(x[0], x[1], x[2], x[3], 0.0, xdg[k], 0.0, p, v, f)
        x = model.rig_step(x, xdg[k], 0.0, 0.0, model.COUPLED, p, a, v, f, road.dt, DEFAULT_SUBSTEPS)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--batch", type=int, default=200)
    args = ap.parse_args()

    t0 = time.perf_counter()
    from controller_fmu.gains import PAPER_GAINS
    from orchestrator.reference.simulator import DEFAULT_SUBSTEPS, simulate, simulate_batch
    from plant_fmu.roads import RoadSignal, load_road

    p1 = load_road("P1")
    simulate(p1)
    simulate_batch(p1, np.zeros((2, 4)))
    simulate(p1, lambda t, s: 0.0)
    warm = time.perf_counter() - t0
    print(f"cores: {os.cpu_count()}, RK4 sub-steps: {DEFAULT_SUBSTEPS}, import + compile/load: {warm:.1f} s")

    single = best_of(lambda: simulate(p1), args.repeat)
    print(f"single run, 60 s of P1, passive:       {single:7.3f} s wall  -> {60 / single:7.0f}x real time")
    cb = best_of(lambda: simulate(p1, lambda t, s: 0.0), max(1, args.repeat // 2))
    print(f"single run, Python controller callback: {cb:7.3f} s wall  -> {60 / cb:7.0f}x real time")

    rng = np.random.default_rng(0)
    w = rng.dirichlet(np.ones(3), size=args.batch)
    gains = w @ np.array([PAPER_GAINS["k_comf"], PAPER_GAINS["k_safe"], PAPER_GAINS["k_susp"]])
    t0 = time.perf_counter()
    simulate_batch(p1, gains)
    batch = time.perf_counter() - t0
    print(f"batch of {args.batch} gain sets x 60 s of P1:  {batch:7.2f} s wall  -> "
          f"{args.batch * 60 / batch:7.0f}x real time in total")

    # Ratios in this run: compiled vs the plain model functions and vs solve_ivp.
    span = 2.0
    short = RoadSignal("P1-2s", p1.x_g[: int(span / p1.dt) + 1])
    ours = best_of(lambda: simulate(short), args.repeat)
    plain = plain_python_seconds(p1, span)
    ivp = best_of(lambda: simulate(short, integrator="solve_ivp"), 1)
    print(f"2 s of P1: compiled {ours * 1e3:.1f} ms, plain-Python model {plain * 1e3:.0f} ms "
          f"({plain / ours:.0f}x slower), solve_ivp DOP853 rtol 1e-9 {ivp * 1e3:.0f} ms ({ivp / ours:.0f}x slower)")
    ok_single = 60 / single >= 500
    ok_batch = batch <= 30 * args.batch / 200
    print(f"targets: single >= 500x: {'met' if ok_single else 'NOT met'}; "
          f"200 x 60 s <= 30 s: {'met' if ok_batch else 'NOT met'}")


if __name__ == "__main__":
    main()
