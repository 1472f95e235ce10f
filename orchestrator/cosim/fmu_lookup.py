"""Where a system's FMU files are found, and the one message for one that is not there.

A system names its FMUs by file name; relative names are looked for beside the system file,
then in :func:`fmu_dirs`: ``$SUSPENSION_FMU_DIR``, ``./fmus`` (a user's own) and the bundle's
(:func:`bundled_fmu_dir`). The sidecar of a run records which of them each FMU came from
(:func:`fmu_origin`). With ``SUSPENSION_FMI=3`` (``--fmi 3``) each of these folders is searched
in its ``fmi3/`` subfolder: the FMI 3 build of the bundle (``suspension build-fmus`` writes both).
:func:`model_description` reads an FMU's model description once per process and file version.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

#: Environment variable that picks the FMI version of the bundle's FMUs a run looks for (2, or 3: ``fmi3/``).
FMI_ENV = "SUSPENSION_FMI"
#: Subfolder of an FMU folder that holds the FMI 3 FMUs.
FMI3_SUBDIR = "fmi3"


def fmi_version() -> int:
    """The FMI version of the FMUs systems look for: ``$SUSPENSION_FMI`` (2 or 3), default 2."""
    text = os.environ.get(FMI_ENV, "").strip()
    if text in ("", "2", "2.0"):
        return 2
    if text in ("3", "3.0"):
        return 3
    raise InputError(f"{FMI_ENV}={text!r}: the FMI version must be 2 or 3")


def _fmi_dir(folder: Path) -> Path:
    return folder / FMI3_SUBDIR if fmi_version() == 3 else folder


def bundled_fmu_dir() -> Path:
    """The bundle's own FMUs: ``orchestrator/fmus/`` of an installed wheel (package data), else
    the checkout's ``fmus/`` (a checkout or an editable install: the folder beside the packages);
    their ``fmi3/`` with ``SUSPENSION_FMI=3``."""
    installed = Path(__file__).resolve().parents[1] / "fmus"
    if installed.is_dir():
        return _fmi_dir(installed)
    return _fmi_dir(Path(__file__).resolve().parents[2] / "fmus")


def fmu_dirs() -> list[Path]:
    """Where systems look for their FMUs (after the system file's own folder), in order:
    ``$SUSPENSION_FMU_DIR``, ``./fmus`` (a user's own), then the bundle's (:func:`bundled_fmu_dir`)."""
    env = os.environ.get("SUSPENSION_FMU_DIR")
    dirs = [_fmi_dir(Path(env))] if env else []
    return [*dirs, _fmi_dir(Path.cwd() / "fmus"), bundled_fmu_dir()]


def fmu_origin(path: Path) -> str:
    """Which place of :func:`fmu_dirs` (or else) an FMU file comes from, in words (for the sidecar)."""
    folder = Path(path).resolve().parent
    env = os.environ.get("SUSPENSION_FMU_DIR")
    if env and folder == _fmi_dir(Path(env)).resolve():
        return "SUSPENSION_FMU_DIR"
    if folder == bundled_fmu_dir().resolve():  # also when ./fmus is the checkout's
        top = folder.parent if folder.name == FMI3_SUBDIR else folder
        return "installed package" if top.parent.name == "orchestrator" else "checkout"
    if folder == _fmi_dir(Path.cwd() / "fmus").resolve():
        return "./fmus"
    return "the system's own path"


#: The bundle's FMU folder (:func:`bundled_fmu_dir`), where a system without a folder of its own looks first.
FMU_DIR = bundled_fmu_dir()


class MissingFMUError(InputError):
    """An FMU file a system names is not there (:func:`fmu_not_found` says where it was looked for)."""


def fmu_not_found(fmu: Path | str, source: str = "", instance: str = "") -> str:
    """The one message for an FMU file that is not there, on every path that needs one: where
    it was looked for and how to get it (``SUSPENSION_FMU_DIR``, ``suspension build-fmus --dest``)."""
    where = f"{source}: instances.{instance}: " if source and instance else f"{source}: " if source else ""
    return (f"{where}FMU file {fmu} not found (also looked in {', '.join(str(d) for d in fmu_dirs())}; run from "
            "the project folder, set SUSPENSION_FMU_DIR, or 'suspension build-fmus --dest DIR')")


def file_sha256(path: Path | str) -> str:
    """The SHA-256 of a file's bytes, as the sidecars record an FMU."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


#: Model descriptions read, by resolved path, with the (size, mtime) of the file they were read from.
_DESCRIPTIONS: dict[str, tuple[tuple[int, int], Any]] = {}


def model_description(path: Path | str) -> Any:
    """fmpy's ``ModelDescription`` of the FMU at ``path`` (an FMI 3 one in the master's terms:
    :func:`orchestrator.cosim.fmi3.scalar_view`), read once per process while the file
    keeps its size and modification time (every check, setting and run of a process asks for the
    same few files; fmpy takes about 6 ms a read). The object is shared: read it, do not change it.

    Raises what fmpy raises for a file that is not a readable FMU (nothing is kept for it)."""
    from fmpy import read_model_description

    from .fmi3 import scalar_view

    key = str(Path(path).resolve())
    st = os.stat(key)
    stamp = (st.st_size, st.st_mtime_ns)
    hit = _DESCRIPTIONS.get(key)
    if hit is not None and hit[0] == stamp:
        return hit[1]
    md = scalar_view(read_model_description(key))
    _DESCRIPTIONS[key] = (stamp, md)
    return md
