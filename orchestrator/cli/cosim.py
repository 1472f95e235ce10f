"""Commands on the co-simulation: run, scenarios, plot, build-fmus, export, coupling-study."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plant_fmu.errors import InputError


def apply_settings(system, items: list[str] | None) -> dict[str, object]:
    """``--set instance.parameter=value`` items, each typed as its FMU variable, set on ``system``."""
    from orchestrator.cosim.master import parse_setting, variable_type

    done: dict[str, object] = {}
    for item in items or []:
        ref, sep, text = item.partition("=")
        inst, _, var = ref.strip().partition(".")
        if not sep or not inst or not var:
            raise InputError(f"--set {item!r}: expected instance.parameter=value, e.g. plant.m_c=100")
        where = f"--set {inst}.{var}"
        value = parse_setting(text, variable_type(system, inst, var, where), where)
        system.instances[inst].parameters[var] = value
        done[f"{inst}.{var}"] = value
    return done


def cmd_run(args: argparse.Namespace) -> int:
    import math

    from orchestrator.cosim.master import CoSimulationError, CoSimulationInterrupted
    from orchestrator.cosim.scenarios import load_scenario, result_kpis, run_scenario
    from orchestrator.results import check_output, claim, partial_path, write_result

    sc = load_scenario(args.scenario, stop_time=args.stop_time)
    overrides = apply_settings(sc.system, args.set)
    if args.algorithm:
        sc.system.algorithm = args.algorithm
    if args.stop_time is not None:
        if not (math.isfinite(args.stop_time) and args.stop_time > 0):
            raise InputError(f"--stop-time {args.stop_time!r}: needs a positive number of seconds")
        sc.stop_time = args.stop_time
    out = Path(args.out) / f"{sc.name}.csv"
    inputs = [sc.source, sc.system.source, *(str(i.fmu) for i in sc.system.instances.values()),
              *(str(v) for i in sc.system.instances.values() for k, v in i.parameters.items() if k == "csv_path")]
    check_output(out, inputs)
    reproduce = {"scenario": sc.name, "scenario_file": sc.source, "set": overrides,
                 "algorithm": sc.system.algorithm, "stop_time": sc.stop_time, "command": ["suspension", *sys.argv[1:]]}

    def progress(t: float, stop: float) -> None:
        print(f"\r  {sc.name}: {t:7.2f} / {stop:g} s simulated", end="", file=sys.stderr, flush=True)

    with claim(out):
        try:
            res = run_scenario(sc, progress=progress if sys.stderr.isatty() else None)
        except CoSimulationError as exc:
            print(file=sys.stderr)
            kept = ""
            if exc.result is not None and len(exc.result):
                part = partial_path(out)
                write_result(exc.result, part, {**reproduce, "error": str(exc), "failed_at_s": exc.time,
                                                "partial": True})
                kept = f"; kept the {len(exc.result)} ticks recorded until then in {part}"
            print(f"suspension: {exc}{kept}", file=sys.stderr)
            return 130 if isinstance(exc, CoSimulationInterrupted) else 1
        print(file=sys.stderr)
        d = res.data
        kp = result_kpis(d, sc.system.step)
        res.meta.update(reproduce)
        for w in res.meta.get("warnings", []):
            print(f"suspension: warning: {w}", file=sys.stderr)
        if kp is not None:
            bad = [k for k, v in kp.items() if not math.isfinite(v)]
            if bad:
                part = partial_path(out)
                write_result(d, part, {**res.meta, "error": f"non-finite KPIs {bad}", "partial": True})
                print(f"suspension: the run diverged: KPIs {', '.join(bad)} are not finite; kept the signals in {part}",
                      file=sys.stderr)
                return 1
            res.meta["kpis"] = kp
            for k, v in kp.items():
                print(f"{k:<16}{v:.6g}")
        csv_path, side = write_result(d, out, res.meta)
    print(f"wrote {csv_path} and {side} ({res.meta['realtime_factor']:.1f}x real time, "
          f"{sc.system.algorithm})")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from orchestrator.cosim.scenarios import load_scenario, scenario_names

    for name in scenario_names():
        sc = load_scenario(name)
        print(f"{name:<22} {sc.stop_time:6.1f} s  {sc.description}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    import pandas as pd

    from orchestrator.report.figures import plot_columns

    path = Path(args.result)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        data = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a result table ({str(exc).splitlines()[0]})") from None
    if "time" not in data.columns or len(data) == 0:
        raise InputError(f"{path}: not a result table (needs a 'time' column and rows; columns: "
                         f"{list(data.columns)[:8]})")
    numeric = [c for c in data.columns if pd.api.types.is_numeric_dtype(data[c])]
    if "time" not in numeric:
        raise InputError(f"{path}: column 'time' holds text, not seconds")
    data = data[numeric]
    cols = args.columns.split(",") if args.columns else None
    units = {}
    try:  # the units of the signals, from the FMUs the sidecar names (a plot without them is less helpful)
        import json

        from orchestrator.checks.golden import signal_units

        side = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
        units = signal_units(side.get("fmus", {}), [c for c in data.columns if c != "time"])
    except (OSError, ValueError, AttributeError):
        pass
    png = plot_columns(data, cols, path.with_suffix(".png"), path.stem, units=units)
    print(f"wrote {png}")
    return 0


def cmd_build_fmus(args: argparse.Namespace) -> int:
    from orchestrator.cosim.build import build_all

    for p in build_all(Path(args.dest) if args.dest else None):
        print(f"built {p}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from orchestrator.cosim.scenarios import load_scenario

    sc = load_scenario(args.scenario)
    apply_settings(sc.system, args.set)
    out = Path(args.out or args.dest or f"results/{args.format}")
    if args.format == "ssp":
        from orchestrator.cosim.ssp import write_ssp

        path = write_ssp(sc.system, out, name=sc.name, stop_time=sc.stop_time)
        print(f"wrote {path} (SystemStructure.ssd, the FMUs, the parameter set; {sc.stop_time:g} s; "
              "libcosim: CosimExecution.from_ssp_file)")
    else:
        from orchestrator.cosim.export import write_osp_structure

        path = write_osp_structure(sc.system, out)
        print(f"wrote {path} and the FMUs beside it (run {sc.stop_time:g} s; libcosim steps as Jacobi)")
    return 0


def cmd_coupling(args: argparse.Namespace) -> int:
    from orchestrator.analysis.coupling import coupling_study, format_coupling

    try:
        steps = [float(v) * 1e-3 for v in args.steps.split(",")]
    except ValueError:
        raise InputError(f"--steps: {args.steps!r} is not a comma-separated list of milliseconds") from None
    print(format_coupling(coupling_study(args.scenario, steps)))
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("run", help="co-simulate a scenario with the FMUs: signals CSV + JSON sidecar")
    p.add_argument("scenario", help="scenario name (see 'suspension scenarios') or a scenario JSON file")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), help="override the system's algorithm")
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE",
                   help="parameter override, e.g. controller.law=skyhook or plant.m_c=100 (repeatable)")
    p.add_argument("--stop-time", type=float, help="override the stop time (s)")
    p.add_argument("--out", default="results", help="output folder, default ./results")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenarios", help="list the co-simulation scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("plot", help="plot a result CSV (time series) to PNG beside it")
    p.add_argument("result", help="result CSV written by 'run' or 'simulate'")
    p.add_argument("--columns", help="comma-separated columns (default: a few key signals)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("build-fmus", help="rebuild every FMU of the bundle into fmus/")
    p.add_argument("--dest", help="output folder, default fmus/ of the project")
    p.set_defaults(func=cmd_build_fmus)

    p = sub.add_parser("export", help="write the system for another master: an SSP archive (.ssp) or an OSP "
                                      "system structure, with the FMUs")
    p.add_argument("scenario", help="scenario name or file (its time functions cannot be exported)")
    p.add_argument("--format", choices=("ssp", "osp"), default="ssp", help="ssp (default) or osp")
    p.add_argument("--out", help="output folder, default results/<format>")
    p.add_argument("--dest", help=argparse.SUPPRESS)  # the former name of --out
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE", help="parameter override (repeatable)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("coupling-study", help="co-simulation vs monolithic rig at several steps")
    p.add_argument("--scenario", default="actuator-open-loop")
    p.add_argument("--steps", default="1,0.5,0.1", help="communication steps in ms, default 1,0.5,0.1")
    p.set_defaults(func=cmd_coupling)
