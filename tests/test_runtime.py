"""The bundle's own FMI runtime (``fmu_glue/fmi2_runtime.c``, the linux64 binary of every FMU).

Run from a plain C host with nothing set up, from fmpy, loaded and unloaded many times, with
refused calls, bad resource URIs and FMU-state pointers; compared with pythonfmu's own binary
on the same FMUs (docs/hosts.md, "Which runtime").
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import foreign_build

from orchestrator.fmubuild.build import (
    ROOT,
    RUNTIME_DIR,
    SLAVES,
    carries_runtime,
    runtime_version,
    with_pythonfmu_binary,
)

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="linux64 runtime")]

FMUS = ROOT / "fmus"
#: Each FMU's constant inputs for the runs below (a plant pushed by the actuator, a controller fed estimates).
INPUTS = {
    "QuarterCarPlant": {"F": 500.0, "x_g": 0.01, "xd_g": 0.0},
    "LinearMotorActuator": {"u_v": 2.0},
    "RoadProfile": {},
    "SuspensionEstimator": {"xdd_c_meas": 0.3, "xdd_w_meas": -1.0, "x_cw_meas": 0.01, "i_act_meas": 0.5},
    "AdaptiveSuspensionController": {"x_cw_hat": 0.01, "xd_c_hat": 0.0, "x_wg_hat": 0.0, "xd_w_hat": 0.0,
                                     "F_dyn_hat": 200.0, "v_d_hat": 0.0, "x_cw_meas": 0.01},
}
#: ``env -i PATH=/usr/bin:/bin``: what a simulator started from a desktop or a CI job gets.
BARE = {"PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    build = foreign_build()
    out = tmp_path_factory.mktemp("host")
    return build, build.compile_host(out)


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    """Every committed FMU extracted once, as it is: model -> (folder, model description)."""
    from fmpy import extract, read_model_description

    base = tmp_path_factory.mktemp("unzipped")
    return {s.model: (Path(extract(str(FMUS / f"{s.model}.fmu"), str(base / s.model))),
                      read_model_description(str(FMUS / f"{s.model}.fmu"))) for s in SLAVES}


def _outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def _host(build, host, folder: Path, md, stop: float, *, env=None, bare=True, outputs=None, inputs=None,
          log=False, resources=None, extra=()):
    cmd = build.host_command(host, folder, md, stop, 1e-3, outputs=outputs if outputs is not None else _outputs(md),
                             inputs=inputs if inputs is not None else INPUTS[md.coSimulation.modelIdentifier],
                             log=log, resources=resources, extra=extra)
    full = {**BARE, **(env or {})} if bare else {**os.environ, **(env or {})}
    return subprocess.run(cmd, capture_output=True, text=True, env=full, timeout=600)


def _fmpy_same_calls(folder: Path, md, stop: float, inputs: dict) -> np.ndarray:
    """The C host's calls made through fmpy's FMU2Slave: rows of time and every Real output."""
    from fmpy.fmi2 import FMU2Slave

    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr[n] for n in _outputs(md)]
    ins = [vr[n] for n in inputs]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setupExperiment(startTime=0.0, stopTime=stop)
    if ins:
        s.setReal(ins, list(inputs.values()))
    s.enterInitializationMode()
    s.exitInitializationMode()
    n_steps = round(stop / 1e-3)
    rows = np.empty((n_steps + 1, len(outs) + 1))
    for n in range(n_steps + 1):
        t = n * 1e-3
        rows[n, 0], rows[n, 1:] = t, s.getReal(outs)
        if n == n_steps:
            break
        if ins:
            s.setReal(ins, list(inputs.values()))
        s.doStep(t, 1e-3)
    s.terminate()
    s.freeInstance()
    return rows


def _csv(text: str) -> np.ndarray:
    return np.loadtxt(text.splitlines()[1:], delimiter=",", ndmin=2)


def test_the_committed_fmus_carry_this_runtime():
    for s in SLAVES:
        assert carries_runtime(FMUS / f"{s.model}.fmu") == runtime_version(), s.model


@pytest.mark.slow
@pytest.mark.parametrize("model", [s.model for s in SLAVES])
def test_a_c_host_with_an_empty_environment_runs_each_fmu_for_60_s_as_fmpy_does(foreign, unzipped, model):
    """``env -i PATH=/usr/bin:/bin host ...``: no LD_PRELOAD, PYTHONHOME or PYTHONPATH, no record
    of the build; the FMU finds an interpreter of the machine that has what it requires. Its
    numbers equal fmpy's making the same calls, bit for bit."""
    build, host = foreign
    folder, md = unzipped[model]
    proc = _host(build, host, folder, md, 60.0)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ours = _csv(proc.stdout)
    assert ours.shape == (60001, len(_outputs(md)) + 1)
    theirs = _fmpy_same_calls(folder, md, 60.0, INPUTS[model])
    assert np.isfinite(ours).all()
    np.testing.assert_array_equal(ours, theirs)
    assert np.ptp(ours[:, 1:], axis=0).max() > 0.0  # something moved: not a run of start values


