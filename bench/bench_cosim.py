"""Speed of the three-FMU passive co-simulation (road, plant, actuator) on 60 s of P1.

    python bench/bench_cosim.py [--stop-time 60]

Prints the real-time factor, the time per macro step split into time inside the FMUs
(their FMI calls: doStep, setReal, getReal) and master overhead, and the same run in the
reference simulator as a ratio, all measured in this run. Target (issue): >= 40x real time.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=60.0)
    args = ap.parse_args()

    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import load_scenario, reference_run

    sc = load_scenario("passive-P1")
    sc.stop_time = args.stop_time
    t0 = time.perf_counter()
    res = Execution(sc.system, record=["plant.x_cw", "plant.F_dyn", "plant.xdd_c"], timing=True).run(sc.stop_time)
    wall = time.perf_counter() - t0
    steps = round(sc.stop_time / sc.system.step)
    inside = res.meta["time_in_fmus_s"]
    total_in = sum(inside.values())
    print(f"co-simulation, {sc.stop_time:g} s of P1, 3 FMUs, {sc.system.algorithm}: {wall:.2f} s wall, "
          f"{sc.stop_time / wall:.1f}x real time (target >= 40x)")
    print(f"per macro step: {1e6 * wall / steps:.1f} us = inside FMUs {1e6 * total_in / steps:.1f} us "
          f"({', '.join(f'{n} {1e6 * v / steps:.1f}' for n, v in inside.items())}) "
          f"+ master {1e6 * (wall - total_in) / steps:.1f} us (incl. instantiation)")
    reference_run(sc)  # compile / load the cached callback path
    t0 = time.perf_counter()
    reference_run(sc)
    ref_cb = time.perf_counter() - t0
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import load_road

    road = load_road("P1")
    simulate(road, coupling="held")
    t0 = time.perf_counter()
    simulate(road, coupling="held")
    ref = time.perf_counter() - t0
    print(f"reference simulator, same run: compiled {ref:.3f} s ({wall / ref:.0f}x faster than the co-simulation), "
          f"with a Python controller callback {ref_cb:.2f} s ({wall / ref_cb:.1f}x)")


if __name__ == "__main__":
    main()
