"""Throughput of ``suspension sweep`` on Dask against the same runs in a plain loop, and the studies' wall times.

    python bench/bench_sweep.py [--workers 2] [--points 12] [--run-studies]

* **loop**: the points run one after the other in this process (:func:`run_point`, no Dask);
* **sweep**: the same points through :func:`run_sweep` on a LocalCluster of ``--workers``
  processes, with the cluster's start-up measured apart;
* both for the co-simulation engine (the FMUs, the bump, 3 s) and the reference engine
  (an ISO 8608 class C road, 20 s, true states);
* the studies' wall times from the sidecars in ``results/`` (``--run-studies`` runs them
  first into a temporary folder: about 5 + 15 + 1 + 3 minutes on 2 shared cores).

Prints runs per minute, the speed-up and the overhead per run; asserts nothing (these
machines are shared and noisy: compare numbers measured in the same run).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAWS = ["passive", "skyhook", "sa-skyhook", "sa-adaptive", "lqr", "adaptive-lqr"]


def _spec(engine: str, n: int):
    from orchestrator.sweep.spec import spec_from_dict

    scales = [round(0.8 + 0.4 * i / max(1, (n + len(LAWS) - 1) // len(LAWS) - 1), 4)
              for i in range((n + len(LAWS) - 1) // len(LAWS))]
    if engine == "cosim":
        data = {"scenario": "ideal-bump", "stop_time": 3.0, "grid": {"road.scale": scales, "controller.law": LAWS}}
    else:
        data = {"scenario": "ideal-bump", "engine": "reference", "stop_time": 20.0,
                "set": {"road.profile": "iso8608", "road.road_class": "C", "road.duration": 20.0},
                "grid": {"road.scale": scales, "controller.law": LAWS}}
    return spec_from_dict(data, f"<bench {engine}>")


def _loop(spec) -> float:
    from orchestrator.sweep.point import run_point
    from orchestrator.sweep.runner import _task

    t0 = time.perf_counter()
    for p in spec.points():
        row = run_point(_task(spec, p, None))
        assert row["error"] is None, row["error"]
    return time.perf_counter() - t0


def _sweep(spec, workers: int, warm) -> tuple[float, float, float]:
    """Cluster start, the first (warm-up) sweep's wall time on the fresh workers, the timed sweep's wall time."""
    from orchestrator.sweep.runner import dask_client, run_sweep

    t0 = time.perf_counter()
    with dask_client(workers) as client:
        started = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as tmp:
            t1 = time.perf_counter()  # fresh workers: imports, numba caches, the FMUs' first load
            run_sweep(warm, Path(tmp) / "warm", client=client, progress=False)
            cold = time.perf_counter() - t1
            t1 = time.perf_counter()
            res = run_sweep(spec, Path(tmp) / "out", client=client, progress=False)
            wall = time.perf_counter() - t1
    assert res.failed == 0 and len(res.results) == len(spec.points())
    return started, cold, wall


def bench_engine(engine: str, n: int, workers: int) -> dict:
    spec = _spec(engine, n)
    n = len(spec.points())
    warm = _spec(engine, len(LAWS))
    warm = type(warm)(**{**warm.__dict__, "stop_time": 1.0})  # other points, same code paths
    _loop(warm)  # imports, numba caches, the FMUs' first extraction in this process
    loop = _loop(spec)
    _, cold1, one = _sweep(spec, 1, warm)
    start, cold, many = _sweep(spec, workers, warm)
    out = {"engine": engine, "runs": n, "loop_s": loop, "sweep_1_worker_s": one, f"sweep_{workers}_workers_s": many,
           "cluster_start_s": start, "warm_up_sweep_s": cold, "runs_per_min_loop": 60 * n / loop,
           "runs_per_min_sweep": 60 * n / many,
           "runs_per_min_sweep_with_start": 60 * n / (many + start), "speedup": loop / many,
           "overhead_per_run_1_worker_ms": 1e3 * (one - loop) / n,
           "overhead_per_run_ms": 1e3 * (many * workers - loop) / n}
    print(f"{engine:>9}: {n} runs; plain loop {loop:6.1f} s ({out['runs_per_min_loop']:6.0f}/min); sweep on 1 worker "
          f"{one:6.1f} s; on {workers} workers {many:6.1f} s ({out['runs_per_min_sweep']:6.0f}/min, "
          f"{out['runs_per_min_sweep_with_start']:6.0f}/min with the {start:.1f} s cluster start; the first "
          f"{len(warm.points())} runs on fresh workers {cold:.1f} s); speed-up "
          f"{out['speedup']:.2f}x; overhead per run {out['overhead_per_run_1_worker_ms']:+.0f} ms (1 worker), "
          f"{out['overhead_per_run_ms']:+.0f} ms worker time ({workers} workers)", flush=True)
    return out


def study_times(run: bool, workers: int) -> dict[str, float | None]:
    specs = {"operating-map": "operating_map.json", "passive-front": "passive_front.json", "sag": "sag.json",
             "ordering": "ordering.json"}
    out: dict[str, float | None] = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench-studies-")) if run else None
    for name, file in specs.items():
        side = ROOT / "results" / name / "sweep.json"
        if run:
            from orchestrator.sweep.runner import run_sweep
            from orchestrator.sweep.spec import load_spec

            res = run_sweep(load_spec(ROOT / "orchestrator" / "data" / "sweeps" / file), tmp / name, workers=workers,
                            progress=False)
            out[name] = res.wall_time_s
        elif side.is_file():
            data = json.loads(side.read_text(encoding="utf-8"))
            out[name] = data.get("wall_time_total_s") if data.get("complete") else None
        else:
            out[name] = None
        n = "not run (suspension sweep orchestrator/data/sweeps/" + file + f" --out results/{name})"
        print(f"study {name:>14}: " + (f"{out[name]:.0f} s" if out[name] is not None else n), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--points", type=int, default=12, help="points per engine (rounded up to the 6 laws)")
    ap.add_argument("--run-studies", action="store_true", help="run the four studies (about 25 minutes)")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args()
    res = {"engines": [bench_engine(e, args.points, args.workers) for e in ("cosim", "reference")],
           "studies_s": study_times(args.run_studies, args.workers)}
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
