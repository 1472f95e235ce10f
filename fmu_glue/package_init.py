"""Private copy of the model packages bundled with one FMU (this file is its ``__init__``).

``suspension build-fmus`` copies this file into every FMU as the ``__init__.py`` of the
FMU's private top-level package (``_<Model>_<digest>``). It runs inside the FMU, in whatever
host loads it, with the standard library only.

Where the build compiled a model module (Cython), its binaries lie in ``_native/<platform>/``:
one for the CPython that built the FMU (its own ABI, the fastest) and one for the limited
API (``abi3``: every CPython from 3.9 on). On import of such a module this file loads the
first binary that the running interpreter accepts, in the order of its extension suffixes;
when there is none, or none loads (another platform, an older Python, a damaged file), the
plain Python module is imported instead, with the same results. So is a ``.py`` edited after
the build (its sha256 differs from the one the binary was compiled from, ``BUILD.json``):
an edit of the bundled source always takes effect. :data:`NATIVE` records
what each compiled module became and why. ``SUSPENSION_FMU_PURE_PYTHON=1`` in the
environment forces the plain modules.
"""

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
import sysconfig

#: Environment variable that makes every FMU of the bundle run its plain Python modules.
PURE_PYTHON_ENV = "SUSPENSION_FMU_PURE_PYTHON"
#: module name (inside this package, e.g. ``plant_fmu.model``) -> "compiled" or "plain Python (why)"
NATIVE = {}

_HERE = os.path.dirname(os.path.abspath(__file__))
_PREFIX = __name__ + "."


def native_dir():
    """Folder of this platform's compiled modules (it may not exist)."""
    return os.path.join(_HERE, "_native", sysconfig.get_platform())


def _binaries(rel):
    """This platform's binaries of ``rel`` that the running interpreter may load, best first."""
    base = os.path.join(native_dir(), *rel.split("."))
    return [base + suffix for suffix in importlib.machinery.EXTENSION_SUFFIXES if os.path.isfile(base + suffix)]


def _compiled_modules():
    """The modules the build compiled (``_native/modules.txt``, one per line)."""
    try:
        with open(os.path.join(_HERE, "_native", "modules.txt"), encoding="utf-8") as f:
            return {line.strip() for line in f if line.strip()}
    except OSError:
        return set()


_COMPILED = _compiled_modules()


def _build_record():
    """sha256 of the .py each of this platform's binaries was compiled from (``BUILD.json``)."""
    try:
        with open(os.path.join(native_dir(), "BUILD.json"), encoding="utf-8") as f:
            return {name: m["py_sha256"] for name, m in json.load(f)["modules"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


_COMPILED_FROM = _build_record() if _COMPILED else {}


def _source_sha256(rel):
    try:
        with open(os.path.join(_HERE, *rel.split(".")) + ".py", "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return None


class _Loaded(importlib.abc.Loader):
    """Hands the import system a module that is already executed."""

    def __init__(self, module):
        self._module = module

    def create_module(self, spec):
        return self._module

    def exec_module(self, module):
        pass


class _NativeFinder(importlib.abc.MetaPathFinder):
    """Finds this package's compiled modules; declines (so the .py is imported) when one cannot load."""

    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith(_PREFIX) or fullname[len(_PREFIX):] not in _COMPILED:
            return None
        if getattr(sys.modules.get(__name__), "__file__", None) != __file__:
            return None  # another copy of this package (same name, other folder) is the imported one
        rel = fullname[len(_PREFIX):]
        binaries = _binaries(rel)
        if not binaries:
            NATIVE[rel] = f"plain Python (no compiled module for {sysconfig.get_platform()} and this Python)"
            return None
        if os.environ.get(PURE_PYTHON_ENV, "") not in ("", "0"):
            NATIVE[rel] = f"plain Python ({PURE_PYTHON_ENV} is set)"
            return None
        if _COMPILED_FROM.get(rel) != _source_sha256(rel):
            NATIVE[rel] = "plain Python (the .py is not the one the binary was compiled from: edited after the build?)"
            return None
        failures = []
        for binary in binaries:
            spec = importlib.util.spec_from_file_location(fullname, binary)
            try:
                module = importlib.util.module_from_spec(spec)  # loads the binary: a wrong ABI fails here
                sys.modules[fullname] = module
                spec.loader.exec_module(module)
            except Exception as exc:  # noqa: BLE001 - any failure means: try the next, then the plain module
                failures.append(f"{os.path.basename(binary)}: {type(exc).__name__}: {exc}")
                continue
            finally:
                sys.modules.pop(fullname, None)  # the import system puts it back from the spec below
            NATIVE[rel] = f"compiled ({os.path.basename(binary)})"
            return importlib.util.spec_from_file_location(fullname, binary, loader=_Loaded(module))
        NATIVE[rel] = f"plain Python (the compiled module did not load: {'; '.join(failures)})"
        return None


# one finder per package name: a copy of this package imported again (another folder, same name)
# replaces the finder of the copy before it
sys.meta_path[:] = [f for f in sys.meta_path if getattr(f, "prefix", None) != _PREFIX]
_finder = _NativeFinder()
_finder.prefix = _PREFIX
sys.meta_path.insert(0, _finder)