def _script(path: Path, text: str) -> Path:
    path.write_text("#!/bin/sh\n" + text)
    path.chmod(0o755)
    return path


def test_without_any_usable_python_instantiate_names_each_candidate_and_why(foreign, unzipped, tmp_path):
    """A copy of the road whose requires.txt names a module no Python has: every candidate is
    probed for exactly that, and fmi2Instantiate returns NULL with one message (loggingOn false)
    naming each and why. Then, with the FMU as built, the variable (an executable or a libpython)
    or a python3 on PATH serves."""
    build, host = foreign
    folder, md = unzipped["RoadProfile"]
    copy = tmp_path / "road"
    shutil.copytree(folder, copy)
    (copy / "resources" / RUNTIME_DIR / "requires.txt").write_text("suspension_absent_module\n")
    bare = tmp_path / "bin"
    bare.mkdir()
    _script(bare / "python3", f'exec "{sys.executable}" -S "$@"\n')  # a real CPython, without its site
    _script(bare / "python3.14", "exit 0\n")  # not a Python at all
    _script(bare / "python3.13", "echo version=3.9; echo executable=/opt/old/bin/python3.9; echo home=/opt/old\n")
    _script(bare / "python3.12", "echo version=3.12; echo executable=/usr/bin/python3.12; echo home=/usr\n")
    home = tmp_path / "home"  # no ~/.pyenv
    home.mkdir()
    proc = _host(build, host, copy, md, 0.01, env={"PATH": str(bare), "HOME": str(home)})
    assert proc.returncode == 1, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("[fmi2Error]")]
    assert len(errors) == 1, proc.stderr
    said = errors[0]
    assert "no usable Python found (the FMU needs CPython >= 3.10 with its shared libpython and " \
           "suspension_absent_module)" in said
    assert "the process (no Python in it); SUSPENSION_FMU_PYTHON (not set); " in said
    assert f"{bare}/python3 (no suspension_absent_module)" in said
    assert f"{bare}/python3.14 (it did not run the probe)" in said
    assert f"{bare}/python3.13 (Python 3.9, older than 3.10)" in said
    hint = "Debian's package libpython3.12 has it" if Path("/etc/debian_version").is_file() else \
        "a CPython built with --enable-shared has one"
    assert f"{bare}/python3.12 (Python 3.12 without its shared libpython3.12: {hint})" in said
    assert "Set SUSPENSION_FMU_PYTHON to a python3 executable or a libpython3.x.so that has " \
           "suspension_absent_module, or use the self-contained FMU" in said
    assert "no numpy" not in said  # said only of an interpreter that lacks numpy, where numpy is required
    proc = _host(build, host, copy, md, 0.01, env={"SUSPENSION_FMU_PYTHON": str(bare / "python3")})
    assert proc.returncode == 1 and f"SUSPENSION_FMU_PYTHON={bare}/python3 (no suspension_absent_module)" \
        in proc.stderr  # the variable is not second-guessed
    # the FMU as built: each way to name a Python serves
    shutil.copy(folder / "resources" / RUNTIME_DIR / "requires.txt", copy / "resources" / RUNTIME_DIR)
    expected = _fmpy_same_calls(folder, md, 0.01, {})
    lib = build.libpython()
    required = (copy / "resources" / RUNTIME_DIR / "requires.txt").read_text().split()
    base_has_all = all((Path(sys.base_prefix) / "lib" / f"python3.{sys.version_info.minor}" / "site-packages" / m)
                       .is_dir() for m in required)
    for env in ({"SUSPENSION_FMU_PYTHON": sys.executable}, {"PATH": f"{Path(sys.executable).parent}:{bare}"},
                *([{"SUSPENSION_FMU_PYTHON": str(lib)}] if base_has_all else [])):
        proc = _host(build, host, copy, md, 0.01, env={"HOME": str(home), **env}, log=True)
        assert proc.returncode == 0, (env, proc.stderr[-2000:])
        np.testing.assert_array_equal(_csv(proc.stdout), expected)
    proc = _host(build, host, copy, md, 0.01, env={"SUSPENSION_FMU_PYTHON": "/nonexistent/python3"})
    assert proc.returncode == 1 and "SUSPENSION_FMU_PYTHON=/nonexistent/python3 (not an executable file)" in proc.stderr


def _old_python() -> str | None:
    """A CPython older than 3.10 of this machine (the newest), in the places the runtime looks, or None."""
    import glob
    import pwd

    home = pwd.getpwuid(os.getuid()).pw_dir
    found = glob.glob(f"{home}/.pyenv/versions/3.[6-9].*/bin/python3") + glob.glob("/usr/bin/python3.[6-9]")
    found = [p for p in found if os.access(p, os.X_OK)]
    return max(found, key=lambda p: [int(x) for x in re.findall(r"3\.(\d+)", p)[-1:]], default=None)


