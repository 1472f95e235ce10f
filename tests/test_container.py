"""The closed loop as one FMU (``suspension export SCENARIO --format fmu``): a container of the
system's FMUs built with the FMU Manipulation Toolbox, run by fmpy and by the C host, against
our master's run of the same scenario."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from helpers import foreign_build

from orchestrator.cosim.exchange.container import write_container
from orchestrator.cosim.scenarios import load_scenario, run_scenario
from orchestrator.fmubuild.build import ROOT
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

#: The signals the requirement names: the plant's and the controller's KPI signals.
KEY_SIGNALS = ["plant.x_cw", "plant.F_dyn", "plant.xdd_c", "controller.u_v", "controller.q_fdyn", "controller.q_susp"]
RTOL = 1e-9


def _ours(name: str, algorithm: str | None = None, stop_time: float | None = None, **settings):
    sc = load_scenario(name)
    if algorithm:
        sc.system.algorithm = algorithm
    for ref, value in settings.items():
        inst, _, var = ref.partition("__")
        sc.system.instances[inst].parameters[var] = value
    if stop_time is not None:
        sc.stop_time = stop_time
    return sc, run_scenario(sc).data


def _assert_equal(result, ours, columns, every: int = 1):
    """Each column of the container's ``result`` equals ours at the same ticks, to RTOL of the signal's peak."""
    rows = ours.iloc[::every].reset_index(drop=True)
    assert len(result) == len(rows)
    np.testing.assert_allclose(result["time"], rows["time"], rtol=0, atol=1e-9)
    for c in columns:
        peak = float(np.max(np.abs(rows[c])))
        np.testing.assert_allclose(result[c], rows[c], rtol=0, atol=RTOL * peak, err_msg=c)


@pytest.fixture(scope="module")
def est_bump(tmp_path_factory):
    """est-bump exported as the CLI does, once with the scenario's algorithm (Gauss-Seidel), once as Jacobi."""
    out = tmp_path_factory.mktemp("container")
    for alg in ("gauss-seidel", "jacobi"):
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "est-bump", "--format", "fmu",
                               "--out", str(out / alg), "--algorithm", alg], capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        assert f"wrote {out / alg / 'est-bump.fmu'}" in proc.stdout
    return out


def test_the_container_in_fmpy_equals_our_jacobi_run(est_bump):
    """fmpy.simulate_fmu(DIR/est-bump.fmu, stop_time=3) with fmpy's own choice of output interval (it
    doubles the 1 ms step until at most 1000 points: every 4th tick here; the container steps 1 ms inside)."""
    fmu = est_bump / "jacobi" / "est-bump.fmu"
    result = simulate_fmu(str(fmu), stop_time=3.0, output=KEY_SIGNALS)
    _, ours = _ours("est-bump", "jacobi")
    every = round((result["time"][1] - result["time"][0]) / 1e-3)
    assert every == 4 and result["time"][-1] == pytest.approx(3.0)
    _assert_equal(result, ours, KEY_SIGNALS, every)


def test_the_gauss_seidel_container_equals_our_gauss_seidel_run_in_every_output(est_bump):
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    _, ours = _ours("est-bump")
    columns = [c for c in ours.columns if c != "time"]
    result = simulate_fmu(str(fmu), stop_time=3.0, output_interval=1e-3, output=columns)
    _assert_equal(result, ours, columns)
    # and the two algorithms differ: the test above can tell them apart
    _, jacobi = _ours("est-bump", "jacobi")
    assert np.max(np.abs(jacobi["plant.x_cw"] - ours["plant.x_cw"])) > 1e-6


def test_the_container_exposes_every_output_and_parameter_by_instance(est_bump):
    md = read_model_description(str(est_bump / "jacobi" / "est-bump.fmu"))
    variables = {v.name: v for v in md.modelVariables}
    sc, ours = _ours("est-bump", stop_time=0.001)
    assert {c for c in ours.columns if c != "time"} == {n for n, v in variables.items() if v.causality == "output"}
    fixed_text = {(i, k) for i, spec in sc.system.instances.items() for k, v in spec.parameters.items()
                  if isinstance(v, str)}
    assert ("estimator", "kind") in fixed_text and ("road", "profile") in fixed_text
    for inst, spec in sc.system.instances.items():
        for v in read_model_description(str(spec.fmu)).modelVariables:
            if v.causality == "parameter" and (inst, v.name) not in fixed_text:
                assert variables[f"{inst}.{v.name}"].causality == "parameter"
                assert variables[f"{inst}.{v.name}"].type == v.type
    # the scenario's values are the container parameters' start values; its text values stay inside
    assert variables["plant.sensor_noise"].start in ("true", True)
    assert variables["controller.gain_set"].start == "paper"  # not set: the FMU's default
    assert "estimator.kind" not in variables
    assert md.coSimulation.modelIdentifier == "est_bump"
    assert float(md.defaultExperiment.stepSize) == pytest.approx(1e-3)
    assert float(md.defaultExperiment.stopTime) == pytest.approx(3.0)


