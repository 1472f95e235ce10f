"""The FMI 3.0 co-simulation FMUs of the bundle (``fmus/fmi3/``), made from the FMI 2 build of the same sources.

An FMI 3 FMU carries what its FMI 2 twin carries (the private package, the compiled modules, the
bytecode, the runtime's probe and build record, ``documentation/``) with

* ``modelDescription.xml`` written here from the slave's declarations (:func:`fmu_glue.fmi3.layout`:
  the same names, units, ranges, start values and descriptions as the FMI 2 one; the damper table
  and the gain vectors as Float64 arrays; ``fixedInternalStepSize`` the model step), its
  ``instantiationToken`` the FMI 2 build's guid (the runtime checks it against the build record),
  ``needsExecutionTool="false"`` (FMI 3.0, 2.5.4: no tool runs beside the FMU; the binary loads a CPython
  itself, an external resource that ``documentation/externalDependencies.txt`` documents, 2.5.1);
* ``documentation/index.html`` listing the FMI 3 variables (:mod:`.documentation`, the generator of the FMI 2
  page), ``documentation/externalDependencies.txt`` (what the machine needs: a CPython 3.10 or later, or
  nothing beyond the C library for a self-contained FMU);
* ``binaries/x86_64-linux/<model>.so``: the FMI 3 face of the bundle's runtime
  (``fmu_glue/fmi3_runtime.c``, which includes ``fmi2_runtime.c``), compiled once per build.

:func:`~orchestrator.fmubuild.freshness.fmi3_problems` is the freshness check of such an FMU beyond
what :func:`~orchestrator.fmubuild.freshness.stale_files` checks of the resources: its binary and its
model description against the current sources.
"""

from __future__ import annotations

import hashlib
import importlib
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree.ElementTree import fromstring

from .documentation import EXTERNAL_DEPENDENCIES, INDEX, ZIP_TIME, documentation_files, external_dependencies
from .fmi3_description import model_description
from .runtime import RECORD, RUNTIME_SOURCE, compile_runtime, runtime_problem

ROOT = Path(__file__).resolve().parents[2]

#: Folder of the FMI 3 FMUs inside an FMU folder (``fmus/fmi3/``).
FMI3_DIR = "fmi3"
#: The FMI 3 platform tuple of the binary.
PLATFORM = "x86_64-linux"
#: The FMI 3 face of the runtime.
RUNTIME3_SOURCE = ROOT / "fmu_glue" / "fmi3_runtime.c"
#: What the FMI 3 binary carries to say which sources it was compiled from.
RUNTIME3_MARK = b"suspension-fmi3-runtime "
_BINARY: dict[str, bytes | None] = {}


class Fmi3BuildError(RuntimeError):
    """An FMI 3 FMU cannot be made (its FMI 2 twin does not match the declarations, no runtime)."""


# --- the runtime ------------------------------------------------------------------------

def runtime3_version() -> str:
    """The FMI 3 runtime's version: a digest of both C files it is compiled from."""
    h = hashlib.sha256()
    for source in (RUNTIME_SOURCE, RUNTIME3_SOURCE):
        h.update(source.read_bytes() + b"\0")
    return h.hexdigest()[:12]


def runtime3_binary() -> bytes | None:
    """The compiled FMI 3 runtime (once per process), or None where it cannot be compiled (a warning says why)."""
    version = runtime3_version()
    if version not in _BINARY:
        problem = runtime_problem()
        if problem:
            print(f"warning: {problem}: no FMI 3 FMUs are built", file=sys.stderr)
            _BINARY[version] = None
        else:
            _BINARY[version] = _compile(version)
    return _BINARY[version]


def _compile(version: str) -> bytes | None:
    return compile_runtime(RUNTIME3_SOURCE, version, "no FMI 3 FMUs are built")


def carries_runtime3(fmu: Path) -> str | None:
    """The version of the FMI 3 runtime that ``fmu``'s x86_64-linux binary is, or None (another binary, or none)."""
    with zipfile.ZipFile(fmu) as z:
        try:
            data = z.read(f"binaries/{PLATFORM}/{Path(fmu).stem}.so")
        except KeyError:
            return None
    at = data.find(RUNTIME3_MARK)
    if at < 0:
        return None
    return data[at + len(RUNTIME3_MARK):data.index(b"\0", at)].decode("ascii", "replace")


def slave_class(script: str, model: str, root: Path = ROOT):
    """The slave class ``model`` of slave script ``script`` (a path from the project root), from the sources."""
    module = ".".join(Path(script).with_suffix("").parts)
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return getattr(importlib.import_module(module), model)


def _fmi2_facts(xml: bytes) -> tuple[str, str, dict[str, int]]:
    md = fromstring(xml)
    vrs = {sv.get("name"): int(sv.get("valueReference")) for sv in md.iter("ScalarVariable")}
    return md.get("guid"), md.get("generationDateAndTime") or "", vrs


def check_value_references(cls, fmi2_vrs: dict[str, int]) -> None:
    """Fmi3BuildError unless the FMI 2 model description gives every declared variable the value
    reference :func:`fmu_glue.fmi3.layout` gives it (its place in the declarations)."""
    for i, v in enumerate(cls.variables):
        if fmi2_vrs.get(v.name) != i:
            raise Fmi3BuildError(f"{cls.__name__}: {v.name} has value reference {fmi2_vrs.get(v.name)} in the FMI 2 "
                                 f"model description, {i} in the FMI 3 layout")


def fmi3_from_fmi2(fmu2: Path, script: str, model: str, dest: Path, binary: bytes, root: Path = ROOT) -> Path:
    """The FMI 3 FMU ``dest/<model>.fmu`` made from the FMI 2 FMU ``fmu2`` of the same build (written whole, then
    moved into place); returns its path."""
    cls = slave_class(script, model, root)
    with zipfile.ZipFile(fmu2) as z:
        entries = [(info, z.read(info)) for info in z.infolist()]
    xml2 = dict((i.filename, d) for i, d in entries)["modelDescription.xml"]
    guid, date, vrs = _fmi2_facts(xml2)
    check_value_references(cls, vrs)
    xml3 = model_description(cls, guid, date)
    by_name = dict((i.filename, d) for i, d in entries)
    sources = by_name["resources/slavemodule.txt"].decode().strip().rpartition("_")[2]
    docs = documentation_files(script, model, root, sources, fmi=3)  # the FMI 3 page; the images are the twin's
    carried = any(line.startswith("carried=") for line in by_name.get(f"resources/{RECORD}", b"").decode().split())
    docs[EXTERNAL_DEPENDENCIES] = external_dependencies(carried)
    replaced = {INDEX: docs[INDEX], EXTERNAL_DEPENDENCIES: docs[EXTERNAL_DEPENDENCIES]}
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / f"{model}.fmu"
    with tempfile.TemporaryDirectory(prefix="suspension-fmi3-") as tmp:
        partial = Path(tmp) / target.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as out:
            out.writestr(zipfile.ZipInfo("modelDescription.xml", entries[0][0].date_time), xml3, zipfile.ZIP_DEFLATED)
            out.writestr(f"binaries/{PLATFORM}/{model}.so", binary, zipfile.ZIP_DEFLATED)
            for info, data in entries:
                if info.filename == "modelDescription.xml" or info.filename.startswith("binaries/") or \
                        info.filename in replaced:
                    continue
                out.writestr(info, data, zipfile.ZIP_DEFLATED)
            for rel, data in replaced.items():
                out.writestr(zipfile.ZipInfo(rel, ZIP_TIME), data, zipfile.ZIP_DEFLATED)
        shutil.move(str(partial), str(target))
    return target
