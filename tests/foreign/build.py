"""Build and drive the foreign (non-Python) FMI 2 pieces of tests/foreign with ``cc``.

* :func:`compile_gain_fmu` -- ``gain_controller.c`` + ``GainController_modelDescription.xml``
  -> ``GainController.fmu`` (a hand-written C FMU, not pythonfmu).
* :func:`compile_host` -- ``host.c`` -> ``host``, a tiny C co-simulation master.
* :func:`python_host_env` -- the environment variables a C host needs to run an FMU that
  carries pythonfmu's own binary (the bundle's FMUs carry their own runtime and need none).
* :func:`run_host` -- run ``host`` on an FMU, value references looked up with fmpy; returns a
  pandas DataFrame of its CSV.

Both C files compile against fmpy's bundled FMI 2 headers (``fmpy/c-code``).  Linux only
(``binaries/linux64``).  Run ``python tests/foreign/build.py OUTDIR`` to build both into
OUTDIR and print the shell variables of :func:`python_host_env`.
"""

from __future__ import annotations

import io
import os
import re
import shlex
import shutil
import site
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
GAIN_SOURCE = HERE / "gain_controller.c"
GAIN_MODEL_DESCRIPTION = HERE / "GainController_modelDescription.xml"
HOST_SOURCE = HERE / "host.c"
GAIN_MODEL_IDENTIFIER = "GainController"
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic")


class BuildError(RuntimeError):
    """``cc`` failed (or warned, with ``werror``); the message holds its output."""


class HostError(RuntimeError):
    """The C host exited non-zero.  ``returncode`` (negative: killed by that signal),
    ``stdout``, ``stderr`` and ``args`` are kept for inspection."""

    def __init__(self, returncode: int, args: Sequence[str], stdout: str, stderr: str):
        self.returncode = returncode
        self.args_ = list(args)
        self.stdout = stdout
        self.stderr = stderr
        super().__init__(f"host exited with {returncode}: {stderr.strip()[-2000:]}")


def fmi2_headers() -> Path:
    """fmpy's directory of FMI headers (fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h)."""
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    for name in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        if not (path / name).is_file():
            raise BuildError(f"fmpy has no {name} in {path}")
    return path


def _cc() -> str:
    cc = os.environ.get("CC") or shutil.which("cc")
    if not cc:
        raise BuildError("no C compiler: neither $CC nor cc on PATH")
    return cc


