"""Ecos (the Open Simulation Platform's "ecos" engine, PyPI ``ecospy``) runs the .ssp we write,
tick for tick as our master in Jacobi mode.

What ecos needs here (ecospy 0.7.2, Linux x86_64):

* ``libecosc.so`` is linked against ``libtbb.so.12`` but ecospy does not depend on ``tbb``:
  ``pip install tbb`` puts it in ``<venv>/lib``, which the loader only searches when
  ``LD_LIBRARY_PATH`` says so *at process start*. So ecos runs in a subprocess with that set.
* The SSD's parameter set is applied only when ``init(parameter_set=NAME)`` names it (an unknown
  name is silently ignored); the step size is an argument (the OSP step annotation is ignored).
* In-process (plain ``resources/X.fmu`` sources) the pythonfmu FMUs run in the runner's own
  interpreter, so numpy comes from there. Proxy mode (``proxyfmu://localhost?file=...`` sources,
  one ``proxyfmu`` process per FMU) needs an executable ``proxyfmu`` (the wheel installs it
  without the execute bit); in those processes the FMUs' own runtime starts the interpreter
  that built them (pythonfmu's binary needed ``LD_PRELOAD`` of libpython, ``PYTHONHOME`` and a
  ``PYTHONPATH`` with numpy there).
* Values are read with ``get_real`` after each ``step(1)``: the CSV writer prints 6 decimals.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import re
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from orchestrator.cosim.exchange.ssp import SSD, SSV, write_ssp
from orchestrator.cosim.master import Execution
from orchestrator.cosim.scenarios import load_scenario
from orchestrator.fmubuild.build import ROOT

pytestmark = pytest.mark.fmu

SIGNALS = ("x_cw", "F_dyn", "xdd_c")
RTOL = 1e-9  # of each signal's largest magnitude

# Runs in a fresh interpreter: rows of (ecos time, values...) after init and after every step.
RUNNER = """
import sys
import numpy as np
from ecospy import EcosLib, EcosSimulation

ssp, parameter_set, stop, step, out = sys.argv[1:6]
names = sys.argv[6:]
EcosLib.set_log_level("warn")
step = float(step)
n = round(float(stop) / step)
rows = np.empty((n + 1, 1 + len(names)))
sim = EcosSimulation(ssp_path=ssp, step_size=step)
if not sim.init(parameter_set=parameter_set):
    raise SystemExit("ecos init failed: " + EcosLib.get_last_error())

def record(k):
    rows[k, 0] = sim.get_time()
    rows[k, 1:] = [sim.get_real(name) for name in names]

record(0)
for k in range(n):
    sim.step(1)
    record(k + 1)
sim.terminate()
np.save(out, rows)
sim.free()
sys.stdout.flush()
"""


def _tbb_libdir() -> Path | None:
    """Folder of the ``libtbb.so.12`` that ``pip install tbb`` put in the environment, if any."""
    try:
        files = importlib.metadata.files("tbb") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.name == "libtbb.so.12":
            path = Path(f.locate()).resolve()
            if path.is_file():
                return path.parent
    return None


@pytest.fixture(scope="module")
def ecos_env() -> dict[str, str]:
    """Environment in which ``import ecospy`` works in a subprocess of this interpreter."""
    if importlib.util.find_spec("ecospy") is None:
        pytest.skip("ecospy is not installed in this interpreter (pip install ecospy tbb)")
    env = dict(os.environ)
    if sys.platform.startswith("linux"):
        libdir = _tbb_libdir()
        if libdir is not None:
            env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(libdir), env.get("LD_LIBRARY_PATH")) if p)
    probe = subprocess.run([sys.executable, "-c", "import ecospy; print(ecospy.EcosLib.version())"],
                           env=env, capture_output=True, text=True, timeout=120)
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["no message"])[-1]
        pytest.skip(f"ecospy is installed but not importable: {last} "
                    "(on Linux its libecosc.so needs libtbb.so.12: pip install tbb)")
    return env


def _parameter_set(ssp: Path) -> str:
    """Name of the (one) parameter set bound inline to the components of the .ssp."""
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    names = {ps.get("name") for ps in root.iter(f"{{{SSV}}}ParameterSet")}
    assert len(names) == 1, names
    return names.pop()


def _run_ecos(ssp: Path, stop: float, step: float, env: dict[str, str], workdir: Path,
              names=tuple(f"plant::{s}" for s in SIGNALS)) -> np.ndarray:
    runner = workdir / "run_ecos.py"
    runner.write_text(RUNNER)
    out = workdir / "ecos.npy"
    cmd = [sys.executable, str(runner), str(ssp), _parameter_set(ssp), repr(stop), repr(step), str(out), *names]
    done = subprocess.run(cmd, env=env, cwd=workdir, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"ecos run failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    return np.load(out)


def _jacobi(scenario: str):
    sc = load_scenario(scenario)
    sc.system.algorithm = "jacobi"
    return sc, Execution(sc.system).run(sc.stop_time).data


def _assert_same(rows: np.ndarray, ours, step: float) -> None:
    assert rows.shape[0] == len(ours)
    # ecos records after init and after every step; its clock is a running sum of steps
    np.testing.assert_allclose(rows[:, 0], ours["time"].to_numpy(), rtol=0, atol=1e-9 * step * len(ours))
    for j, name in enumerate(SIGNALS, start=1):
        ref = ours[f"plant.{name}"].to_numpy()
        err = np.max(np.abs(rows[:, j] - ref)) / np.max(np.abs(ref))
        assert err <= RTOL, f"plant.{name}: max |ecos - ours| / max |ours| = {err:.3g}"


def test_ecos_runs_our_ssp_like_our_jacobi_master(tmp_path, ecos_env):
    sc, ours = _jacobi("passive-bump")
    ssp = write_ssp(sc.system, tmp_path, name="passive-bump", stop_time=sc.stop_time)
    rows = _run_ecos(ssp, sc.stop_time, sc.system.step, ecos_env, tmp_path)
    _assert_same(rows, ours, sc.system.step)


def _proxy_ssp(ssp: Path, dest: Path) -> Path:
    """A copy of ``ssp`` whose FMUs ecos loads each in its own ``proxyfmu`` process."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as out:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "SystemStructure.ssd":
                text = re.sub(r'source="(resources/[^"]+\.fmu)"', r'source="proxyfmu://localhost?file=\1"',
                              data.decode())
                assert text.count("proxyfmu://") == len(ET.fromstring(data).findall(f".//{{{SSD}}}Component"))
                data = text.encode()
            out.writestr(info, data)
    return dest


