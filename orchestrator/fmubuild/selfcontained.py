"""Self-contained FMUs: each carries the interpreter that built it, so that it runs on a machine
with no Python at all (``suspension build-fmus --self-contained``, ``suspension fmus --copy DIR
--self-contained``).

:func:`make_self_contained` adds to a built FMU, under ``resources/python/`` (the carried
interpreter's home, in CPython's own layout):

* ``lib/libpython3.X.so.1.0``: the building interpreter's shared libpython, stripped, its run path
  removed and its compiled-in prefix overwritten (the runtime always gives it its home);
* ``lib/python3X.zip``: the standard-library modules the slave imports, as bytecode (stored, so
  that reading it needs no zlib). Which modules is measured, not listed by hand
  (:func:`stdlib_closure`): a fresh interpreter, isolated as the carried one will be, loads the
  slave the way the runtime does, initialises it, steps it, refuses a step, reads every
  variable, saves and restores its state and terminates it, then imports every standard-library
  module the FMU's code names (lazy imports included); what ``sys.modules`` then holds from the
  standard library is carried, with the whole ``encodings`` package (codecs are looked up by name);
* ``lib/python3.X/lib-dynload/``: the standard library's extension modules among them (math,
  _struct, _json, ...; a zip cannot hold them), stripped, without run path. One that needs a
  library beyond glibc is left out when the slave runs without it (``_hashlib``: hashlib then
  uses its own sha256); else that library is carried beside libpython (``lib/libz.so.1`` for
  binascii), and the runtime loads it first;
* ``LICENSE.txt``: Python's licence.

An FMI 3 FMU (``fmus/fmi3/``, the same resources) is made self-contained the same way; its
``documentation/externalDependencies.txt`` then says it needs nothing beyond the C library.

``build.txt`` then names the carried libpython (``carried=python/lib/libpython3.X.so.1.0``). The
runtime starts it when the host process has no interpreter of its own and
``$SUSPENSION_FMU_PYTHON`` is not set, isolated: its own home, no site, no environment variable,
no user folder, no bytecode written. A Python host's interpreter is used as before.

Only an FMU whose code needs the standard library alone can be made self-contained
(``requires.txt`` empty): the carried interpreter has nothing else.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from plant_fmu.errors import InputError

from . import elf
from .documentation import EXTERNAL_DEPENDENCIES, ZIP_TIME, external_dependencies
from .runtime import CARRIED_HOME, RECORD, REQUIRES, ROOT, RUNTIME_SOURCE, carries_runtime, fmu_record

#: What a carried shared object may need from the machine: glibc's libraries (and the loader).
GLIBC = frozenset({"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "librt.so.1", "libutil.so.1",
                   "ld-linux-x86-64.so.2"})


class SelfContainedError(InputError):
    """The FMU cannot carry its interpreter (it needs more than the standard library, or this
    interpreter has no shared libpython, say): one line for the user, exit 2."""


def _tag() -> tuple[str, str]:
    """``("3.11", "311")`` of the building interpreter."""
    return "{}.{}".format(*sys.version_info[:2]), "{}{}".format(*sys.version_info[:2])


def building_libpython() -> Path | None:
    """The shared libpython of the building interpreter, or None (a Python built without one)."""
    var = sysconfig.get_config_var
    libdir = var("LIBDIR") or ""
    names = [n for n in (var("INSTSONAME"), var("LDLIBRARY")) if n and ".so" in n]
    for d in (libdir, os.path.join(libdir, var("MULTIARCH") or ""), os.path.join(sys.base_prefix, "lib")):
        for n in names:
            if os.path.isfile(os.path.join(d, n)):
                return Path(os.path.realpath(os.path.join(d, n)))
    return None


def self_contained_problem() -> str | None:
    """Why this interpreter cannot be carried (not CPython on linux64, no shared libpython, no
    ``strip``), or None."""
    if sys.implementation.name != "cpython" or not sys.platform.startswith("linux") or \
            platform.machine() not in ("x86_64", "AMD64"):
        return f"an FMU carries a CPython for linux64 only (this is {sys.implementation.name} on {sys.platform} " \
               f"{platform.machine()})"
    if building_libpython() is None:
        return (f"{sys.executable} has no shared libpython to carry (a CPython built with --enable-shared has; "
                "Debian's package libpython3.X gives it)")
    if shutil.which("strip") is None:
        return "no strip (binutils) on the PATH"
    return None


def _helper_source() -> str:
    """The Python source the runtime runs in every interpreter (HELPER_SOURCE of fmi2_runtime.c)."""
    import ast
    import re

    text = RUNTIME_SOURCE.read_text(encoding="utf-8")
    body = text[text.index("HELPER_SOURCE[] ="):]
    body = body[:body.index(";\n")]
    return "".join(ast.literal_eval(s) for s in re.findall(r'^\s*("(?:[^"\\]|\\.)*")\s*$', body, re.M))


# Run by the building interpreter with -I -S -X utf8 (isolated, no site: as the carried one starts).
_CLOSURE = r'''
import importlib, json, sys, types
resources, helper_source = sys.argv[1], sys.argv[2]
blocked, names = set(json.loads(sys.argv[3])), json.loads(sys.argv[4])
class NotCarried:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name in blocked:
            raise ModuleNotFoundError(f"No module named {name!r} (left out of the FMU)", name=name)
        return None
sys.meta_path.insert(0, NotCarried)
helper = types.ModuleType("_closure_helper")
exec(helper_source, helper.__dict__)
with open(resources + "/slavemodule.txt", encoding="utf-8") as f:
    module = f.read().strip()
cls = helper.find_class(resources, module)
slave, queue, port, caps = helper.make(cls, "closure", resources, False)
kinds = {}
for vr, var in slave.vars.items():
    kinds.setdefault(type(var).__name__, []).append(vr)
slave.setup_experiment(0.0, None, None)
slave.enter_initialization_mode()
slave.exit_initialization_mode()
for n in range(20):
    assert slave.do_step(n * 1e-3, 1e-3), helper.drain(queue)
slave.do_step(0.5, 1.5e-3)  # refused: its message
for kind, vrs in kinds.items():
    getattr(slave, "get_" + kind.lower())(vrs)
for entry in slave._fmi3_table():  # the FMI 3 face's calls: its table, each array read
    if entry[3] == 1:
        slave._fmi3_get_array(entry[0])
state = slave._get_fmu_state()
slave._set_fmu_state(cls._fmu_state_from_bytes(cls._fmu_state_to_bytes(state)))
slave.terminate()
helper.drain(queue)
helper.missing(["sys"])
helper.add_paths([])
import atexit
for name in names:
    try:
        importlib.import_module(name)
    except Exception:
        pass
maps = set()
with open("/proc/self/maps") as f:
    for line in f:
        part = line.split(maxsplit=5)
        if len(part) == 6 and ".so" in part[5]:
            maps.add(part[5].strip())
print(json.dumps({"modules": {n: getattr(m, "__file__", None) for n, m in list(sys.modules.items()) if m},
                  "loaded": sorted(maps)}))
'''


def _named_stdlib_modules(files: dict[str, bytes]) -> list[str]:
    """Every standard-library module (dotted) that an import statement of ``files`` names."""
    import ast

    names: set[str] = set()
    for rel, data in files.items():
        for node in ast.walk(ast.parse(data, rel)):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                names.add(node.module)
                names.update(f"{node.module}.{a.name}" for a in node.names if a.name != "*")
    return sorted(n for n in names if n.split(".")[0] in sys.stdlib_module_names)


def stdlib_closure(resources: Path, blocked: set[str] = frozenset()) -> dict:
    """What the slave of the unzipped FMU at ``resources`` loads from the standard library in an
    isolated interpreter (module docstring): ``{"modules": {name: file or None}, "loaded": [shared
    objects]}``. ``blocked`` modules refuse to import (as modules left out of the FMU would).

    Raises
    ------
    SelfContainedError
        When the slave does not run so (a blocked module it cannot do without, say).
    """
    files = {p.relative_to(resources).as_posix(): p.read_bytes() for p in resources.rglob("*.py")}
    proc = subprocess.run([sys.executable, "-I", "-S", "-X", "utf8", "-c", _CLOSURE, str(resources), _helper_source(),
                           json.dumps(sorted(blocked)), json.dumps(_named_stdlib_modules(files))],
                          capture_output=True, text=True, timeout=600, cwd=resources)
    if proc.returncode != 0:
        raise SelfContainedError(f"the slave of {resources.parent.name} does not run in an isolated interpreter "
                                 f"with the standard library only:\n{proc.stderr.strip()[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _stdlib_dirs() -> tuple[Path, Path]:
    stdlib = Path(sysconfig.get_path("stdlib", vars={"installed_base": sys.base_prefix, "base": sys.base_prefix}))
    return stdlib, stdlib / "lib-dynload"


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def _plan(resources: Path) -> tuple[list[Path], list[Path], dict[str, Path], list[str]]:
    """The standard library's sources, extension modules and extra libraries to carry, and the
    extension modules left out: found by :func:`stdlib_closure`, leaving out each extension that
    needs more than glibc while the slave runs without it."""
    stdlib, dynload = _stdlib_dirs()
    blocked: set[str] = set()
    kept: set[str] = set()  # extensions the slave cannot do without: their libraries are carried
    for _ in range(20):
        try:
            found = stdlib_closure(resources, blocked)
        except SelfContainedError as exc:
            culprit = next((b for b in sorted(blocked) if f"No module named {b!r} (left out" in str(exc)), None)
            if culprit is None:
                raise
            blocked.discard(culprit)
            kept.add(culprit)
            continue
        extensions = {n: Path(f) for n, f in found["modules"].items() if f and _inside(Path(f), dynload)}
        greedy = {n for n, f in extensions.items() if n not in kept and set(elf.needed(f.read_bytes())) - GLIBC}
        if not greedy - blocked:
            break
        blocked |= greedy
    else:
        raise SelfContainedError(f"{resources.parent.name}: no set of standard-library modules settles")
    sources = sorted({Path(f) for n, f in found["modules"].items()
                      if f and f.endswith(".py") and _inside(Path(f), stdlib) and not _inside(Path(f), dynload)
                      and "site-packages" not in Path(f).relative_to(stdlib).parts})
    sources = sorted(set(sources) | set((stdlib / "encodings").glob("*.py")))
    libraries = _libraries([extensions[n] for n in sorted(kept)], found["loaded"])
    return sources, sorted(extensions.values()), libraries, sorted(blocked)


def _libraries(extensions: list[Path], loaded: list[str]) -> dict[str, Path]:
    """The shared objects beyond glibc that ``extensions`` need (and those need), by the name they
    are needed by, as the closure's process loaded them."""
    by_name = {}
    for path in map(Path, loaded):
        try:
            by_name.setdefault(elf.soname(path.read_bytes()) or path.name, path)
        except (OSError, elf.ElfError):
            continue
    out: dict[str, Path] = {}
    todo = [n for e in extensions for n in elf.needed(e.read_bytes()) if n not in GLIBC]
    while todo:
        name = todo.pop()
        if name in out or name.startswith("libpython"):
            continue
        if name not in by_name:
            raise SelfContainedError(f"{name} (needed by a carried extension module) is not loaded where the "
                                     "build could find it")
        out[name] = by_name[name]
        todo += [n for n in elf.needed(by_name[name].read_bytes()) if n not in GLIBC]
    return dict(sorted(out.items()))


