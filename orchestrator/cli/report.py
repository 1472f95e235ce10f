"""The Section V report: report."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from plant_fmu.errors import InputError


def cmd_report(args: argparse.Namespace) -> int:
    from orchestrator.report.section5 import CONTROLLERS, ROADS, parse_names

    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs: {args.jobs} must be at least 1")
    roads = parse_names(args.roads, list(ROADS), "--roads")
    ctrls = parse_names(args.controllers, list(CONTROLLERS), "--controllers")
    if "passive" not in ctrls:
        ctrls.insert(0, "passive")  # the gains (41) are against passive
    from orchestrator.results import writing

    with writing(Path(args.out), "report.md") as out:
        return _report(args, roads, ctrls, out)


def _report(args: argparse.Namespace, roads: list[str], ctrls: list[str], out: Path) -> int:
    from orchestrator.cosim.master import CoSimulationError
    from orchestrator.report.section5 import run_all, write_report

    print(f"{len(roads) * len(ctrls)} co-simulations ({', '.join(roads)} x {len(ctrls)} controllers), "
          f"{args.jobs or 'all'} worker(s)", flush=True)
    t0 = time.perf_counter()
    try:
        results = run_all(roads, ctrls, args.jobs, progress=lambda m: print(m, flush=True))
    except CoSimulationError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 1
    files = write_report(results, out, time.perf_counter() - t0)
    from orchestrator.report.section5 import findings, kpi_frame

    for f in findings(kpi_frame(results)):
        print(f"  [{'agrees' if f.agrees else 'differs'}] {f.topic}: {f.paper} -- ours: {f.ours}")
    print(f"wrote {files['report']} with {sum(1 for k in files if k not in ('report', 'kpis', 'bump_signals'))} "
          f"figures, {files['kpis']} ({time.perf_counter() - t0:.0f} s)")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("report", help="Section V: every controller on the roads through the full co-simulation, "
                                      "a Markdown report with figures (bump: about 1 min; --roads all: several)")
    p.add_argument("--roads", default="bump", help="comma-separated: bump, P1, P2, P1+25%%, or all (default bump)")
    p.add_argument("--controllers", default="all",
                   help="comma-separated: passive, act-skyhook, sa-skyhook, sa-adaptive, lqr, adaptive/paper, "
                        "adaptive/redesigned, or all (default)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes, default: one per core")
    p.add_argument("--out", default="results/report", help="output folder, default results/report")
    p.set_defaults(func=cmd_report)
