"""The closed loop as one FMU (``suspension export SCENARIO --format fmu``): a container of the
system's FMUs built with the FMU Manipulation Toolbox and its runtime patched here, run by fmpy,
the C host and the FMI Compliance Checker against our master's run of the same scenario; its steps,
its model description, its page; what is refused before anything is written."""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from helpers import foreign_build

from orchestrator.cosim.exchange.container import write_container
from orchestrator.cosim.exchange.container_native import RUNTIME_SOURCES
from orchestrator.cosim.scenarios import load_scenario, run_scenario
from orchestrator.fmubuild.build import ROOT
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

#: The signals the requirement names: the plant's and the controller's KPI signals.
KEY_SIGNALS = ["plant.x_cw", "plant.F_dyn", "plant.xdd_c", "controller.u_v", "controller.q_fdyn", "controller.q_susp"]
RTOL = 1e-9
FMUCHK = ROOT.parent / "shared" / "tools" / "fmuchk" / "fmuCheck.linux64"
#: What the runtime says of a step off its grid.
REFUSED = ("DoStep refused: communicationStepSize = 0.0015 s is not a whole multiple of the container's step, 0.001 s",
           "Allowed: 0.001, 0.002, 0.003 s, ... (any whole multiple of 0.001 s)")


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


class _Log:
    """fmpy's logger callback (FMI 2), keeping (status, message)."""

    def __init__(self):
        self.messages: list[tuple[int, str]] = []

    def __call__(self, component, instance, status, category, message):
        self.messages.append((int(status), message.decode("utf-8", "replace")))


@pytest.fixture(scope="module")
def est_bump(tmp_path_factory):
    """est-bump exported as the CLI does, once with the scenario's algorithm (Gauss-Seidel), once as Jacobi,
    once with the FMI 3.0 interface around the FMI 2 FMUs (the FMI 3 FMUs inside: tests/test_fmi3.py)."""
    out = tmp_path_factory.mktemp("container")
    for alg, fmi in (("gauss-seidel", "2"), ("jacobi", "2"), ("gauss-seidel", "3")):
        folder = out / (alg if fmi == "2" else "fmi3")
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "est-bump", "--format", "fmu",
                               "--out", str(folder), "--algorithm", alg, "--fmi", fmi, "--embed-fmi", "2"],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        assert f"wrote {folder / 'est-bump.fmu'}" in proc.stdout
    return out


@pytest.fixture(scope="module")
def ours_gs():
    return _ours("est-bump")[1]


def test_the_container_in_fmpy_equals_our_jacobi_run(est_bump):
    """fmpy.simulate_fmu(DIR/est-bump.fmu, stop_time=3) with fmpy's own choice of output interval (it
    doubles the 1 ms step until at most 1000 points: every 4th tick here; the container steps 1 ms inside)."""
    fmu = est_bump / "jacobi" / "est-bump.fmu"
    result = simulate_fmu(str(fmu), stop_time=3.0, output=KEY_SIGNALS)
    _, ours = _ours("est-bump", "jacobi")
    every = round((result["time"][1] - result["time"][0]) / 1e-3)
    assert every == 4 and result["time"][-1] == pytest.approx(3.0)
    _assert_equal(result, ours, KEY_SIGNALS, every)


def test_the_gauss_seidel_container_equals_our_gauss_seidel_run_in_every_output(est_bump, ours_gs):
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    columns = [c for c in ours_gs.columns if c != "time"]
    log = _Log()
    result = simulate_fmu(str(fmu), stop_time=3.0, output_interval=1e-3, output=columns, logger=log)
    _assert_equal(result, ours_gs, columns)
    assert all(np.array_equal(result[c], ours_gs[c]) for c in columns)  # bit for bit, in fact
    # a run that went right logs nothing above Info ("Solver configure...." was an error of every instantiation)
    assert [m for m in log.messages if m[0] > 0] == []
    # and the two algorithms differ: the test above can tell them apart
    _, jacobi = _ours("est-bump", "jacobi")
    assert np.max(np.abs(jacobi["plant.x_cw"] - ours_gs["plant.x_cw"])) > 1e-6


