"""Command line: ``suspension <command>``; ``suspension -h`` lists the commands.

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

from . import cosim, design, reference, report, sweep


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="suspension", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for group in (report, reference, cosim, design, sweep):
        group.add_commands(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    from orchestrator.cosim.workarounds import STOP_SIGNALS, Terminated, terminate_as_interrupt

    args = build_parser().parse_args(argv)
    terminate_as_interrupt()  # SIGTERM, SIGHUP clean up like Ctrl-C: partial result kept, temporaries and lock removed
    if getattr(args, "n_sub", 0) is None:
        from orchestrator.reference.simulator import DEFAULT_SUBSTEPS

        args.n_sub = DEFAULT_SUBSTEPS
    try:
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
    from orchestrator.cosim.workarounds import exit_process

    exit_process(main())


if __name__ == "__main__":
    console()
