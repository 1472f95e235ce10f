"""Command line: ``suspension <command>``; ``suspension -h`` lists the commands, ``--version`` says
which package and which FMUs run.

Thin: parses arguments, calls the library, prints. Errors in user input end with a
one-line message naming the file or field and exit status 2, never a traceback.
One module per command group: :mod:`.reference`, :mod:`.cosim`, :mod:`.design`, :mod:`.report`,
:mod:`.sweep`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from plant_fmu.errors import InputError

from . import cosim, design, example, reference, report, sweep

#: What ``suspension -h`` says first (plain text: the module's docstring is for Python readers).
DESCRIPTION = ("The adaptive quarter-car suspension bundle: the five FMUs co-simulated, the reference simulator, "
               "the design tools, the Section V report. 'suspension COMMAND -h' tells more of a command.")


def version_text() -> str:
    """What ``suspension --version`` prints: the package's version and where it runs from, the FMUs'
    version(s) and where they are found."""
    from importlib import metadata

    import orchestrator

    try:
        version = metadata.version("adaptive-suspension")
    except metadata.PackageNotFoundError:
        from plant_fmu import __version__ as version
    lines = [f"adaptive-suspension {version} ({os.path.dirname(orchestrator.__file__)}, Python "
             f"{sys.version.split()[0]})"]
    from orchestrator.fmubuild.inventory import bundled_fmus

    entries = bundled_fmus()
    found = [e for e in entries if e.path is not None]
    versions = sorted({e.version for e in found})
    folders = sorted({f"{e.path.parent}{f' ({e.origin})' if e.origin else ''}" for e in found})
    if found:
        lines.append(f"FMUs {', '.join(versions)} ({len(found)} of {len(entries)}) in {', '.join(folders)}")
    missing = [e.model for e in entries if e.path is None]
    if missing:
        lines.append(f"not found: {', '.join(missing)} (suspension fmus says where it looked)")
    return "\n".join(lines)


class _Version(argparse.Action):
    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="suspension", description=DESCRIPTION)
    ap.add_argument("--version", action=_Version,
                    help="print the package's version, the FMUs' version and where they are found, and exit")
    sub = ap.add_subparsers(dest="command", required=True)
    for group in (report, reference, cosim, design, sweep, example):
        group.add_commands(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    from orchestrator.cosim.workarounds import STOP_SIGNALS, Terminated, terminate_as_interrupt

    args = build_parser().parse_args(argv)
    terminate_as_interrupt()  # SIGTERM, SIGHUP clean up like Ctrl-C: partial result kept, temporaries and lock removed
    try:  # from here on a signal is answered as one (nothing outside this block may take it)
        if getattr(args, "n_sub", 0) is None:
            from orchestrator.reference.simulator import DEFAULT_SUBSTEPS

            args.n_sub = DEFAULT_SUBSTEPS
        return args.func(args)
    except InputError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"suspension: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated):
            _say(f"suspension: terminated ({STOP_SIGNALS.get(exc.signum, exc.signum)})")
            return 128 + exc.signum
        _say("suspension: interrupted")
        return 130
    except MemoryError:
        print("suspension: error: out of memory (a road, a stop time or a sweep too large for this machine)",
              file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - a user sees one line; SUSPENSION_DEBUG=1 shows the traceback
        if os.environ.get("SUSPENSION_DEBUG"):
            raise
        print(f"suspension: internal error: {type(exc).__name__}: {exc} (SUSPENSION_DEBUG=1 shows where)",
              file=sys.stderr)
        return 70


def _say(message: str) -> None:
    """A last line on stderr, if there is still somewhere to write it (after SIGHUP the terminal may be gone)."""
    try:
        print(message, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def console() -> None:
    """The ``suspension`` command: :func:`main`, then an exit that pythonfmu cannot spoil."""
    import signal

    from orchestrator.cosim.workarounds import _raise_terminated, exit_process

    code = main()
    for sig in (signal.SIGTERM, signal.SIGHUP):  # the command is done: a signal now ends the process as it would
        if signal.getsignal(sig) is _raise_terminated:  # (its results are whole; nothing is left to clean up)
            signal.signal(sig, signal.SIG_DFL)
    exit_process(code)


if __name__ == "__main__":
    console()
