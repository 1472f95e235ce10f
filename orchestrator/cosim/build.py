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
* :func:`stale_files` compares a built FMU with what a build from the current sources
  would bundle; :func:`foreign_imports` lists every import of a bundled module that is
  neither the standard library, numpy, pythonfmu nor the FMU's own bundle.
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
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: The packages that run inside FMUs; nothing else of the project is ever bundled.
FMU_PACKAGES = ("plant_fmu", "controller_fmu")
#: What a bundled module may import besides its own bundle and the standard library.
RUNTIME_DEPENDENCIES = ("numpy", "pythonfmu")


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

#: Capability flags: full state get/set and serialisation, constant step only.
OPTIONS = {
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
    "canHandleVariableCommunicationStepSize": False,
}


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


def plan(slave: SlaveScript, root: Path = ROOT) -> Bundle:
    """The bundle a build of ``slave`` from the sources under ``root`` produces."""
    script = root / slave.script
    modules = bundle_modules(script, root)
    sources = [*modules, *bundle_data(modules)]
    digest = hashlib.sha256(slave.model.encode())
    for path in [script, *sources]:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    tag = digest.hexdigest()[:10]
    private = f"_{slave.model}_{tag}"
    module = f"{script.stem}_{tag}"
    files = {f"{private}/__init__.py": (f'"""Private copy of the model packages bundled with {slave.model} '
                                        f'(build {tag})."""\n').encode()}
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
    return Bundle(slave.model, private, module, dict(sorted(files.items())))


# --- build ------------------------------------------------------------------------------

def fmu_path(model: str, dest: Path | None = None) -> Path:
    return (dest or ROOT / "fmus") / f"{model}.fmu"


def build_all(dest: Path | None = None, root: Path = ROOT) -> list[Path]:
    """Rebuild every FMU of :data:`SLAVES` into ``dest`` (default ``fmus/``)."""
    return [build_one(slave, dest, root) for slave in SLAVES]


def build_one(slave: SlaveScript, dest: Path | None = None, root: Path = ROOT) -> Path:
    """Build ``slave`` from the sources under ``root`` into ``dest`` (default ``fmus/``).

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
        partial = Path(tmp) / target.name  # written whole, then moved: never a torn FMU in dest
        proc = subprocess.run([sys.executable, "-I", "-c", _BUILD, str(stage / f"{bundle.module}.py"),
                               str(stage / bundle.private), str(partial), json.dumps(OPTIONS)],
                              capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0 or not partial.is_file():
            raise BuildError(f"pythonfmu could not build {slave.model}:\n{proc.stderr.strip()}")
        shutil.move(str(partial), str(target))
    return target


_BUILD = """
import json, sys
from pythonfmu.builder import FmuBuilder
script, package, out, options = sys.argv[1:5]
FmuBuilder.build_FMU(script, dest=out, project_files=[package], **json.loads(options))
"""


# --- checks of built FMUs ----------------------------------------------------------------

def _our_resources(z: zipfile.ZipFile) -> dict[str, bytes]:
    out = {}
    for name in z.namelist():
        if not name.startswith("resources/") or name.endswith("/"):
            continue
        rel = name[len("resources/"):]
        if rel.startswith("pythonfmu/") or rel == "slavemodule.txt":
            continue  # pythonfmu's own copy and loader note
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
    problems = []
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
    return problems


def foreign_imports(fmu: Path) -> list[str]:
    """Imports in ``fmu``'s bundled modules of anything but the standard library, numpy,
    pythonfmu and the FMU's own private packages: ``file: module``."""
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
