"""Where the packages' data files are: ``data/`` of the package, found through the package.

A module's own ``__file__`` is no guide inside an FMU: a compiled module lies in
``_native/<platform>/``, away from the package's ``data/`` folder.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def data_path(package: str, name: str) -> Path:
    """``data/<name>`` of the (imported) package ``package``, e.g. ``data_path(__package__, "roads.json")``."""
    return Path(str(files(package) / "data" / name))