def test_a_python_host_older_than_3_10_gets_a_message_naming_it_not_a_crash(unzipped):
    """A Python 3.9 host loads the FMU through ctypes: fmi2Instantiate returns NULL and logs one
    message naming that Python (no second interpreter can be loaded beside it)."""
    old = _old_python()
    if old is None:
        pytest.skip("no CPython older than 3.10 on this machine")
    folder, md = unzipped["RoadProfile"]
    proc = subprocess.run([old, "-c", OLD_HOST, str(folder), "RoadProfile"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    instance, *said = proc.stdout.splitlines()
    version = subprocess.run([old, "-c", "import platform; print(platform.python_version())"], capture_output=True,
                             text=True).stdout.strip()
    assert instance == "NULL" and len(said) == 1, proc.stdout
    assert "no usable Python found" in said[0] and f"(Python {version}, older than 3.10; no other Python can be " \
        "loaded beside it)" in said[0]


OLD_HOST = """
import ctypes, pathlib, re, sys
d, model = pathlib.Path(sys.argv[1]), sys.argv[2]
guid = re.search(r'\\sguid="([^"]*)"', (d / "modelDescription.xml").read_text()).group(1)
lib = ctypes.CDLL(str(d / "binaries" / "linux64" / (model + ".so")))
LOG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                       ctypes.c_char_p)
said = []
logger = LOG(lambda env, name, status, cat, fmt, arg: said.append((arg or fmt).decode()))
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOG), ("alloc", ctypes.c_void_p), ("free", ctypes.c_void_p), ("step", ctypes.c_void_p),
                ("env", ctypes.c_void_p)]
cb = Callbacks(logger, None, None, None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
c = lib.fmi2Instantiate(b"r", 1, guid.encode(), (d / "resources").as_uri().encode(), ctypes.byref(cb), 0, 0)
print("NULL" if c is None else "instance")
print("\\n".join(said))
"""


def _uri(path: Path) -> str:
    return "file://" + str(path).replace("%", "%25").replace(" ", "%20")


def test_every_file_uri_form_is_accepted_and_anything_else_is_a_logged_error(foreign, unzipped, tmp_path):
    build, host = foreign
    folder, md = unzipped["RoadProfile"]
    odd = tmp_path / "a dir%with Ä"
    shutil.copytree(folder, odd)
    res = odd / "resources"
    good = [_uri(res), _uri(res).replace("file://", "file:"), _uri(res).replace("file://", "file://localhost"),
            _uri(res).replace("file://", "FILE://LocalHost") + "/",
            "file://" + "".join("/" if b == 47 else f"%{b:02X}" for b in str(res).encode())]
    expected = None
    for uri in good:
        proc = _host(build, host, odd, md, 0.01, resources=uri)
        assert proc.returncode == 0, (uri, proc.stderr[-2000:])
        expected = proc.stdout if expected is None else expected
        assert proc.stdout == expected
    bad = {str(res): "is not a file: URI", "http://example.org/resources": "is not a file: URI",
           "file://otherhost" + str(res): "names host 'otherhost', not this machine",
           "file:relative/resources": "is not an absolute file: URI",
           _uri(res) + "%2": "not followed by two hex digits", _uri(res) + "%00": "encodes a NUL byte",
           _uri(tmp_path / "missing"): "is not this FMU's resources folder"}
    for uri, said in bad.items():
        proc = _host(build, host, odd, md, 0.01, resources=uri)
        assert proc.returncode == 1, (uri, proc.returncode, proc.stderr[-2000:])  # an answer, never a crash
        assert "[fmi2Error]" in proc.stderr and said in proc.stderr, (uri, proc.stderr)


@pytest.mark.slow
def test_fifty_c_host_processes_load_several_fmus_and_two_instances_and_return_from_main(foreign, unzipped):
    """Each process loads an FMU (two instances of it, in lockstep and equal) and the road beside
    it, twice (dlclose in between), and returns from main: every exit status is 0."""
    build, host = foreign
    road_dir, road_md = unzipped["RoadProfile"]
    also = ["--also", f"{road_dir},RoadProfile,{road_md.guid}"]
    codes = []
    for k in range(50):
        model = SLAVES[k % len(SLAVES)].model
        folder, md = unzipped[model]
        proc = _host(build, host, folder, md, 0.05, extra=["--instances", "2", "--cycles", "2", *also])
        codes.append(proc.returncode)
        assert len(proc.stdout.splitlines()) == 52, proc.stderr[-2000:]
    assert codes == [0] * 50


LOAD_UNLOAD = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
folder = extract(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
first = None
for k in range(50):
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="QuarterCarPlant", instanceName=f"p{k}")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.setReal([vr["F"]], [500.0])
    s.enterInitializationMode(); s.exitInitializationMode()
    for n in range(10):
        s.doStep(n * 1e-3, 1e-3)
    x = s.getReal([vr["x_cw"]])[0]
    first = x if first is None else first
    assert x == first and x > 0, (k, x, first)
    s.terminate()
    s.freeInstance()  # fmi2FreeInstance, then fmpy unloads the library (dlclose)
from orchestrator.cosim.scenarios import load_scenario, run_scenario
sc = load_scenario("est-bump")
sc.stop_time = 0.2
res = run_scenario(sc)
print(len(res.data), float(res.data["plant.x_cw"].abs().max()), flush=True)
"""


@pytest.mark.slow
def test_the_plant_loads_and_unloads_50_times_in_fmpy_then_all_five_run_and_the_process_exits_normally(tmp_path):
    proc = subprocess.run([sys.executable, "-c", LOAD_UNLOAD, str(FMUS / "QuarterCarPlant.fmu")],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]  # no os._exit: the interpreter shuts down as usual
    rows, peak = proc.stdout.split()
    assert int(rows) == 201 and 0 < float(peak) < 0.1


# --- refused calls: fmi2Error at the call (this runtime) or Discard at the next doStep (pythonfmu's) ----

@pytest.fixture(scope="module")
def pythonfmu_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("pythonfmu-binary")
    return {s.model: with_pythonfmu_binary(FMUS / f"{s.model}.fmu", out) for s in SLAVES}


def _instance(fmu: Path, tmp_path: Path, name: str):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / name)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize("runtime", ["native", "pythonfmu"])
def test_a_refused_setter_or_lifecycle_call_answers_error_at_that_call(runtime, pythonfmu_fmus, tmp_path):
    fmu = FMUS / "QuarterCarPlant.fmu" if runtime == "native" else pythonfmu_fmus["QuarterCarPlant"]
    s, vr = _instance(fmu, tmp_path, runtime)
    c, dll = s.component, s.dll
    one = (ctypes.c_uint * 1)

    def set_real(ref, value):
        return dll.fmi2SetReal(c, one(ref), 1, (ctypes.c_double * 1)(value))

    def step(n):
        return dll.fmi2DoStep(c, n * 1e-3, 1e-3, 1)

    # pythonfmu's binary: OK at the call, and from the next doStep on every step is a Discard
    at_call, at_step = (3, 0) if runtime == "native" else (0, 2)
    assert dll.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert dll.fmi2EnterInitializationMode(c) == 0
    assert dll.fmi2ExitInitializationMode(c) == 0
    assert step(0) == 0
    assert set_real(vr["m_c"], 200.0) == at_call  # a fixed parameter after initialisation
    assert step(1) == at_step
    assert set_real(9999, 1.0) == at_call  # no such value reference
    assert step(2) == at_step
    assert dll.fmi2EnterInitializationMode(c) == at_call  # out of lifecycle
    assert step(3) == at_step
    assert set_real(vr["F"], 100.0) == 0 and step(4) == at_step  # native: the instance goes on
    s.terminate()
    s.freeInstance()


def test_an_invalid_parameter_fails_initialisation_and_every_step_after_it(tmp_path, capsys):
    s, vr = _instance(FMUS / "QuarterCarPlant.fmu", tmp_path, "bad")
    c, dll = s.component, s.dll
    assert dll.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert dll.fmi2EnterInitializationMode(c) == 0
    assert dll.fmi2SetReal(c, (ctypes.c_uint * 1)(vr["m_c"]), 1, (ctypes.c_double * 1)(-1.0)) == 0
    assert dll.fmi2ExitInitializationMode(c) == 3
    assert [dll.fmi2DoStep(c, n * 1e-3, 1e-3, 1) for n in range(3)] == [3, 3, 3]
    s.freeInstance()
    said = capsys.readouterr().out  # fmpy's default logger prints every message
    assert said.count("invalid parameter: m_c = -1.0 kg: must be > 0") == 4, said  # at the exit, then each step


def test_the_runtime_asks_for_the_capsules_the_compiled_port_hands_out():
    import re

    pxd = (ROOT / "fmu_glue" / "port.pxd").read_text()
    c = (ROOT / "fmu_glue" / "fmi2_runtime.c").read_text()
    wanted = re.search(r"PORT_CAPSULES\[(\d+)\] = \{([^}]*)\}", c)
    assert int(wanted.group(1)) == len(re.findall(r'"(suspension\.Port\.[a-z_]+\.v\d+)"', wanted.group(2))) == 4
    wanted = wanted.group(2)
    assert re.findall(r'"(suspension\.Port\.[a-z_]+\.v\d+)"', wanted) == re.findall(
        r'b"(suspension\.Port\.[a-z_]+\.v\d+)"', pxd)


def test_the_plain_python_port_gives_the_same_numbers_through_the_python_methods(foreign, unzipped):
    build, host = foreign
    folder, md = unzipped["QuarterCarPlant"]
    runs = {}
    for pure in ("0", "1"):
        proc = _host(build, host, folder, md, 1.0, env={"SUSPENSION_FMU_PURE_PYTHON": pure}, log=True)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[pure] = (proc.stdout, proc.stderr)
    assert "; compiled port" in runs["0"][1] and "; the slave's Python methods" in runs["1"][1]
    np.testing.assert_allclose(_csv(runs["1"][0]), _csv(runs["0"][0]), rtol=1e-12, atol=1e-15)


CTYPES_HOST = """
import ctypes, pathlib, re, sys
d, model = pathlib.Path(sys.argv[1]), sys.argv[2]
guid = re.search(r'\\sguid="([^"]*)"', (d / "modelDescription.xml").read_text()).group(1)
lib = ctypes.CDLL(str(d / "binaries" / "linux64" / f"{model}.so"))
LOG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                       ctypes.c_char_p)
said = []
logger = LOG(lambda env, name, status, cat, fmt, arg: said.append((arg or fmt).decode()))
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOG), ("alloc", ctypes.c_void_p), ("free", ctypes.c_void_p), ("step", ctypes.c_void_p),
                ("env", ctypes.c_void_p)]
