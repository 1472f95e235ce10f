"""Commands on parameter sweeps: sweep (Dask, one Parquet row per run, resumable) and study (a study's
sweeps and reports in one go)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

from plant_fmu.errors import InputError

from .fmi import add_fmi_option


def cmd_sweep(args: argparse.Namespace) -> int:
    """``suspension sweep SPEC.json --out DIR``: run every point not yet done, then (``--report``) the study report."""
    from orchestrator.cli.extras import require_extra

    require_extra("sweep", "suspension sweep")  # before anything is printed or written
    from orchestrator.sweep.registry import study_names
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import load_spec

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: needs at least 1")
    if args.stop_after is not None and args.stop_after < 1:
        raise InputError(f"--stop-after {args.stop_after}: needs at least 1")
    from orchestrator.cli.cosim import own_controllers

    own = own_controllers(args, repeatable=False)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; give a folder")
    from orchestrator.results import check_output

    check_output(out / "results.parquet", [args.spec])  # before any work (the run takes its lock)
    spec = spec_with_controller(Path(args.spec), own[0], out) if own else load_spec(args.spec)
    if args.report and spec.study is None:
        raise InputError(f"{args.spec}: --report needs the spec's field 'study' ({', '.join(study_names())})")
    n = len(spec.points())
    where = f"scheduler {args.scheduler}" if args.scheduler else f"{args.workers or 2} local worker(s)"
    print(f"{spec.source}: {n} point(s), engine {spec.engine}, scenario {spec.scenario}, {spec.stop_time:g} s each; "
          f"{where}; into {out}", flush=True)
    try:
        res = run_sweep(spec, out, workers=args.workers or 2, scheduler=args.scheduler,
                        upload=True if args.upload else None, retry_failed=args.retry_failed,
                        stop_after=args.stop_after, progress=not args.quiet,
                        command=["suspension", "sweep", *sys.argv[2:]] if sys.argv[1:2] == ["sweep"] else None)
    except KeyboardInterrupt as exc:
        from orchestrator.cosim.workarounds import STOP_SIGNALS, stop_signal

        signum = stop_signal(exc)
        what = "interrupted" if signum == 2 else f"terminated ({STOP_SIGNALS.get(signum, signum)})"
        try:
            print(f"suspension: sweep {what}; the finished points are kept in {out}/parts and "
                  f"{out}/results.parquet: run the same command again to resume", file=sys.stderr)
        except (OSError, ValueError):  # after SIGHUP the terminal may be gone
            pass
        return 128 + signum
    import pandas as pd

    failed = res.results["error"].notna() if "error" in res.results else pd.Series(False, index=res.results.index)
    n_failed = int(failed.sum())
    print(f"{res.ran} run(s) now, {res.done_before} done before; {len(res.results)}/{res.points} points done, "
          f"{n_failed} failed, {res.left} left; {res.wall_time_s:.1f} s")
    print(f"wrote {out / 'results.parquet'} and {out / 'sweep.json'}")
    if res.stopped:
        print("stopped early (--stop-after); run the same command again to resume")
        return 1 if n_failed else 0
    if args.report:
        from orchestrator.studies import write_study_report

        files = write_study_report(spec, res.results, out)
        print(f"wrote {files['report']}")
    if n_failed:
        print(failure_summary(res.results[failed], res.points, out), file=sys.stderr)
        return 1
    return 0


def spec_with_controller(path: Path, own, out: Path):
    """The spec of ``path`` with its scenario's controller replaced by ``own`` (an OwnController).

    The scenario as run is written into ``out`` (``scenario+<name>-<digest>.json``: the
    scenario's fields, its system made absolute, and a ``controller`` field with the FMU and
    the map), so that every worker, a resumed sweep and the sidecar see the same thing; the
    digest of the FMU's bytes and the map keeps the points of two controllers apart."""
    from orchestrator.cosim.master import read_json
    from orchestrator.cosim.scenarios import SCENARIO_DIR, SYSTEM_DIR
    from orchestrator.results import write_text
    from orchestrator.sweep.spec import _scenario_ref, spec_from_dict

    data = read_json(path)
    ref = data.get("scenario") if isinstance(data, dict) else None
    if not isinstance(ref, str) or not ref:
        return spec_from_dict(data, str(path), base=path)  # it says what is wrong
    resolved = Path(_scenario_ref(ref, path))
    sc_path = resolved if resolved.suffix else SCENARIO_DIR / f"{ref}.json"
    if sc_path.suffix.lower() in (".ssp", ".ssd"):
        raise InputError(f"--controller: {path}: the scenario {ref} is an SSP file; give a scenario (JSON) whose "
                         "system has a controller")
    if not sc_path.is_file():
        return spec_from_dict(data, str(path), base=path)
    scenario = read_json(sc_path)
    if not isinstance(scenario, dict) or not isinstance(scenario.get("system"), str):
        return spec_from_dict(data, str(path), base=path)
    system = Path(scenario["system"])
    if not system.is_absolute():
        system = (sc_path.parent / system) if (sc_path.parent / system).is_file() else SYSTEM_DIR / system
    scenario["system"] = str(system.resolve())
    scenario["controller"] = {"fmu": str(own.fmu), "name": own.name,
                              **({"map": own.map_data} if own.map_data is not None else {})}
    scenario["description"] = (f"{scenario.get('description', sc_path.stem)}; the controller replaced by "
                               f"{own.fmu.name}" + (f" (map {own.map_file})" if own.map_file else ""))
    derived = out / f"{sc_path.stem}+{own.name}-{own.digest()}.json"
    out.mkdir(parents=True, exist_ok=True)
    write_text(derived, json.dumps(scenario, indent=1))
    return spec_from_dict({**data, "scenario": str(derived)}, str(path), base=path)