@pytest.mark.parametrize("every", [2, 4])
def test_a_step_of_whole_milliseconds_equals_the_1ms_run_at_its_points(est_bump, ours_gs, every):
    """A 2 ms or 4 ms communication step: the container does 2 or 4 steps of 1 ms, the values at its points are
    those of the 1 ms run, bit for bit."""
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    result = simulate_fmu(str(fmu), stop_time=3.0, output_interval=every * 1e-3, output=KEY_SIGNALS)
    _assert_equal(result, ours_gs, KEY_SIGNALS, every)
    assert all(np.array_equal(result[c], ours_gs[c].iloc[::every]) for c in KEY_SIGNALS)


@pytest.mark.parametrize("folder", ["gauss-seidel", "fmi3"])
@pytest.mark.parametrize("step", [1.5e-3, 0.5e-3, 2.5e-3])
def test_a_step_off_the_1ms_grid_is_refused_naming_the_steps_allowed(est_bump, folder, step):
    """Not answered with the values of the last whole millisecond (the toolbox 2.0 did, without a word): the
    step is refused with fmi2Error / fmi3Error, which fmpy raises, and the message names the steps allowed."""
    fmu = est_bump / folder / "est-bump.fmu"
    messages: list[str] = []

    def log2(component, instance, status, category, message):
        messages.append(message.decode())

    def log3(env, status, category, message):
        messages.append(message.decode())

    with pytest.raises(FMICallException) as err:
        simulate_fmu(str(fmu), stop_time=0.01, output_interval=step, output=["plant.x_cw"],
                     logger=log3 if folder == "fmi3" else log2)
    assert err.value.status == 3  # fmi2Error, fmi3Error
    said = [m for m in messages if m.startswith("DoStep refused")]
    assert len(said) == 1, messages
    assert f"communicationStepSize = {step!r} s is not a whole multiple of the container's step, 0.001 s" in said[0]
    assert REFUSED[1] in said[0] and "The container stays at t = 0 s." in said[0]


def test_the_hosts_tolerance_does_not_change_the_containers_steps(est_bump, ours_gs):
    """A relative tolerance of 1e-3 once compared the container's times: each 1 ms step
    made two internal steps. Now it goes to the FMUs only, and the run is the run without it."""
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    result = simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3, output=KEY_SIGNALS, relative_tolerance=1e-3)
    _assert_equal(result, ours_gs.iloc[:1001], KEY_SIGNALS)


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


@pytest.mark.parametrize("folder", ["gauss-seidel", "fmi3"])
def test_every_variable_carries_the_unit_and_description_of_the_variable_it_stands_for(est_bump, folder):
    """Units, display units, bounds, descriptions and types as the embedded FMUs declare them, and the
    UnitDefinitions of every unit used, defined as the embedded FMUs define them (FMI 2 and 3)."""
    fmu = est_bump / folder / "est-bump.fmu"
    md = read_model_description(str(fmu))
    sc = load_scenario("est-bump")
    embedded = {inst: read_model_description(str(spec.fmu)) for inst, spec in sc.system.instances.items()}
    lower = {Path(spec.fmu.name).stem.lower(): inst for inst, spec in sc.system.instances.items()}
    defined = {u.name: u for u in md.unitDefinitions}
    checked = with_unit = 0
    for v in md.modelVariables:
        if v.name == "time":
            continue
        head, _, var = v.name.partition(".")
        inst = head if head in embedded else lower[head]  # <instance>.<variable> or a link <fmu>.<output>
        src = next(x for x in embedded[inst].modelVariables if x.name == var)
        assert (v.unit, v.displayUnit, v.description) == (src.unit, src.displayUnit, src.description), v.name
        assert (v.min, v.max) == (src.min, src.max), v.name
        assert v.type.replace("Float64", "Real").replace("Int32", "Integer") == src.type, v.name
        if src.unit:
            with_unit += 1
            theirs = next(u for u in embedded[inst].unitDefinitions if u.name == src.unit)
            ours = defined[src.unit]
            assert [getattr(ours.baseUnit, k) for k in ("kg", "m", "s", "A", "factor", "offset")] == \
                [getattr(theirs.baseUnit, k) for k in ("kg", "m", "s", "A", "factor", "offset")], src.unit
        checked += 1
    assert checked == len(md.modelVariables) - 1 >= 170 and with_unit > 120


