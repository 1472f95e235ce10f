"""Build every FMU of the bundle into ``fmus/`` with pythonfmu (``suspension build-fmus``).

What an FMU carries is derived from its slave script, not from a hand list:

* :func:`bundle_modules` follows the script's imports (at any depth, lazy ones included)
  through the FMU-side packages ``plant_fmu`` and ``controller_fmu``, with every parent
  package's ``__init__`` (it runs on import); a bundled module's data files are the
  ``data/*.json`` files whose names it spells out.
* The packages go into the FMU under a name private to the build,
  ``_<Model>_<digest>.plant_fmu`` and so on, and the slave script becomes
  ``<script>_<digest>.py``; the digest is a hash of what is bundled. All pythonfmu FMUs in
  one process share one interpreter and one ``sys.modules``: private names make each FMU
  run the code it carries, whatever else is loaded (the installed project, another FMU of
  the bundle, another version of the bundle).
* A bundled module with a ``.pxd`` beside it (static types for Cython's pure-Python mode)
  is also compiled into ``_native/<platform>/`` of the private package, twice: for the
  building CPython's own ABI (fastest) and for the limited API (``abi3``: every CPython
  from 3.9 on). The FMU imports the binary
  where it loads and the plain ``.py`` everywhere else (``fmu_glue/package_init.py``); the
  results are the same. Without Cython or a C compiler the build warns and the FMUs run
  their plain modules.
* the bundle's own FMI runtime replaces pythonfmu's linux64 binary where a C compiler is at
  hand (:mod:`.runtime`; the model description then says ``needsExecutionTool="false"``: the
  binary finds its Python itself), and the FMU's documentation is generated (:mod:`.documentation`);
* no path of the build machine goes into an FMU: the compiled modules are linked without a run
  path and compiled with the staging folder mapped away (``-ffile-prefix-map``), the pycs name
  their sources relative to ``resources/``, the runtime's record holds no path;
* ``--self-contained`` (:mod:`.selfcontained`) adds the building interpreter to each FMU, so that
  it runs where no Python is installed;
* :mod:`.freshness` compares a built FMU with what a build from the current sources would
  bundle (:func:`~orchestrator.fmubuild.freshness.stale_files`) and lists its foreign imports.
"""

from __future__ import annotations

import ast
import hashlib
import json
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from fmu_glue.declarations import CAPABILITIES

from .runtime import (  # noqa: F401 - the runtime's names, also the build's
    RECORD,
    REQUIRES,
    RUNTIME_CFLAGS,
    RUNTIME_DIR,
    RUNTIME_PROBE,
    RUNTIME_SOURCE,
    carries_runtime,
    fmu_record,
    install_runtime,
    pythonfmu_binary,
    required_modules,
    runtime_binary,
    runtime_problem,
    runtime_version,
    with_pythonfmu_binary,
)

ROOT = Path(__file__).resolve().parents[2]

#: The packages that run inside FMUs; nothing else of the project is ever bundled.
FMU_PACKAGES = ("plant_fmu", "controller_fmu", "fmu_glue")
#: What a bundled module may import besides its own bundle and the standard library: pythonfmu, whose
#: pure-Python package every FMU carries (no numpy, nothing else third-party).
RUNTIME_DEPENDENCIES = ("pythonfmu",)


@dataclass(frozen=True)
class SlaveScript:
    script: str  # path from the project root
    model: str  # class name = model identifier = FMU file stem


SLAVES = (
    SlaveScript("plant_fmu/slaves/quarter_car_plant.py", "QuarterCarPlant"),
    SlaveScript("plant_fmu/slaves/linear_motor_actuator.py", "LinearMotorActuator"),
    SlaveScript("plant_fmu/slaves/road_profile.py", "RoadProfile"),
    SlaveScript("controller_fmu/slaves/adaptive_suspension_controller.py", "AdaptiveSuspensionController"),
    SlaveScript("controller_fmu/slaves/suspension_estimator.py", "SuspensionEstimator"),
)

