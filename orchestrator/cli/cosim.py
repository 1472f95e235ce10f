"""Commands on the co-simulation: run, scenarios, plot, build-fmus, fmus, export, coupling-study."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plant_fmu.errors import InputError

from .fmi import add_fmi_option


def settings_of(items: list[str] | None) -> dict[str, str]:
    """``--set instance.parameter=value`` items as ``{"instance.parameter": "value"}``, each value
    text to be typed as its FMU variable (:func:`orchestrator.cosim.values.apply_settings`)."""
    out: dict[str, str] = {}
    for item in items or []:
        ref, sep, text = item.partition("=")
        inst, _, var = ref.strip().partition(".")
        if not sep or not inst or not var:
            raise InputError(f"--set {item!r}: expected instance.parameter=value, e.g. plant.m_c=100")
        out[f"{inst}.{var}"] = text
    return out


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


def cmd_run(args: argparse.Namespace) -> int:
    import math

    from orchestrator.analysis.kpis import MAX_COMFORT_DT, KpiRecorder, comfort_filter_valid
    from orchestrator.cosim.execution import CoSimulationError, CoSimulationInterrupted
    from orchestrator.cosim.prepare import prepare
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.cosim.workarounds import signals_deferred
    from orchestrator.results import (
        FORMATS,
        ResultWriter,
        check_every,
        check_output,
        check_space,
        claim,
        select_columns,
    )

    own = own_controllers(args, repeatable=False)
    sc = load_scenario(args.scenario)
    system_file = sc.system.source
    run = prepare(sc, settings_of(args.set), controller=own[0] if own else None, stop_time=args.stop_time,
                  algorithm=args.algorithm, where="--set", stop_where="--stop-time")
    overrides = run.applied
    if own:
        sc.name = f"{sc.name}+{own[0].name}"
    fmt = getattr(args, "format", None) or "csv"
    out = Path(args.out) / f"{result_name(getattr(args, 'name', None), sc.name)}{FORMATS[fmt]}"
    inputs = [sc.source, system_file, *(str(i.fmu) for i in sc.system.instances.values()),
              *(str(v) for i in sc.system.instances.values() for k, v in i.parameters.items() if k == "csv_path"),
              *(str(o.map_file) for o in own if o.map_file is not None)]
    check_output(out, inputs)
    every = check_every(args.every)
    recorded = select_columns(run.columns(), args.record)  # before the run: a pattern matching nothing
    check_space(out, run.n_steps // every + 1, len(recorded), fmt)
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

    shown_progress = sys.stderr.isatty()
    with claim(out), ResultWriter(out, fmt, record=args.record, every=every) as writer:
        kpis = KpiRecorder(comfort=comfort)
        try:
            res = run.run(progress=progress if shown_progress else None, recorders=[writer, kpis])
        except CoSimulationError as exc:
            with signals_deferred():  # a second signal waits until the partial result is whole
                if shown_progress:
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
            if shown_progress:
                print(file=sys.stderr)  # ends the progress line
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
                print(format_kpis(kp))
            path, side = writer.commit(res.meta)
    print(f"wrote {path} and {side} ({res.meta['realtime_factor']:.1f}x real time, "
          f"{sc.system.algorithm})")
    return 0


def result_name(name: str | None, default: str) -> str:
    """The name of a result file without its suffix: ``--name NAME``, or ``default`` (the scenario's name).
    A name is one file name: no folder, not empty, not ``.`` or ``..``, no control character."""
    if name is None:
        return default
    if not name.strip() or name in (".", "..") or "/" in name or "\\" in name or any(ord(c) < 32 for c in name):
        raise InputError(f"--name {name!r}: needs a file name without a folder (letters, digits, - _ . +), e.g. "
                         "--name heavy-chassis")
    for suffix in (".csv", ".parquet"):
        if name.lower().endswith(suffix):
            raise InputError(f"--name {name!r}: give it without {suffix}; --format says the suffix")
    return name


def format_kpis(kpis: dict[str, float]) -> str:
    """The KPIs of a run, one a line: name, value (6 significant digits) and unit."""
    from orchestrator.analysis.kpis import KPIS

    units = {k.name: k.unit.replace("s2", "s²") for k in KPIS}
    units["lift_off_share"] = "(share of the samples)"
    return "\n".join(f"{k:<16}{v:<12.6g}{units.get(k, '')}".rstrip() for k, v in kpis.items())


def add_record_options(p: argparse.ArgumentParser) -> None:
    """``--record PATTERNS`` and ``--every N`` on ``p``: which signals and ticks go into the result file."""
    p.add_argument("--record", metavar="PATTERNS",
                   help="write only the signals these comma-separated glob patterns match, e.g. "
                        "'plant.*,controller.u_v' (time always); the KPIs are computed from every signal all the same")
    p.add_argument("--every", type=int, default=1, metavar="N",
                   help="write every N-th tick only (ticks 0, N, 2N, ...; default 1: every tick); the KPIs are "
                        "computed from every tick all the same")


def cmd_scenarios(args: argparse.Namespace) -> int:
    from orchestrator.cosim.scenarios import load_scenario, scenario_names

    for name in scenario_names():
        sc = load_scenario(name)
        print(f"{name:<22} {sc.stop_time:6.1f} s  {sc.description}")
    return 0


def _result_columns(path: Path) -> list[str]:
    """The column names of a result file (CSV or Parquet), read without its rows."""
    import pandas as pd

    from orchestrator.results import FORMATS

    suffix = path.suffix.lower()
    if suffix not in FORMATS.values():
        raise InputError(f"{path}: plot reads result files as CSV (.csv) or Parquet (.parquet), as 'run' and "
                         f"'simulate' write them; {path.name} is neither")
    if suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            return list(pq.read_schema(path).names)
        except (pa.ArrowException, OSError) as exc:
            raise InputError(f"{path}: not a Parquet result file ({str(exc).splitlines()[0]})") from None
    try:
        return [str(c) for c in pd.read_csv(path, nrows=0).columns]
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a result table ({str(exc).splitlines()[0]})") from None


def cmd_plot(args: argparse.Namespace) -> int:
    """``suspension plot RESULT``: reads the header, then only the plotted columns (a long result is not held)."""
    import pandas as pd

    from orchestrator.report.figures import default_plot_columns, plot_columns
    from orchestrator.results import check_output, claim, read_result, read_result_meta

    path = Path(args.result)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    names = _result_columns(path)
    if "time" not in names:
        raise InputError(f"{path}: not a result table (needs a 'time' column; columns: {names[:8]})")
    if args.columns:
        cols = [c.strip() for c in args.columns.split(",") if c.strip()]
        missing = [c for c in cols if c not in names]
        if missing:
            raise InputError(f"{path}: --columns: no column(s) {', '.join(missing)}; columns: "
                             f"{', '.join(c for c in names if c != 'time')}")
    else:
        cols = default_plot_columns(names)
    if not cols:
        raise InputError(f"{path}: no signal to plot besides 'time'")
    try:
        data = read_result(path, ["time", *[c for c in cols if c != "time"]])
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError, OSError) as exc:
        raise InputError(f"{path}: not a result table ({str(exc).splitlines()[0]})") from None
    if len(data) == 0:
        raise InputError(f"{path}: not a result table (no rows)")
    text = [c for c in data.columns if not pd.api.types.is_numeric_dtype(data[c])]
    if text:
        raise InputError(f"{path}: column {text[0]!r} holds text, not numbers")
    units = {}
    try:  # the units of the signals, from the FMUs the sidecar names (a plot without them is less helpful)
        from orchestrator.checks.golden import signal_units

        side = read_result_meta(path)
        units = signal_units(side.get("fmus", {}), [c for c in cols if c != "time"])
    except (OSError, ValueError, AttributeError, InputError):
        pass
    with claim(check_output(path.with_suffix(".png"), [path])):
        png = plot_columns(data, cols, path.with_suffix(".png"), path.stem, units=units)
    print(f"wrote {png}")
    return 0


def cmd_build_fmus(args: argparse.Namespace) -> int:
    from orchestrator.fmubuild.build import build_all

    fmi = {"2": (2,), "3": (3,), "all": (2, 3)}[args.fmi]
    for p in build_all(Path(args.dest) if args.dest else None, fmi=fmi, self_contained=args.self_contained):
        print(f"built {p}" + (" (self-contained)" if args.self_contained else ""))
    return 0


def cmd_fmus(args: argparse.Namespace) -> int:
    from orchestrator.fmubuild.inventory import bundled_fmus, copy_fmus, format_fmus

    if args.self_contained and not args.copy:
        raise InputError("--self-contained: only with --copy DIR (the FMUs that carry their Python are written there)")
    entries = bundled_fmus()
    if args.copy:  # before anything is printed: a refused copy says only why
        others = _other_files(entries, Path(args.copy))
        if others and not args.force:
            raise InputError(f"--copy {args.copy}: {'; '.join(others)}; give --force to replace "
                             f"{'them' if len(others) > 1 else 'it'}, or copy into another folder")
    print(format_fmus(entries))
    if args.copy:
        paths = copy_fmus(entries, Path(args.copy), self_contained=args.self_contained)
        for line in others:
            print(f"suspension: note: replaced {line}", file=sys.stderr)
        print(f"copied {len(paths)} FMUs to {Path(args.copy)}" + (", each carrying its Python" if args.self_contained
                                                                   else ""))
    return 0 if all(e.path is not None and not e.problem for e in entries) else 1


def _check_archive(fmu: Path) -> None:
    """InputError naming ``fmu`` if a member of its archive does not read back (a corrupt deflate stream, a
    wrong CRC, a truncated file)."""
    import zipfile
    import zlib

    try:
        with zipfile.ZipFile(fmu) as z:
            bad = z.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        raise InputError(f"{fmu}: broken zip archive ({exc}); the FMU file is damaged") from None
    if bad is not None:
        raise InputError(f"{fmu}: broken zip archive (member {bad} does not read back); the FMU file is damaged")


def _other_files(entries: list, dest: Path) -> list[str]:
    """The files in ``dest`` that a copy of the bundle's FMUs would replace and that differ from them
    (another build, another FMU of the same name, not an FMU at all), each said with what it is."""
    from orchestrator.cosim.fmu_lookup import file_sha256, model_description

    out = []
    for e in entries:
        if e.path is None or not (dest / e.path.name).is_file():
            continue
        target = dest / e.path.name
        if target.resolve() == e.path.resolve() or file_sha256(target) == file_sha256(e.path):
            continue
        try:
            md = model_description(target)
            what = f"version {md.version or '?'}, GUID {md.guid}"
        except Exception:  # noqa: BLE001 - fmpy raises several kinds on a file that is no FMU
            what = "not a readable FMU"
        out.append(f"{target} is another file ({what}; this one is version {e.version}, GUID {e.guid})")
    return out


#: Why an OSP system structure holds FMI 2 FMUs only: what libcosim answers an FMI 3 one (libcosimpy 0.0.6).
OSP_FMI3 = ("--fmi 3: an OSP system structure is read by libcosim, which loads FMI 1.0 and 2.0 FMUs only "
            "(\"Unsupported FMI version\"): export the FMI 3 FMUs as --format ssp --fmi 3, or --format osp with the "
            "FMI 2 ones")


def export_versions(args: argparse.Namespace) -> tuple[int, int]:
    """``(interface, embedded)``: the FMI version of what ``export`` writes (the SSP's components, the
    container's interface; ``--fmi``, else ``$SUSPENSION_FMI``, else 2) and of the FMUs it takes from the
    bundle (``--embed-fmi`` for a container, else the same). InputError for a combination that cannot be."""
    from orchestrator.cosim.fmu_lookup import fmi_version

    fmi = args.fmi if args.fmi is not None else fmi_version()
    if args.embed_fmi is not None and args.format != "fmu":
        raise InputError(f"--embed-fmi {args.embed_fmi}: only for --format fmu (an SSP or OSP export holds the "
                         "FMUs of --fmi)")
    if args.format == "osp" and fmi == 3:
        raise InputError(OSP_FMI3)
    return fmi, args.embed_fmi if args.embed_fmi is not None else fmi


def cmd_export(args: argparse.Namespace) -> int:
    from orchestrator.cli.extras import require_extra
    from orchestrator.cosim.scenarios import load_scenario, replace_controller
    from orchestrator.cosim.values import apply_settings
    from orchestrator.results import writing

    from .fmi import fmi_picked

    if args.format == "fmu":  # before anything is written
        require_extra("container", "suspension export --format fmu")
    fmi, embedded = export_versions(args)
    own = own_controllers(args, repeatable=False)
    for o in own:  # packed as it is into what is written: a damaged archive is refused now, not by its user's tool
        _check_archive(o.fmu)
    with fmi_picked(embedded):  # the bundle's FMUs of that version (fmus/fmi3/ for 3)
        sc = load_scenario(args.scenario)
    if own:  # the placed controller is an ordinary system: its force gain travels as a linear transformation
        replace_controller(sc, own[0])
        sc.name = f"{sc.name}-{own[0].name}"  # an SSP name: no '+'
    apply_settings(sc.system, settings_of(args.set), "--set")
    if args.algorithm:
        sc.system.algorithm = args.algorithm
    out = Path(args.out or args.dest or f"results/{args.format}")
    args.fmi = fmi
    main = {"ssp": f"{sc.name}.ssp", "fmu": f"{sc.name}.fmu"}.get(args.format, "OspSystemStructure.xml")
    if args.format == "fmu":  # checked before the folder exists: a refused container leaves nothing behind
        from orchestrator.cosim.exchange.container import check_container

        args.checked = check_container(sc.system, sc.name, sc.stop_time, args.fmi)
    with writing(out, main, [sc.source, sc.system.source]):
        return _export(args, sc, out)


def _export(args: argparse.Namespace, sc, out: Path) -> int:
    if args.format == "fmu":
        from orchestrator.cosim.exchange.container import write_container

        path = write_container(sc.system, out, name=sc.name, stop_time=sc.stop_time, fmi_version=args.fmi,
                               checked=args.checked)
        inside = sorted({str(md.fmiVersion) for md in args.checked.values()})
        print(f"wrote {path} (FMI {args.fmi}.0 container of {len(sc.system.instances)} FMI {'/'.join(inside)} FMUs, "
              f"{sc.system.algorithm}, step {sc.system.step:g} s, {sc.stop_time:g} s; "
              f"fmpy.simulate_fmu('{path}', stop_time={sc.stop_time:g}))")
    elif args.format == "ssp":
        from orchestrator.cosim.exchange.ssp.writer import write_ssp

        path = write_ssp(sc.system, out, name=sc.name, stop_time=sc.stop_time)
        print(f"wrote {path} (SystemStructure.ssd, the FMI {args.fmi}.0 FMUs, the parameter set; {sc.stop_time:g} s; "
              + ("libcosim: CosimExecution.from_ssp_file)" if args.fmi == 2 else "suspension run FILE.ssp; libcosim "
                 "loads no FMI 3 FMU)"))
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
    add_fmi_option(p)
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), help="override the system's algorithm")
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE",
                   help="parameter override, e.g. controller.law=skyhook or plant.m_c=100 (repeatable)")
    p.add_argument("--stop-time", type=float, help="override the stop time (s)")
    p.add_argument("--out", default="results", help="output folder, default ./results")
    p.add_argument("--name", help="the result's name: DIR/NAME.csv and its sidecar DIR/NAME.csv.json (default: the "
                                  "scenario's name); a run into the name of an earlier result replaces it and says "
                                  "so, with what ran before")
    add_controller_options(p, repeatable=False)
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="signals as CSV (default) or Parquet (one row group per block of ticks, the sidecar in "
                        "the file's metadata); both at full precision")
    add_record_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenarios", help="list the co-simulation scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("plot", help="plot a result file (CSV or Parquet, time series) to PNG beside it")
    p.add_argument("result", help="result file written by 'run' or 'simulate': .csv or .parquet")
    p.add_argument("--columns", help="comma-separated columns (default: a few key signals)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("build-fmus", help="rebuild every FMU of the bundle into fmus/")
    p.add_argument("--dest", help="output folder, default fmus/ of the project (FMI 3: its fmi3/)")
    p.add_argument("--fmi", choices=("2", "3", "all"), default="all",
                   help="FMI versions to build: 2 (DEST), 3 (DEST/fmi3), all (default)")
    p.add_argument("--self-contained", action="store_true",
                   help="each FMU carries this interpreter (libpython, the standard library it needs): it runs "
                        "where no Python is installed (linux64; docs/hosts.md, \"Which runtime\")")
    p.set_defaults(func=cmd_build_fmus)

    p = sub.add_parser("fmus", help="list the bundle's FMUs a system would load (path, version, GUID, sources "
                                    "digest); --copy DIR copies them out")
    p.add_argument("--copy", metavar="DIR", help="copy the FMUs into DIR (created) for another tool; a different "
                                                 "file of the same name there is refused unless --force")
    p.add_argument("--force", action="store_true", help="with --copy: replace different files of the same name")
    add_fmi_option(p)
    p.add_argument("--self-contained", action="store_true",
                   help="with --copy: the copies carry this interpreter, for a machine with no Python")
    p.set_defaults(func=cmd_fmus)

    p = sub.add_parser("export", help="write the system for another master: an SSP archive (.ssp), an OSP "
                                      "system structure with the FMUs, or one container FMU of the closed loop")
    p.add_argument("scenario", help="scenario name or file (its time functions cannot be exported)")
    p.add_argument("--format", choices=("ssp", "osp", "fmu"), default="ssp",
                   help="ssp (default), osp, or fmu: DIR/SCENARIO.fmu, one FMU holding the system (needs "
                        "'adaptive-suspension[container]')")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=None,
                   help="FMI version of what is exported: the SSP's FMUs (3: fmus/fmi3/), the container's interface "
                        "and the FMUs it embeds; default $SUSPENSION_FMI, else 2. OSP: 2 only (libcosim)")
    p.add_argument("--embed-fmi", type=int, choices=(2, 3), default=None,
                   help="--format fmu: FMI version of the FMUs the container embeds, if not that of --fmi")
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
