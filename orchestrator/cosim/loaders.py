"""Loading a system from its file: :func:`load_system` picks the loader by the file's suffix.

One loader per format, each building the data model of :mod:`.system`: JSON systems
(:mod:`.system_json`) and SSP packages or bare SSDs made by any tool (:mod:`.exchange.ssp.reader`).
"""

from __future__ import annotations

from pathlib import Path

from .exchange.ssp.reader import load_ssp
from .system import System
from .system_json import load_json_system

#: The loader of each file suffix (lower case); any other suffix is read as JSON.
LOADERS = {".ssp": load_ssp, ".ssd": load_ssp}


def load_system(path: str | Path) -> System:
    """A system from its JSON file, or from an SSP file (``.ssp``, ``.ssd``) made by any tool."""
    path = Path(path)
    return LOADERS.get(path.suffix.lower(), load_json_system)(path)
