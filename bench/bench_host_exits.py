"""Exit statuses of many plain C host processes, each running FMUs of the bundle and returning from main.

    python bench/bench_host_exits.py [--runs 300] [--stop-time 0.05] [--fmu-dir fmus] [--pythonfmu]

Compiles ``tests/foreign/host.c`` and runs it ``--runs`` times, round robin over the five FMUs,
with an empty environment but ``PATH=/usr/bin:/bin`` (``env -i``). Each process runs two
instances of its FMU in lockstep and the road beside them, twice (load, run, free, dlclose),
then returns from ``main`` (no ``_Exit``). Prints the count of each exit status (negative: the
signal that killed it) and the first message of a failed run. ``--pythonfmu`` runs the same
FMUs with pythonfmu 0.7's binary put in place of the bundle's runtime instead, with the
environment that binary needs (``LD_PRELOAD``, ``PYTHONHOME``, ``PYTHONPATH``): the comparison
behind the failure-mode table of ``tests/foreign/README.md``. Exits 1 when any run failed.
"""

from __future__ import annotations

import argparse
import collections
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--stop-time", type=float, default=0.05, help="seconds of each run (default 0.05)")
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "fmus")
    ap.add_argument("--pythonfmu", action="store_true", help="the same FMUs with pythonfmu's binary")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "tests"))
    from fmpy import extract, read_model_description
    from foreign import build as host_build

    from orchestrator.fmubuild.build import SLAVES, with_pythonfmu_binary

    with tempfile.TemporaryDirectory(prefix="bench-exits-") as tmp:
        work = Path(tmp)
        host = host_build.compile_host(work)
        fmus = {s.model: args.fmu_dir / f"{s.model}.fmu" for s in SLAVES}
        env = {"PATH": "/usr/bin:/bin"}
        if args.pythonfmu:
            fmus = {m: with_pythonfmu_binary(f, work / "pythonfmu") for m, f in fmus.items()}
            env.update(host_build.python_host_env())
        unzipped = {m: (Path(extract(str(f), str(work / m))), read_model_description(str(f))) for m, f in fmus.items()}
        road_dir, road_md = unzipped["RoadProfile"]
        codes: collections.Counter[int] = collections.Counter()
        first_failure = None
        t0 = time.perf_counter()
        for k in range(args.runs):
            model = SLAVES[k % len(SLAVES)].model
            folder, md = unzipped[model]
            outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"][:3]
            cmd = host_build.host_command(host, folder, md, args.stop_time, 1e-3, outputs=outputs,
                                          extra=["--instances", "2", "--cycles", "2", "--also",
                                                 f"{road_dir},RoadProfile,{road_md.guid}"])
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
            codes[proc.returncode] += 1
            if proc.returncode != 0 and first_failure is None:
                first_failure = f"{model}: exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"
            if (k + 1) % 50 == 0:
                print(f"  {k + 1}/{args.runs} runs ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    runtime = "pythonfmu's binary (LD_PRELOAD, PYTHONHOME, PYTHONPATH)" if args.pythonfmu else "the bundle's runtime"
    print(f"{args.runs} C host processes, {runtime}, env -i PATH=/usr/bin:/bin: exit statuses "
          + ", ".join(f"{c}: {n}" for c, n in sorted(codes.items())))
    if first_failure:
        print(f"first failure: {first_failure}")
    return 0 if set(codes) == {0} else 1


if __name__ == "__main__":
    sys.exit(main())