@pytest.mark.parametrize("folder", ["gauss-seidel", "jacobi", "fmi3"])
def test_fmpy_validate_finds_no_problem(est_bump, folder):
    """The toolbox listed outputs with initial="exact" among the InitialUnknowns (FMI 2.0 2.2.8 leaves them out)."""
    fmu = est_bump / folder / "est-bump.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert {u.variable.name for u in md.initialUnknowns} == {
        v.name for v in md.modelVariables if v.causality == "output" and v.initial in (None, "approx", "calculated")}
    assert any(v.causality == "output" and v.initial == "exact" for v in md.modelVariables)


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
def test_the_c_host_runs_the_container_and_refuses_a_step_off_its_grid(est_bump, ours_gs, tmp_path):
    """The C host (tests/foreign/host.c) with the environment it needs for the bundle's FMUs today
    (``python_host_env``: whatever the embedded FMUs' runtime needs, the container passes on): at 1 ms and
    2 ms equal to our master at their points; at 1.5 ms it stops at the first step with the runtime's message."""
    build = foreign_build()
    host = build.compile_host(tmp_path)
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    for every in (1, 2):
        result = build.run_host(host, fmu, 3.0, every * 1e-3, outputs=KEY_SIGNALS, env=build.python_host_env())
        _assert_equal(result, ours_gs, KEY_SIGNALS, every)
    with pytest.raises(build.HostError) as err:
        build.run_host(host, fmu, 0.003, 1.5e-3, outputs=KEY_SIGNALS, env=build.python_host_env())
    assert "host: fmi2DoStep (est_bump #1) returned fmi2Error at t = 0\n" in err.value.stderr
    assert REFUSED[0] in err.value.stderr and REFUSED[1] in err.value.stderr


