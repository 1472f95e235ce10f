"""The speed of ``suspension run`` as a user meets it, against a baseline install, in one run.

    python bench/bench_speed.py --baseline DIR [--rounds 5] [--stop-time 20] [--no-busy] [--breakdown]

``DIR`` is another checkout with its own venv (``DIR/.venv/bin/python``), for example an older commit::

    git worktree add /tmp/speed-base 51b784e && cd /tmp/speed-base && python3 -m venv .venv \\
        && .venv/bin/pip install -q -e .

Two measures, each for this install (the interpreter running the bench) and the baseline, in
interleaved rounds (a slow spell of the machine hits both alike), the best of ``--rounds`` kept (the
step's medians are printed beside it: on a machine whose speed moves, the best alone can flatter either
side):

* **stepping**: µs per macro step of ``est-P1`` through ``suspension run --stop-time`` (every output
  recorded to CSV, the KPIs streamed): from the start of the master's macro steps
  (``Execution._step``) to the end of its recorders' flush (``Blocks.finish``: the last block written,
  the KPIs summed), stamped inside the ``suspension run`` process, over the steps; instantiation and
  the end are outside, the writing of the file and the KPIs inside. Once with the second core free and
  once with it loaded by a busy process of its own (a Python loop, started before the run and ended
  after it; ``--no-busy`` leaves this out);
* **whole process**: the wall time of the process ``suspension run est-P1 --stop-time 1``, from its
  start to its exit, the second core free.

Every child runs with the bytecode cache written (``PYTHONDONTWRITEBYTECODE`` unset) and once before
the rounds, as an installed package runs. Prints each number, the ratios and the load average
before and after (the machine is shared: say what the load was). ``--breakdown`` then splits one
whole process of this install into its parts (imports, preparation, instantiation, stepping,
writing, the end), best of the rounds. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BUSY = "import signal, sys; signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))\nwhile True:\n    pass\n"

#: One whole process of ``suspension run`` cut into its parts: each phase's end stamped (perf_counter).
BREAKDOWN = r'''
import json, sys, time
t0 = time.perf_counter()
stamps = {}
import orchestrator.cli as cli
import orchestrator.analysis.kpis, orchestrator.cosim.execution, orchestrator.cosim.prepare  # what cmd_run imports
import orchestrator.cosim.scenarios, orchestrator.results, fmpy, fmpy.fmi2
stamps["imports"] = time.perf_counter()
from orchestrator.cosim import execution, prepare, recording

def stamped(owner, name, key):
    real = getattr(owner, name)
    def timed(*a, **k):
        try:
            return real(*a, **k)
        finally:
            stamps[key] = time.perf_counter()
    setattr(owner, name, timed)

stamped(prepare, "prepare", "preparation")
for phase in ("_instantiate", "_initialise", "_step", "_finish"):
    stamped(execution.Execution, phase, phase)
stamped(recording.Blocks, "finish", "writing")
cli.main(sys.argv[1:])
stamps["end"] = time.perf_counter()
print("BREAKDOWN " + json.dumps({"t0": t0, **stamps}))
'''


#: ``suspension run`` with the stepping stamped: the start of Execution._step, the end of Blocks.finish.
STEPPING = r'''
import json, sys, time
from orchestrator.cli import main
from orchestrator.cosim import execution, recording
stamps = {}
step, finish = execution.Execution._step, recording.Blocks.finish
def timed_step(self, *a, **k):
    stamps["start"] = time.perf_counter()
    return step(self, *a, **k)
def timed_finish(self, *a, **k):
    try:
        return finish(self, *a, **k)
    finally:
        stamps["end"] = time.perf_counter()
execution.Execution._step, recording.Blocks.finish = timed_step, timed_finish
code = main(sys.argv[1:])
print("STEPPING " + json.dumps(stamps))
sys.exit(code)
'''


def _stepping(python: str, stop: float, out: Path) -> float:
    """µs per macro step of ``suspension run est-P1 --stop-time stop`` (:data:`STEPPING`)."""
    proc = subprocess.run([python, "-c", STEPPING, "run", "est-P1", "--stop-time", repr(stop), "--out", str(out)],
                          capture_output=True, text=True, env=_env(), cwd=out.parent)
    if proc.returncode != 0:
        raise RuntimeError(f"{python}: suspension run failed: {proc.stderr[-2000:]}")
    line = next(x for x in proc.stdout.splitlines() if x.startswith("STEPPING "))
    st = json.loads(line.split(" ", 1)[1])
    return 1e6 * (st["end"] - st["start"]) / round(stop / 1e-3)


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.pop("SUSPENSION_PYTHON_LOOP", None)
    return env


def _run(python: str, stop: float, out: Path) -> dict:
    """``suspension run est-P1 --stop-time stop`` in a process of its own: its sidecar and the process's wall time."""
    t0 = time.perf_counter()
    proc = subprocess.run([python, "-m", "orchestrator.cli", "run", "est-P1", "--stop-time", repr(stop), "--out",
                           str(out)], capture_output=True, text=True, env=_env(), cwd=out.parent)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{python}: suspension run failed: {proc.stderr[-2000:]}")
    # the sidecar by its name, or by the name an earlier install gave it (a baseline)
    side = json.loads(next(p for p in (out / "est-P1.csv.json", out / "est-P1.json") if p.is_file()).read_text())
    side["process_s"] = wall
    return side


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="a checkout with its own venv (DIR/.venv/bin/python)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--stop-time", type=float, default=20.0, help="the long run of the stepping measure (s)")
    ap.add_argument("--no-busy", action="store_true", help="leave out the stepping with the second core loaded")
    ap.add_argument("--breakdown", action="store_true", help="then split one whole process of this install")
    args = ap.parse_args(argv)
    base = Path(args.baseline) / ".venv" / "bin" / "python"
    if not base.exists():
        ap.error(f"no {base}")
    installs = {"this": sys.executable, "baseline": str(base)}
    stop, rounds = args.stop_time, max(1, args.rounds)
    loads = ["free"] + ([] if args.no_busy else ["busy"])
    stepping = {(i, load): [] for i in installs for load in loads}
    whole = {i: [] for i in installs}
    print(f"load average before: {_load()} ({os.cpu_count()} cores)", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as tmp:
        work = Path(tmp)
        for name, python in installs.items():  # once before the rounds: bytecode written, caches warm
            _run(python, 1.0, work / f"warm-{name}")
        for r in range(rounds):
            for load in loads:
                for name, python in installs.items():
                    busy = subprocess.Popen([sys.executable, "-c", BUSY]) if load == "busy" else None
                    try:
                        stepping[name, load].append(_stepping(python, stop, work / f"{name}-{load}-{r}"))
                    finally:
                        if busy is not None:
                            busy.terminate()
                            busy.wait()
            for name, python in installs.items():
                whole[name].append(_run(python, 1.0, work / f"{name}-whole-{r}")["process_s"])
        print(f"load average after: {_load()}")
        print(f"est-P1 through suspension run --stop-time {stop:g}, µs per macro step (steps, writing and KPIs; "
              f"best of {rounds}):")
        for load in loads:
            a, b = min(stepping["this", load]), min(stepping["baseline", load])
            ma, mb = statistics.median(stepping["this", load]), statistics.median(stepping["baseline", load])
            print(f"    second core {load:4s}: this {a:.2f} µs ({1e3 / a:.0f}x real time), baseline {b:.2f} µs "
                  f"({1e3 / b:.0f}x): {b / a:.2f}x faster; medians {ma:.2f} and {mb:.2f} µs: {mb / ma:.2f}x")
        a, b = min(whole["this"]), min(whole["baseline"])
        print(f"whole process suspension run est-P1 --stop-time 1 (best of {rounds}): this {a:.3f} s, baseline "
              f"{b:.3f} s: {b / a:.2f}x faster")
        if args.breakdown:
            parts = []
            for r in range(rounds):
                out = work / f"breakdown-{r}"
                t_start = time.perf_counter()
                proc = subprocess.run([sys.executable, "-c", BREAKDOWN, "run", "est-P1", "--stop-time", "1", "--out",
                                       str(out)], capture_output=True, text=True, env=_env(), cwd=work)
                t_exit = time.perf_counter()
                line = next(x for x in proc.stdout.splitlines() if x.startswith("BREAKDOWN "))
                st = json.loads(line.split(" ", 1)[1])
                parts.append((t_exit - t_start, st))
            total, st = min(parts, key=lambda x: x[0])
            order = [("imports", "t0", "imports"), ("preparation", "imports", "preparation"),
                     ("instantiation", "preparation", "_instantiate"),
                     ("initialisation", "_instantiate", "_initialise"),
                     ("stepping (1000 steps)", "_initialise", "_step"),
                     ("writing (the last blocks)", "_step", "writing"),
                     ("the end (FMUs freed, extraction removed)", "writing", "_finish"),
                     ("KPIs printed, file and sidecar committed", "_finish", "end")]
            print(f"one whole process of this install, its parts (the quickest of {rounds}: {total:.3f} s from spawn "
                  "to exit):")
            print(f"    interpreter start (to the first import): {total - (st['end'] - st['t0']):.3f} s, including the "
                  "exit")
            for label, a, b in order:
                print(f"    {label}: {st[b] - st[a]:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
