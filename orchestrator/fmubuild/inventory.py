"""Which FMUs of the bundle a system would load, and from where (``suspension fmus``).

Each bundled model (:data:`orchestrator.fmubuild.build.SLAVES`) resolves like an FMU named in a
system file: the first of :func:`~orchestrator.cosim.master.fmu_dirs` that holds
``<Model>.fmu`` (``$SUSPENSION_FMU_DIR``, ``./fmus``, then the bundle's own: the installed
package's own ``fmus/`` folder or the checkout's ``fmus/``).
"""

from __future__ import annotations

import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

from orchestrator.cosim.fmu_lookup import fmu_dirs, fmu_origin
from orchestrator.fmubuild.build import SLAVES
from orchestrator.results import atomic_write
from plant_fmu.errors import InputError


@dataclass(frozen=True)
class FmuEntry:
    """One bundled model: the file that runs, where it was found, and what its model description says."""

    model: str
    path: Path | None  # None: in none of the folders searched
    origin: str = ""
    version: str = ""
    guid: str = ""
    sources: str = ""  # digest of the bundled sources (the private package's tag)
    problem: str = ""


def sources_digest(fmu: Path) -> str:
    """The digest of what ``fmu`` bundles: the tag of its private package (``_<Model>_<tag>``)."""
    with zipfile.ZipFile(fmu) as z:
        module = z.read("resources/slavemodule.txt").decode().strip()
    return module.rpartition("_")[2]


def bundled_fmus() -> list[FmuEntry]:
    """Every model of the bundle, resolved through :func:`fmu_dirs` as a system would."""
    from fmpy import read_model_description

    entries = []
    for slave in SLAVES:
        found = next((d / f"{slave.model}.fmu" for d in fmu_dirs() if (d / f"{slave.model}.fmu").is_file()), None)
        if found is None:
            entries.append(FmuEntry(slave.model, None, problem="not found"))
            continue
        try:
            md = read_model_description(str(found))
            entries.append(FmuEntry(slave.model, found, fmu_origin(found), md.version or "", md.guid,
                                    sources_digest(found)))
        except Exception as exc:  # noqa: BLE001 - fmpy and zipfile raise several kinds on a broken file
            entries.append(FmuEntry(slave.model, found, fmu_origin(found), problem=f"not a readable FMU ({exc})"))
    return entries


def copy_fmus(entries: list[FmuEntry], dest: Path, self_contained: bool = False) -> list[Path]:
    """Copy the FMUs of ``entries`` into ``dest`` (created), each written whole and renamed; with
    ``self_contained`` each copy carries this interpreter
    (:func:`~orchestrator.fmubuild.selfcontained.make_self_contained`).

    Raises
    ------
    InputError
        If one is missing or unreadable, or ``dest`` is the folder they are in (a copy onto itself),
        or (``self_contained``) one cannot carry its Python (it needs numpy, say).
    """
    dest = Path(dest)
    missing = [f"{e.model}: {e.problem}" for e in entries if e.problem]
    if missing:
        raise InputError("cannot copy the FMUs: " + "; ".join(missing))
    if dest.exists() and not dest.is_dir():
        raise InputError(f"--copy {dest}: is a file, not a folder")
    for e in entries:
        target = dest / e.path.name
        if target.exists() and target.resolve() == e.path.resolve():
            raise InputError(f"--copy {dest}: {e.path.name} is already there (that is where it is loaded from)")
    if self_contained:
        from orchestrator.fmubuild.selfcontained import make_self_contained

        return [atomic_write(dest / e.path.name, lambda tmp, src=e.path: make_self_contained(src, tmp))
                for e in entries]
    return [atomic_write(dest / e.path.name, lambda tmp, src=e.path: shutil.copyfile(src, tmp)) for e in entries]


def format_fmus(entries: list[FmuEntry]) -> str:
    """The table that ``suspension fmus`` prints: model, version, GUID, sources digest, where."""
    lines = [f"{'model':<30} {'version':<8} {'guid':<37} {'sources':<11} file"]
    for e in entries:
        if e.path is None:
            searched = ", ".join(str(d) for d in fmu_dirs())
            lines.append(f"{e.model:<30} not found (searched {searched}; 'suspension build-fmus' builds them)")
        elif e.problem:
            lines.append(f"{e.model:<30} {e.path}: {e.problem}")
        else:
            lines.append(f"{e.model:<30} {e.version or '-':<8} {e.guid:<37} {e.sources:<11} {e.path} ({e.origin})")
    return "\n".join(lines)
