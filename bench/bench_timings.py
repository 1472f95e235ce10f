"""The wall times that the README, the docs and the help state, measured, printed as the table of
docs/speed.md ("Timings said in the documentation and the help").

    python bench/bench_timings.py [ROW ...] [--list]

Each row is a command run once in a fresh temporary folder, in a process of its own, timed from
its start to its exit (the interpreter's start included: what a user waits for). Without ROWs it
measures the short ones (``report``, ``report-all``, ``convergence``, ``simulator-compile``,
``cloop-compile``, ``container-compile``); name the long ones to measure them too (``design``, ``tune-estimator``,
``suite``, ``study-operating-map``, ``study-passive-front``, ``sweep-ordering``: minutes each).
The last column is how the help says it (:func:`orchestrator.cli.timings.said`); a row whose
number moved to another ``said`` needs the table and :data:`orchestrator.cli.timings.TIMINGS`
changed together (tests/test_timings.py holds them to each other).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SUSPENSION = str(BIN / "suspension")

#: row -> (what, command as a function of the temporary folder, extra environment)
ROWS = {
    "report": ("`suspension report` (bump, 7 controllers), after the install",
               lambda d: [SUSPENSION, "report", "--out", str(d / "r")], {}),
    "report-all": ("`suspension report --roads all` (28 co-simulations, two workers)",
                   lambda d: [SUSPENSION, "report", "--roads", "all", "--out", str(d / "r")], {}),
    "convergence": ("`suspension convergence`, one run (P1, passive, one sub-step count against solve_ivp)",
                    lambda d: [SUSPENSION, "convergence", "--substeps", "1", "--controllers", "passive"], {}),
    "simulator-compile": ("the first run on a machine: the reference simulator compiled (an empty numba cache)",
                          lambda d: [SUSPENSION, "simulate", "--out", str(d / "s.csv")],
                          {"NUMBA_CACHE_DIR": "{tmp}/numba"}),
    "cloop-compile": ("`pip install`: the master's loop `_cloop.c` compiled",
                      lambda d: [os.environ.get("CC", "cc"), "-O2", "-ffp-contract=off", "-shared", "-fPIC",
                                 "-I", sysconfig.get_paths()["include"], str(ROOT / "orchestrator/cosim/_cloop.c"),
                                 "-o", str(d / "_cloop.so")], {}),
    "container-compile": ("the first container export on a machine: its runtime compiled (an empty cache)",
                          lambda d: [SUSPENSION, "export", "est-bump", "--format", "fmu", "--out", str(d / "c")],
                          {"XDG_CACHE_HOME": "{tmp}/cache"}),
    "design": ("`suspension design` (NSGA-II 200 x 35 on P1, then the gain set)",
               lambda d: [SUSPENSION, "design", "--out", str(d / "design")], {}),
    "tune-estimator": ("`suspension tune-estimator`",
                       lambda d: [SUSPENSION, "tune-estimator", "--out", str(d / "tuning.json")], {}),
    "suite": ("the whole test suite, `python -m pytest` (2 cores, slow tests included)",
              lambda d: [sys.executable, "-m", "pytest", "-q", "-n", "2", "-p", "no:cacheprovider"], {"cwd": ROOT}),
    "study-operating-map": ("`suspension study operating-map` (1320 runs, 2 workers)",
                            lambda d: [SUSPENSION, "study", "operating-map", "--out", str(d / "s"), "--quiet"], {}),
    "study-passive-front": ("`suspension study passive-front` (2 workers)",
                            lambda d: [SUSPENSION, "study", "passive-front", "--out", str(d / "s"), "--quiet"], {}),
    "sweep-ordering": ("`suspension sweep orchestrator/data/sweeps/ordering.json` (36 variants, 2 workers)",
                       lambda d: [SUSPENSION, "sweep", str(ROOT / "orchestrator/data/sweeps/ordering.json"),
                                  "--out", str(d / "s"), "--quiet"], {}),
}
SHORT = ("report", "report-all", "convergence", "simulator-compile", "cloop-compile", "container-compile")


def measure(row: str) -> float:
    """Wall time (s) of the row's command, run once in a fresh temporary folder."""
    _, command, extra = ROWS[row]
    with tempfile.TemporaryDirectory(prefix=f"bench-{row}-") as tmp:
        d = Path(tmp)
        env = {**os.environ, **{k: v.format(tmp=tmp) for k, v in extra.items() if k != "cwd"}}
        t0 = time.perf_counter()
        proc = subprocess.run(command(d), cwd=extra.get("cwd", d), env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):  # stability-like commands exit 1 on a finding, not on a failure
        raise SystemExit(f"{row}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    return wall


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from orchestrator.cli.timings import TIMINGS, said

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rows", nargs="*", help=f"rows to measure (default: {', '.join(SHORT)})")
    ap.add_argument("--list", action="store_true", help="list the rows")
    args = ap.parse_args(argv)
    if args.list:
        for name, (what, _, _) in ROWS.items():
            print(f"{name:<22} {what}")
        return 0
    rows = args.rows or list(SHORT)
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        ap.error(f"unknown row(s) {', '.join(unknown)}; --list names them")
    print(f"cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f} at the start\n")
    print("| row | what | measured | said as |\n|---|---|---|---|")
    moved = []
    for r in rows:
        wall = measure(r)
        shown = f"{wall:.1f} s" if wall < 120 else f"{wall / 60:.1f} min"
        wall = float(shown.split()[0]) * (60 if wall >= 120 else 1)  # "said as" rounds the number shown
        print(f"| `{r}` | {ROWS[r][0]} | {shown} | {said(wall)} |", flush=True)
        if said(wall) != TIMINGS[r]:
            moved.append(f"{r}: {said(wall)} (the help says {TIMINGS[r]})")
    if moved:
        print("\nmoved: " + "; ".join(moved))
    return 0


if __name__ == "__main__":
    sys.exit(main())
