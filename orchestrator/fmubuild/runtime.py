"""The bundle's own FMI 2.0 runtime (``fmu_glue/fmi2_runtime.c``) in the FMUs: compiled once per
build where a C compiler is at hand (linux64), put in place of pythonfmu's linux64 binary with the
probe it runs and the building interpreter's record, recognised in a built FMU
(:func:`carries_runtime`), and swapped back for pythonfmu's binary to compare the two
(:func:`with_pythonfmu_binary`). :mod:`.build` calls it.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


class RuntimeBuildError(RuntimeError):
    """The runtime's record or pythonfmu's binary cannot be had (the building interpreter's probe failed, say)."""


#: The FMI 2.0 runtime in C that replaces pythonfmu's linux64 binary, and the probe it runs on a Python.
RUNTIME_SOURCE = ROOT / "fmu_glue" / "fmi2_runtime.c"
RUNTIME_PROBE = ROOT / "fmu_glue" / "python_probe.py"
#: Folder in an FMU's ``resources/`` with the probe and the record of the building interpreter.
RUNTIME_DIR = "native-runtime"
#: What the runtime's binary carries to say which source it was compiled from.
RUNTIME_MARK = b"suspension-fmi2-runtime "
_RUNTIME: dict[str, bytes | None] = {}


def runtime_version(source: Path = RUNTIME_SOURCE) -> str:
    """The runtime's version: a digest of its C source."""
    return hashlib.sha256(source.read_bytes()).hexdigest()[:12]


def runtime_problem() -> str | None:
    """Why the runtime cannot be compiled here (not Linux x86-64, no C compiler), or None."""
    import platform

    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return f"the bundle's FMI runtime is built for linux64 only (this is {sys.platform} {platform.machine()})"
    if shutil.which("cc") is None:
        return "no C compiler (cc) on the PATH"
    return None


#: How the runtime is compiled: C99, only the FMI functions exported, bound to its own symbols (five
#: copies in one process never call each other's), every symbol resolved but Python's (looked up at run time).
RUNTIME_CFLAGS = ("-std=c99", "-O2", "-g0", "-fPIC", "-shared", "-fvisibility=hidden", "-Wl,-Bsymbolic", "-Wl,-z,defs")


def runtime_binary() -> bytes | None:
    """The compiled runtime (once per process), or None when :func:`runtime_problem` finds one or
    the compiler fails (a one-line warning: the FMUs keep pythonfmu's binary)."""
    version = runtime_version()
    if version not in _RUNTIME:
        _RUNTIME[version] = None if runtime_problem() else _compile_runtime(version)
    return _RUNTIME[version]


def _compile_runtime(version: str) -> bytes | None:
    with tempfile.TemporaryDirectory(prefix="suspension-runtime-") as tmp:
        out = Path(tmp) / "runtime.so"
        cmd = ["cc", *RUNTIME_CFLAGS, f'-DFMI2_RUNTIME_VERSION="{version}"', "-o", str(out), str(RUNTIME_SOURCE),
               "-ldl", "-lpthread"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            print(f"warning: compiling {RUNTIME_SOURCE.name} failed ({last}): the FMUs keep pythonfmu's linux64 "
                  "binary", file=sys.stderr)
            return None
        return out.read_bytes()


def build_python_record() -> str:
    """``KEY=VALUE`` lines on the building interpreter (:data:`RUNTIME_PROBE` run by it)."""
    proc = subprocess.run([sys.executable, str(RUNTIME_PROBE)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeBuildError(f"{RUNTIME_PROBE.name} failed under {sys.executable}:\n{proc.stderr.strip()}")
    return proc.stdout


def install_runtime(fmu: Path, model: str, binary: bytes) -> None:
    """Put the runtime in place of pythonfmu's linux64 binary in ``fmu`` (rewritten whole), with
    the probe and the building interpreter's record (and the FMU's guid) in ``resources/``."""
    with zipfile.ZipFile(fmu) as z:
        entries = [(info, z.read(info)) for info in z.infolist()]
        guid = re.search(rb'\sguid="([^"]*)"', z.read("modelDescription.xml")).group(1).decode()
    record = f"guid={guid}\n{build_python_record()}".encode()
    so = f"binaries/linux64/{model}.so"
    extra = {f"resources/{RUNTIME_DIR}/build.txt": record,
             f"resources/{RUNTIME_DIR}/python-probe.py": RUNTIME_PROBE.read_bytes()}
    partial = fmu.with_suffix(".runtime")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as out:
        for info, data in entries:
            if info.filename in extra:
                continue
            out.writestr(info, binary if info.filename == so else data, zipfile.ZIP_DEFLATED)
        if so not in (info.filename for info, _ in entries):
            out.writestr(so, binary)
        for name, data in extra.items():
            out.writestr(name, data)
    partial.replace(fmu)


def pythonfmu_binary() -> bytes:
    """pythonfmu's own linux64 binary (the one ``pythonfmu build`` puts in an FMU), from the installed
    distribution: in a process that loaded FMUs, ``import pythonfmu`` may find an FMU's copy, which
    has no binaries."""
    import importlib.metadata

    dist = importlib.metadata.distribution("pythonfmu")
    rel = "pythonfmu/resources/binaries/linux64/libpythonfmu-export.so"
    found = [f for f in dist.files or () if f.as_posix() == rel]
    if not found:
        raise RuntimeBuildError(f"the installed pythonfmu {dist.version} has no {rel}")
    return Path(dist.locate_file(found[0])).read_bytes()


def with_pythonfmu_binary(fmu: Path, dest: Path) -> Path:
    """A copy of ``fmu`` in folder ``dest`` that carries pythonfmu's linux64 binary instead of the
    bundle's runtime (to compare the two runtimes on the same FMU); returns its path."""
    fmu, dest = Path(fmu), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / fmu.name
    binary = pythonfmu_binary()
    so = f"binaries/linux64/{fmu.stem}.so"
    with zipfile.ZipFile(fmu) as z:
        entries = [(info, z.read(info)) for info in z.infolist()]
    partial = target.with_suffix(".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as out:
        for info, data in entries:
            if not info.filename.startswith(f"resources/{RUNTIME_DIR}/"):
                out.writestr(info, binary if info.filename == so else data, zipfile.ZIP_DEFLATED)
    partial.replace(target)
    return target


def carries_runtime(fmu: Path) -> str | None:
    """The version of the bundle's runtime that ``fmu``'s linux64 binary is, or None (another binary)."""
    with zipfile.ZipFile(fmu) as z:
        try:
            data = z.read(f"binaries/linux64/{Path(fmu).stem}.so")
        except KeyError:
            return None
    at = data.find(RUNTIME_MARK)
    if at < 0:
        return None
    return data[at + len(RUNTIME_MARK):data.index(b"\0", at)].decode("ascii", "replace")
