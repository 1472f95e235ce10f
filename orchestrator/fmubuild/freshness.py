"""Checks of a built FMU against the sources: :func:`stale_files` (what a build of the current
sources would bundle differently, the compiled modules, the runtime and the generated
documentation included; for an FMI 3 FMU of ``fmus/fmi3/`` also its binary and model description,
:func:`fmi3_problems`) and :func:`foreign_imports` (an import of anything but the standard
library, pythonfmu and the FMU's own bundle).
"""

from __future__ import annotations

import ast
import hashlib
import json
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree.ElementTree import fromstring

from .build import ROOT, RUNTIME_DEPENDENCIES, SLAVES, Bundle, _digest_of, plan
from .bytecode import bytecode_problems
from .documentation import documentation_problems
from .fmi3 import PLATFORM, carries_runtime3, model_description, runtime3_version, slave_class
from .runtime import CARRIED_HOME, RUNTIME_DIR, RUNTIME_SOURCE, carries_runtime, runtime_version


def _our_resources(z: zipfile.ZipFile) -> dict[str, bytes]:
    out = {}
    for name in z.namelist():
        if not name.startswith("resources/") or name.endswith("/"):
            continue
        rel = name[len("resources/"):]
        if rel.startswith(("pythonfmu/", f"{RUNTIME_DIR}/", f"{CARRIED_HOME}/")) or rel == "slavemodule.txt" or \
                "__pycache__/" in rel:
            continue  # pythonfmu's own copy and loader note, the runtime's probe and record, a carried
            # interpreter, bytecode
        out[rel] = z.read(name)
    return out


def stale_files(fmu: Path, root: Path = ROOT) -> list[str]:
    """How ``fmu`` differs from a build of the current sources (empty: up to date)."""
    model = Path(fmu).stem
    slave = next((s for s in SLAVES if s.model == model), None)
    if slave is None:
        return [f"{fmu}: not an FMU of this bundle"]
    expected = plan(slave, root)
    with zipfile.ZipFile(fmu) as z:
        have = _our_resources(z)
        module = z.read("resources/slavemodule.txt").decode().strip()
        python = {n[len("resources/"):]: z.read(n) for n in z.namelist()
                  if n.startswith("resources/") and n.endswith((".py", ".pyc"))}
    problems = bytecode_problems(fmu.name, python)
    native_prefix = f"{expected.private}/_native/"
    binaries = {k: v for k, v in have.items() if k.startswith(native_prefix) and k not in expected.files}
    have = {k: v for k, v in have.items() if k not in binaries}
    problems += _native_problems(fmu, expected, binaries)
    version = carries_runtime(fmu)
    if version is not None and version != runtime_version():
        problems.append(f"{fmu.name}: its linux64 binary was compiled from another {RUNTIME_SOURCE.name} "
                        f"(version {version}, the source gives {runtime_version()})")
    if module != expected.module:
        problems.append(f"{fmu.name}: built from other sources (slave module {module}, the sources give "
                        f"{expected.module})")
    for rel, data in expected.files.items():
        if rel not in have:
            problems.append(f"{rel}: missing in {fmu.name}")
        elif have[rel] != data:
            problems.append(f"{rel}: differs from the source")
    for rel in sorted(set(have) - set(expected.files)):
        problems.append(f"{rel}: bundled in {fmu.name} but not needed by its slave")
    problems += documentation_problems(fmu, slave.script, slave.model, root, _digest_of(expected))
    with zipfile.ZipFile(fmu) as z:
        fmi3 = b'fmiVersion="3.0"' in z.read("modelDescription.xml")[:400]
    if fmi3:
        problems += fmi3_problems(fmu, root)
    return problems


def _native_problems(fmu: Path, expected: Bundle, binaries: dict[str, bytes]) -> list[str]:
    """How the compiled modules of ``fmu`` differ from what the sources would compile."""
    prefix = f"{expected.private}/_native/"
    by_platform: dict[str, dict[str, bytes]] = {}
    for rel, data in binaries.items():
        platform, _, rest = rel[len(prefix):].partition("/")
        by_platform.setdefault(platform, {})[rest] = data
    if not expected.native:
        return [f"{prefix}{p}: compiled modules in {fmu.name}, whose sources have none" for p in by_platform]
    if not by_platform:
        return [f"{fmu.name}: no compiled modules ({', '.join(expected.native)}); rebuild with Cython installed"]
    problems = []
    for platform, files in sorted(by_platform.items()):
        try:
            info = json.loads(files.get("BUILD.json", b"{}"))
        except ValueError:
            info = {}
        built = info.get("modules", {})
        for name, pxd in expected.native.items():
            stem = "/".join(name.split("."))
            if not any(f.startswith(stem + ".") for f in files):
                problems.append(f"{prefix}{platform}/{stem}: compiled module missing in {fmu.name}")
                continue
            py = expected.files[f"{expected.private}/{stem}.py"]
            rec = built.get(name, {})
            if (rec.get("py_sha256") != hashlib.sha256(py).hexdigest()
                    or rec.get("pxd_sha256") != hashlib.sha256(pxd).hexdigest()):
                problems.append(f"{prefix}{platform}/{stem}: compiled from other sources than the bundled .py/.pxd")
    return problems


def foreign_imports(fmu: Path) -> list[str]:
    """Imports in ``fmu``'s bundled modules of anything but the standard library, pythonfmu
    (bundled in every FMU) and the FMU's own private packages: ``file: module``."""
    allowed = set(sys.stdlib_module_names) | set(RUNTIME_DEPENDENCIES) | {"__future__"}
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(fmu) as z:
            files = {k: v for k, v in _our_resources(z).items() if k.endswith(".py")}
        private = {k.split("/")[0] for k in files if "/" in k}
        for rel, data in files.items():
            path = Path(tmp) / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            for node in ast.walk(ast.parse(data)):
                if isinstance(node, ast.Import):
                    mods = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    mods = [node.module or ""]
                else:
                    continue
                out.extend(f"{rel}: {m}" for m in mods if m.split(".")[0] not in allowed | private)
    return out


# --- freshness --------------------------------------------------------------------------------

def fmi3_problems(fmu: Path, root: Path = ROOT) -> list[str]:
    """How the FMI 3 parts of ``fmu`` differ from a build of the current sources: its binary (the FMI 3
    runtime of these C files) and its model description (what the declarations give)."""
    fmu = Path(fmu)
    slave = next((s for s in SLAVES if s.model == fmu.stem), None)
    if slave is None:
        return [f"{fmu}: not an FMU of this bundle"]
    problems = []
    version = carries_runtime3(fmu)
    if version is None:
        problems.append(f"{fmu.name}: binaries/{PLATFORM}/{fmu.stem}.so is not the bundle's FMI 3 runtime")
    elif version != runtime3_version():
        problems.append(f"{fmu.name}: its {PLATFORM} binary was compiled from other runtime sources (version "
                        f"{version}, the sources give {runtime3_version()})")
    with zipfile.ZipFile(fmu) as z:
        have = z.read("modelDescription.xml")
    md = fromstring(have)
    expected = model_description(slave_class(slave.script, slave.model, root), md.get("instantiationToken") or "",
                                 md.get("generationDateAndTime") or "")
    if have != expected:
        problems.append(f"{fmu.name}: modelDescription.xml differs from what the declarations give")
    return problems