_PYC = """
import json, py_compile, sys
for src, dst, shown in json.loads(sys.argv[1]):
    py_compile.compile(src, cfile=dst, dfile=shown, doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
"""


def _stripped(path: Path, tmp: Path) -> bytes:
    """``path`` stripped of what a run does not need (symbols beyond the dynamic ones, debug
    information), its run path removed."""
    out = tmp / f"stripped-{path.name}"
    proc = subprocess.run(["strip", "--strip-unneeded", "-o", str(out), str(path)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SelfContainedError(f"strip {path}: {proc.stderr.strip()}")
    return elf.without_run_path(out.read_bytes())


def _overwrite(data: bytes, text: str) -> bytes:
    """Every occurrence of ``text`` (a folder of the build machine compiled into a binary)
    replaced by a placeholder of the same length, so that no offset moves."""
    old = text.encode()
    if len(old) < 2:
        return data
    filler = b"/.not-the-build-prefix"
    new = (filler * (len(old) // len(filler) + 1))[:len(old)]
    return data.replace(old, new)


def build_paths() -> list[str]:
    """The folders of the build machine that no FMU may name: the home, the venv, the checkout,
    the interpreter's installation (pyenv's versions folder included)."""
    import pwd

    home = pwd.getpwuid(os.getuid()).pw_dir  # not $HOME, which a test or a sandbox may move
    paths = {home, sys.prefix, sys.base_prefix, str(ROOT)}
    pyenv = os.environ.get("PYENV_ROOT") or os.path.join(home, ".pyenv")
    if Path(pyenv).is_dir():
        paths.add(pyenv)
    return sorted(p for p in paths if p and p != "/")


def carried_files(resources: Path) -> tuple[dict[str, bytes], str, list[str]]:
    """The files of the carried interpreter (path inside ``resources/`` -> bytes), the place of
    its libpython and the extension modules left out, for the slave unzipped at ``resources``."""
    version, short = _tag()
    stdlib, dynload = _stdlib_dirs()
    sources, extensions, libraries, blocked = _plan(resources)
    files: dict[str, bytes] = {}
    lib = f"{CARRIED_HOME}/lib"
    with tempfile.TemporaryDirectory(prefix="suspension-carried-") as tmp:
        tmp = Path(tmp)
        pairs = []
        for src in sources:
            rel = src.relative_to(stdlib).as_posix()
            pairs.append((str(src), str(tmp / "pyc" / (rel[:-3] + ".pyc")), f"lib/python{version}/{rel}"))
        proc = subprocess.run([sys.executable, "-I", "-c", _PYC, json.dumps(pairs)], capture_output=True, text=True,
                              env={**os.environ, "PYTHONHASHSEED": "0"})
        if proc.returncode != 0:
            raise SelfContainedError(f"compiling the standard library failed:\n{proc.stderr.strip()}")
        archive = tmp / f"python{short}.zip"
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_STORED) as z:
            for _, pyc, _ in sorted(pairs, key=lambda p: p[1]):
                z.writestr(zipfile.ZipInfo(Path(pyc).relative_to(tmp / "pyc").as_posix(), ZIP_TIME),
                           Path(pyc).read_bytes())
        files[f"{lib}/python{short}.zip"] = archive.read_bytes()
        libpython = building_libpython()
        data = _stripped(libpython, tmp)
        for folder in build_paths():
            data = _overwrite(data, folder)
        soname = sysconfig.get_config_var("INSTSONAME") or libpython.name
        files[f"{lib}/{soname}"] = data
        for ext in extensions:
            files[f"{lib}/python{version}/lib-dynload/{ext.name}"] = _stripped(ext, tmp)
        for name, library in libraries.items():
            files[f"{lib}/{name}"] = _stripped(library, tmp)
    licence = stdlib / "LICENSE.txt"
    if licence.is_file():
        files[f"{CARRIED_HOME}/LICENSE.txt"] = licence.read_bytes()
    carried = {rel.rpartition("/")[2] for rel in files}
    for rel, data in files.items():
        for folder in build_paths():
            if folder.encode() in data:
                raise SelfContainedError(f"resources/{rel} names {folder} of the build machine")
        if data[:4] == b"\x7fELF":
            extra = set(elf.needed(data)) - GLIBC - carried
            if extra:
                raise SelfContainedError(f"resources/{rel} needs {sorted(extra)}, which the FMU does not carry")
    return files, f"{lib}/{soname}", blocked


def make_self_contained(fmu: Path, dest: Path) -> Path:
    """Write to ``dest`` (a file; may be ``fmu`` itself) ``fmu`` carrying its interpreter
    (module docstring); returns ``dest``.

    Raises
    ------
    SelfContainedError
        If ``fmu`` does not carry the bundle's runtime, needs more than the standard library, or
        this interpreter cannot be carried (:func:`self_contained_problem`).
    """
    fmu, dest = Path(fmu), Path(dest)
    problem = self_contained_problem()
    if problem:
        raise SelfContainedError(problem)
    from .fmi3 import carries_runtime3

    if carries_runtime(fmu) is None and carries_runtime3(fmu) is None:
        raise SelfContainedError(f"{fmu.name} does not carry the bundle's runtime (built without a C compiler?): "
                                 "pythonfmu's binary cannot start a carried interpreter")
    with zipfile.ZipFile(fmu) as z:
        entries = [(info, z.read(info)) for info in z.infolist()
                   if not info.filename.startswith(f"resources/{CARRIED_HOME}/")]
    by_name = {info.filename: data for info, data in entries}
    if EXTERNAL_DEPENDENCIES in by_name:  # an FMI 3 FMU: what it needs of the machine is now the C library only
        entries = [(info, external_dependencies(True) if info.filename == EXTERNAL_DEPENDENCIES else data)
                   for info, data in entries]
    requires = by_name.get(f"resources/{REQUIRES}", b"").decode().split()
    if requires:
        raise SelfContainedError(f"{fmu.name} imports {', '.join(requires)} beyond the standard library "
                                 f"(resources/{REQUIRES}); a self-contained FMU carries the standard library only")
    record = by_name.get(f"resources/{RECORD}", b"").decode()
    guid = next((line[5:] for line in record.splitlines() if line.startswith("guid=")), "")
    with tempfile.TemporaryDirectory(prefix="suspension-self-contained-") as tmp:
        folder = Path(tmp) / fmu.stem
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        files, library, _ = carried_files(folder / "resources")
        partial = dest.with_name(dest.name + ".partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as out:
            for info, data in entries:
                if info.filename == f"resources/{RECORD}":
                    data = fmu_record(guid, library).encode()
                out.writestr(info, data, zipfile.ZIP_DEFLATED)
            for rel, data in sorted(files.items()):
                info = zipfile.ZipInfo(f"resources/{rel}", ZIP_TIME)
                info.external_attr = (0o755 if ".so" in rel else 0o644) << 16
                out.writestr(info, data, zipfile.ZIP_DEFLATED)
        partial.replace(dest)
    return dest
