"""The bundled modules' bytecode inside each FMU, so that loading an FMU compiles nothing.

An FMU is unzipped afresh by most hosts (fmpy and our master each time into a new folder), so
Python would compile every bundled ``.py`` on every load: about half of the time it takes to
instantiate the five FMUs (0.21 s against 0.11 s with the bytecode, in a new process). The
build therefore adds, beside each ``.py`` in the FMU's ``resources/`` (the slave module, its
private package, pythonfmu's copy), its ``__pycache__/<name>.<tag>.pyc`` for the interpreter
that builds (``tag``:
``sys.implementation.cache_tag``, e.g. ``cpython-311``). These are *checked-hash* pycs (PEP
552): the interpreter compares them with the hash of the ``.py`` beside them, not with file
times, so they hold however the host unzips, and a ``.py`` edited after the build is
compiled afresh as before. Another Python version ignores them (another tag) and compiles, as
it did without them.

They are compiled in an interpreter of their own with ``PYTHONHASHSEED=0`` (a set's order in
the bytecode follows the string hashes), so two builds of the same sources carry the same
bytes. :func:`bytecode_problems` checks a built FMU: each pyc a checked-hash one of its
``.py`` as bundled, none without its ``.py``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from .documentation import ZIP_TIME  # the zip entries' time: a build's bytes do not depend on the clock

_COMPILE = """
import json, py_compile, sys
for src, dst in json.loads(sys.argv[1]):
    py_compile.compile(src, cfile=dst, dfile=src.rpartition("/stage/")[2], doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
"""


def _pyc_name(rel: str, tag: str) -> str:
    """``pkg/mod.py`` -> ``pkg/__pycache__/mod.<tag>.pyc`` (the import system's place for it)."""
    folder, _, name = rel.rpartition("/")
    return f"{folder + '/' if folder else ''}__pycache__/{name[:-3]}.{tag}.pyc"


def add_bytecode(fmu: Path) -> list[str]:
    """Append to the built ``fmu`` the pyc of every ``.py`` in its ``resources/`` (the slave
    module, its private package, pythonfmu's copy); returns the entries added."""
    tag = sys.implementation.cache_tag
    if tag is None:  # an interpreter that caches no bytecode
        return []
    with zipfile.ZipFile(fmu) as z:
        files = {n[len("resources/"):]: z.read(n) for n in z.namelist()
                 if n.startswith("resources/") and n.endswith(".py")}
    sources = sorted(files)
    with tempfile.TemporaryDirectory(prefix="suspension-pyc-") as tmp:
        stage = Path(tmp) / "stage"
        pairs = []
        for rel in sources:
            src = stage / rel
            src.parent.mkdir(parents=True, exist_ok=True)
            src.write_bytes(files[rel])
            pairs.append((src.as_posix(), (stage / _pyc_name(rel, tag)).as_posix()))
        env = {**os.environ, "PYTHONHASHSEED": "0"}
        proc = subprocess.run([sys.executable, "-I", "-c", _COMPILE, json.dumps(pairs)], env=env,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{fmu.name}: compiling the bundled modules failed:\n{proc.stderr.strip()}")
        added = []
        with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
            for rel in sources:
                entry = f"resources/{_pyc_name(rel, tag)}"
                z.writestr(zipfile.ZipInfo(entry, ZIP_TIME), (stage / _pyc_name(rel, tag)).read_bytes(),
                           zipfile.ZIP_DEFLATED)
                added.append(entry)
    return added


def bytecode_problems(fmu_name: str, resources: dict[str, bytes]) -> list[str]:
    """How the pycs among ``resources`` (path in ``resources/`` -> bytes) fail to be checked-hash
    bytecode of the ``.py`` bundled beside them."""
    problems = []
    for rel, data in sorted(resources.items()):
        if "/__pycache__/" not in f"/{rel}" or not rel.endswith(".pyc"):
            continue
        folder, _, name = rel.rpartition("__pycache__/")
        source = f"{folder}{name.split('.')[0]}.py"
        if source not in resources:
            problems.append(f"{rel}: bytecode in {fmu_name} without its source {source}")
            continue
        if name.split(".")[1] != sys.implementation.cache_tag:
            continue  # another interpreter's: its source hash is keyed by that interpreter
        flags = int.from_bytes(data[4:8], "little") if len(data) >= 16 else 0
        if flags != 0b11:
            problems.append(f"{rel}: not a checked-hash pyc (PEP 552) in {fmu_name}: it would not follow its source")
        elif data[8:16] != importlib.util.source_hash(resources[source]):
            problems.append(f"{rel}: compiled from another source than the bundled {source}")
    return problems
