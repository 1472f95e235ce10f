"""What this Python offers an FMU's native runtime, as ``KEY=VALUE`` lines on stdout.

``suspension build-fmus`` runs it with the building interpreter and stores its output in every
FMU as ``resources/native-runtime/build.txt`` (with the FMU's guid); the runtime
(``fmi2_runtime.c``) runs the copy in ``resources/native-runtime/python-probe.py`` with a
``python3`` it considers (``$SUSPENSION_FMU_PYTHON``, ``python3`` on ``PATH``). Keys:
``version`` (``3.11``), ``executable``, ``home`` (``sys.base_prefix``), ``library`` (the shared
libpython, absent for a Python without one), ``numpy`` (the folder numpy is imported from,
absent without numpy) and one ``site`` line per site-packages folder on ``sys.path``.
Written for any Python that may be on a user's ``PATH`` (no f-strings), standard library only.
"""

import os
import sys
import sysconfig


def lines():
    out = ["version=" + ".".join(str(v) for v in sys.version_info[:2]), "executable=" + (sys.executable or ""),
           "home=" + getattr(sys, "base_prefix", sys.prefix)]
    var = sysconfig.get_config_var
    libdir = var("LIBDIR") or ""
    names = [n for n in (var("INSTSONAME"), var("LDLIBRARY")) if n and ".so" in n]
    dirs = [libdir, os.path.join(libdir, var("MULTIARCH") or ""), os.path.join(out[2][5:], "lib")]
    found = [os.path.join(d, n) for n in names for d in dirs if os.path.isfile(os.path.join(d, n))]
    if found:
        out.append("library=" + os.path.realpath(found[0]))
    try:
        import importlib.util

        spec = importlib.util.find_spec("numpy")
        if spec is not None and spec.origin:
            out.append("numpy=" + os.path.dirname(os.path.dirname(os.path.abspath(spec.origin))))
    except Exception:  # noqa: BLE001 - a broken numpy is no numpy
        pass
    out.extend("site=" + p for p in sys.path if os.path.basename(p) in ("site-packages", "dist-packages"))
    return out


if __name__ == "__main__":
    sys.stdout.write("\n".join(lines()) + "\n")
