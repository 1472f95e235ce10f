"""The FMUs sent to the sweep's workers: what a worker needs to run a scenario on its own.

With ``upload`` (automatic for a remote scheduler) the client sends the scenario, its system
and the FMU files (:func:`upload_payload`) to every worker, present and future, with a worker
plugin (:class:`FMUUpload`) that writes them into a temporary folder of the worker; the
points then load the scenario from there (:func:`uploaded_scenario`) and
``SUSPENSION_FMU_DIR`` points at it. A folder left by a worker that was killed is removed by
the next sweep on that machine (:func:`remove_stale_uploads`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from plant_fmu.errors import InputError

#: Uploaded folders on this worker: content digest → folder (filled by :class:`FMUUpload`).
UPLOADS: dict[str, Path] = {}


def upload_payload(scenario_ref: str) -> dict[str, bytes]:
    """The files a worker needs to run ``scenario_ref`` on its own: scenario, system, FMUs.

    The scenario's ``system`` and the system's ``fmu`` entries are rewritten to the plain
    file names, so that everything resolves inside the worker's folder.
    """
    from orchestrator.cosim.master import read_json
    from orchestrator.cosim.scenarios import load_scenario

    sc = load_scenario(scenario_ref)
    if Path(sc.source).suffix.lower() in (".ssp", ".ssd") or Path(sc.system.source).suffix.lower() in (".ssp",
                                                                                                        ".ssd"):
        raise InputError(f"--upload: {sc.source}: SSP scenarios are not uploaded; run the workers beside the files")
    scenario = read_json(Path(sc.source))
    system = read_json(Path(sc.controller[1].rig_source if sc.controller else sc.system.source))
    scenario["system"] = "system.json"
    if sc.controller is not None:  # a controller of your own: its FMU beside the others, its map inline
        own = sc.controller[0]
        scenario["controller"] = {"fmu": own.fmu.name, "name": own.name,
                                  **({"map": own.map_data} if own.map_data is not None else {})}
    files: dict[str, bytes] = {}
    for name, inst in sc.system.instances.items():
        fmu = Path(inst.fmu)
        if not fmu.is_file():
            from orchestrator.cosim.master import MissingFMUError, fmu_not_found

            raise MissingFMUError("--upload: " + fmu_not_found(fmu, sc.system.source, name))
        system["instances"][name]["fmu"] = fmu.name
        files[fmu.name] = fmu.read_bytes()
    files["scenario.json"] = json.dumps(scenario, indent=1).encode("utf-8")
    files["system.json"] = json.dumps(system, indent=1).encode("utf-8")
    return files


def payload_digest(files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return h.hexdigest()[:16]


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # distributed missing: run_sweep says so
    _WorkerPlugin = object  # type: ignore[assignment,misc]


#: Upload folders are ``<tmp>/suspension-sweep-<digest>-<random>``, with a file naming their worker.
UPLOAD_PREFIX = "suspension-sweep-"
UPLOAD_OWNER = ".owner.json"


def remove_stale_uploads(before: float | None = None, tmp: str | Path | None = None) -> list[Path]:
    """Remove the upload folders (in ``tmp``, default the temporary directory) whose worker is gone.

    A folder is stale when the worker process that wrote it (same host, its pid) no longer
    runs, e.g. a worker killed with SIGKILL, whose plugin never tore down. With ``before``
    (a time stamp, s since the epoch), only folders created before it are removed: the stale
    ones older than a sweep that starts at ``before``. Returns the folders removed.
    """
    import socket

    from orchestrator.locks import _alive

    removed = []
    for folder in Path(tmp or tempfile.gettempdir()).glob(f"{UPLOAD_PREFIX}*"):
        try:
            owner = json.loads((folder / UPLOAD_OWNER).read_text(encoding="utf-8"))
            host, pid, created = str(owner["host"]), int(owner["pid"]), float(owner["created"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # not one of ours, or being written: leave it
        if host != socket.gethostname() or _alive(pid) or (before is not None and created >= before):
            continue
        shutil.rmtree(folder, ignore_errors=True)
        removed.append(folder)
    return removed


class FMUUpload(_WorkerPlugin):  # type: ignore[misc,valid-type]
    """Worker plugin: writes the scenario, system and FMU bytes into a temporary folder of each worker.

    Registered once on the scheduler, it is set up on every worker that joins later too (a
    worker restarted after a crash gets the files again). Its folder goes when the sweep
    unregisters it at the end (:meth:`teardown`); a folder whose worker was killed goes then
    too, or when the next sweep starts on that machine (the stale ones older than that sweep).
    """

    def __init__(self, files: dict[str, bytes], started: float | None = None):
        self.files = files
        self.digest = payload_digest(files)
        self.name = f"suspension-fmus-{self.digest}"
        self.started = time.time() if started is None else float(started)
        self._env: str | None = None

    def setup(self, worker=None) -> None:
        import socket

        remove_stale_uploads(before=self.started)
        folder = Path(tempfile.mkdtemp(prefix=f"{UPLOAD_PREFIX}{self.digest}-"))
        (folder / UPLOAD_OWNER).write_text(json.dumps({"host": socket.gethostname(), "pid": os.getpid(),
                                                       "created": time.time()}), encoding="utf-8")
        for name, data in self.files.items():
            (folder / name).write_bytes(data)
        UPLOADS[self.digest] = folder
        self._env = os.environ.get("SUSPENSION_FMU_DIR")
        os.environ["SUSPENSION_FMU_DIR"] = str(folder)

    def teardown(self, worker=None) -> None:
        folder = UPLOADS.pop(self.digest, None)
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
            if os.environ.get("SUSPENSION_FMU_DIR") == str(folder):  # the worker reads the bundle's FMUs again
                if self._env is None:
                    os.environ.pop("SUSPENSION_FMU_DIR", None)
                else:
                    os.environ["SUSPENSION_FMU_DIR"] = self._env
        remove_stale_uploads()  # the folders of workers killed during the sweep, on this machine


def uploaded_scenario(digest: str) -> str:
    """The uploaded scenario file on this worker (raises if the upload did not reach it)."""
    folder = UPLOADS.get(digest)
    if folder is None or not (folder / "scenario.json").is_file():
        raise RuntimeError(f"the uploaded FMUs ({digest}) are not on this worker")
    os.environ["SUSPENSION_FMU_DIR"] = str(folder)
    return str(folder / "scenario.json")