cb = Callbacks(logger, None, None, None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
c = ctypes.c_void_p(lib.fmi2Instantiate(b"p", 1, guid.encode(), (d / "resources").as_uri().encode(),
                                        ctypes.byref(cb), 0, 1))
lib.fmi2SetupExperiment(c, 0, ctypes.c_double(0), ctypes.c_double(0), 0, ctypes.c_double(0))
lib.fmi2EnterInitializationMode(c)
lib.fmi2ExitInitializationMode(c)
vr, val = (ctypes.c_uint * 1)(int(sys.argv[3])), (ctypes.c_double * 1)(500.0)
out, x = (ctypes.c_uint * 1)(int(sys.argv[4])), (ctypes.c_double * 1)()
for n in range(1000):
    lib.fmi2SetReal(c, vr, 1, val)
    assert lib.fmi2DoStep(c, ctypes.c_double(n * 1e-3), ctypes.c_double(1e-3), 1) == 0
lib.fmi2GetReal(c, out, 1, x)
lib.fmi2FreeInstance(c)
print(repr(x[0]))
print("\\n".join(said))
"""


def _other_pythons() -> list[str]:
    """CPython executables of another minor version (>= 3.10) of this machine (on PATH or pyenv's) that
    can import what the plant FMU requires (its requires.txt), one per version."""
    import glob
    import pwd
    import zipfile

    with zipfile.ZipFile(FMUS / "QuarterCarPlant.fmu") as z:
        required = z.read(f"resources/{RUNTIME_DIR}/requires.txt").decode().split()
    home = pwd.getpwuid(os.getuid()).pw_dir
    found = {}
    for minor in range(10, 16):
        if minor == sys.version_info.minor:
            continue
        for exe in [*(os.path.join(d, f"python3.{minor}") for d in os.environ.get("PATH", "").split(os.pathsep)),
                    *glob.glob(f"{home}/.pyenv/versions/3.{minor}.*/bin/python3.{minor}")]:
            if minor in found or not os.access(exe, os.X_OK):
                continue
            probe = subprocess.run([exe, "-c", f"import sys; assert sys.version_info[:2] == (3, {minor})\n" +
                                    "".join(f"import {m}\n" for m in required)], capture_output=True, timeout=120)
            if probe.returncode == 0:
                found[minor] = exe
    return list(found.values())


@pytest.mark.parametrize("python", _other_pythons() or [None])
def test_a_python_host_of_another_version_runs_the_fmu_with_its_abi3_modules(unzipped, python):
    if python is None:
        pytest.skip("no other CPython >= 3.10 with what the FMU requires on this machine")
    folder, md = unzipped["QuarterCarPlant"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    runs = [subprocess.run([exe, "-c", CTYPES_HOST, str(folder), "QuarterCarPlant", str(vr["F"]), str(vr["x_cw"])],
                           capture_output=True, text=True, timeout=300) for exe in (sys.executable, python)]
    for proc in runs:
        assert proc.returncode == 0, proc.stderr[-2000:]
    assert runs[0].stdout.splitlines()[0] == runs[1].stdout.splitlines()[0]  # the same number, bit for bit
    assert "from the running interpreter" in runs[1].stdout and "abi3" in runs[1].stdout


def test_fmu_state_calls_with_null_or_foreign_pointers_answer_error(tmp_path):
    s, vr = _instance(FMUS / "RoadProfile.fmu", tmp_path, "state")
    other, _ = _instance(FMUS / "RoadProfile.fmu", tmp_path, "other")
    c, dll = s.component, s.dll
    dll.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    dll.fmi2EnterInitializationMode(c)
    dll.fmi2ExitInitializationMode(c)
    state, foreign_state, size = ctypes.c_void_p(), ctypes.c_void_p(), ctypes.c_size_t()
    buf = ctypes.create_string_buffer(1 << 16)
    assert dll.fmi2SetFMUstate(c, None) == 3
    assert dll.fmi2SerializedFMUstateSize(c, None, ctypes.byref(size)) == 3
    assert dll.fmi2SerializeFMUstate(c, None, buf, len(buf)) == 3
    assert dll.fmi2FreeFMUstate(c, None) == 3
    assert dll.fmi2GetFMUstate(c, None) == 3
    assert dll.fmi2GetFMUstate(c, ctypes.byref(state)) == 0 and state.value
    assert other.dll.fmi2GetFMUstate(other.component, ctypes.byref(foreign_state)) == 0
    assert dll.fmi2SetFMUstate(c, foreign_state) == 3  # a state of another instance
    assert dll.fmi2SetFMUstate(c, ctypes.c_void_p(ctypes.addressof(buf))) == 3  # not a state at all
    assert dll.fmi2SerializedFMUstateSize(c, state, ctypes.byref(size)) == 0 and size.value > 0
    assert dll.fmi2SerializeFMUstate(c, state, buf, size.value - 1) == 3  # buffer too small
    assert dll.fmi2SerializeFMUstate(c, state, buf, len(buf)) == 0
    assert dll.fmi2SetFMUstate(c, state) == 0
    assert dll.fmi2FreeFMUstate(c, ctypes.byref(state)) == 0 and state.value is None
    assert dll.fmi2FreeFMUstate(c, ctypes.byref(state)) == 0  # NULL: nothing to free
    garbage = (ctypes.c_char * 4)(*b"{no ")
    assert dll.fmi2DeSerializeFMUstate(c, garbage, 4, ctypes.byref(state)) == 0  # refused when it is set
    assert dll.fmi2SetFMUstate(c, state) == 3
    assert dll.fmi2DoStep(c, 0.0, 1e-3, 1) == 0  # the instance is unchanged and goes on
    other.freeInstance()
    s.freeInstance()


def test_messages_reach_the_logger_as_data_and_errors_even_with_logging_off(foreign, unzipped):
    """A ``%`` in a message (here a refused String parameter, quoted back) is text, never a
    format; the host's logger formats ``message`` as FMI 2 says, so a format would show here."""
    build, host = foreign
    folder, md = unzipped["RoadProfile"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    weird = "%s%n%x%%"
    proc = _host(build, host, folder, md, 0.01, extra=["--set-string", f"{vr['profile']}={weird}"])
    assert proc.returncode == 1, proc.stderr  # fmi2ExitInitializationMode answers fmi2Error
    assert "fmi2ExitInitializationMode (RoadProfile #1) returned fmi2Error" in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("[fmi2Error] RoadProfile")]
    assert len(errors) == 1 and f"road '{weird}' is not defined" in errors[0], proc.stderr


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_valgrind_finds_no_invalid_read_or_write_through_exit(foreign, unzipped):
    """Two instances of the road, loaded and unloaded twice, then a normal return from main."""
    build, host = foreign
    folder, md = unzipped["RoadProfile"]
    cmd = build.host_command(host, folder, md, 0.02, 1e-3, outputs=["x_g"], extra=["--instances", "2", "--cycles", "2"])
    proc = subprocess.run(["valgrind", "--error-exitcode=9", "--errors-for-leak-kinds=none",
                           f"--suppressions={ROOT / 'tests' / 'foreign' / 'valgrind.supp'}", *cmd],
                          capture_output=True, text=True, env=BARE, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr and len(proc.stdout.splitlines()) == 22


@pytest.mark.slow
@pytest.mark.parametrize("model", [s.model for s in SLAVES])
def test_the_c_host_gets_the_numbers_of_pythonfmus_binary(foreign, unzipped, pythonfmu_fmus, tmp_path, model):
    """The same FMU with either binary, 10 s in the C host: equal bit for bit (pythonfmu's binary
    with the environment it needs, ending with _Exit)."""
    from fmpy import extract

    build, host = foreign
    folder, md = unzipped[model]
    theirs_dir = Path(extract(str(pythonfmu_fmus[model]), str(tmp_path / "theirs")))
    ours = _host(build, host, folder, md, 10.0)
    cmd = build.host_command(host, theirs_dir, md, 10.0, 1e-3, outputs=_outputs(md), inputs=INPUTS[model],
                             exit_fast=True)
    theirs = subprocess.run(cmd, capture_output=True, text=True, env={**BARE, **build.python_host_env()}, timeout=600)
    assert ours.returncode == 0 and theirs.returncode == 0, (ours.stderr[-1000:], theirs.stderr[-1000:])
    assert ours.stdout == theirs.stdout and len(ours.stdout.splitlines()) == 10002


@pytest.mark.slow
def test_without_a_c_compiler_the_build_keeps_pythonfmus_binary_and_says_so_once(tmp_path, monkeypatch, capsys):
    from orchestrator.fmubuild import build, fmi3
    from orchestrator.fmubuild import runtime as fmu_runtime

    for module in (build, fmu_runtime, fmi3):  # the build's warning, and the runtimes it would compile
        monkeypatch.setattr(module, "runtime_problem", lambda: "no C compiler (cc) on the PATH")
    monkeypatch.setattr(fmi3, "_BINARY", {})
    monkeypatch.setattr(build, "native_toolchain_problem", lambda: None)
    monkeypatch.setattr(fmu_runtime, "_RUNTIME", {})
    monkeypatch.setattr(build, "compile_native", lambda *a: [])  # the model modules are not the point here
    built = build.build_all(tmp_path)  # FMI 2 and 3 asked: the FMI 3 FMUs need the runtime, so none
    err = capsys.readouterr().err.splitlines()
    lines = [x for x in err if "linux64" in x]
    assert lines == ["warning: no C compiler (cc) on the PATH: the FMUs keep pythonfmu's linux64 binary "
                     '(docs/hosts.md, "Which runtime")']
    assert "warning: no C compiler (cc) on the PATH: no FMI 3 FMUs are built" in err
    assert len(built) == len(build.SLAVES) and not (tmp_path / "fmi3").exists()
    for fmu in built:
        assert build.carries_runtime(fmu) is None
        import zipfile

        with zipfile.ZipFile(fmu) as z:
            assert z.read(f"binaries/linux64/{fmu.stem}.so") == build.pythonfmu_binary()
            assert not [n for n in z.namelist() if n.startswith(f"resources/{RUNTIME_DIR}/")]


def test_the_runtime_compiles_without_a_warning(tmp_path):
    from orchestrator.fmubuild.build import RUNTIME_CFLAGS, RUNTIME_SOURCE

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    out = tmp_path / "runtime.so"
    proc = subprocess.run(["cc", *RUNTIME_CFLAGS, "-Wall", "-Wextra", "-pedantic", "-Werror", "-o", str(out),
                           str(RUNTIME_SOURCE), "-ldl", "-lpthread"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    exported = subprocess.run(["nm", "-D", "--defined-only", str(out)], capture_output=True, text=True).stdout
    names = {line.split()[-1] for line in exported.splitlines() if " T " in line}
    # every FMI 2 CS function and, beside them, only the mark that the compiled loop may keep the GIL
    assert "suspension_runtime_gil_reentrant" in names, names
    names.discard("suspension_runtime_gil_reentrant")
    assert len(names) == 34 and all(n.startswith("fmi2") for n in names), names


def test_instantiate_refuses_another_guid_or_model_exchange_and_null_components_are_errors(unzipped, capsys):
    from fmpy.fmi2 import FMU2Slave

    folder, md = unzipped["RoadProfile"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier="RoadProfile", instanceName="r")
    dll, uri = s.dll, (folder / "resources").as_uri().encode()
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(printLogMessage)
    from fmpy.logging import addLoggerProxy

    addLoggerProxy(ctypes.byref(callbacks))
    assert dll.fmi2Instantiate(b"r", 1, b"not-the-guid", uri, ctypes.byref(callbacks), 0, 0) is None
    assert dll.fmi2Instantiate(b"r", 0, md.guid.encode(), uri, ctypes.byref(callbacks), 0, 0) is None  # ModelExchange
    assert dll.fmi2Instantiate(b"", 1, md.guid.encode(), uri, ctypes.byref(callbacks), 0, 0) is None
    said = capsys.readouterr().out
    assert "fmuGUID 'not-the-guid' is not this FMU's guid" in said and "Co-Simulation only" in said
    assert "instanceName is empty" in said
    assert dll.fmi2DoStep(None, 0.0, 1e-3, 1) == 3 and dll.fmi2SetupExperiment(None, 0, 0.0, 0.0, 0, 0.0) == 3
    dll.fmi2FreeInstance(None)  # nothing to free, no crash


def test_strings_reset_and_status_queries(tmp_path):
    s, vr = _instance(FMUS / "RoadProfile.fmu", tmp_path, "reset")
    c, dll = s.component, s.dll
    def profile() -> str:
        (value,) = s.getString([vr["profile"]])
        return value.decode() if isinstance(value, bytes) else value

    assert profile() == "P1"
    null = (ctypes.c_char_p * 1)(None)
    assert dll.fmi2SetString(c, (ctypes.c_uint * 1)(vr["profile"]), 1, null) == 3  # a NULL string
    s.setString([vr["profile"]], ["bump"])
    assert profile() == "bump"
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    out = [vr["x_g"]]
    for n in range(50):
        s.doStep(n * 1e-3, 1e-3)
    x_50 = s.getReal(out)[0]
    when, done = ctypes.c_double(), ctypes.c_int(7)
    assert dll.fmi2GetRealStatus(c, 2, ctypes.byref(when)) == 0 and when.value == pytest.approx(0.05)
    assert dll.fmi2GetBooleanStatus(c, 3, ctypes.byref(done)) == 0 and done.value == 0
    assert dll.fmi2GetStatus(c, 0, ctypes.byref(done)) == 3  # no asynchronous step to ask about
    s.reset()  # a new slave: start values again, initialisation again
    assert profile() == "P1"
    s.setString([vr["profile"]], ["bump"])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for n in range(50):
        s.doStep(n * 1e-3, 1e-3)
    assert s.getReal(out)[0] == x_50
    s.terminate()
    s.freeInstance()


LAZY_HOST = """
import json, math, sys
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
folder, model = sys.argv[1], sys.argv[2]
md = read_model_description(folder)
vr = {v.name: v.valueReference for v in md.modelVariables}
reals = [v.valueReference for v in md.modelVariables if v.type == "Real"]
ins = [v.name for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
scale = {"F": 100.0, "F_dyn_hat": 300.0, "xdd_c_meas": 2.0, "xdd_w_meas": 5.0, "i_act_meas": 0.5, "u_v": 0.5}
s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=model, instanceName=model)
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
if "sensor_noise" in vr:
    s.setBoolean([vr["sensor_noise"]], [True])
s.exitInitializationMode()
def step(n):
    if ins:  # every input moves (the plant's road velocity too: its common path)
        s.setReal([vr[k] for k in ins],
                  [scale.get(k, 0.01) * math.sin(0.013 * (n + 1) * (i + 1)) for i, k in enumerate(ins)])
    s.doStep(n * 1e-3, 1e-3)
    return s.getReal(outs)
rows, said = [], []
for n in range(400):
    rows.append(step(n))
    if n == 200:  # the state after steps taken in C: every value set or computed there is in it
        state = s.getFMUstate()
        blob = bytes(s.serializeFMUstate(state)).hex()
    if n == 250:  # a refused setter (an output) between fast steps, then every Real, parameters too
        try:
            s.setReal([outs[0]], [1.0])
            said.append("accepted")
        except FMICallException as exc:
            said.append(f"refused {exc.status}")
        said.append(s.getReal(reals))
        said.append(s.getInteger([v.valueReference for v in md.modelVariables if v.type == "Integer"]))
s.setFMUstate(state)
replay = [step(n) for n in range(201, 400)]
s.terminate()
s.freeInstance()
native = [m.NATIVE for k, m in sys.modules.items() if k.startswith(f"_{model}_") and "." not in k]
port = native[0]["fmu_glue.port"]
print(json.dumps({"rows": rows, "replay": replay, "blob": blob, "said": said, "port": port}))
"""


@pytest.mark.parametrize("model", [s.model for s in SLAVES])
def test_the_values_kept_in_c_reach_every_python_call_as_the_plain_port_gives_them(unzipped, model):
    """The compiled port keeps the common path's values in C and brings the slave's attributes up to date
    only when Python code looks: the FMU state, a refused setter, every Real and Integer read between
    steps taken in C, a restored state replayed, are bit for bit those of the plain Python port (and
    models), which keeps every value in the attributes."""
    folder, _ = unzipped[model]
    runs = {}
    for pure in ("0", "1"):
        proc = subprocess.run([sys.executable, "-c", LAZY_HOST, str(folder), model], capture_output=True, text=True,
                              env={**os.environ, "SUSPENSION_FMU_PURE_PYTHON": pure}, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs[pure] = json.loads(proc.stdout.splitlines()[-1])
    fast, plain = runs["0"], runs["1"]
    assert fast.pop("port").startswith("compiled") and plain.pop("port").startswith("plain Python")
    assert fast == plain
    assert fast["replay"] == fast["rows"][201:]  # the restored state replays the steps after it exactly
    if model != "RoadProfile":  # it has no input, so no output can be set either way: the refusal
        assert fast["said"][0] == "refused 3"  # fmi2Error at that call


def test_the_last_successful_time_is_the_ports_after_a_restored_state_a_refused_step_and_a_reset(tmp_path):
    s, vr = _instance(FMUS / "RoadProfile.fmu", tmp_path, "time")
    c, dll = s.component, s.dll
    when = ctypes.c_double()

    def last() -> float:
        assert dll.fmi2GetRealStatus(c, 2, ctypes.byref(when)) == 0  # fmi2LastSuccessfulTime
        return when.value

    def step(t: float) -> int:
        return dll.fmi2DoStep(c, ctypes.c_double(t), ctypes.c_double(1e-3), 1)

    s.setupExperiment(startTime=0.25)
    assert last() == 0.25
    s.enterInitializationMode()
    s.exitInitializationMode()
    t = 0.25
    for _ in range(50):
        assert step(t) == 0
        t += 1e-3
    assert last() == t
    at_state, state = t, s.getFMUstate()
    for _ in range(30):
        assert step(t) == 0
        t += 1e-3
    assert last() == t
    s.setFMUstate(state)
    assert last() == at_state  # the restored state's time, not the latest step's
    assert step(at_state + 0.1) == 3 and last() == at_state  # a step that skips ahead is refused: fmi2Error
    s.reset()
    assert dll.fmi2GetRealStatus(c, 2, ctypes.byref(when)) == 3  # no time before fmi2SetupExperiment
    s.setupExperiment(startTime=0.0)
    assert last() == 0.0
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()


LIBCOSIM_TO_THE_END = """
import sys
from pathlib import Path
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimSlave import CosimLocalSlave
log_output_level(CosimLogLevel.WARNING)
ex = CosimExecution.from_step_size(step_size=int(1e6))
for fmu in sorted(Path(sys.argv[1]).glob("*.fmu")):
    assert ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=fmu.stem)) >= 0
assert ex.simulate_until(int(1e8))
print("ran to", ex.status().current_time, "ns", flush=True)
"""


def test_a_python_host_that_exits_before_freeing_its_fmus_logs_nothing(tmp_path):
    """libcosimpy frees its execution's FMUs only after the interpreter has shut down (the script
    keeps ``ex`` to its end): the runtime's exit hook has terminated and released them by then, so
    the late fmi2Terminate and fmi2FreeInstance answer quietly."""
    pytest.importorskip("libcosimpy.CosimExecution")
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_TO_THE_END, str(FMUS)], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.splitlines() == ["ran to 100000000 ns"]
    said = [line for line in (proc.stdout + proc.stderr).splitlines() if "error" in line.lower()]
    assert said == [], said