def test_ecos_runs_our_ssp_with_each_fmu_in_a_proxy_process(tmp_path, ecos_env):
    if not sys.platform.startswith("linux"):
        pytest.skip("the proxy recipe here is for Linux")
    # ecos starts ./proxyfmu when the working folder has one: an executable copy of the wheel's
    binaries = Path(importlib.util.find_spec("ecospy").submodule_search_locations[0]) / "binaries"
    proxyfmu = tmp_path / "proxyfmu"
    shutil.copy2(binaries / "proxyfmu", proxyfmu)
    proxyfmu.chmod(proxyfmu.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    env = {k: v for k, v in ecos_env.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    with zipfile.ZipFile(ROOT / "fmus" / "RoadProfile.fmu") as z:  # FMUs built on another machine: say which Python
        record = z.read("resources/native-runtime/build.txt").decode() if any(
            n == "resources/native-runtime/build.txt" for n in z.namelist()) else ""
    built_with = [line[11:] for line in record.splitlines() if line.startswith("executable=")]
    if not (built_with and Path(built_with[0]).is_file()):
        env["SUSPENSION_FMU_PYTHON"] = sys.executable

    sc, ours = _jacobi("passive-bump")
    ssp = write_ssp(sc.system, tmp_path / "ssp", name="passive-bump", stop_time=sc.stop_time)
    rows = _run_ecos(_proxy_ssp(ssp, tmp_path / "passive-bump-proxy.ssp"), sc.stop_time, sc.system.step, env,
                     tmp_path)
    _assert_same(rows, ours, sc.system.step)


def test_ecos_runs_the_closed_loop_like_our_jacobi_master_from_t_0(tmp_path, ecos_env):
    """est-P1 (its road moves at t = 0) for 60 s, bit for bit at every step from t = 0: ecos leaves
    initialisation for all FMUs in one pass, and no output at t = 0 depends on an input."""
    sc, ours = _jacobi("est-P1")
    ssp = write_ssp(sc.system, tmp_path, name="est-P1", stop_time=sc.stop_time)
    names = ("plant::F_dyn", "plant::xdd_c_meas", "plant::x_cw", "estimator::x_cw_hat", "estimator::F_dyn_hat",
             "controller::u_v", "controller::q_fdyn", "actuator::F", "road::xd_g")
    rows = _run_ecos(ssp, sc.stop_time, sc.system.step, ecos_env, tmp_path, names)
    assert rows.shape == (len(ours), 1 + len(names)) and ours["road.xd_g"].iloc[0] != 0.0
    for j, name in enumerate(names, start=1):
        np.testing.assert_array_equal(rows[:, j], ours[name.replace("::", ".")].to_numpy(), err_msg=name)