#: Oldest CPython the compiled modules load in (the limited API they are built against).
LIMITED_API = (3, 9)
#: Text of every FMU's private top-level ``__init__.py``: the loader of compiled modules.
PACKAGE_INIT = ROOT / "fmu_glue" / "package_init.py"


class BuildError(RuntimeError):
    """A slave's imports cannot be bundled (a module outside the FMU packages, say)."""


# --- what a slave imports ---------------------------------------------------------------

def _module_file(name: str, root: Path) -> Path | None:
    """The source file of a dotted module name inside the FMU packages, or None."""
    parts = name.split(".")
    if parts[0] not in FMU_PACKAGES:
        return None
    base = root.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _package_of(path: Path, root: Path) -> list[str]:
    return list(path.relative_to(root).parts[:-1])


def _imported_names(path: Path, root: Path) -> set[str]:
    """Every absolute module name ``path`` imports (relative imports resolved), at any depth."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    inside = path.resolve().is_relative_to(root.resolve())
    pkg = _package_of(path, root) if inside else []
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if not inside:
                    raise BuildError(f"{path}: relative import outside the project packages")
                base = pkg[: len(pkg) - node.level + 1] if node.level > 1 else pkg
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            names.add(mod)
            # "from package import submodule" imports the submodule
            names.update(f"{mod}.{a.name}" for a in node.names if a.name != "*")
    return {n for n in names if n}


def bundle_modules(script: Path, root: Path = ROOT) -> list[Path]:
    """Source files of the FMU packages that ``script`` needs at run time, sorted."""
    found: set[Path] = set()
    todo = [script]
    seen_scripts: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen_scripts:
            continue
        seen_scripts.add(path)
        for name in _imported_names(path, root):
            parts = name.split(".")
            if parts[0] not in FMU_PACKAGES:
                continue
            for i in range(1, len(parts) + 1):  # parent packages run their __init__ on import
                f = _module_file(".".join(parts[:i]), root)
                if f is None:
                    if i < len(parts) or _module_file(".".join(parts[:-1]), root) is None:
                        raise BuildError(f"{path}: imports {name}, which is not a module of {', '.join(FMU_PACKAGES)}")
                    continue  # "from pkg import name" where name is not a module
                if f not in found:
                    found.add(f)
                    todo.append(f)
    return sorted(found)


def bundle_data(modules: list[Path]) -> list[Path]:
    """The ``data/*.json`` files beside a bundled module that the module names in its code."""
    files: set[Path] = set()
    for path in modules:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.endswith(".json"):
                candidate = path.parent / "data" / node.value
                if candidate.is_file():
                    files.add(candidate)
    return sorted(files)


# --- private names ----------------------------------------------------------------------

_IMPORT = re.compile(rf"^(\s*)(from|import)\s+({'|'.join(FMU_PACKAGES)})\b", re.M)


def _rewrite(source: bytes, private: str) -> bytes:
    text = source.decode("utf-8")

    def sub(m: re.Match) -> str:
        if m.group(2) == "import":
            raise BuildError(f"'import {m.group(3)}…' cannot be renamed; use 'from {m.group(3)}… import …'")
        return f"{m.group(1)}from {private}.{m.group(3)}"

    return _IMPORT.sub(sub, text).encode("utf-8")


@dataclass(frozen=True)
class Bundle:
    """What one FMU carries: ``files`` maps a path inside ``resources/`` to its bytes."""

    model: str
    private: str  # the private top-level package
    module: str  # the slave script's module name
    files: dict[str, bytes]
    #: modules compiled too, inside the private package (``plant_fmu.model``), with their ``.pxd`` bytes
    native: dict[str, bytes] = field(default_factory=dict)


def plan(slave: SlaveScript, root: Path = ROOT) -> Bundle:
    """The bundle a build of ``slave`` from the sources under ``root`` produces."""
    script = root / slave.script
    modules = bundle_modules(script, root)
    pxds = [m.with_suffix(".pxd") for m in modules if m.with_suffix(".pxd").is_file()]
    sources = [*modules, *bundle_data(modules)]
    digest = hashlib.sha256(slave.model.encode())
    for path in [script, *sources, *pxds]:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    digest.update(b"__init__\0" + PACKAGE_INIT.read_bytes())
    tag = digest.hexdigest()[:10]
    private = f"_{slave.model}_{tag}"
    module = f"{script.stem}_{tag}"
    files = {f"{private}/__init__.py": PACKAGE_INIT.read_bytes()}
    native = {".".join(p.relative_to(root).with_suffix("").parts): p.read_bytes() for p in pxds}
    if native:
        files[f"{private}/_native/modules.txt"] = "".join(f"{m}\n" for m in sorted(native)).encode()
    for path in sources:
        data = path.read_bytes()
        files[f"{private}/{path.relative_to(root).as_posix()}"] = (
            _rewrite(data, private) if path.suffix == ".py" else data)
    # every package on the way down needs its __init__ even when nothing imports it by name
    for key in [k for k in files if k.endswith(".py")]:
        parts = key.split("/")[1:-1]
        for i in range(1, len(parts) + 1):
            init = "/".join([private, *parts[:i], "__init__.py"])
            if init not in files:
                files[init] = _rewrite((root.joinpath(*parts[:i]) / "__init__.py").read_bytes(), private)
    files[f"{module}.py"] = _rewrite(script.read_bytes(), private)
    return Bundle(slave.model, private, module, dict(sorted(files.items())), dict(sorted(native.items())))


# --- build ------------------------------------------------------------------------------

def fmu_path(model: str, dest: Path | None = None) -> Path:
    return (dest or ROOT / "fmus") / f"{model}.fmu"


def build_all(dest: Path | None = None, root: Path = ROOT, fmi: tuple[int, ...] = (2, 3),
              self_contained: bool = False) -> list[Path]:
    """Rebuild every FMU of :data:`SLAVES` into ``dest`` (default ``fmus/``) for the FMI versions ``fmi``:
    FMI 2 into ``dest``, FMI 3 into ``dest/fmi3/`` (made from an FMI 2 build of the same sources,
    :mod:`.fmi3`). With ``self_contained`` each carries the building interpreter
    (:func:`~orchestrator.fmubuild.selfcontained.make_self_contained`)."""
    problem = native_toolchain_problem()
    if problem:
        print(f"warning: {problem}: the FMUs carry their plain Python model modules only (slower, same results)",
              file=sys.stderr)
    runtime = runtime_problem()
    if runtime:
        print(f"warning: {runtime}: the FMUs keep pythonfmu's linux64 binary (docs/hosts.md, \"Which runtime\")",
              file=sys.stderr)
    if self_contained:
        from .selfcontained import SelfContainedError, self_contained_problem

        why = self_contained_problem()
        if why:
            raise SelfContainedError(f"--self-contained: {why}")

    def fmi2(slave, into):
        fmu = build_one(slave, into, root, native=problem is None)
        if self_contained:
            from .selfcontained import make_self_contained

            fmu = make_self_contained(fmu, fmu)
        return fmu

    if 3 not in fmi:
        return [fmi2(slave, dest) for slave in SLAVES]
    from .fmi3 import FMI3_DIR, fmi3_from_fmi2, runtime3_binary

    binary = runtime3_binary()
    if binary is None and 2 not in fmi:
        raise BuildError("the FMI 3 runtime cannot be compiled here (see the warning): no FMI 3 FMUs")
    if binary is None:  # the FMI 2 FMUs run on pythonfmu's binary; FMI 3 has no such fallback (warned)
        return [fmi2(slave, dest) for slave in SLAVES]
    dest3 = Path(dest or root / "fmus") / FMI3_DIR
    out = []
    with tempfile.TemporaryDirectory(prefix="suspension-fmi2-") as tmp:
        for slave in SLAVES:
            fmu2 = fmi2(slave, dest if 2 in fmi else Path(tmp))
            out += [fmu2] if 2 in fmi else []
            out.append(fmi3_from_fmi2(fmu2, slave.script, slave.model, dest3, binary, root))
    return out


def native_toolchain_problem() -> str | None:
    """Why the model modules cannot be compiled here (no Cython, no setuptools, no C compiler), or None."""
    import importlib.util
    import sysconfig

    for module, extra in (("Cython", "Cython"), ("setuptools", "setuptools")):
        if importlib.util.find_spec(module) is None:
            return f"{extra} is not installed (pip install '.[build]')"
    if sys.platform != "win32":
        cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
        if shutil.which(cc) is None and shutil.which("cc") is None:
            return f"no C compiler ({cc}) on the PATH"
    return None


def build_one(slave: SlaveScript, dest: Path | None = None, root: Path = ROOT, native: bool | None = None) -> Path:
    """Build ``slave`` from the sources under ``root`` into ``dest`` (default ``fmus/``), its model
    modules compiled too when ``native`` (default: when :func:`native_toolchain_problem` finds none).

    pythonfmu runs in a fresh interpreter: it imports the script it packs, and in a process
    that has loaded FMUs the name ``pythonfmu`` may resolve to an FMU's embedded copy, which
    lacks the binaries.
    """
    dest = Path(dest or root / "fmus")
    dest.mkdir(parents=True, exist_ok=True)
    bundle = plan(slave, root)
    target = dest / f"{slave.model}.fmu"
    with tempfile.TemporaryDirectory(prefix="suspension-bundle-") as tmp:
        stage = Path(tmp) / "stage"
        for rel, data in bundle.files.items():
            (stage / rel).parent.mkdir(parents=True, exist_ok=True)
            (stage / rel).write_bytes(data)
        if native is None:
            native = native_toolchain_problem() is None
        if bundle.native and native:
            compile_native(bundle, stage, Path(tmp) / "native")
        partial = Path(tmp) / target.name  # written whole, then moved: never a torn FMU in dest
        runtime = runtime_binary()
        # the bundle's runtime finds a Python itself: the FMU needs no tool beside it (pythonfmu's
        # binary needs its host's interpreter set up, pythonfmu's default)
        options = {**CAPABILITIES, "needsExecutionTool": runtime is None}
        proc = subprocess.run([sys.executable, "-I", "-c", _BUILD, str(stage / f"{bundle.module}.py"),
                               str(stage / bundle.private), str(partial), json.dumps(options)],
                              capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0 or not partial.is_file():
            raise BuildError(f"pythonfmu could not build {slave.model}:\n{proc.stderr.strip()}")
        from orchestrator.fmubuild.documentation import add_documentation  # documentation/ and model.png, generated

        add_documentation(partial, slave.script, slave.model, root, _digest_of(bundle))
        if runtime is not None:
            install_runtime(partial, slave.model, runtime)
        from orchestrator.fmubuild.bytecode import add_bytecode  # loading the FMU compiles nothing

        add_bytecode(partial)  # last: every .py is in place
        shutil.move(str(partial), str(target))
    return target


def native_platform() -> str:
    """Name of this platform's folder of compiled modules (``sysconfig.get_platform()``)."""
    import sysconfig

    return sysconfig.get_platform()


def compile_native(bundle: Bundle, stage: Path, work: Path) -> list[str]:
    """Compile the bundle's native modules into ``<private>/_native/<platform>/`` of ``stage``.

    Returns the compiled module names. Without Cython or a working C compiler it warns on
    stderr and returns []: the FMU then runs its plain modules (slower, same results).
    """
    pkg = stage / bundle.private
    for name, pxd in bundle.native.items():
        (pkg / Path(*name.split("."))).with_suffix(".pxd").write_bytes(_rewrite(pxd, bundle.private))
    work.mkdir(parents=True, exist_ok=True)
    out = work / "lib"
    api = f"0x{LIMITED_API[0]:02X}{LIMITED_API[1]:02X}0000"
    names = [f"{bundle.private}.{n}" for n in bundle.native]
    proc = subprocess.run([sys.executable, "-I", "-c", _COMPILE, str(stage), str(out), str(work / "tmp"), api, *names],
                          capture_output=True, text=True, cwd=stage)
    for name in bundle.native:  # the .pxd is build input only
        (pkg / Path(*name.split("."))).with_suffix(".pxd").unlink()
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-5:])
        print(f"warning: {bundle.model}: compiled modules not built, the FMU runs plain Python (slower, same "
              f"results):\n{tail}", file=sys.stderr)
        return []
    dest = pkg / "_native" / native_platform()
    built = []
    for name in bundle.native:
        parts = [bundle.private, *name.split(".")]
        found = sorted((out.joinpath(*parts[:-1])).glob(parts[-1] + ".*"))
        found = [f for f in found if f.suffix in (".so", ".pyd")]
        if len(found) != 2:  # this Python's own ABI and abi3
            raise BuildError(f"{bundle.model}: compiling {name} gave {[f.name for f in found]}")
        for f in found:
            target = dest.joinpath(*name.split(".")[:-1]) / f.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(f, target)
        built.append(name)
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    info.update({"limited_api": "{}.{}".format(*LIMITED_API), "modules": {
        n: {"py_sha256": hashlib.sha256((pkg / Path(*n.split("."))).with_suffix(".py").read_bytes()).hexdigest(),
            "pxd_sha256": hashlib.sha256(bundle.native[n]).hexdigest()} for n in built}})
    (dest / "BUILD.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return built


# Cython's pure-Python mode over the staged (renamed) modules, limited API, no debug info; no contraction of a
# multiply and an add into one fused operation (-ffp-contract=off) and no fast-math, so the compiled module
# rounds as the plain one does; no path of the build machine: the staging folder mapped to ".", the
# interpreter's run path (a pyenv or conda Python links its extensions with -Wl,-rpath,<its lib>) left out
# of the link.
_COMPILE = """
import json, os, sys, sysconfig
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
import Cython
from Cython.Build import cythonize
stage, out, tmp, api, names = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:]
flags = ["/fp:precise"] if os.name == "nt" else ["-g0", "-O2", "-ffp-contract=off", "-fno-fast-math",
                                                 "-ffile-prefix-map=" + stage + "=.", "-ffile-prefix-map=" + tmp + "=."]
class build_ext_here(build_ext):
    def build_extensions(self):
        link = getattr(self.compiler, "linker_so", None)
        if link:
            self.compiler.linker_so = [a for a in link if not a.startswith(("-Wl,-rpath", "-Wl,-R"))]
        super().build_extensions()
sources = {n: os.path.join(*n.split(".")) + ".py" for n in names}
for limited in (False, True):  # this interpreter's own ABI, then abi3 (the same C, another macro)
    exts = [Extension(n, [src], define_macros=[("Py_LIMITED_API", api)] if limited else [], py_limited_api=limited,
                      extra_compile_args=flags) for n, src in sources.items()]
    exts = cythonize(exts, language_level=3, quiet=True, build_dir=os.path.join(tmp, "c"),
                     compiler_directives={"embedsignature": False})  # Python semantics: bounds, wraparound, division
    setup(name="native", ext_modules=exts, cmdclass={"build_ext": build_ext_here},
          script_args=["-q", "build_ext", "--build-lib", out, "--build-temp",
                       os.path.join(tmp, "abi3" if limited else "own")])
print(json.dumps({"cython": Cython.__version__, "built_with_python": sys.version.split()[0],
                  "platform": sysconfig.get_platform()}))
"""

_BUILD = """
import json, sys
from pythonfmu.builder import FmuBuilder
script, package, out, options = sys.argv[1:5]
FmuBuilder.build_FMU(script, dest=out, project_files=[package], **json.loads(options))
"""


def _digest_of(bundle: Bundle) -> str:
    """The digest of what ``bundle`` carries: the tag of its private package name."""
    return bundle.private.rpartition("_")[2]
