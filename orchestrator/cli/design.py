"""Commands of the design toolchain: design, stability, interpolation, tune-estimator."""

from __future__ import annotations

import argparse
from pathlib import Path

from plant_fmu.errors import InputError


def _write_json(path: Path, data: dict, indent: int | None = 1) -> Path:
    from orchestrator.results import write_json

    return write_json(path, data, indent)


def cmd_design(args: argparse.Namespace) -> int:
    from orchestrator.cli.extras import require_extra
    from orchestrator.results import writing

    # NSGA-II (pymoo; not for --from-search) and the CQLF (cvxpy with Clarabel)
    require_extra("design", "suspension design", ("cvxpy", "clarabel") if args.from_search else None)

    with writing(Path(args.out), "design.json", [args.from_search] if args.from_search else []) as out:
        return _design(args, out)


def _design(args: argparse.Namespace, out: Path) -> int:
    import pandas as pd

    from controller_fmu.gains import REDESIGN_FILE
    from orchestrator.datafiles import read_json
    from orchestrator.design.pareto import (
        ParetoSettings,
        design_gain_set,
        front_on_road,
        pareto_search,
        progress_line,
        shipped_gains,
    )
    from orchestrator.design.plots import plot_circle, plot_pareto
    from orchestrator.report.section5 import DESIGN_FILE
    from orchestrator.results import write_csv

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
        chk = design["check_road"] = front_on_road(design["front"], args.check_road,
                                                   gains={n: g["k"] for n, g in design["gains"].items()})
        p, b = chk["passive"], chk["best_within_bound"]
        verdict = ("no gain of the front keeps the bound" if b is None else
                   f"the most comfortable gain of the front within the bound: {b['xdd_c_comf_rms']:.4f} m/s² "
                   f"at {b['F_dyn_rms']:.1f} N ({100 * (1 - b['xdd_c_comf_rms'] / p['xdd_c_comf_rms']):+.1f} % "
                   "comfort against passive)")
        print(f"on {args.check_road}: passive {p['xdd_c_comf_rms']:.4f} m/s², F_dyn {p['F_dyn_rms']:.1f} N; {verdict}")
    arch = pd.DataFrame(search["archive"])
    arch[["log10_q_xdd_c", "log10_q_F_dyn", "log10_q_x_cw"]] = pd.DataFrame(arch.pop("log10_eta").tolist())
    arch[["k1", "k2", "k3", "k4"]] = pd.DataFrame(arch.pop("k").tolist())
    write_csv(out / "archive.csv", arch, "%.8g")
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
    from orchestrator.cli.extras import require_extra
    from orchestrator.results import writing

    require_extra("design", "suspension stability", ("cvxpy", "clarabel") if args.solver.upper() == "CLARABEL"
                  else ("cvxpy",))

    with writing(Path(args.out), f"circle_{args.gain_set}.png"):
        return _stability(args)


def _stability(args: argparse.Namespace) -> int:
    import numpy as np

    from controller_fmu.gains import gain_set
    from orchestrator.design.plots import plot_circle
    from orchestrator.design.stability import check_lyapunov, circle_criterion, find_cqlf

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
        from orchestrator.design.stability import PAPER_P

        chk = check_lyapunov(PAPER_P, trio)
        print(f"the paper's P (39): largest eigenvalue of P A + Aᵀ P over the vertices "
              f"{max(chk.worst.values()):.4f} (needs <= -1; rounded to 1e-4 in the paper)")
    path = plot_circle(gains, Path(args.out) / f"circle_{args.gain_set}.png",
                       title=f"Circle criterion (23), gain set {args.gain_set}")
    print(f"wrote {path}")
    return 0 if res.feasible else 1


def cmd_interpolation(args: argparse.Namespace) -> int:
    from orchestrator.results import writing

    with writing(Path(args.out), f"interpolation_{args.gain_set}.csv") as out:
        return _interpolation(args, out)


def _interpolation(args: argparse.Namespace, out: Path) -> int:
    from controller_fmu.gains import gain_set
    from orchestrator.datafiles import read_json
    from orchestrator.design.interpolation import interpolation_study
    from orchestrator.design.plots import plot_interpolation
    from orchestrator.report.section5 import DESIGN_FILE
    from orchestrator.results import write_csv
    from plant_fmu.parameters import QuarterCarParameters

    gains = gain_set(args.gain_set)
    design = read_json(DESIGN_FILE) if DESIGN_FILE.exists() else None
    study = interpolation_study(gains, road=args.road, levels=args.levels)
    csv = out / f"interpolation_{args.gain_set}.csv"
    write_csv(csv, study, "%.8g")
    plant = QuarterCarParameters()
    png = plot_interpolation(study, design, out / f"interpolation_{args.gain_set}.png",
                             plant.F_stat,
                             title=f"Interpolated gains (17), set {args.gain_set}, road {args.road}")
    from orchestrator.design.interpolation import interpolation_bounds

    print(f"{len(study)} interpolated gains (17) on {args.road}, as fixed state feedback:")
    passive = design["passive"] if design else None
    for name, (rel, limit) in interpolation_bounds(plant.F_stat).items():
        n_ok = int(study[f"ok_{name}"].sum())
        col = study[name]
        extra = ""
        if name == "F_dyn_min" and "passive_lift_off_share" in study:  # a Gaussian road: SPEC's reading
            lift = study["lift_off_share"]
            print(f"  {'lift-off':<13} <= passive's {100 * study['passive_lift_off_share'].iloc[0]:.3g} % of the time: "
                  f"{n_ok}/{len(study)} keep it (range {100 * lift.min():.3g} … {100 * lift.max():.3g} %)")
            continue
        if passive is not None:
            keeps = passive[name] <= limit if rel == "<=" else passive[name] > limit
            extra = f"; passive {passive[name]:.4g} ({'keeps' if keeps else 'violates'} it)"
        print(f"  {name:<13} {rel} {limit:<8.4g}: {n_ok}/{len(study)} keep it "
              f"(range {col.min():.4g} … {col.max():.4g}{extra})")
    bad = study[~study["within_bounds"]]
    print(f"wrote {csv}, {png}")
    return 0 if bad.empty else 1


def cmd_tune_estimator(args: argparse.Namespace) -> int:
    from orchestrator.design.estimator_tuning import TUNING_FILE
    from orchestrator.design.estimator_tuning import main as tune_main

    tune_main(maxiter=args.maxiter, popsize=args.popsize, path=Path(args.out) if args.out else TUNING_FILE)
    print("rebuild the FMUs ('suspension build-fmus') so that the estimator FMU carries the new defaults")
    return 0


def add_commands(sub) -> None:
    from orchestrator.cli.timings import TIMINGS

    p = sub.add_parser("design", help="NSGA-II Pareto front of the LQR weights, then k_comf, k_safe, k_susp, "
                                      f"the classical LQR and the CQLF (full run {TIMINGS['design']}; needs "
                                      "'adaptive-suspension[design]')")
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

    p = sub.add_parser("stability", help="circle criterion and common quadratic Lyapunov function of a gain set "
                                         "(needs 'adaptive-suspension[design]')")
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

    p = sub.add_parser("tune-estimator", help="tune the Kalman filters' covariances by differential evolution "
                                              f"({TIMINGS['tune-estimator']})")
    p.add_argument("--maxiter", type=int, default=60)
    p.add_argument("--popsize", type=int, default=15)
    p.add_argument("--out", help="output JSON (default: the estimator's defaults, controller_fmu/data/)")
    p.set_defaults(func=cmd_tune_estimator)
