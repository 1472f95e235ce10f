"""Command line: ``suspension compare | simulate | roads | calibrate | convergence``.

Thin: parses arguments, calls the library, prints. Errors in user input end with a
one-line message naming the file or field and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from plant_fmu.errors import InputError
from plant_fmu.parameters import QuarterCarParameters

DEFAULT_CONTROLLERS = "passive,skyhook,sa-skyhook,sa-adaptive,k_comf,k_safe,k_susp,adaptive-lqr"


def _controllers(spec: str, plant: QuarterCarParameters | None = None, friction_compensation: bool = False,
                 estimator: str = "ideal", gains: str = "paper") -> dict[str, object]:
    """Controllers by name: a law of controller_fmu or a gain of the set ``gains`` (fixed LQR).

    ``estimator``: ``ideal`` (true states), ``two-filter`` or ``single`` (sensor noise on, the
    estimator in the loop; runs named ``law/est``), or ``both`` (each law twice).
    """
    from controller_fmu.controller import (
        LAWS,
        ControllerParameters,
        EstimatedController,
        IdealEstimatorController,
        SensorNoise,
    )
    from controller_fmu.estimator import EstimatorParameters
    from controller_fmu.gains import GAIN_NAMES, gain_set

    from .reference import Passive

    if estimator not in ("ideal", "two-filter", "single", "both"):
        raise InputError(f"--estimator: {estimator!r} is not ideal, two-filter, single or both")
    plant = plant or QuarterCarParameters()
    ks = gain_set(gains)
    out: dict[str, object] = {}
    names = [s.strip() for s in spec.split(",") if s.strip()]
    for name in names:
        if name == "passive":
            out[name] = Passive()
            continue
        if name in GAIN_NAMES:
            params = ControllerParameters.from_gain_set(gains, law="lqr", plant=plant,
                                                        friction_compensation=friction_compensation)
            params = params.replace(k_lqr=ks[name])
        elif name in LAWS:
            params = ControllerParameters.from_gain_set(gains, law=name, plant=plant,
                                                        friction_compensation=friction_compensation)
        else:
            known = ", ".join(["passive", *GAIN_NAMES, *LAWS[1:]])
            raise InputError(f"--controllers: unknown controller {name!r}; known: {known}")
        if estimator in ("ideal", "both"):
            out[name] = IdealEstimatorController(params)
        if estimator != "ideal":
            kind = "two-filter" if estimator == "both" else estimator
            out[f"{name}/est"] = EstimatedController(params, EstimatorParameters(kind=kind, plant=plant),
                                                     noise=SensorNoise())
    if not out:
        raise InputError("--controllers: give at least one controller")
    return out


def _road(args: argparse.Namespace):
    from .roads import csv_road, load_road

    if getattr(args, "csv", None):
        road = csv_road(args.csv, speed_kmh=args.speed)
    else:
        if args.speed is not None:
            raise InputError("--speed applies to --csv profiles only")
        road = load_road(args.road)
    if args.scale != 1.0:
        road = road.scaled(args.scale, name=f"{road.name}*{args.scale:g}")
    return road


def _plant(overrides: Sequence[str] | None) -> QuarterCarParameters:
    """Plant parameters with ``NAME=VALUE`` overrides (``--param``), validated."""
    names = [n for n in QuarterCarParameters.field_names() if n != "damper"]
    changes: dict[str, object] = {}
    for item in overrides or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise InputError(f"--param {item!r}: expected NAME=VALUE, e.g. m_c=100")
        if name not in names:
            raise InputError(f"--param {item!r}: unknown parameter {name!r}; known: {', '.join(names)}")
        if name == "tire_lift_off":
            flags = {"true": True, "on": True, "1": True, "false": False, "off": False, "0": False}
            if value.strip().lower() not in flags:
                raise InputError(f"--param {item!r}: tire_lift_off takes true or false")
            changes[name] = flags[value.strip().lower()]
        else:
            try:
                changes[name] = float(value)
            except ValueError:
                raise InputError(f"--param {item!r}: {value!r} is not a number") from None
    return QuarterCarParameters(**changes)


def _parse_gains(text: str) -> np.ndarray:
    try:
        k = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InputError(f"--gains: {text!r} is not a comma-separated list of 4 numbers") from None
    if k.size != 4 or not np.all(np.isfinite(k)):
        raise InputError(f"--gains: need 4 finite gains (x_cw, ẋ_c, x_w-x_g, ẋ_w), got {text!r}")
    return k


def cmd_compare(args: argparse.Namespace) -> int:
    import pandas as pd

    from .performance import kpi_table
    from .reference import simulate
    from .report import format_comparison, plot_gains, plot_time_series

    plant = _plant(args.param)
    ctrls = _controllers(args.controllers, plant, args.friction_compensation, args.estimator, args.gain_set)
    if "passive" not in ctrls:
        ctrls = {"passive": _controllers("passive")["passive"], **ctrls}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    roads = [r.strip() for r in args.road.split(",")] if not args.csv else [None]
    tables, written = [], []
    t0 = time.perf_counter()
    for road_name in roads:
        if road_name is not None:
            args.road = road_name
        road = _road(args)
        runs, kpis = {}, {}
        for name, ctrl in ctrls.items():
            res = simulate(road, ctrl, plant)
            runs[name] = res.data
            kpis[name] = res.kpis()
            note = " (includes compiling the simulator, once per machine)" if res.wall_time > 3 else ""
            print(f"  {road.name:<8} {name:<12} {road.duration:5.1f} s simulated in {res.wall_time:.3f} s{note}",
                  file=sys.stderr)
        table = kpi_table(kpis, "passive", plant.F_stat)
        table.insert(0, "road", road.name)
        tables.append(table)
        feed = {"ideal": "true states fed to the controllers (ideal estimator)",
                "both": "ideal estimator, and '/est': sensor noise and the two-filter estimator",
                }.get(args.estimator, f"sensor noise and the {args.estimator} estimator ('/est')")
        print(f"\nRoad {road.name} ({road.duration:g} s), {feed}, gain set {args.gain_set}:\n")
        print(format_comparison(table, plant.F_stat))
        stem = road.name.replace("%", "pct").replace("+", "plus").replace("*", "x")
        if not args.no_plots:
            written.append(plot_time_series(runs, out / f"{stem}_timeseries.png", f"Road {road.name}",
                                            plant.F_stat))
            written.append(plot_gains(table, out / f"{stem}_gains.png",
                                      f"Gains (41) against passive, road {road.name}"))
    combined = pd.concat(tables, ignore_index=True)
    combined.to_csv(out / "comparison.csv", index=False)
    written.insert(0, out / "comparison.csv")
    print(f"\nwrote {', '.join(str(p) for p in written)} ({time.perf_counter() - t0:.1f} s)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from .reference import StateFeedback, simulate
    from .report import write_result

    road = _road(args)
    plant = _plant(args.param)
    if args.gains:
        ctrl, cname = StateFeedback(_parse_gains(args.gains)), f"gains {args.gains}"
    else:
        ctrl, cname = next(iter(_controllers(args.controller, plant).values())), args.controller
    res = simulate(road, ctrl, plant, n_sub=args.n_sub, coupling=args.coupling)
    kp = res.kpis()
    meta = {"road": road.name, "road_meta": road.meta, "controller": cname, **res.meta,
            "parameter_overrides": args.param or [],
            "wall_time_s": res.wall_time, "realtime_factor": res.realtime_factor, "kpis": kp}
    csv_path, side = write_result(res.data, Path(args.out), meta)
    for k, v in kp.items():
        print(f"{k:<16}{v:.6g}")
    print(f"wrote {csv_path} and {side} ({res.realtime_factor:.0f}x real time)")
    return 0


def cmd_roads(args: argparse.Namespace) -> int:
    from .roads import road_names, road_spec

    for name in road_names():
        spec = road_spec(name)
        extra = f"  G_d(n0) = {spec['gd_n0']:.4g} m³" if "gd_n0" in spec else ""
        print(f"{name:<8} {spec.get('description', '')}{extra}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibration import calibrate_all, write_calibrations

    results = calibrate_all()
    for c in results:
        print(f"{c.road:<4} {c.kpi} = {c.achieved:.6g} (target {c.target:g}) at G_d(n0) = {c.gd_n0:.6e} m³ "
              f"(stored {c.gd_n0_stored:.6e}, {100 * c.stored_error:.3g} % off)")
    if args.write:
        print(f"stored in {write_calibrations(results)}")
    return 0


def cmd_convergence(args: argparse.Namespace) -> int:
    from .convergence import format_study, substep_study

    try:
        counts = [int(v) for v in args.substeps.split(",")]
    except ValueError:
        raise InputError(f"--substeps: {args.substeps!r} is not a comma-separated list of integers") from None
    study = substep_study(args.road, counts, controllers=args.controllers.split(","))
    print(format_study(study))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from .master import CoSimulationError
    from .report import write_result
    from .scenarios import load_scenario, result_kpis, run_scenario

    sc = load_scenario(args.scenario)
    for item in args.set or []:
        ref, sep, value = item.partition("=")
        inst, _, var = ref.partition(".")
        if not sep or inst not in sc.system.instances or not var:
            raise InputError(f"--set {item!r}: expected instance.parameter=value with an instance of "
                             f"{', '.join(sc.system.instances)}")
        sc.system.instances[inst].parameters[var] = _value(value)
    if args.algorithm:
        sc.system.algorithm = args.algorithm
    if args.stop_time:
        sc.stop_time = args.stop_time
    out = Path(args.out) / f"{sc.name}.csv"

    def progress(t: float, stop: float) -> None:
        print(f"\r  {sc.name}: {t:7.2f} / {stop:g} s simulated", end="", file=sys.stderr, flush=True)

    try:
        res = run_scenario(sc, progress=progress if sys.stderr.isatty() else None)
    except CoSimulationError as exc:
        print(file=sys.stderr)
        if exc.result is not None:
            write_result(exc.result, out, {"scenario": sc.name, "error": str(exc)})
            print(f"suspension: kept {len(exc.result)} recorded ticks in {out}", file=sys.stderr)
        raise InputError(str(exc)) from None
    print(file=sys.stderr)
    d = res.data
    kp = result_kpis(d, sc.system.step)
    if kp is not None:
        res.meta["kpis"] = kp
        for k, v in kp.items():
            print(f"{k:<16}{v:.6g}")
    csv_path, side = write_result(d, out, res.meta)
    print(f"wrote {csv_path} and {side} ({res.meta['realtime_factor']:.1f}x real time, "
          f"{sc.system.algorithm})")
    return 0


def _value(text: str):
    """A --set value: number, true/false, or text."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(text) if text.strip().lstrip("-").isdigit() else float(text)
    except ValueError:
        return text


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import load_scenario, scenario_names

    for name in scenario_names():
        sc = load_scenario(name)
        print(f"{name:<22} {sc.stop_time:6.1f} s  {sc.description}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    import pandas as pd

    from .report import plot_columns

    path = Path(args.result)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    data = pd.read_csv(path)
    cols = args.columns.split(",") if args.columns else None
    png = plot_columns(data, cols, path.with_suffix(".png"), path.stem)
    print(f"wrote {png}")
    return 0


def cmd_build_fmus(args: argparse.Namespace) -> int:
    from .fmu_build import build_all

    for p in build_all(Path(args.dest) if args.dest else None):
        print(f"built {p}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .export import write_osp_structure
    from .scenarios import load_scenario

    sc = load_scenario(args.scenario)
    path = write_osp_structure(sc.system, Path(args.dest))
    print(f"wrote {path} and the FMUs beside it (run {sc.stop_time:g} s; libcosim steps as Jacobi)")
    return 0


def cmd_coupling(args: argparse.Namespace) -> int:
    from .coupling import coupling_study, format_coupling

    try:
        steps = [float(v) * 1e-3 for v in args.steps.split(",")]
    except ValueError:
        raise InputError(f"--steps: {args.steps!r} is not a comma-separated list of milliseconds") from None
    print(format_coupling(coupling_study(args.scenario, steps)))
    return 0


def cmd_tune_estimator(args: argparse.Namespace) -> int:
    from .tune_estimator import TUNING_FILE
    from .tune_estimator import main as tune_main

    tune_main(maxiter=args.maxiter, popsize=args.popsize, path=Path(args.out) if args.out else TUNING_FILE)
    print("rebuild the FMUs ('suspension build-fmus') so that the estimator FMU carries the new defaults")
    return 0


def _write_json(path: Path, data: dict, indent: int | None = 1) -> Path:
    import json

    from .report import _json_default

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")  # never leave a half-written result behind
    tmp.write_text(json.dumps(data, indent=indent, default=_json_default) + "\n",
                   encoding="utf-8")
    tmp.replace(path)
    return path


def cmd_design(args: argparse.Namespace) -> int:
    import pandas as pd

    from controller_fmu.gains import REDESIGN_FILE
    from controller_fmu.pareto import (
        ParetoSettings,
        design_gain_set,
        front_on_road,
        pareto_search,
        progress_line,
        shipped_gains,
    )

    from .design_plots import plot_circle, plot_pareto
    from .master import read_json
    from .paper_report import DESIGN_FILE

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    say = (lambda msg: print(msg, flush=True))  # noqa: E731
    if args.from_search:
        search = read_json(Path(args.from_search))
        for key in ("settings", "front", "passive", "archive"):
            if key not in search:
                raise InputError(f"{args.from_search}: not a search result (no {key!r})")
        print(f"re-using the search in {args.from_search} ({len(search['archive'])} simulations)")
    else:
        settings = ParetoSettings(road=args.road, pop_size=args.pop, generations=args.generations, seed=args.seed,
                                  resolution=args.resolution)
        print(f"NSGA-II: {settings.pop_size} individuals x {settings.generations} generations on {settings.road}")
        search = pareto_search(settings, progress=lambda d: say(progress_line(d)))
        _write_json(out / "search.json", search, indent=None)
        print(f"search: {search['evaluations']} simulations in {search['wall_time_s']:.1f} s "
              f"({search['simulations_per_s']:.1f}/s), {len(search['front'])} points on the front; "
              f"saved to {out / 'search.json'}")
    design = design_gain_set(search=search, progress=say)
    if args.check_road:
        say(f"simulating the front's gains on {args.check_road} ...")
        chk = design["check_road"] = front_on_road(design["front"], args.check_road)
        p, b = chk["passive"], chk["best_within_bound"]
        verdict = ("no gain of the front keeps the bound" if b is None else
                   f"the most comfortable gain of the front within the bound: {b['xdd_c_comf_rms']:.4f} m/s² "
                   f"at {b['F_dyn_rms']:.1f} N ({100 * (1 - b['xdd_c_comf_rms'] / p['xdd_c_comf_rms']):+.1f} % "
                   "comfort against passive)")
        print(f"on {args.check_road}: passive {p['xdd_c_comf_rms']:.4f} m/s², F_dyn {p['F_dyn_rms']:.1f} N; {verdict}")
    arch = pd.DataFrame(search["archive"])
    arch[["log10_q_xdd_c", "log10_q_F_dyn", "log10_q_x_cw"]] = pd.DataFrame(arch.pop("log10_eta").tolist())
    arch[["k1", "k2", "k3", "k4"]] = pd.DataFrame(arch.pop("k").tolist())
    arch.to_csv(out / "archive.csv", index=False, float_format="%.8g")
    written = [_write_json(out / "design.json", design), out / "archive.csv",
               plot_pareto(design, out / "pareto.png"),
               plot_circle({n: g["k"] for n, g in design["gains"].items()}, out / "circle.png")]
    for name, g in design["gains"].items():
        kp = g["kpis"]
        print(f"{name:<7} k = [{', '.join(f'{v:.2f}' for v in g['k'])}]  comfort {kp['xdd_c_comf_rms']:.4f} m/s², "
              f"F_dyn {kp['F_dyn_rms']:.1f} N, max|x_cw| {100 * kp['x_cw_max_abs']:.2f} cm, circle margin "
              f"{g['circle_margin']:.2e}")
    print(f"CQLF for all six vertices: {'found' if design['lyapunov']['passed'] else 'NOT found'} "
          f"(margin {design['lyapunov']['margin']:.3g})")
    if args.write:
        written.append(_write_json(DESIGN_FILE, design, indent=None))
        written.append(_write_json(REDESIGN_FILE, shipped_gains(design)))
        print("rebuild the FMUs ('suspension build-fmus') so that the controller FMU carries the new set")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_stability(args: argparse.Namespace) -> int:
    from controller_fmu.design import check_lyapunov, circle_criterion, find_cqlf
    from controller_fmu.gains import gain_set

    from .design_plots import plot_circle

    gains = gain_set(args.gain_set)
    for name, k in gains.items():
        r = circle_criterion(k)
        where = "as ω → ∞" if np.isinf(r.frequency_hz) else f"at {r.frequency_hz:.2f} Hz"
        print(f"circle criterion {name:<7}: {'passed' if r.passed else 'FAILED'}, margin {r.margin:.3e} m/(N s) "
              f"{where}, sector [{r.sector[0]:.0f}, {r.sector[1]:.0f}] N s/m")
    trio = {n: gains[n] for n in ("k_comf", "k_safe", "k_susp")}
    res = find_cqlf(trio, solver=args.solver)
    print(f"CQLF (24)-(27), eps = 1, {res.solver}: {'found' if res.feasible else 'none'} (status {res.status})")
    if res.P is not None:
        print(np.array2string(res.P, precision=4, suppress_small=True))
    if args.gain_set == "paper":
        from controller_fmu.design import PAPER_P

        chk = check_lyapunov(PAPER_P, trio)
        print(f"the paper's P (39): largest eigenvalue of P A + Aᵀ P over the vertices "
              f"{max(chk.worst.values()):.4f} (needs <= -1; rounded to 1e-4 in the paper)")
    path = plot_circle(gains, Path(args.out) / f"circle_{args.gain_set}.png",
                       title=f"Circle criterion (23), gain set {args.gain_set}")
    print(f"wrote {path}")
    return 0 if res.feasible else 1


def cmd_interpolation(args: argparse.Namespace) -> int:
    from controller_fmu.gains import gain_set
    from controller_fmu.interpolation import interpolation_study

    from .design_plots import plot_interpolation
    from .master import read_json
    from .paper_report import DESIGN_FILE

    gains = gain_set(args.gain_set)
    design = read_json(DESIGN_FILE) if DESIGN_FILE.exists() else None
    study = interpolation_study(gains, road=args.road, levels=args.levels)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv = out / f"interpolation_{args.gain_set}.csv"
    study.to_csv(csv, index=False, float_format="%.8g")
    plant = QuarterCarParameters()
    png = plot_interpolation(study, design, out / f"interpolation_{args.gain_set}.png",
                             plant.F_stat,
                             title=f"Interpolated gains (17), set {args.gain_set}, road {args.road}")
    from controller_fmu.interpolation import interpolation_bounds

    print(f"{len(study)} interpolated gains (17) on {args.road}, as fixed state feedback:")
    passive = design["passive"] if design else None
    for name, (rel, limit) in interpolation_bounds(plant.F_stat).items():
        n_ok = int(study[f"ok_{name}"].sum())
        col = study[name]
        extra = ""
        if passive is not None:
            keeps = passive[name] <= limit if rel == "<=" else passive[name] > limit
            extra = f"; passive {passive[name]:.4g} ({'keeps' if keeps else 'violates'} it)"
        print(f"  {name:<13} {rel} {limit:<8.4g}: {n_ok}/{len(study)} keep it "
              f"(range {col.min():.4g} … {col.max():.4g}{extra})")
    bad = study[~study["within_bounds"]]
    print(f"wrote {csv}, {png}")
    return 0 if bad.empty else 1


def cmd_report(args: argparse.Namespace) -> int:
    from .master import CoSimulationError
    from .paper_report import CONTROLLERS, ROADS, parse_names, run_all, write_report

    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs: {args.jobs} must be at least 1")
    roads = parse_names(args.roads, list(ROADS), "--roads")
    ctrls = parse_names(args.controllers, list(CONTROLLERS), "--controllers")
    if "passive" not in ctrls:
        ctrls.insert(0, "passive")  # the gains (41) are against passive
    out = Path(args.out)
    print(f"{len(roads) * len(ctrls)} co-simulations ({', '.join(roads)} x {len(ctrls)} controllers), "
          f"{args.jobs or 'all'} worker(s)", flush=True)
    t0 = time.perf_counter()
    try:
        results = run_all(roads, ctrls, args.jobs, progress=lambda m: print(m, flush=True))
    except CoSimulationError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 1
    files = write_report(results, out, time.perf_counter() - t0)
    from .paper_report import findings, kpi_frame

    for f in findings(kpi_frame(results)):
        print(f"  [{'agrees' if f.agrees else 'differs'}] {f.topic}: {f.paper} -- ours: {f.ours}")
    print(f"wrote {files['report']} with {sum(1 for k in files if k not in ('report', 'kpis', 'bump_signals'))} "
          f"figures, {files['kpis']} ({time.perf_counter() - t0:.0f} s)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="suspension", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    def road_args(p: argparse.ArgumentParser, default: str = "bump") -> None:
        p.add_argument("--road", default=default,
                       help=f"named road(s), comma-separated (see 'suspension roads'), default {default}")
        p.add_argument("--csv", help="measured profile: CSV with distance,elevation (m) or time,x_g (s, m)")
        p.add_argument("--speed", type=float, help="speed in km/h for a distance,elevation CSV")
        p.add_argument("--scale", type=float, default=1.0, help="road amplitude factor, default 1")
        p.add_argument("--param", action="append", metavar="NAME=VALUE",
                       help="plant parameter override (Table I names, e.g. m_c=100), repeatable")

    p = sub.add_parser("report", help="Section V: every controller on the roads through the full co-simulation, "
                                      "a Markdown report with figures (bump: about 1 min; --roads all: several)")
    p.add_argument("--roads", default="bump", help="comma-separated: bump, P1, P2, P1+25%%, or all (default bump)")
    p.add_argument("--controllers", default="all",
                   help="comma-separated: passive, act-skyhook, sa-skyhook, sa-adaptive, lqr, adaptive/paper, "
                        "adaptive/redesigned, or all (default)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes, default: one per core")
    p.add_argument("--out", default="results/report", help="output folder, default results/report")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("compare", help="run several controllers on roads: KPI tables, CSV and plots")
    road_args(p)
    p.add_argument("--controllers", default=DEFAULT_CONTROLLERS,
                   help="comma-separated: passive, skyhook, sa-skyhook, sa-adaptive, adaptive-lqr, lqr, "
                        f"or a gain k_comf, k_safe, k_susp, k_lqr as fixed LQR (default {DEFAULT_CONTROLLERS})")
    p.add_argument("--estimator", default="ideal", choices=("ideal", "two-filter", "single", "both"),
                   help="what the controllers see: true states (ideal, default), an estimator with sensor "
                        "noise, or both side by side")
    p.add_argument("--friction-compensation", action="store_true",
                   help="controllers add the estimated friction forces to their demand")
    p.add_argument("--gain-set", default="paper", choices=("paper", "redesigned"),
                   help="gains of adaptive-lqr, lqr and the named gains k_comf, …, k_lqr (default paper)")
    p.add_argument("--out", default="results", help="output folder, default ./results")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("simulate", help="one run with the reference simulator: signals CSV + JSON sidecar")
    road_args(p)
    p.add_argument("--controller", default="passive", help="a law (adaptive-lqr, skyhook, …) or k_comf, k_safe, k_susp")
    p.add_argument("--gains", help="state-feedback gains k1,k2,k3,k4 instead of --controller")
    p.add_argument("--n-sub", type=int, default=None, help="RK4 sub-steps per 1 ms step")
    p.add_argument("--coupling", default="continuous", choices=("continuous", "held"))
    p.add_argument("--out", default="results/run.csv", help="signals CSV, default results/run.csv")
    p.set_defaults(func=cmd_simulate)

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

    p = sub.add_parser("export", help="write an OSP system structure and the FMUs for another master")
    p.add_argument("scenario", help="scenario name or file (its time functions cannot be exported)")
    p.add_argument("--dest", default="results/osp", help="output folder, default results/osp")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("coupling-study", help="co-simulation vs monolithic rig at several steps")
    p.add_argument("--scenario", default="actuator-open-loop")
    p.add_argument("--steps", default="1,0.5,0.1", help="communication steps in ms, default 1,0.5,0.1")
    p.set_defaults(func=cmd_coupling)

    p = sub.add_parser("tune-estimator", help="tune the Kalman filters' covariances by differential evolution "
                                              "(about 4 min)")
    p.add_argument("--maxiter", type=int, default=60)
    p.add_argument("--popsize", type=int, default=15)
    p.add_argument("--out", help="output JSON (default: the estimator's defaults, controller_fmu/data/)")
    p.set_defaults(func=cmd_tune_estimator)

    p = sub.add_parser("design", help="NSGA-II Pareto front of the LQR weights, then k_comf, k_safe, k_susp, "
                                      "the classical LQR and the CQLF (full run about 10 min)")
    p.add_argument("--road", default="P1")
    p.add_argument("--pop", type=int, default=200, help="individuals, default 200")
    p.add_argument("--generations", type=int, default=35, help="generations, default 35")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--resolution", type=float, default=0.05, help="grid of log10 η in decades, default 0.05")
    p.add_argument("--from-search", help="choose the gains from a saved search.json instead of searching")
    p.add_argument("--check-road", default="P1+25%",
                   help="also simulate the front's gains on this road (default P1+25%%; '' to skip)")
    p.add_argument("--out", default="results/design", help="output folder, default results/design")
    p.add_argument("--write", action="store_true", help="ship the result as the 'redesigned' gain set")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("stability", help="circle criterion and common quadratic Lyapunov function of a gain set")
    p.add_argument("--gain-set", default="paper", choices=("paper", "redesigned"))
    p.add_argument("--solver", default="CLARABEL", help="SDP solver for cvxpy, default CLARABEL")
    p.add_argument("--out", default="results", help="output folder for the Nyquist plot")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("interpolation", help="interpolated gains (17) on a grid of q_fdyn, q_susp: KPIs, bounds, "
                                             "conflict diagrams (Fig. 11)")
    p.add_argument("--gain-set", default="redesigned", choices=("paper", "redesigned"))
    p.add_argument("--road", default="P1")
    p.add_argument("--levels", type=int, default=11, help="grid levels per scheduling parameter, default 11")
    p.add_argument("--out", default="results", help="output folder")
    p.set_defaults(func=cmd_interpolation)

    p = sub.add_parser("roads", help="list the named roads")
    p.set_defaults(func=cmd_roads)

    p = sub.add_parser("calibrate", help="recompute G_d(n0) of the P1/P2 surrogates on the passive rig")
    p.add_argument("--write", action="store_true", help="store the values in the road data")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("convergence", help="RK4 sub-step study against solve_ivp (slow: about 1 min a run)")
    p.add_argument("--road", default="P1")
    p.add_argument("--substeps", default="1,2,4,8")
    p.add_argument("--controllers", default="passive,k_safe")
    p.set_defaults(func=cmd_convergence)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "n_sub", 0) is None:
        from .reference import DEFAULT_SUBSTEPS

        args.n_sub = DEFAULT_SUBSTEPS
    try:
        return args.func(args)
    except InputError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("suspension: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
