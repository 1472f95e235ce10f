"""The full seeded bad-input campaign: many more cases than the fuzz test of the suite runs.

    python bench/fuzz_campaign.py [--seed 1381] [--fmu 800] [--cli 300] [--more 400] [--root DIR]

Runs ``tests/fuzz_driver.py`` (FMI call sequences, parameters, inputs and state blobs; command
lines, systems, scenarios and CSV roads; the orchestrator's own inputs: locks, output folders,
system steps, reference CSVs, sweep folders and specs, SSP archives and their cache, study
steps, SIGTERM, ``--set`` on inputs, missing FMUs) in a process of its own and prints the total
number of cases, the counts per outcome and per class, and every case that was not a clear
error (a one-line message naming what the user gave) or a good result. ``--root`` fuzzes
another checkout of the project with this driver (for a before/after count). Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DRIVER = Path(__file__).resolve().parents[1] / "tests" / "fuzz_driver.py"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1381)
    ap.add_argument("--fmu", type=int, default=800, help="FMI call sequences")
    ap.add_argument("--cli", type=int, default=300, help="command lines, systems, scenarios, roads")
    ap.add_argument("--more", type=int, default=400, help="cases of the orchestrator's own inputs")
    ap.add_argument("--root", help="another checkout of the project to fuzz (default: this one)")
    a = ap.parse_args()
    env = dict(os.environ)
    if a.root:
        env["SUSPENSION_FUZZ_ROOT"] = str(Path(a.root).resolve())
    with tempfile.TemporaryDirectory(prefix="fuzz-campaign-") as work:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(DRIVER), str(a.seed), str(a.fmu), str(a.cli), work, str(a.more)],
                              capture_output=True, text=True, cwd=work, env=env)
        wall = time.perf_counter() - t0
    if proc.returncode != 0 or not proc.stdout.strip():
        last = proc.stderr.strip().splitlines()[-3:]
        raise SystemExit(f"the driver died (exit {proc.returncode}); last case: {last}")
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    counts = summary["counts"]
    total = sum(sum(c.values()) for c in counts.values())
    clear = sum(c.get("ok", 0) + c.get("refused", 0) for c in counts.values())
    print(f"seed {a.seed}, {a.root or 'this checkout'}: {total} cases in {wall:.0f} s; {total - clear} not a clear "
          "error or a good result")
    for group, c in counts.items():
        print(f"  {group:<5} {sum(c.values()):5d}  " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    for kind, c in sorted(summary.get("classes", {}).items()):
        print(f"    {kind:<12} {sum(c.values()):4d}  " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    for note in summary["bad"]:
        print(f"  - {note.splitlines()[0][:300] if note else '(no note)'}")


if __name__ == "__main__":
    main()
