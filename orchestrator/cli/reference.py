"""Commands on the reference simulator: compare, simulate, roads, calibrate, convergence."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from plant_fmu.errors import InputError

if TYPE_CHECKING:
    import numpy as np

    from plant_fmu.parameters import QuarterCarParameters

DEFAULT_CONTROLLERS = "passive,skyhook,sa-skyhook,sa-adaptive,k_comf,k_safe,k_susp,adaptive-lqr"


def _controllers(spec: str, plant: QuarterCarParameters | None = None, friction_compensation: bool = False,
                 estimator: str = "ideal", gains: str = "paper") -> dict[str, object]:
    """Controllers by name: a law of controller_fmu or a gain of the set ``gains`` (fixed LQR).

    ``estimator``: ``ideal`` (true states), ``two-filter`` or ``single`` (sensor noise on, the
    estimator in the loop; runs named ``law/est``), or ``both`` (each law twice).
    """
    from controller_fmu.controller import LAWS, ControllerParameters
    from controller_fmu.estimator import EstimatorParameters
    from controller_fmu.gains import GAIN_NAMES, gain_set
    from orchestrator.reference.controllers import EstimatedController, IdealEstimatorController, SensorNoise
    from orchestrator.reference.simulator import Passive
    from plant_fmu.parameters import QuarterCarParameters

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
    from plant_fmu.roads import csv_road, load_road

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
    from plant_fmu.parameters import PLANT_PARAMETERS, QuarterCarParameters

    names = [n for n in QuarterCarParameters.field_names() if n != "damper"]
    declared = {v.name: v for v in PLANT_PARAMETERS}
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
    plant = QuarterCarParameters(**changes)  # its own checks first (a sign, a number), then the plausibility
    for name, value in changes.items():  # the plant FMU checks, from its declarations
        problem = declared[name].range_problem(value) if name in declared else None
        if problem:
            raise InputError(f"--param {name}={value!r}: {problem}")
    return plant


def _parse_gains(text: str) -> np.ndarray:
    import numpy as np

    try:
        k = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InputError(f"--gains: {text!r} is not a comma-separated list of 4 numbers") from None
    if k.size != 4 or not np.all(np.isfinite(k)):
        raise InputError(f"--gains: need 4 finite gains (x_cw, ẋ_c, x_w-x_g, ẋ_w), got {text!r}")
    return k


def cmd_compare(args: argparse.Namespace) -> int:
    from orchestrator.results import writing

    plant = _plant(args.param)
    ctrls = _controllers(args.controllers, plant, args.friction_compensation, args.estimator, args.gain_set)
    if "passive" not in ctrls:
        ctrls = {"passive": _controllers("passive")["passive"], **ctrls}
    with writing(Path(args.out), "comparison.csv", [args.csv] if args.csv else []) as out:
        return _compare(args, plant, ctrls, out)


def _compare(args: argparse.Namespace, plant: QuarterCarParameters, ctrls: dict, out: Path) -> int:
    import pandas as pd

    from orchestrator.analysis.kpis import gaussian_road, kpi_table, lift_off_share
    from orchestrator.reference.simulator import simulate
    from orchestrator.report.figures import format_comparison, plot_gains, plot_time_series
    from orchestrator.results import write_csv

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
        gaussian = gaussian_road(road.name)
        if gaussian:
            for name, res_data in runs.items():
                kpis[name]["lift_off_share"] = float(lift_off_share(res_data["F_dyn"].to_numpy(), plant.F_stat))
        table = kpi_table(kpis, "passive", plant.F_stat, lift_off=gaussian)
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
                                            plant.F_stat, lift_off=gaussian))
            written.append(plot_gains(table, out / f"{stem}_gains.png",
                                      f"Gains (41) against passive, road {road.name}", plant.F_stat, gaussian))
    combined = pd.concat(tables, ignore_index=True)
    write_csv(out / "comparison.csv", combined, "%.10g")
    written.insert(0, out / "comparison.csv")
    print(f"\nwrote {', '.join(str(p) for p in written)} ({time.perf_counter() - t0:.1f} s)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from orchestrator.cli.cosim import format_kpis
    from orchestrator.reference.simulator import SIGNALS, StateFeedback, simulate
    from orchestrator.results import (
        check_every,
        check_output,
        check_space,
        claim,
        partial_path,
        result_format,
        select_columns,
        write_result,
    )

    out = Path(args.out)
    check_output(out, [args.csv] if getattr(args, "csv", None) else [])
    every = check_every(args.every)
    if args.n_sub < 1:
        raise InputError(f"--n-sub {args.n_sub}: needs at least 1 sub-step")
    road = _road(args)
    plant = _plant(args.param)
    if args.gains:
        ctrl, cname = StateFeedback(_parse_gains(args.gains)), f"gains {args.gains}"
    else:
        ctrl, cname = next(iter(_controllers(args.controller, plant).values())), args.controller
    recorded = select_columns(list(SIGNALS), args.record)  # before the run: a pattern matching nothing
    check_space(out, road.n_steps // every + 1, len(recorded), result_format(out))  # before computing it
    with claim(out):
        res = simulate(road, ctrl, plant, n_sub=args.n_sub, coupling=args.coupling)
        kp = res.kpis()
        meta = {"road": road.name, "road_meta": road.meta, "controller": cname, **res.meta,
                "parameter_overrides": args.param or [], "n_sub": args.n_sub, "coupling": args.coupling,
                "scale": args.scale, "command": ["suspension", *sys.argv[1:]],
                "wall_time_s": res.wall_time, "realtime_factor": res.realtime_factor, "kpis": kp}
        values = res.data.drop(columns="time").to_numpy()
        finite = np.isfinite(values).all(axis=1)
        if not finite.all() or not all(np.isfinite(v) for v in kp.values()):
            first = int(np.argmin(finite)) if not finite.all() else len(finite)
            part = partial_path(out)
            t_bad = float(res.data["time"].iloc[first]) if first < len(finite) else float(res.data["time"].iloc[-1])
            write_result(res.data.iloc[:first], part,
                         {**meta, "error": f"diverged at t = {t_bad:g} s", "partial": True}, args.record, every)
            print(f"suspension: the simulation diverged at t = {t_bad:.6g} s (states no longer finite); kept the "
                  f"{first} finite ticks in {part}", file=sys.stderr)
            return 1
        csv_path, side = write_result(res.data, out, meta, args.record, every)
    print(format_kpis(kp))
    print(f"wrote {csv_path} and {side} ({res.realtime_factor:.0f}x real time)")
    return 0


def cmd_roads(args: argparse.Namespace) -> int:
    from plant_fmu.roads import road_names, road_spec

    for name in road_names():
        spec = road_spec(name)
        extra = f"  G_d(n0) = {spec['gd_n0']:.4g} m³" if "gd_n0" in spec else ""
        print(f"{name:<8} {spec.get('description', '')}{extra}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from orchestrator.analysis.calibration import calibrate_all, write_calibrations

    results = calibrate_all()
    for c in results:
        print(f"{c.road:<4} {c.kpi} = {c.achieved:.6g} (target {c.target:g}) at G_d(n0) = {c.gd_n0:.6e} m³ "
              f"(stored {c.gd_n0_stored:.6e}, {100 * c.stored_error:.3g} % off)")
    if args.write:
        print(f"stored in {write_calibrations(results)}")
    return 0


def cmd_convergence(args: argparse.Namespace) -> int:
    from orchestrator.analysis.convergence import format_study, substep_study

    try:
        counts = [int(v) for v in args.substeps.split(",")]
    except ValueError:
        raise InputError(f"--substeps: {args.substeps!r} is not a comma-separated list of integers") from None
    study = substep_study(args.road, counts, controllers=args.controllers.split(","))
    print(format_study(study))
    return 0


def add_commands(sub) -> None:
    def road_args(p: argparse.ArgumentParser, default: str = "bump") -> None:
        p.add_argument("--road", default=default,
                       help=f"named road(s), comma-separated (see 'suspension roads'), default {default}")
        p.add_argument("--csv", help="measured profile: CSV with distance,elevation (m) or time,x_g (s, m)")
        p.add_argument("--speed", type=float, help="speed in km/h for a distance,elevation CSV")
        p.add_argument("--scale", type=float, default=1.0, help="road amplitude factor, default 1")
        p.add_argument("--param", action="append", metavar="NAME=VALUE",
                       help="plant parameter override (Table I names, e.g. m_c=100), repeatable")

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
    p.add_argument("--out", default="results/run.csv",
                   help="signals file, default results/run.csv; a .parquet name writes Parquet")
    from orchestrator.cli.cosim import add_record_options

    add_record_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("roads", help="list the named roads")
    p.set_defaults(func=cmd_roads)

    p = sub.add_parser("calibrate", help="recompute G_d(n0) of the P1/P2 surrogates on the passive rig")
    p.add_argument("--write", action="store_true", help="store the values in the road data")
    p.set_defaults(func=cmd_calibrate)

    from orchestrator.cli.timings import TIMINGS

    p = sub.add_parser("convergence", help=f"RK4 sub-step study against solve_ivp (slow: {TIMINGS['convergence']} "
                                           "a run)")
    p.add_argument("--road", default="P1")
    p.add_argument("--substeps", default="1,2,4,8")
    p.add_argument("--controllers", default="passive,k_safe")
    p.set_defaults(func=cmd_convergence)
