"""The bundle's own FMI 2.0 runtime (``fmu_glue/fmi2_runtime.c``) in the FMUs: compiled once per
build where a C compiler is at hand (linux64), put in place of pythonfmu's linux64 binary with the
probe it runs on a candidate Python and the FMU's record, recognised in a built FMU
(:func:`carries_runtime`), and swapped back for pythonfmu's binary to compare the two
(:func:`with_pythonfmu_binary`). :mod:`.build` calls it.

The record holds no path of the build machine: ``resources/native-runtime/build.txt`` says the
FMU's guid and the building Python's version (``python=3.11``; a self-contained FMU adds
``carried=``, the place of its libpython in ``resources/``), and ``requires.txt`` the modules
beyond the standard library that the FMU's Python code imports (:func:`required_modules`), one a
line, which the runtime asks a candidate interpreter for.
"""

from __future__ import annotations

import ast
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
#: Folder in an FMU's ``resources/`` with the probe, the FMU's record and what it requires of a Python.
RUNTIME_DIR = "native-runtime"
#: The record (``guid=``, ``python=``, ``carried=``) and the required modules, inside ``resources/``.
RECORD = f"{RUNTIME_DIR}/build.txt"
REQUIRES = f"{RUNTIME_DIR}/requires.txt"
#: Folder of a self-contained FMU's interpreter in ``resources/``: its home, ``sys.prefix`` (:mod:`.selfcontained`).
CARRIED_HOME = "python"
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
    return compile_runtime(RUNTIME_SOURCE, version, "the FMUs keep pythonfmu's linux64 binary")


def compile_runtime(source: Path, version: str, otherwise: str) -> bytes | None:
    """``source`` (a runtime face: FMI 2, or FMI 3 on top of it) compiled into a shared library with the
    runtime's flags and ``version``; None if the compiler fails, with a one-line warning that ends with
    ``otherwise`` (what the build does without it)."""
    with tempfile.TemporaryDirectory(prefix="suspension-runtime-") as tmp:
        out = Path(tmp) / "runtime.so"
        cmd = ["cc", *RUNTIME_CFLAGS, f'-DFMI2_RUNTIME_VERSION="{version}"', "-o", str(out), str(source),
               "-ldl", "-lpthread"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            print(f"warning: compiling {source.name} failed ({last}): {otherwise}", file=sys.stderr)
            return None
        return out.read_bytes()


def fmu_record(guid: str, carried: str = "") -> str:
    """The FMU's ``build.txt``: its guid, the building Python's ``X.Y`` and, for a self-contained
    FMU, where its libpython lies inside ``resources/``."""
    lines = [f"guid={guid}", "python={}.{}".format(*sys.version_info[:2])]
    return "\n".join([*lines, *([f"carried={carried}"] if carried else [])]) + "\n"


def required_modules(files: dict[str, bytes]) -> list[str]:
    """The top-level modules that the Python files ``files`` (path in ``resources/`` -> bytes: the
    slave module, its private package, pythonfmu's copy) import and that are neither in the
    standard library nor among the files themselves: what a Python must have to run the FMU."""
    local = {rel.split("/")[0].removesuffix(".py") for rel in files}
    found: set[str] = set()
    for rel, data in files.items():
        if not rel.endswith(".py") or rel.startswith(f"{RUNTIME_DIR}/"):
            continue
        for node in ast.walk(ast.parse(data, rel)):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            else:
                continue
            found.update(n.split(".")[0] for n in names)
    return sorted(n for n in found - local - set(sys.stdlib_module_names) - {"__future__", ""})


def install_runtime(fmu: Path, model: str, binary: bytes) -> None:
    """Put the runtime in place of pythonfmu's linux64 binary in ``fmu`` (rewritten whole), with
    the probe, the FMU's record and its required modules in ``resources/``."""
    with zipfile.ZipFile(fmu) as z:
        entries = [(info, z.read(info)) for info in z.infolist()]
        guid = re.search(rb'\sguid="([^"]*)"', z.read("modelDescription.xml")).group(1).decode()
    python = {info.filename[len("resources/"):]: data for info, data in entries
              if info.filename.startswith("resources/") and info.filename.endswith(".py")}
    requires = "".join(f"{m}\n" for m in required_modules(python))
    so = f"binaries/linux64/{model}.so"
    extra = {f"resources/{RECORD}": fmu_record(guid).encode(), f"resources/{REQUIRES}": requires.encode(),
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
