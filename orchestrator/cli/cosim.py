"""Commands on the co-simulation: run, scenarios, plot, build-fmus, fmus, export, coupling-study."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plant_fmu.errors import InputError


def apply_settings(system, items: list[str] | None) -> dict[str, object]:
    """``--set instance.parameter=value`` items, each typed as its FMU variable, set on ``system``.

    A parameter is set on its instance; an input no connection feeds is given that fixed value
    (as a system's ``inputs``); a connected input is refused, naming its connection."""
    from orchestrator.cosim.values import parse_setting, variable_type

    done: dict[str, object] = {}
    for item in items or []:
        ref, sep, text = item.partition("=")
        inst, _, var = ref.strip().partition(".")
        if not sep or not inst or not var:
            raise InputError(f"--set {item!r}: expected instance.parameter=value, e.g. plant.m_c=100")
        where = f"--set {inst}.{var}"
        value = parse_setting(text, variable_type(system, inst, var, where), where)
        if _is_input(system, inst, var):
            feed = next((c for c in system.connections if c.target == (inst, var)), None)
            if feed is not None:
                raise InputError(f"{where}: {inst}.{var} is an input fed by the connection {feed} of "
                                 f"{system.source}, not a parameter; --set takes parameters and unconnected inputs")
            system.inputs[(inst, var)] = value
        else:
            system.instances[inst].parameters[var] = value
        done[f"{inst}.{var}"] = value
    return done


class _OwnControllerOption(argparse.Action):
    """``--controller FILE.fmu[=NAME]`` and the ``--map MAP.json`` after it, kept in the order given."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, "own_controllers", None) or [])
        items.append((option_string, values))
        namespace.own_controllers = items


def add_controller_options(p: argparse.ArgumentParser, repeatable: bool) -> None:
    """``--controller FILE.fmu[=NAME]`` (repeatable or not) and ``--map MAP.json`` on ``p``."""
    p.add_argument("--controller", action=_OwnControllerOption, dest="own_controllers", metavar="FILE.fmu[=NAME]",
                   help="a controller FMU of your own in the controller's place of the closed loop"
                        + (" (repeatable; NAME: its name in the report, default the file's stem)" if repeatable
                           else "") + "; its inputs and output are mapped by --map, or by name")
    p.add_argument("--map", action=_OwnControllerOption, dest="own_controllers", metavar="MAP.json",
                   help="the map of the --controller before it: the rig signal of each input, the output that "
                        "drives the actuator (a voltage, or a force in N), parameters")


def own_controllers(args: argparse.Namespace, repeatable: bool = True) -> list:
    """The :class:`~orchestrator.cosim.controller_map.OwnController` of each ``--controller`` (with its ``--map``)."""
    from orchestrator.cosim.controller_map import own_controller

    pairs: list[list] = []
    for option, value in getattr(args, "own_controllers", None) or []:
        if option == "--controller":
            pairs.append([value, None])
        elif not pairs:
            raise InputError(f"--map {value}: give it after the --controller FILE.fmu it maps")
        elif pairs[-1][1] is not None:
            raise InputError(f"--map {value}: --controller {pairs[-1][0]} has a map already ({pairs[-1][1]})")
        else:
            pairs[-1][1] = value
    if len(pairs) > 1 and not repeatable:
        raise InputError(f"--controller: given {len(pairs)} times; this command runs one controller")
    out = [own_controller(fmu, m) for fmu, m in pairs]
    names = [o.name for o in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"--controller: the name {twice[0]!r} is given twice; name them FILE.fmu=NAME")
    return out


def _is_input(system, inst: str, var: str) -> bool:
    from fmpy import read_model_description

    md = read_model_description(str(system.instances[inst].fmu))
    return any(v.name == var and v.causality == "input" for v in md.modelVariables)


def cmd_run(args: argparse.Namespace) -> int:
    import math

    from orchestrator.analysis.kpis import MAX_COMFORT_DT, comfort_filter_valid
    from orchestrator.cosim.execution import CoSimulationError, CoSimulationInterrupted, Execution
    from orchestrator.cosim.scenarios import KpiRecorder, load_scenario, replace_controller, run_scenario
    from orchestrator.cosim.workarounds import signals_deferred
    from orchestrator.results import FORMATS, ResultWriter, check_output, check_space, claim

    own = own_controllers(args, repeatable=False)
    sc = load_scenario(args.scenario, stop_time=args.stop_time)
    system_file = sc.system.source
    if own:
        replace_controller(sc, own[0])
        sc.name = f"{sc.name}+{own[0].name}"
    overrides = apply_settings(sc.system, args.set)
    if args.algorithm:
        sc.system.algorithm = args.algorithm
    if args.stop_time is not None:
        if not (math.isfinite(args.stop_time) and args.stop_time > 0):
            raise InputError(f"--stop-time {args.stop_time!r}: needs a positive number of seconds")
        sc.stop_time = args.stop_time
    fmt = getattr(args, "format", None) or "csv"
    out = Path(args.out) / f"{sc.name}{FORMATS[fmt]}"
    inputs = [sc.source, system_file, *(str(i.fmu) for i in sc.system.instances.values()),
              *(str(v) for i in sc.system.instances.values() for k, v in i.parameters.items() if k == "csv_path"),
              *(str(o.map_file) for o in own if o.map_file is not None)]
    check_output(out, inputs)
    n_steps = round(sc.stop_time / sc.system.step)
    check_space(out, n_steps + 1, len(Execution(sc.system).columns()), fmt)
    reproduce = {"scenario": sc.name, "scenario_file": sc.source, "set": overrides,
                 "algorithm": sc.system.algorithm, "stop_time": sc.stop_time, "command": ["suspension", *sys.argv[1:]]}
    notes: list[str] = []
    comfort = comfort_filter_valid(sc.system.step)
    if not comfort:  # known before the run: the signals are written, this one KPI is left out
        notes.append(f"{sc.system.source}: step {sc.system.step:g} s: the comfort filter (6) needs samples at least "
                     f"every {MAX_COMFORT_DT * 1e3:g} ms, so the KPI xdd_c_comf_rms is left out")
        print(f"suspension: warning: {notes[-1]}", file=sys.stderr)

    def progress(t: float, stop: float) -> None:
        print(f"\r  {sc.name}: {t:7.2f} / {stop:g} s simulated", end="", file=sys.stderr, flush=True)

    with claim(out), ResultWriter(out, fmt) as writer:
        kpis = KpiRecorder(comfort=comfort)
        try:
            res = run_scenario(sc, progress=progress if sys.stderr.isatty() else None, recorders=[writer, kpis])
        except CoSimulationError as exc:
            with signals_deferred():  # a second signal waits until the partial result is whole
                print(file=sys.stderr)
                kept = ""
                if writer.ticks:
                    part, _ = writer.keep_partial({**reproduce, "error": str(exc), "failed_at_s": exc.time,
                                                   "warnings": notes})
                    kept = f"; kept the {writer.ticks} ticks recorded until then in {part}"
                print(f"suspension: {exc}{kept}", file=sys.stderr)
                if isinstance(exc, CoSimulationInterrupted):
                    return 128 + exc.signum
                return 1
        with signals_deferred():  # the run is done: a signal now waits until its result is whole
            print(file=sys.stderr)
            kp = kpis.kpis
            res.meta.update(reproduce)
            res.meta["warnings"] = [*res.meta.get("warnings", []), *notes]
            for w in res.meta["warnings"][: len(res.meta["warnings"]) - len(notes)]:
                print(f"suspension: warning: {w}", file=sys.stderr)
            if kp is not None:
                bad = [k for k, v in kp.items() if not math.isfinite(v)]
                if bad:
                    part, _ = writer.keep_partial({**res.meta, "error": f"non-finite KPIs {bad}"})
                    print(f"suspension: the run diverged: KPIs {', '.join(bad)} are not finite; "
                          f"kept the signals in {part}", file=sys.stderr)
                    return 1
                res.meta["kpis"] = kp
                for k, v in kp.items():
                    print(f"{k:<16}{v:.6g}")
            path, side = writer.commit(res.meta)
    print(f"wrote {path} and {side} ({res.meta['realtime_factor']:.1f}x real time, "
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
    from orchestrator.results import check_output, claim

    cols = args.columns.split(",") if args.columns else None
    units = {}
    try:  # the units of the signals, from the FMUs the sidecar names (a plot without them is less helpful)
        import json

        from orchestrator.checks.golden import signal_units

        side = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
        units = signal_units(side.get("fmus", {}), [c for c in data.columns if c != "time"])
    except (OSError, ValueError, AttributeError):
        pass
    with claim(check_output(path.with_suffix(".png"), [path])):
        png = plot_columns(data, cols, path.with_suffix(".png"), path.stem, units=units)
    print(f"wrote {png}")
    return 0


def cmd_build_fmus(args: argparse.Namespace) -> int:
    from orchestrator.fmubuild.build import build_all

    for p in build_all(Path(args.dest) if args.dest else None, self_contained=args.self_contained):
        print(f"built {p}" + (" (self-contained)" if args.self_contained else ""))
    return 0


def cmd_fmus(args: argparse.Namespace) -> int:
    from orchestrator.fmubuild.inventory import bundled_fmus, copy_fmus, format_fmus

    if args.self_contained and not args.copy:
        raise InputError("--self-contained: only with --copy DIR (the FMUs that carry their Python are written there)")
    entries = bundled_fmus()
    print(format_fmus(entries))
    if args.copy:
        paths = copy_fmus(entries, Path(args.copy), self_contained=args.self_contained)
        print(f"copied {len(paths)} FMUs to {Path(args.copy)}" + (", each carrying its Python" if args.self_contained
                                                                   else ""))
    return 0 if all(e.path is not None and not e.problem for e in entries) else 1


def cmd_export(args: argparse.Namespace) -> int:
    from orchestrator.cosim.scenarios import load_scenario, replace_controller
    from orchestrator.results import writing

    own = own_controllers(args, repeatable=False)
    sc = load_scenario(args.scenario)
    if own:  # the placed controller is an ordinary system: its force gain travels as a linear transformation
        replace_controller(sc, own[0])
        sc.name = f"{sc.name}-{own[0].name}"  # an SSP name: no '+'
    apply_settings(sc.system, args.set)
    if args.algorithm:
        sc.system.algorithm = args.algorithm
    out = Path(args.out or args.dest or f"results/{args.format}")
    if args.fmi != 2 and args.format != "fmu":
        raise InputError(f"--fmi {args.fmi}: only for --format fmu (SSP and OSP reference the FMI 2.0 FMUs)")
    main = {"ssp": f"{sc.name}.ssp", "fmu": f"{sc.name}.fmu"}.get(args.format, "OspSystemStructure.xml")
    with writing(out, main, [sc.source, sc.system.source]):
        return _export(args, sc, out)


def _export(args: argparse.Namespace, sc, out: Path) -> int:
    if args.format == "fmu":
        from orchestrator.cosim.exchange.container import write_container

        path = write_container(sc.system, out, name=sc.name, stop_time=sc.stop_time, fmi_version=args.fmi)
        print(f"wrote {path} (FMI {args.fmi}.0 container of {len(sc.system.instances)} FMUs, "
              f"{sc.system.algorithm}, step {sc.system.step:g} s, {sc.stop_time:g} s; "
              f"fmpy.simulate_fmu('{path}', stop_time={sc.stop_time:g}))")
    elif args.format == "ssp":
        from orchestrator.cosim.exchange.ssp.writer import write_ssp

        path = write_ssp(sc.system, out, name=sc.name, stop_time=sc.stop_time)
        print(f"wrote {path} (SystemStructure.ssd, the FMUs, the parameter set; {sc.stop_time:g} s; "
              "libcosim: CosimExecution.from_ssp_file)")
    else:
        from orchestrator.cosim.exchange.osp import write_osp_structure

        path = write_osp_structure(sc.system, out)
        print(f"wrote {path} and the FMUs beside it (run {sc.stop_time:g} s; libcosim steps as Jacobi)")
    return 0


def cmd_coupling(args: argparse.Namespace) -> int:
    import math

    from orchestrator.analysis.coupling import coupling_study, format_coupling

    try:
        steps = [float(v) * 1e-3 for v in args.steps.split(",")]
    except ValueError:
        raise InputError(f"--steps: {args.steps!r} is not a comma-separated list of milliseconds") from None
    bad = [v for v, h in zip(args.steps.split(","), steps) if not (math.isfinite(h) and h > 0)]
    if bad:
        raise InputError(f"--steps {args.steps}: {bad[0].strip()} ms is not a positive step")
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
    add_controller_options(p, repeatable=False)
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="signals as CSV (default) or Parquet (one row group per block of ticks, the sidecar in "
                        "the file's metadata); both at full precision")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenarios", help="list the co-simulation scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("plot", help="plot a result CSV (time series) to PNG beside it")
    p.add_argument("result", help="result CSV written by 'run' or 'simulate'")
    p.add_argument("--columns", help="comma-separated columns (default: a few key signals)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("build-fmus", help="rebuild every FMU of the bundle into fmus/")
    p.add_argument("--dest", help="output folder, default fmus/ of the project")
    p.add_argument("--self-contained", action="store_true",
                   help="each FMU carries this interpreter (libpython, the standard library it needs): it runs "
                        "where no Python is installed (linux64; docs/hosts.md, \"Which runtime\")")
    p.set_defaults(func=cmd_build_fmus)

    p = sub.add_parser("fmus", help="list the bundle's FMUs a system would load (path, version, GUID, sources "
                                    "digest); --copy DIR copies them out")
    p.add_argument("--copy", metavar="DIR", help="copy the FMUs into DIR (created) for another tool")
    p.add_argument("--self-contained", action="store_true",
                   help="with --copy: the copies carry this interpreter, for a machine with no Python")
    p.set_defaults(func=cmd_fmus)

    p = sub.add_parser("export", help="write the system for another master: an SSP archive (.ssp), an OSP "
                                      "system structure with the FMUs, or one container FMU of the closed loop")
    p.add_argument("scenario", help="scenario name or file (its time functions cannot be exported)")
    p.add_argument("--format", choices=("ssp", "osp", "fmu"), default="ssp",
                   help="ssp (default), osp, or fmu: DIR/SCENARIO.fmu, one FMU holding the system (needs "
                        "'adaptive-suspension[container]')")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="--format fmu: FMI version of the "
                                                                      "container's interface (default 2)")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                   help="--format fmu: override the system's algorithm (the container steps as our master does)")
    p.add_argument("--out", help="output folder, default results/<format>")
    p.add_argument("--dest", help=argparse.SUPPRESS)  # the former name of --out
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE", help="parameter override (repeatable)")
    add_controller_options(p, repeatable=False)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("coupling-study", help="co-simulation vs monolithic rig at several steps")
    p.add_argument("--scenario", default="actuator-open-loop")
    p.add_argument("--steps", default="1,0.5,0.1", help="communication steps in ms, default 1,0.5,0.1")
    p.set_defaults(func=cmd_coupling)
