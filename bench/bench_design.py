"""Speed of the design toolchain (a benchmark, not a test: these machines are noisy).

    python bench/bench_design.py [--single 20] [--full]

Measured in one run, on the weights of one NSGA-II generation (200 individuals drawn as the
first generation is):
* LQR design time per individual;
* the batch simulator on 200 gain sets × 60 s of P1 (simulations per second);
* the same gains one by one through ``simulate`` (``--single`` of them, extrapolated to
  200), and the batch speed-up;
* the CQLF SDP for the six vertices of the shipped gains.
``--full`` also runs the whole 200 × 35 NSGA-II search (about 9 minutes on 2 cores; target
≤ 10 minutes) and prints its wall time and simulations per second.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--single", type=int, default=20, help="gain sets run one by one, default 20")
    ap.add_argument("--full", action="store_true", help="also run the full 200 x 35 search")
    args = ap.parse_args()

    from controller_fmu.gains import gain_set
    from orchestrator.design.lqr import lqr_gain
    from orchestrator.design.pareto import ParetoSettings, pareto_search
    from orchestrator.design.stability import find_cqlf
    from orchestrator.reference.simulator import StateFeedback, simulate, simulate_batch
    from plant_fmu.roads import load_road

    print(f"cores: {os.cpu_count()}")
    s = ParetoSettings()
    rng = np.random.default_rng(s.seed)
    steps = rng.integers(0, s.grid_steps() + 1, size=(s.pop_size, 3))
    road = load_road(s.road)
    simulate_batch(road, np.zeros((2, 4)))  # compile / load the compiled kernel
    simulate(road, StateFeedback(np.zeros(4)))

    t0 = time.perf_counter()
    K = []
    for le in s.log10_eta(steps):
        try:
            K.append(lqr_gain(10.0 ** le)[0])
        except Exception:
            pass
    t_lqr = (time.perf_counter() - t0) / len(steps)
    K = np.array(K)
    t0 = time.perf_counter()
    simulate_batch(road, K)
    t_batch = time.perf_counter() - t0
    n1 = min(args.single, len(K))
    t0 = time.perf_counter()
    for k in K[:n1]:
        simulate(road, StateFeedback(k))
    t_one = (time.perf_counter() - t0) / n1
    t0 = time.perf_counter()
    cq = find_cqlf({n: k for n, k in gain_set("redesigned").items() if n != "k_lqr"})
    t_sdp = time.perf_counter() - t0

    print(f"LQR design: {1e3 * t_lqr:.2f} ms per individual ({len(K)} of {len(steps)} weights give a design)")
    print(f"batch: {len(K)} gain sets x {road.duration:g} s of {road.name} in {t_batch:.2f} s "
          f"= {len(K) / t_batch:.1f} simulations/s")
    print(f"one by one: {t_one:.3f} s per simulation ({n1} runs) -> {t_one * len(K):.1f} s for {len(K)}; "
          f"batch speed-up {t_one * len(K) / t_batch:.2f}x")
    print(f"one generation (LQR + batch): {t_lqr * len(steps) + t_batch:.1f} s -> 35 generations "
          f"~{35 * (t_lqr * len(steps) + t_batch) / 60:.1f} min")
    print(f"CQLF SDP (six vertices, Clarabel, incl. problem set-up): {t_sdp:.2f} s, feasible {cq.feasible}")
    if args.full:
        res = pareto_search(s, progress=lambda d: print(
            f"  generation {d['generation']}/{d['generations']}: {d['elapsed']:.0f} s", flush=True))
        print(f"full NSGA-II {s.pop_size} x {s.generations}: {res['wall_time_s']:.1f} s "
              f"({res['wall_time_s'] / 60:.1f} min), {res['simulations_per_s']:.1f} simulations/s, "
              f"{len(res['front'])} points on the front")


if __name__ == "__main__":
    main()
