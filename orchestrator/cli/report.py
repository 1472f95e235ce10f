"""The Section V report: report."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from plant_fmu.errors import InputError

from .fmi import add_fmi_option


def cmd_report(args: argparse.Namespace) -> int:
    from orchestrator.cli.cosim import own_controllers
    from orchestrator.report.section5 import CONTROLLERS, ROADS, parse_names, scenario_for

    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs: {args.jobs} must be at least 1")
    roads = parse_names(args.roads, list(ROADS), "--roads")
    ctrls = parse_names(args.controllers, list(CONTROLLERS), "--controllers")
    if "passive" not in ctrls:
        ctrls.insert(0, "passive")  # the gains (41) are against passive
    own = own_controllers(args)
    for o in own:
        if o.name in CONTROLLERS:
            raise InputError(f"--controller {o.fmu}={o.name}: {o.name!r} is the name of one of ours; "
                             "name yours FILE.fmu=NAME")
        scenario_for(roads[0], o, args.states)  # every problem of its map, before anything runs
    from orchestrator.results import writing

    with writing(Path(args.out), "report.md") as out:
        return _report(args, roads, ctrls, own, out)


def _report(args: argparse.Namespace, roads: list[str], ctrls: list[str], own: list, out: Path) -> int:
    from orchestrator.cosim.execution import CoSimulationError
    from orchestrator.report.section5 import run_all, write_report

    n = len(ctrls) + len(own)
    print(f"{len(roads) * n} co-simulations ({', '.join(roads)} x {n} controllers"
          f"{f', {len(own)} of them yours' if own else ''}; {args.states} states), "
          f"{args.jobs or 'all'} worker(s)", flush=True)
    t0 = time.perf_counter()
    previous = (out / "report.md").is_file()
    try:
        results = run_all(roads, [*ctrls, *own], args.jobs, progress=lambda m: print(m, flush=True),
                          states=args.states)
        files = write_report(results, out, time.perf_counter() - t0)
    except CoSimulationError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: every run stopped, nothing half-written
        from orchestrator.cosim.workarounds import stop_signal

        kept = f"the previous report {out / 'report.md'} is kept as it was" if previous else "no report written"
        try:
            print(f"suspension: report {'interrupted' if stop_signal(exc) == 2 else 'terminated'}; {kept}",
                  file=sys.stderr, flush=True)
        except (OSError, ValueError):  # after SIGHUP the terminal may be gone
            pass
        raise
    from orchestrator.report.section5 import findings, kpi_frame

    for f in findings(kpi_frame(results), [o.name for o in own]):
        print(f"  [{f.label}] {f.topic}: {f.paper} -- ours: {f.ours}")
    print(f"wrote {files['report']} with {sum(1 for k in files if k not in ('report', 'kpis', 'bump_signals'))} "
          f"figures, {files['kpis']} ({time.perf_counter() - t0:.0f} s)")
    return 0


def add_commands(sub) -> None:
    from orchestrator.cli.cosim import add_controller_options
    from orchestrator.cli.timings import TIMINGS

    p = sub.add_parser("report", help="Section V: every controller on the roads through the full co-simulation, "
                                      f"a Markdown report with figures (bump: {TIMINGS['report']}; --roads all: "
                                      f"{TIMINGS['report-all']} on 2 cores)")
    add_fmi_option(p)
    p.add_argument("--roads", default="bump", help="comma-separated: bump, P1, P2, P1+25%%, or all (default bump)")
    p.add_argument("--controllers", default="all",
                   help="comma-separated: passive, act-skyhook, sa-skyhook, sa-adaptive, lqr, adaptive/paper, "
                        "adaptive/redesigned, or all (default)")
    add_controller_options(p, repeatable=True)
    p.add_argument("--states", choices=("estimated", "true"), default="estimated",
                   help="what every controller reads: 'estimated' (default; the estimator on the noisy sensors) or "
                        "'true' (the plant's true states)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes, default: one per core")
    p.add_argument("--out", default="results/report", help="output folder, default results/report")
    p.set_defaults(func=cmd_report)
