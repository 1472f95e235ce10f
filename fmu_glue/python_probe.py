"""What this Python offers an FMU's native runtime, as ``KEY=VALUE`` lines on stdout.

The runtime (``fmi2_runtime.c``) runs the FMU's copy, ``resources/native-runtime/python-probe.py``,
with each ``python3`` it considers (``$SUSPENSION_FMU_PYTHON``, then ``python3``, ``python3.14``
... ``python3.10`` on ``PATH`` and in the usual places), passing the FMU's
``resources/native-runtime/requires.txt``: the modules beyond the standard library that the FMU
imports, one a line (written by the build from its import scan; empty when the FMU needs the
standard library only). Keys: ``version`` (``3.11``), ``executable``, ``home``
(``sys.base_prefix``), ``library`` (the shared libpython, absent for a Python without one),
``missing`` (the required modules this Python cannot import, ``, ``-separated; absent when it has
them all) and one ``site`` line per site-packages folder on ``sys.path``. Written for any Python
that may be on a user's machine (no f-strings: an old one must still answer with its version),
standard library only.
"""

import os
import sys
import sysconfig


def required(path):
    """The module names of a requires.txt (one a line, blank lines skipped)."""
    try:
        with open(path) as f:
            return [line.strip() for line in f if line.strip()]
    except OSError:
        return []


def lines(requires=()):
    out = ["version=" + ".".join(str(v) for v in sys.version_info[:2]), "executable=" + (sys.executable or ""),
           "home=" + getattr(sys, "base_prefix", sys.prefix)]
    var = sysconfig.get_config_var
    libdir = var("LIBDIR") or ""
    names = [n for n in (var("INSTSONAME"), var("LDLIBRARY")) if n and ".so" in n]
    dirs = [libdir, os.path.join(libdir, var("MULTIARCH") or ""), os.path.join(out[2][5:], "lib")]
    found = [os.path.join(d, n) for n in names for d in dirs if os.path.isfile(os.path.join(d, n))]
    if found:
        out.append("library=" + os.path.realpath(found[0]))
    missing = []
    for name in requires:
        try:
            import importlib.util

            if importlib.util.find_spec(name) is None:
                missing.append(name)
        except Exception:  # noqa: BLE001 - a broken module is no module
            missing.append(name)
    if missing:
        out.append("missing=" + ", ".join(missing))
    out.extend("site=" + p for p in sys.path if os.path.basename(p) in ("site-packages", "dist-packages"))
    return out


if __name__ == "__main__":
    sys.stdout.write("\n".join(lines(required(sys.argv[1]) if len(sys.argv) > 1 else ())) + "\n")