def failure_summary(failed: pd.DataFrame, points: int, out: Path, show: int = 5) -> str:
    """What a user reads when points failed: how many, the first few errors, where all of them are."""
    lines = [f"suspension: {len(failed)} of {points} point(s) failed; every error is in the 'error' column of "
             f"{out / 'results.parquet'} (counts in {out / 'sweep.json'}); 'suspension sweep ... --retry-failed' "
             "runs them again"]
    lines += [f"  failed {row.point_id}: {row.error}" for row in failed.head(show).itertuples()]
    if len(failed) > show:
        lines.append(f"  ... and {len(failed) - show} more")
    return "\n".join(lines)


def cmd_study(args: argparse.Namespace) -> int:
    """``suspension study NAME --out DIR``: every sweep of the study with its report, then ``DIR/README.md``."""
    from orchestrator.cli.extras import require_extra
    from orchestrator.results import writing

    require_extra("sweep", "suspension study")

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; give a folder")
    with writing(out, "README.md"):
        return _study(args, out)


def _study(args: argparse.Namespace, out: Path) -> int:
    from orchestrator import studies
    from orchestrator.results import write_text

    title, specs = studies.COMMANDS[args.name]
    parts = []
    failing = []
    for stem in specs:
        ns = argparse.Namespace(spec=str(studies.SPEC_DIR / f"{stem}.json"), out=str(out / stem.replace("_", "-")),
                                workers=args.workers, scheduler=args.scheduler, upload=args.upload,
                                retry_failed=args.retry_failed, report=True, quiet=args.quiet, stop_after=None)
        code = cmd_sweep(ns)
        if code not in (0, 1):  # interrupted: what ran is kept, the rest resumes with the same command
            return code
        parts.append((stem, Path(ns.out)))
        if code == 1:  # points failed: the sweep's report leaves them out and names them; go on with the others
            failing.append(Path(ns.out))
    lines = [f"# {title}", "", f"`suspension study {args.name}` ran {len(parts)} sweep(s); each folder holds its rows "
             "(`results.parquet`), its sidecar (`sweep.json`) and its report.", ""]
    for stem, folder in parts:
        report = next(iter(sorted(folder.glob("*.md"))), None)
        figures = sorted((folder / "figures").glob("*.png")) if (folder / "figures").is_dir() else []
        lines += [f"## {stem.replace('_', ' ')}", "",
                  f"[{report.name}]({folder.name}/{report.name})" if report else "(no report)", ""]
        lines += [f"![{f.stem}]({folder.name}/figures/{f.name})" for f in figures] + [""]
    if failing:
        lines += ["## Failed points", "", "Some points failed; each sweep's report names them and leaves them out: "
                  + ", ".join(f"`{f.name}/results.parquet`" for f in failing) + " (column `error`).", ""]
    index = write_text(out / "README.md", "\n".join(lines))
    print(f"wrote {index}")
    if failing:
        print(f"suspension: points failed in {len(failing)} of {len(parts)} sweep(s): "
              + ", ".join(str(f / "results.parquet") for f in failing) + " (column 'error')", file=sys.stderr)
        return 1
    return 0