@pytest.mark.slow
@pytest.mark.skipif(not FMUCHK.is_file(), reason="no FMI Compliance Checker at ../shared/tools/fmuchk")
def test_the_fmi_compliance_checker_runs_the_container_at_1ms_as_our_master(est_bump, ours_gs, tmp_path):
    """``fmuCheck.linux64 -h 1e-3 -s 3`` (``-n 0``: a row at every step), from an empty environment but the
    machine's OpenBLAS settings (the estimator's last digits follow OpenBLAS's kernel; with them the run is ours bit
    for bit): no warning or error, every output equal to ours (it prints 17 digits); a 1.5 ms step: the
    runtime's message, exit 1."""
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    out = tmp_path / "out.csv"
    env = {"PATH": "/usr/bin:/bin", **{k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")}}
    proc = subprocess.run([str(FMUCHK), "-h", "1e-3", "-s", "3", "-n", "0", "-o", str(out), str(fmu)],
                          capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "FMU reported:\n\t0 warning(s) and error(s)" in proc.stderr and "\t0 Error(s)" in proc.stderr
    result = pd.read_csv(out)
    columns = [c for c in ours_gs.columns if c != "time"]
    assert set(columns) <= set(result.columns)
    _assert_equal(result, ours_gs, columns)
    proc = subprocess.run([str(FMUCHK), "-h", "1.5e-3", "-s", "0.01", "-n", "0", "-o", str(tmp_path / "o.csv"),
                           str(fmu)], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 1
    assert REFUSED[0] in proc.stderr and REFUSED[1] in proc.stderr


def test_the_containers_page_lists_every_variable_draws_the_system_and_links_each_fmu(est_bump):
    fmu = est_bump / "gauss-seidel" / "est-bump.fmu"
    md = read_model_description(str(fmu))
    sc = load_scenario("est-bump")
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        page = z.read("documentation/index.html").decode()
        svg = z.read("documentation/system.svg").decode()
        icon = z.read("model.png")
    rows = dict(re.findall(r'<tr id="([^"]+)">(.*?)</tr>', page))
    assert set(rows) == {v.name for v in md.modelVariables}
    for v in md.modelVariables:
        cells = re.findall(r"<td>(.*?)</td>", rows[v.name])
        assert cells[1] == v.causality and html.unescape(cells[4]) == (v.unit or "")
        assert html.unescape(cells[6]) == (v.description or ""), v.name
    assert html.escape("estimated dynamic wheel load") in rows["estimator.F_dyn_hat"]
    links = re.findall(r'<a href="\.\./(resources/\d\d/documentation/index\.html)">', page)
    assert len(links) == len(sc.system.instances) and set(links) <= names
    for inst in sc.system.instances:  # every instance drawn (text kept as text in the SVG)
        assert f">{inst}<" in svg
    assert "x_cw_hat" in svg and "u_v" in svg
    assert "Gauss-Seidel, in the order estimator, controller, plant, actuator, road" in page
    assert "whole multiple of 0.001 s" in page and "output_interval=0.001" in page
    assert icon.startswith(b"\x89PNG\r\n\x1a\n")
    # the embedded FMUs are unchanged
    for spec in sc.system.instances.values():
        with zipfile.ZipFile(spec.fmu) as fz, zipfile.ZipFile(fmu) as z:
            md_bytes = fz.read("modelDescription.xml")
            assert md_bytes in [z.read(n) for n in names if n.endswith("/modelDescription.xml") and n.count("/") == 2]


def test_the_runtime_is_the_toolboxs_with_the_patch_kept_beside_it(est_bump, tmp_path):
    """The patch in toolbox_runtime/ is the difference the sources there carry (it reverses cleanly), and the
    container's linux64 binary is the one built from them (its version tag), the toolbox's win64 one left."""
    if shutil.which("patch") is None:
        pytest.skip("no patch program")
    with zipfile.ZipFile(est_bump / "gauss-seidel" / "est-bump.fmu") as z:
        assert b"V2.0+adaptive-suspension.1" in z.read("binaries/linux64/est_bump.so")
        assert "binaries/win64/est_bump.dll" in z.namelist()
    with zipfile.ZipFile(est_bump / "fmi3" / "est-bump.fmu") as z:
        assert b"V2.0+adaptive-suspension.1" in z.read("binaries/x86_64-linux/est_bump.so")
        assert not [n for n in z.namelist() if n.startswith("binaries/linux64")]
    patch = RUNTIME_SOURCES / "fmu-manipulation-toolbox-2.0.patch"
    assert (RUNTIME_SOURCES / "LICENSE.txt").read_text().startswith("Copyright (c) 2024-2026 Renault SAS")
    sources = tmp_path / "container"  # the patch names container/... from the sdist's root
    sources.mkdir()
    for f in [*RUNTIME_SOURCES.glob("*.c"), *RUNTIME_SOURCES.glob("*.h")]:
        shutil.copyfile(f, sources / f.name)
    proc = subprocess.run(["patch", "-R", "-p1", "--dry-run", "-d", str(tmp_path), "-i", str(patch)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "container/container.c" in proc.stdout and "container/version.h" in proc.stdout


def test_a_scenario_with_a_time_function_is_refused_by_name(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "actuator-open-loop", "--format", "fmu",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "inputs.actuator.u_v: is a time function (kind 'sine')" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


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
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("setting, said", [
    ("plant.m_c=-1", "plant.m_c = -1.0: must be > 0 kg"),
    ("plant.n_sub=0", "plant.n_sub = 0: must be >= 1"),
])
def test_a_value_an_fmu_refuses_is_refused_as_run_refuses_it_and_nothing_is_written(tmp_path, setting, said):
    """``--set plant.m_c=-1``: the message ``suspension run`` gives, exit 2, no results/fmu/ folder."""
    run = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "est-bump", "--set", setting,
                          "--out", str(tmp_path / "run")], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 2 and said in run.stderr, run.stderr
    here = tmp_path / "export"
    here.mkdir()
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "est-bump", "--format", "fmu",
                           "--set", setting], capture_output=True, text=True, cwd=here)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == run.stderr  # the very message of run
    assert "Traceback" not in proc.stderr
    assert list(here.iterdir()) == []  # no results/fmu/


def test_without_the_container_extra_the_export_names_it_and_writes_nothing(tmp_path):
    """The toolbox hidden from the interpreter: the extra is named first, exit 2, no folder."""
    code = ("import sys; sys.modules['fmu_manipulation_toolbox'] = None\n"
            "from orchestrator.cli import main\n"
            "sys.exit(main(['export', 'est-bump', '--format', 'fmu', '--out', 'out']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert "--format fmu needs the extra [container]" in proc.stderr
    assert "pip install 'adaptive-suspension[container]'" in proc.stderr
    assert list(tmp_path.iterdir()) == []
