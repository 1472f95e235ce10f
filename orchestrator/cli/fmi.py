"""The ``--fmi`` option of the commands that run systems: which FMI build of the bundle's FMUs they load."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator

from orchestrator.cosim.fmu_lookup import FMI_ENV


class _FmiVersion(argparse.Action):
    """``--fmi 3``: the bundle's FMUs from ``fmus/fmi3/`` (``SUSPENSION_FMI=3`` for this process and the
    processes it starts: sweep workers, pytest checks)."""

    def __call__(self, parser, namespace, values, option_string=None):
        os.environ[FMI_ENV] = str(values)
        setattr(namespace, self.dest, int(values))


def add_fmi_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--fmi {2,3}`` to ``parser``."""
    parser.add_argument("--fmi", choices=("2", "3"), action=_FmiVersion, default=None,
                        help="FMI version of the bundle's FMUs to load: 2 (fmus/, the default) or 3 (fmus/fmi3/; "
                             "also SUSPENSION_FMI=3)")


@contextlib.contextmanager
def fmi_picked(version: int) -> Iterator[None]:
    """Systems loaded inside resolve the bundle's FMUs of FMI ``version`` (``SUSPENSION_FMI``), as before after."""
    saved = os.environ.get(FMI_ENV)
    os.environ[FMI_ENV] = str(version)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(FMI_ENV, None)
        else:
            os.environ[FMI_ENV] = saved
