"""A controller of the user's own inside the closed-loop container: the force-output skyhooks of
examples/own-controller/ (C, and pythonfmu), their force turned into the actuator's voltage by a
LinearTransformation FMU the export adds, against ``suspension run`` with the same controller."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from orchestrator.cosim.controller_map import dc_gain_of, own_controller
from orchestrator.cosim.scenarios import load_scenario, replace_controller
from orchestrator.cosim.system_check import check_system
from orchestrator.fmubuild.build import ROOT

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

EXAMPLE = ROOT / "examples" / "own-controller"
CONTROLLERS = {"c-skyhook": ("CSkyhook.fmu", "c_skyhook.map.json"),
               "guarded-skyhook": ("GuardedSkyhook.fmu", "guarded_skyhook.map.json")}
#: fmpy in a process of its own (pythonfmu's binary, which the guarded skyhook carries, aborts at teardown):
#: the container at 1 ms, every output, at full precision.
_FMPY = textwrap.dedent("""
    import os, sys
    from fmpy import read_model_description, simulate_fmu
    import pandas as pd
    fmu, out = sys.argv[1:3]
    names = [v.name for v in read_model_description(fmu).modelVariables if v.causality == "output"]
    result = simulate_fmu(fmu, stop_time=3.0, output_interval=1e-3, output=names)
    pd.DataFrame({n: result[n] for n in ["time", *names]}).to_csv(out, index=False, float_format="%.17g")
    sys.stdout.flush()
    os._exit(0)
""")


@pytest.fixture(scope="module")
def controllers(tmp_path_factory) -> Path:
    """The example's two controllers, built as its build.py builds them."""
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    spec = importlib.util.spec_from_file_location("own_controller_example_build", EXAMPLE / "build.py")
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    out = tmp_path_factory.mktemp("own")
    build.compile_c_skyhook(out)
    build.build_guarded_skyhook(out)
    return out


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_a_force_output_controller_in_the_container_equals_suspension_run_with_it(controllers, tmp_path, name):
    fmu_file, map_file = CONTROLLERS[name]
    own = ["--controller", str(controllers / fmu_file), "--map", str(EXAMPLE / map_file)]
    proc = _cli("export", "est-bump", "--format", "fmu", *own, "--out", str(tmp_path / "fmu"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    stem = Path(fmu_file).stem
    container = tmp_path / "fmu" / f"est-bump-{stem}.fmu"
    proc = _cli("run", "est-bump", *own, "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ours = pd.read_csv(tmp_path / "run" / f"est-bump+{stem}.csv")
    proc = subprocess.run([sys.executable, "-c", _FMPY, str(container), str(tmp_path / "c.csv")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    theirs = pd.read_csv(tmp_path / "c.csv")
    columns = [c for c in ours.columns if c != "time"]
    assert set(theirs.columns) == set(ours.columns) and len(theirs) == len(ours) == 3001
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    for c in columns:
        peak = float(np.max(np.abs(ours[c])))
        np.testing.assert_allclose(theirs[c], ours[c], rtol=0, atol=1e-9 * peak, err_msg=c)
    assert np.max(np.abs(ours["actuator.F"])) > 50.0  # the controller acts: the force crosses the transformation
    # the transformation is an FMU of its own inside, valid, with the actuator's DC gain as the run used it
    sc = replace_controller(load_scenario("est-bump"), own_controller(controllers / fmu_file, EXAMPLE / map_file))
    gain = dc_gain_of(sc.system, check_system(sc.system)[1])
    md = read_model_description(str(container))
    k = next(v for v in md.modelVariables if v.name == "transform_actuator_u_v.k")
    assert float(k.start) == 1 / gain and k.causality == "parameter"
    assert "transform_actuator_u_v.y" not in {v.name for v in md.modelVariables}
    with zipfile.ZipFile(container) as z:
        folder = next(n.split("/")[1] for n in z.namelist() if n.endswith("/binaries/linux64/LinearTransformation.so"))
        z.extractall(tmp_path / "x", [n for n in z.namelist() if n.startswith(f"resources/{folder}/")])
        page = z.read("documentation/index.html").decode()
    assert validate_fmu(str(tmp_path / "x" / "resources" / folder)) == []
    assert "transform_actuator_u_v" in page and "LinearTransformation" in page


def test_in_jacobi_a_converting_connection_is_refused_naming_why(controllers, tmp_path):
    fmu_file, map_file = CONTROLLERS["c-skyhook"]
    proc = _cli("export", "est-bump", "--format", "fmu", "--controller", str(controllers / fmu_file), "--map",
                str(EXAMPLE / map_file), "--algorithm", "jacobi", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 2
    assert "connection controller.F_cmd -> actuator.u_v: converts its value" in proc.stderr
    assert "export it with --algorithm gauss-seidel" in proc.stderr
    assert not (tmp_path / "out").exists()