def _compile(args: Sequence[str], werror: bool) -> None:
    cmd = [*shlex.split(_cc()), *WARNINGS, *(["-Werror"] if werror else []), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or (werror and proc.stderr.strip()):
        raise BuildError(f"{shlex.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}")


def _guid_of_source() -> str:
    m = re.search(r'^#define GAIN_GUID "([^"]+)"', GAIN_SOURCE.read_text(), re.MULTILINE)
    if not m:
        raise BuildError(f"no GAIN_GUID in {GAIN_SOURCE}")
    return m.group(1)


def compile_gain_fmu(dest_dir: str | os.PathLike, *, werror: bool = True) -> Path:
    """Compile gain_controller.c and zip it with its modelDescription.xml into
    ``dest_dir/GainController.fmu``; returns that path.

    Raises :class:`BuildError` when the guid of the XML differs from GAIN_GUID in the C
    source, when the XML's modelIdentifier is not GainController, or when cc fails (or
    warns, with ``werror``).
    """
    if not sys.platform.startswith("linux"):
        raise BuildError("only binaries/linux64 is built")
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    xml = GAIN_MODEL_DESCRIPTION.read_bytes()
    root = ET.fromstring(xml)
    guid = root.get("guid")
    if guid != _guid_of_source():
        raise BuildError(f"guid {guid!r} of {GAIN_MODEL_DESCRIPTION.name} differs from GAIN_GUID "
                         f"{_guid_of_source()!r} of {GAIN_SOURCE.name}")
    cs = root.find("CoSimulation")
    if cs is None or cs.get("modelIdentifier") != GAIN_MODEL_IDENTIFIER:
        raise BuildError(f"{GAIN_MODEL_DESCRIPTION.name} must declare CoSimulation/@modelIdentifier="
                         f"{GAIN_MODEL_IDENTIFIER}")
    fmu = dest / f"{GAIN_MODEL_IDENTIFIER}.fmu"
    with tempfile.TemporaryDirectory(prefix="gain_fmu_") as tmp:
        so = Path(tmp) / f"{GAIN_MODEL_IDENTIFIER}.so"
        _compile(["-O2", "-shared", "-fPIC", "-I", str(fmi2_headers()), str(GAIN_SOURCE),
                  "-o", str(so), "-lm"], werror)
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            z.write(so, f"binaries/linux64/{GAIN_MODEL_IDENTIFIER}.so")
    return fmu


def compile_host(dest_dir: str | os.PathLike, *, werror: bool = True) -> Path:
    """Compile host.c into the executable ``dest_dir/host`` (linked with -ldl -lm); returns it."""
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    exe = dest / "host"
    _compile(["-O2", "-I", str(fmi2_headers()), str(HOST_SOURCE), "-o", str(exe), "-ldl", "-lm"], werror)
    return exe


def libpython() -> Path:
    """The shared libpython of the running interpreter (sysconfig LIBDIR/LDLIBRARY, else
    INSTSONAME and the multiarch directory).  Raises FileNotFoundError for a Python that
    was built without one (Py_ENABLE_SHARED = 0): such a Python cannot be preloaded."""
    cv = sysconfig.get_config_var
    names = [n for n in (cv("LDLIBRARY"), cv("INSTSONAME")) if n and ".so" in n]
    dirs = [d for d in (cv("LIBDIR"), os.path.join(cv("LIBDIR") or "", cv("MULTIARCH") or ""),
                        os.path.join(sys.base_prefix, "lib"), cv("LIBPL")) if d]
    for d in dirs:
        for n in names:
            p = Path(d) / n
            if p.is_file():
                return p.absolute()
    import ctypes.util

    found = ctypes.util.find_library(f"python{sys.version_info.major}.{sys.version_info.minor}")
    if found:
        for d in ("/lib", "/usr/lib", *dirs):
            p = Path(d) / found
            if p.is_file():
                return p.absolute()
    raise FileNotFoundError(f"no shared libpython for {sys.executable} (looked for {names} in {dirs})")


def python_host_env() -> dict[str, str]:
    """The variables a C host needs to run a pythonfmu (0.7) FMU with this interpreter.

    Found by experiment with tests/foreign/host.c on the committed FMUs (README.md there):

    * ``LD_PRELOAD`` -- the shared libpython.  The FMU's .so is not linked against
      libpython (no DT_NEEDED), so without it dlopen fails: ``undefined symbol:
      _Py_NoneStruct``.  Any LD_PRELOAD already set is kept after it.
    * ``PYTHONHOME`` -- ``sys.base_prefix``.  The embedded interpreter otherwise derives its
      prefix from the first ``python3`` on PATH: with ``/usr/bin`` before pyenv it took
      Debian's /usr/lib/python3.11 (another 3.11 patch release) and numpy's C extension failed
      to import ("PyCapsule_Import could not import module datetime").
    * ``PYTHONPATH`` -- this interpreter's site-packages (a venv's are not found from a C
      host), so numpy and friends import; any PYTHONPATH already set follows them.  The
      FMU's own resources directory still comes first on sys.path (pythonfmu inserts it).
    """
    env = {}
    preload = os.environ.get("LD_PRELOAD", "")
    env["LD_PRELOAD"] = str(libpython()) + (" " + preload if preload else "")
    env["PYTHONHOME"] = sys.base_prefix
    paths = [*site.getsitepackages()]
    if site.ENABLE_USER_SITE and site.getusersitepackages():
        paths.append(site.getusersitepackages())
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


def _real(md, name: str, causalities: Sequence[str] | None, what: str) -> int:
    for v in md.modelVariables:
        if v.name == name:
            if v.type != "Real":
                raise ValueError(f"{what} {name!r} is {v.type}: the host handles Real variables only")
            if causalities is not None and v.causality not in causalities:
                raise ValueError(f"{what} {name!r} has causality {v.causality!r}, not {' or '.join(causalities)}")
            return int(v.valueReference)
    raise KeyError(f"{md.modelName} has no variable {name!r}")


def host_command(host: str | os.PathLike, unzipdir: str | os.PathLike, md, stop_time: float, step: float, *,
                 outputs: Sequence[str], inputs: Mapping[str, float] | None = None,
                 parameters: Mapping[str, float] | None = None, log: bool = False,
                 resources: str | None = None, exit_fast: bool = False, extra: Sequence[str] = ()) -> list[str]:
    """The argv of ``host`` for an FMU extracted to ``unzipdir`` whose model description
    (fmpy) is ``md``.  See :func:`run_host` for the arguments."""
    if md.coSimulation is None:
        raise ValueError(f"{md.modelName} is not a co-simulation FMU")
    cmd = [str(host), str(unzipdir), md.coSimulation.modelIdentifier, md.guid, repr(float(stop_time)),
           repr(float(step))]
    for name, value in (parameters or {}).items():
        cmd += ["--set", f"{_real(md, name, None, 'start value')}={float(value)!r}"]
    for name, value in (inputs or {}).items():
        cmd += ["--in", f"{_real(md, name, ('input',), 'input')}={float(value)!r}"]
    for name in outputs:
        if not re.fullmatch(r"[^,\s\"]+", name):
            raise ValueError(f"output name {name!r} cannot be a CSV header here")
        cmd += ["--out", f"{_real(md, name, None, 'output')}={name}"]
    if log:
        cmd.append("--log")
    if resources is not None:
        cmd += ["--resources", resources]
    if exit_fast:
        cmd.append("--exit-fast")
    return [*cmd, *extra]


def run_host(host: str | os.PathLike, fmu_path: str | os.PathLike, stop_time: float, step: float, *,
             outputs: Sequence[str], inputs: Mapping[str, float] | None = None,
             parameters: Mapping[str, float] | None = None, env: Mapping[str, str | None] | None = None,
             log: bool = True, resources: str | None = None, exit_fast: bool = False,
             unzipdir: str | os.PathLike | None = None, timeout: float = 300.0, bare_env: bool = False,
             extra: Sequence[str] = ()):
    """Run the C ``host`` on ``fmu_path`` from 0 to ``stop_time`` with constant ``step``.

    outputs     Real variables to record, by name (columns of the result after ``time``)
    inputs      constant Real inputs {name: value}, set before initialization and before every step
    parameters  Real start values {name: value}, set before fmi2EnterInitializationMode
    env         changes to os.environ for the host: ``{**os.environ, **env}``, a value of None
                removing that variable (pass :func:`python_host_env` for an FMU with pythonfmu's
                own binary; the bundle's runtime needs nothing)
    bare_env    start from an empty environment instead of os.environ (``env -i``)
    log         instantiate with loggingOn (pythonfmu 0.7 reports even fatal errors only then)
    resources   override the resource URI (default file:///<abs unzipdir>/resources)
    exit_fast   end the host with ``_Exit`` (for pythonfmu's binary, which aborts at exit)
    unzipdir    extract here and keep it (default: a temporary directory, removed afterwards)
    extra       more host options (``--instances``, ``--cycles``, ``--also``)

    Returns a pandas DataFrame with columns time, *outputs (``attrs['stderr']`` holds the
    host's stderr); raises :class:`HostError` when the host exits non-zero.
    """
    import fmpy
    import pandas as pd
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    full_env = {} if bare_env else dict(os.environ)
    for key, value in (env or {}).items():
        if value is None:
            full_env.pop(key, None)
        else:
            full_env[key] = value
    with tempfile.TemporaryDirectory(prefix="fmu_") as tmp:
        target = Path(unzipdir) if unzipdir is not None else Path(tmp)
        fmpy.extract(str(fmu_path), unzipdir=str(target))
        cmd = host_command(host, target, md, stop_time, step, outputs=outputs, inputs=inputs,
                           parameters=parameters, log=log, resources=resources, exit_fast=exit_fast,
                           extra=extra)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=full_env, timeout=timeout)
    if proc.returncode != 0:
        raise HostError(proc.returncode, cmd, proc.stdout, proc.stderr)
    df = pd.read_csv(io.StringIO(proc.stdout))
    df.attrs["stderr"] = proc.stderr
    return df


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python tests/foreign/build.py OUTDIR", file=sys.stderr)
        return 2
    out = Path(args[0])
    print(f"# {compile_host(out)}")
    print(f"# {compile_gain_fmu(out)}")
    for key, value in python_host_env().items():
        print(f"export {key}={shlex.quote(value)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
