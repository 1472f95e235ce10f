"""The folder the plugin writes its own files into: one per pytest process (per xdist worker).

Only the standard library is imported here: the plugin creates a :class:`Workspace` in
every pytest run, including runs that never use it, and the folder itself is created on
first use.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any


def worker_id(config: Any) -> str:
    """The pytest-xdist worker of ``config`` (``"gw0"``, ...), or ``"main"`` without xdist."""
    workerinput = getattr(config, "workerinput", None)
    if isinstance(workerinput, dict):
        return str(workerinput.get("workerid", "main"))
    return "main"


class Workspace:
    """A temporary folder private to one pytest process, removed when the session ends.

    It holds the FMUs built from slave scripts (``"build"`` fields) and the stripped copies
    of scenario files handed to :func:`~orchestrator.cosim.scenarios.load_scenario`. Its
    name carries the xdist worker id, and every worker has its own, so that workers never
    write into the same folder.

    Parameters
    ----------
    worker : str
        The xdist worker id (:func:`worker_id`), ``"main"`` without xdist.
    """

    def __init__(self, worker: str = "main") -> None:
        self.worker = worker
        self._root: Path | None = None
        #: FMUs built in this session: (script, digest of its sources) -> FMU file.
        self.builds: dict[tuple[str, str], Path] = {}

    @property
    def root(self) -> Path:
        """The folder, created on first use."""
        if self._root is None:
            self._root = Path(tempfile.mkdtemp(prefix=f"suspension-checks-{self.worker}-"))
        return self._root

    def folder(self, name: str) -> Path:
        """A sub-folder ``name`` of :attr:`root`, created if needed."""
        path = self.root / name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def cleanup(self) -> None:
        """Remove the folder and everything in it (the end of the session)."""
        if self._root is not None:
            shutil.rmtree(self._root, ignore_errors=True)
            self._root = None
            self.builds.clear()
