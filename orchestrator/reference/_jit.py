"""Compiled clones of the model functions, for the reference simulator.

The model modules (:mod:`plant_fmu.model`) are plain Python so that the FMUs need only
numpy. For thousands of simulations the reference simulator compiles *the same function
objects* with numba: each function is re-created from its code object over a copy of its
module's globals in which the sibling model functions are replaced by their compiled
clones, then wrapped in ``numba.njit``. No equation is written twice, and the FMU never
imports numba.

Without numba (``SUSPENSION_NO_JIT=1`` or numba missing) the plain functions are returned:
results are identical, only slower.
"""

from __future__ import annotations

import hashlib
import os
import sys
import types
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

try:  # numba is a dependency of the project, but keep a pure-Python fallback.
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

# numba-level inlining of the model functions into the kernels: compiling takes about
# 30 s instead of 8 s (once per source version: the result is cached on disk), and the
# compiled simulator runs 60 s of P1 in 0.09 s instead of 0.13 s.
INLINE = "always"
#: Modules whose plain functions may be compiled (scalar model code).
COMPILABLE = ("plant_fmu.model", "controller_fmu.estimator", "controller_fmu.adaptation")
_cache: dict[str, SimpleNamespace] = {}


def _configure_cache_dir() -> None:
    """Keep numba's on-disk cache in a folder keyed by the model and simulator sources.

    numba checks only the time stamp of the file that holds a cached kernel, not of the
    model functions compiled into it; keying the folder by a hash of every source file of
    ``plant_fmu``, ``controller_fmu`` and the reference simulator makes a changed equation compile anew.
    """
    if numba is None or os.environ.get("NUMBA_CACHE_DIR"):
        return
    digest = hashlib.sha256(numba.__version__.encode())
    here = Path(__file__).resolve().parent
    root = here.parents[1]
    for folder in (here, root / "plant_fmu", root / "controller_fmu"):
        for src in sorted(folder.rglob("*.py")):
            digest.update(src.relative_to(root).as_posix().encode())
            digest.update(src.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "adaptive-suspension"
    numba.config.CACHE_DIR = str(base / f"numba-{digest.hexdigest()[:16]}")


_configure_cache_dir()


def jit_enabled() -> bool:
    return numba is not None and os.environ.get("SUSPENSION_NO_JIT", "") in ("", "0")


def compiled(module: ModuleType) -> SimpleNamespace:
    """Namespace of compiled clones of every function defined in ``module``."""
    key = module.__name__
    if key in _cache:
        return _cache[key]
    funcs = {
        name: obj for name, obj in vars(module).items()
        if isinstance(obj, types.FunctionType) and obj.__module__ == module.__name__
    }
    if not jit_enabled():
        ns = SimpleNamespace(**funcs)
    else:
        clone_globals = dict(vars(module))
        # functions imported from other model modules resolve to their compiled clones too
        for name, obj in vars(module).items():
            if (isinstance(obj, types.FunctionType) and obj.__module__ != module.__name__
                    and obj.__module__ in COMPILABLE):
                clone_globals[name] = getattr(compiled(sys.modules[obj.__module__]), obj.__name__)
        clones = {}
        for name, fn in funcs.items():
            clone = types.FunctionType(fn.__code__, clone_globals, name, fn.__defaults__, fn.__closure__)
            clones[name] = numba.njit(cache=True, error_model="numpy", inline=INLINE)(clone)
        clone_globals.update(clones)  # siblings resolve to compiled clones at compile time
        ns = SimpleNamespace(**clones)
    _cache[key] = ns
    return ns


#: Whether this process said that it compiles the simulator (:func:`announce_compile`).
_ANNOUNCED: list[bool] = []


def needs_compile(dispatcher: Any) -> bool:
    """Whether calling the compiled ``dispatcher`` compiles it: not compiled in this process, and
    numba's on-disk cache holds nothing for it (a first run after an install or a change of the
    model sources). False where it cannot tell, and without compilation."""
    if not jit_enabled() or getattr(dispatcher, "signatures", None):
        return False
    try:
        return not dispatcher._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's cache layout is its own: say nothing rather than fail
        return False


def announce_compile(*dispatchers: Any, seconds: str = "15 to 30 s") -> bool:
    """Print one line on stderr before the first compile of the reference simulator in this process
    (where one of ``dispatchers`` is not in numba's cache); True if it did."""
    if _ANNOUNCED or not any(needs_compile(d) for d in dispatchers):
        return False
    _ANNOUNCED.append(True)
    where = numba.config.CACHE_DIR or "numba's cache"
    print(f"suspension: compiling the reference simulator ({seconds}, once: then cached in {where})",
          file=sys.stderr, flush=True)
    return True


def njit(fn=None, **options):
    """``numba.njit`` when compilation is enabled, else the function unchanged."""
    def wrap(f):
        if not jit_enabled():
            return f
        return numba.njit(error_model="numpy", **options)(f)
    return wrap(fn) if fn is not None else wrap


def prange(*args):
    """``numba.prange`` inside compiled kernels, ``range`` otherwise."""
    return range(*args)


if numba is not None:
    prange = numba.prange  # noqa: F811 - numba recognises its own prange only
