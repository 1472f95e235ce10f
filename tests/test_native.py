"""Compiled model modules inside the FMUs: present, used, and equal to the plain Python path.

Each FMU whose bundle holds a module with a ``.pxd`` carries that module compiled (Cython) in
``_native/<platform>/``, for the building CPython's ABI and for the limited API (abi3); the FMU
takes the first binary that loads and falls back to the plain ``.py`` where none does. Every
path must give the same co-simulation bit for bit (the build compiles without fused multiply-add).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestrator.fmubuild.build import ROOT, SLAVES, fmu_path, native_platform, plan

pytestmark = pytest.mark.fmu

FMUS = ROOT / "fmus"
NATIVE_MODELS = [s for s in SLAVES if plan(s).native]

# One scenario, its data written as .npy: a subprocess per path, since a process keeps the
# first copy of an FMU's private modules it imported.
RUN = """
import sys
import numpy as np
from orchestrator.cosim.scenarios import load_scenario, run_scenario
sc = load_scenario(sys.argv[1], stop_time=float(sys.argv[2]))
res = run_scenario(sc)
np.save(sys.argv[3], res.data.to_numpy())
codes = sorted({m for _, _, m in res.meta["log"] if "model code" in m})
open(sys.argv[3] + ".log", "w").write("\\n".join(codes))
"""


def _run(scenario: str, stop: float, out: Path, fmu_dir: Path = FMUS, pure: bool = False) -> tuple[np.ndarray, str]:
    env = {**os.environ, "SUSPENSION_FMU_DIR": str(fmu_dir)}
    env.pop("SUSPENSION_FMU_PURE_PYTHON", None)
    if pure:
        env["SUSPENSION_FMU_PURE_PYTHON"] = "1"
    proc = subprocess.run([sys.executable, "-c", RUN, scenario, repr(stop), str(out)], capture_output=True,
                          text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.load(out), Path(str(out) + ".log").read_text()


def test_the_models_with_a_pxd_are_compiled_into_their_fmus():
    assert {s.model for s in NATIVE_MODELS} == {"QuarterCarPlant", "LinearMotorActuator", "SuspensionEstimator",
                                                "AdaptiveSuspensionController", "RoadProfile"}
    for slave in NATIVE_MODELS:
        bundle = plan(slave)
        with zipfile.ZipFile(fmu_path(slave.model)) as z:
            names = z.namelist()
            info = json.loads(z.read(f"resources/{bundle.private}/_native/{native_platform()}/BUILD.json"))
        for module in bundle.native:
            stem = f"resources/{bundle.private}/_native/{native_platform()}/{module.replace('.', '/')}."
            binaries = sorted(n[len(stem):] for n in names if n.startswith(stem) and n.endswith((".so", ".pyd")))
            assert len(binaries) == 2 and any(b.startswith("abi3.") or b == "pyd" for b in binaries), binaries
            assert module in info["modules"]
        assert info["limited_api"] == "3.9"
        # the .pxd is build input, not shipped
        assert not [n for n in names if n.endswith(".pxd")]


@pytest.mark.slow
@pytest.mark.parametrize("scenario,stop", [("est-bump", 2.0), ("passive-bump", 2.0), ("est-P1", 10.0),
                                           ("ideal-P1", 10.0)])
def test_compiled_and_plain_python_paths_agree(scenario, stop, tmp_path):
    compiled, how_c = _run(scenario, stop, tmp_path / "compiled.npy")
    plain, how_p = _run(scenario, stop, tmp_path / "plain.npy", pure=True)
    assert "compiled" in how_c and "SUSPENSION_FMU_PURE_PYTHON is set" not in how_c
    assert "plain Python (SUSPENSION_FMU_PURE_PYTHON is set)" in how_p and " compiled" not in how_p
    np.testing.assert_array_equal(compiled, plain)  # bit for bit: the same operations in the same order


def _copy_with(tmp_path: Path, change) -> Path:
    """A copy of fmus/ whose plant FMU has its compiled files changed by ``change(name, data)``
    (returns new bytes, or None to leave the file out)."""
    fmus = tmp_path / "fmus"
    shutil.copytree(FMUS, fmus)
    bundle = plan(next(s for s in SLAVES if s.model == "QuarterCarPlant"))
    src = fmus / "QuarterCarPlant.fmu"
    edited = tmp_path / "edited.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(edited, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if f"{bundle.private}/_native/" in item.filename and item.filename.endswith((".so", ".pyd")):
                data = change(item.filename, data)
            if data is not None:
                zout.writestr(item, data)
    shutil.move(edited, src)
    return fmus


@pytest.mark.slow
def test_binaries_that_do_not_load_fall_back_to_plain_python(tmp_path):
    """Damaged compiled modules (as another platform's or a too old Python's would be): the FMU
    says so in its log and runs its plain modules, with the same results."""
    fmus = _copy_with(tmp_path, lambda name, data: b"not a shared object")
    damaged, how = _run("passive-bump", 1.0, tmp_path / "damaged.npy", fmu_dir=fmus)
    assert "plant_fmu.model plain Python (the compiled module did not load" in how
    reference, _ = _run("passive-bump", 1.0, tmp_path / "reference.npy")
    np.testing.assert_array_equal(damaged, reference)


@pytest.mark.slow
def test_the_abi3_binary_serves_where_the_own_abi_one_is_absent(tmp_path):
    """Another CPython than the one that built the FMU finds no binary of its own ABI: it loads
    the abi3 one (here: that binary left alone), with the same results."""
    fmus = _copy_with(tmp_path, lambda name, data: data if ".abi3." in name else None)
    abi3, how = _run("passive-bump", 1.0, tmp_path / "abi3.npy", fmu_dir=fmus)
    assert "plant_fmu.model compiled (model.abi3.so)" in how
    reference, how_ref = _run("passive-bump", 1.0, tmp_path / "reference.npy")
    assert "plant_fmu.model compiled (model.cpython-" in how_ref
    np.testing.assert_array_equal(abi3, reference)


def test_without_the_tool_chain_the_build_warns_once_and_ships_plain_modules(tmp_path, monkeypatch, capsys):
    from orchestrator.fmubuild import build
    from orchestrator.fmubuild import freshness as fmu_checks

    monkeypatch.setattr(build, "native_toolchain_problem", lambda: "Cython is not installed (pip install '.[build]')")
    monkeypatch.setattr(build, "SLAVES", tuple(s for s in SLAVES if s.model == "LinearMotorActuator"))
    (fmu,) = build.build_all(tmp_path)
    err = capsys.readouterr().err
    assert err.count("warning: Cython is not installed") == 1 and "plain Python model modules only" in err
    with zipfile.ZipFile(fmu) as z:
        assert not [n for n in z.namelist() if n.endswith((".so", ".pyd")) and "/_native/" in n]
    assert any("no compiled modules" in p for p in fmu_checks.stale_files(fmu))
