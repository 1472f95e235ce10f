"""The two pieces of C a container FMU gets from this bundle, compiled at export time (linux64):

* the container's runtime: the FMU Manipulation Toolbox 2.0's own ``container`` library, built
  from its sources in ``toolbox_runtime/`` with our patch (``toolbox_runtime/README.md``: a
  communication step off the container's grid is refused instead of answered with the outputs of
  an earlier time, the importer's tolerance no longer compares times, nothing above Info is
  logged by a run that goes right). It replaces the toolbox's linux64 binary in the container;
  the toolbox's win64 binary stays as the toolbox ships it (unpatched, not built or run here);
* ``LinearTransformation.fmu`` (:mod:`.linear_transformation`): ``y = k * u + b``, a connection
  that converts its value.

Each is compiled once per source version and kept in ``~/.cache/adaptive-suspension`` (or
``$XDG_CACHE_HOME``), keyed by a digest of the sources, the FMI headers, the flags and the
compiler's version; a cache that cannot be written costs a compile per process (most of the 9 s of a first
export). A machine that exports needs ``cc`` (as ``suspension build-fmus`` does); one that runs
the container needs nothing of it.
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from plant_fmu.errors import InputError

HERE = Path(__file__).resolve().parent
#: The toolbox's container/ sources (its PyPI sdist 2.0), patched; LICENSE.txt beside them.
RUNTIME_SOURCES = HERE / "toolbox_runtime"
#: The toolbox release whose sources these are: its Python part writes the container.txt they read.
TOOLBOX_VERSION = "2.0"
#: How both are compiled: only the FMI functions exported, every symbol but libc's resolved, and no fused
#: multiply-add (the transformation computes a * v + b as the master does).
CFLAGS = ("-std=gnu11", "-O2", "-g0", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
          "-Wl,-z,defs")
LIBS = ("-ldl", "-lpthread", "-lm")
_BUILT: dict[str, bytes] = {}


def native_problem() -> str | None:
    """Why the container's runtime cannot be compiled here (not Linux x86-64, no ``cc``), or None."""
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return (f"--format fmu builds the container's linux64 runtime from source, on Linux x86-64 only (this is "
                f"{sys.platform} {platform.machine()})")
    if shutil.which("cc") is None:
        return ("--format fmu compiles the container's runtime (the toolbox's, patched: "
                "orchestrator/cosim/exchange/toolbox_runtime) and needs a C compiler: no cc on the PATH")
    return None


def container_txt_version() -> int:
    """The ``container.txt`` format the runtime reads (``CONTAINER_TXT_VERSION`` of its ``container.h``)."""
    m = re.search(r"#define\s+CONTAINER_TXT_VERSION\s+(\d+)", (RUNTIME_SOURCES / "container.h").read_text())
    assert m, "container.h defines CONTAINER_TXT_VERSION"
    return int(m.group(1))


def fmi_headers() -> Path:
    """The FMI 2.0 and 3.0 headers the toolbox ships (``resources/fmi``)."""
    import fmu_manipulation_toolbox

    return Path(fmu_manipulation_toolbox.__file__).resolve().parent / "resources" / "fmi"


def _cc_version() -> str:
    proc = subprocess.run(["cc", "--version"], capture_output=True, text=True)
    return proc.stdout.splitlines()[0] if proc.stdout else "cc"


def _cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "adaptive-suspension"


def _compiled(kind: str, sources: list[Path], defines: tuple[str, ...] = ()) -> bytes:
    """The shared library of ``sources`` (with ``-D`` ``defines``), compiled or taken from the cache."""
    headers = fmi_headers()
    digest = hashlib.sha256("\0".join((*CFLAGS, *LIBS, *defines, _cc_version())).encode())
    for path in [*sources, *sorted(RUNTIME_SOURCES.glob("*.h")), *sorted(headers.glob("*.h"))]:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    key = f"{kind}-{digest.hexdigest()[:16]}"
    if key in _BUILT:
        return _BUILT[key]
    cached = _cache_dir() / f"{key}.so"
    if cached.is_file():
        _BUILT[key] = cached.read_bytes()
        return _BUILT[key]
    with tempfile.TemporaryDirectory(prefix=f"suspension-{kind}-") as tmp:
        out = Path(tmp) / f"{kind}.so"
        cmd = ["cc", *CFLAGS, *(f"-D{d}" for d in defines), "-I", str(RUNTIME_SOURCES), "-I", str(headers),
               "-o", str(out), *map(str, sources), *LIBS]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            text = "\n  ".join(proc.stderr.strip().splitlines()[-8:]) or "no message"
            raise InputError(f"compiling the container's {kind} failed ({' '.join(cmd[:3])} ...):\n  {text}")
        data = out.read_bytes()
    try:  # the cache is a convenience: a folder that cannot be written costs a compile per process
        cached.parent.mkdir(parents=True, exist_ok=True)
        part = cached.with_name(f".{cached.name}.{os.getpid()}")
        part.write_bytes(data)
        os.replace(part, cached)
    except OSError:
        pass
    _BUILT[key] = data
    return data


def runtime_library() -> bytes:
    """The patched container runtime for linux64 (``binaries/linux64/<modelIdentifier>.so`` of a container).

    Raises InputError naming what is missing (:func:`native_problem`) or the compiler's message."""
    problem = native_problem()
    if problem:
        raise InputError(problem)
    sources = sorted(RUNTIME_SOURCES.glob("*.c"))
    return _compiled("container-runtime", sources)


def compiled_fmu_library(kind: str, source: Path, defines: tuple[str, ...]) -> bytes:
    """A one-file FMU of this bundle (``source``, against the toolbox's FMI headers) for linux64."""
    problem = native_problem()
    if problem:
        raise InputError(problem)
    return _compiled(kind, [source], defines)