class _Studies:
    """The names ``suspension study`` takes, read from :data:`orchestrator.studies.COMMANDS` when they are
    first needed (a ``study`` command parsed, its help): importing the studies registers every engine, which
    no other command's start should pay for."""

    def __contains__(self, name: object) -> bool:
        from orchestrator.studies import COMMANDS

        return name in COMMANDS

    def __iter__(self):
        from orchestrator.studies import COMMANDS

        return iter(sorted(COMMANDS))


class _StudyParser(argparse.ArgumentParser):
    """The ``study`` command's parser: its description (each study's title and specs) made when it is shown."""

    def format_help(self) -> str:
        from orchestrator.studies import COMMANDS

        self.description = ("; ".join(f"{name}: {title} ({', '.join(f'{s}.json' for s in specs)})"
                                      for name, (title, specs) in COMMANDS.items())
                            + ". Every sweep resumes like 'suspension sweep'; DIR/README.md links the reports.")
        return super().format_help()


def add_commands(sub) -> None:
    """Register ``sweep`` and ``study`` on the ``suspension`` subcommand parser ``sub``."""
    p = sub.add_parser("sweep", help="run a grid of scenario settings on Dask: one Parquet row per run, resumable",
                       description="Run every point of a sweep spec (a scenario or the reference engine, a grid of "
                                   "instance.parameter values) on Dask workers; rows go to DIR/parts/*.parquet as "
                                   "points finish and DIR/results.parquet at the end. Running the same command "
                                   "again skips the points DIR holds.")
    add_fmi_option(p)
    p.add_argument("spec", help="sweep spec (JSON), e.g. orchestrator/data/sweeps/operating_map.json")
    p.add_argument("--out", required=True, help="sweep folder (created; what it holds is kept and resumed)")
    _run_options(p)
    p.add_argument("--report", action="store_true",
                   help="then write the study's report (figures, report.md) into DIR; the spec names its 'study'")
    p.add_argument("--stop-after", type=int, default=None, help=argparse.SUPPRESS)  # test hook: resume
    from orchestrator.cli.cosim import add_controller_options

    add_controller_options(p, repeatable=False)
    p.set_defaults(func=cmd_sweep)

    q = sub.add_parser("study", help="run one of the studies (its sweeps and reports) into DIR")
    q.__class__ = _StudyParser  # its description when shown
    # argparse checks a metavar when the argument is added: one given there, so the choices are read when shown
    q.add_argument("name", choices=_Studies(), metavar="NAME").metavar = None
    q.add_argument("--out", required=True, help="study folder (one subfolder per sweep)")
    _run_options(q)
    q.set_defaults(func=cmd_study)


def _run_options(p: argparse.ArgumentParser) -> None:
    """Where and how a sweep runs: the options ``sweep`` and ``study`` share."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local worker processes (default 2)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (uploads the FMUs)")
    p.add_argument("--upload", action="store_true",
                   help="send the scenario, its system and the FMU files to the workers (default: only with "
                        "--scheduler; without it the workers read the bundle's fmus/)")
    p.add_argument("--retry-failed", action="store_true", help="run again the points whose row has an error")
    p.add_argument("--quiet", action="store_true", help="no progress display")