def test_a_container_parameter_set_by_the_host_reaches_its_fmu(tmp_path):
    fmu = write_container(load_scenario("passive-bump").system, tmp_path, name="passive-bump", stop_time=1.0)
    result = simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3, output=["plant.x_cw", "plant.F_dyn"],
                          start_values={"plant.m_c": 120.0})
    _, ours = _ours("passive-bump", stop_time=1.0, plant__m_c=120.0)
    _assert_equal(result, ours, ["plant.x_cw", "plant.F_dyn"])
    _, default = _ours("passive-bump", stop_time=1.0)
    assert np.max(np.abs(default["plant.x_cw"] - ours["plant.x_cw"])) > 1e-4  # the heavier car is another run


@pytest.mark.slow
def test_the_fmi3_container_in_fmpy_equals_our_run(tmp_path):
    sc = load_scenario("est-P1")
    fmu = write_container(sc.system, tmp_path, name="est-P1", stop_time=1.0, fmi_version=3)
    assert read_model_description(str(fmu)).fmiVersion == "3.0"
    result = simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3, output=KEY_SIGNALS)
    _, ours = _ours("est-P1", stop_time=1.0)  # P1's road moves at t = 0: the initialisation is ours too
    _assert_equal(result, ours, KEY_SIGNALS)


@pytest.mark.slow
def test_the_c_host_runs_the_container(est_bump, tmp_path):
    """The C host (tests/foreign/host.c) with the environment it needs for the bundle's FMUs today
    (``python_host_env``: whatever the embedded FMUs' runtime needs, the container passes on)."""
    build = foreign_build()
    host = build.compile_host(tmp_path)
    result = build.run_host(host, est_bump / "gauss-seidel" / "est-bump.fmu", 3.0, 1e-3, outputs=KEY_SIGNALS,
                            env=build.python_host_env())
    _, ours = _ours("est-bump")
    _assert_equal(result, ours, KEY_SIGNALS)


def test_a_scenario_with_a_time_function_is_refused_by_name(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "actuator-open-loop", "--format", "fmu",
                           "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "inputs.actuator.u_v: is a time function (kind 'sine')" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_what_a_container_cannot_hold_is_refused_before_anything_is_written(tmp_path):
    sc = load_scenario("passive-bump")
    sc.system.instances["road"].parameters["profile"] = "my road"
    sc.system.instances["plant"].parameters["n_sub"] = 2.5
    with pytest.raises(InputError) as err:
        write_container(sc.system, tmp_path / "out", name="bad name")
    text = str(err.value)
    assert "road.profile = 'my road': the container's start values cannot hold text with spaces" in text
    assert "plant.n_sub = 2.5: needs a whole number" in text
    assert "container name 'bad name'" in text
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_the_container_holds_the_systems_fmus_unchanged(est_bump):
    sc = load_scenario("est-bump")
    with zipfile.ZipFile(est_bump / "jacobi" / "est-bump.fmu") as z:
        names = z.namelist()
        txt = z.read("resources/container.txt").decode()
    # the toolbox unpacks each embedded FMU into resources/<index>/ and names it in container.txt
    page = zipfile.ZipFile(est_bump / "jacobi" / "est-bump.fmu").read("documentation/index.html").decode()
    assert "<code>controller.u_v -&gt; actuator.u_v</code>" in page and "Jacobi" in page
    assert "<code>plant.sensor_noise</code> = True" in page
    for spec in sc.system.instances.values():
        assert spec.fmu.name in txt
        with zipfile.ZipFile(spec.fmu) as fz:
            md = fz.read("modelDescription.xml")
        with zipfile.ZipFile(est_bump / "jacobi" / "est-bump.fmu") as z:
            embedded = [z.read(n) for n in names if n.endswith("/modelDescription.xml") and n.count("/") == 2]
        assert md in embedded
