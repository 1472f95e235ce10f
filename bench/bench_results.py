"""What writing the results costs on a long run: time and peak memory, CSV against Parquet.

    python bench/bench_results.py [--rounds 1] [--formats csv,parquet] [-- COMMAND ...]

COMMAND is a ``suspension run`` command line (default: :func:`default_command`, 30 minutes of
est-P1: ``suspension run est-P1 --stop-time 1800``, with ``--set road.end=repeat`` where the road
FMU has that parameter, so that P1 loops; without it the road holds still after its 60 s, which
costs the FMUs the same per step). It runs, once per round and interleaved, as

* ``none``: the same run with a writer that formats nothing (the simulation and the KPIs alone),
* ``csv`` and ``parquet``: ``--format csv`` / ``--format parquet``, as a user runs it,

each in a process of its own (its peak resident memory from ``wait4``). Prints per format the
wall time of the process, the time the writer spent inside the run (the sidecar's
``write_time_s``), the writing's share against ``none`` and the file size. Targets (docs/results.md):
writing adds at most 20 % (Parquet) and 100 % (CSV) to the simulation time; peak
memory under 300 MB. Asserts nothing (compare numbers measured in the same run).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def default_command() -> str:
    """30 minutes of est-P1, P1 looping where the road FMU can (``road.end``)."""
    from fmpy import read_model_description

    from orchestrator.cosim.master import FMU_DIR

    names = {v.name for v in read_model_description(str(FMU_DIR / "RoadProfile.fmu")).modelVariables}
    return "suspension run est-P1 --stop-time 1800" + (" --set road.end=repeat" if "end" in names else "")


# the 'none' mode: the run as the command gives it, with a writer that writes only the sidecar
NULL_WRITER = """
import sys
from orchestrator import results
from orchestrator.cli import main
from orchestrator.cosim.master import exit_process

def block(self, first, rows):
    self.ticks += len(rows)

results.ResultWriter.block = block
exit_process(main(sys.argv[1:]))
"""


def run(args: list[str], mode: str, out: Path) -> dict:
    """One process: wall time (s), peak resident memory (MiB), the sidecar, the file's size (MB)."""
    out.mkdir(parents=True, exist_ok=True)
    cli = [*args, "--out", str(out), "--format", "csv" if mode == "none" else mode]
    cmd = [sys.executable, "-c", NULL_WRITER, *cli] if mode == "none" else [sys.executable, "-m",
                                                                            "orchestrator.cli", *cli]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stderr = proc.stderr.read().decode(errors="replace")
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cli)} ({mode}): exit {proc.returncode}: {stderr[-2000:]}")
    side = next(p for p in out.glob("*.json"))
    meta = json.loads(side.read_text())
    data = side.with_suffix(".csv" if mode in ("none", "csv") else ".parquet")
    size = data.stat().st_size / 1e6 if mode != "none" and data.exists() else 0.0
    for p in out.iterdir():
        p.unlink()
    return {"wall_s": wall, "rss_mib": usage.ru_maxrss / 1024, "run_s": meta["wall_time_s"],
            "write_s": meta.get("write_time_s", 0.0), "ticks": meta["ticks"], "size_mb": size,
            "loop": meta.get("master_loop")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--formats", default="csv,parquet")
    ap.add_argument("command", nargs="*", help="a 'suspension run' command line (default: 30 min of est-P1)")
    a = ap.parse_args()
    words = a.command or shlex.split(default_command())
    if words[:1] == ["suspension"]:
        words = words[1:]
    modes = ["none", *a.formats.split(",")]
    best: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="bench-results-") as tmp:
        for r in range(a.rounds):
            for mode in modes:
                res = run(words, mode, Path(tmp) / mode)
                print(f"round {r + 1} {mode:<8} {res['wall_s']:7.1f} s, write {res['write_s']:6.1f} s, "
                      f"peak {res['rss_mib']:6.0f} MiB, {res['size_mb']:7.1f} MB", flush=True)
                if mode not in best or res["wall_s"] < best[mode]["wall_s"]:
                    best[mode] = res
    base = best["none"]
    print(f"\n{' '.join(['suspension', *words])}: {base['ticks']} ticks, {base['loop']} loop")
    print(f"{'format':<8} {'process s':>10} {'run s':>8} {'writer s':>9} {'adds':>7} {'peak MiB':>9} {'file MB':>8}")
    for mode in modes:
        b = best[mode]
        adds = (b["run_s"] - base["run_s"]) / base["run_s"]
        print(f"{mode:<8} {b['wall_s']:10.1f} {b['run_s']:8.1f} {b['write_s']:9.1f} {100 * adds:6.1f}% "
              f"{b['rss_mib']:9.0f} {b['size_mb']:8.1f}")
    print("adds: the run's wall time (sidecar) over that of 'none', minus 1; writer s: the time inside the writer")


if __name__ == "__main__":
    main()
