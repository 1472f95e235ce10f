"""The FMUs: slave classes called directly, then the built FMUs (model description, state)."""

from __future__ import annotations

import math
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest

from orchestrator.fmubuild.build import ROOT, SLAVES, fmu_path
from orchestrator.fmubuild.freshness import foreign_imports, stale_files
from plant_fmu import model
from plant_fmu.parameters import QuarterCarParameters

pytestmark = pytest.mark.fmu


# --- slave classes without building ---------------------------------------------------

def _plant_slave(**params):
    from plant_fmu.slaves.quarter_car_plant import QuarterCarPlant

    s = QuarterCarPlant(instance_name="plant")
    for k, v in params.items():
        setattr(s, k, v)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def _messages(slave) -> str:
    return " | ".join(m.msg for m in slave.log_queue)


def test_plant_slave_steps_the_model_functions():
    s = _plant_slave()
    p = QuarterCarParameters()
    pv, v, f = p.to_vector(), tuple(p.damper.velocity), tuple(p.damper.force)
    x = (0.0,) * 6
    for n in range(200):
        s.xd_g, s.F = 0.1 * math.sin(0.01 * n), 50.0
        assert s.do_step(n * 1e-3, 1e-3)
        x = model.rig_step(x, s.xd_g, 0.0, 50.0, model.PLANT_ONLY, pv, None, v, f, 1e-3, 3)
    assert (s.x_cw, s.xd_c, s.x_wg, s.xd_w) == pytest.approx(x[:4], rel=1e-15)
    assert s.F_dyn == pytest.approx(model.tire_force(x[2], x[3], s.xd_g, pv), rel=1e-15)


def test_nan_input_is_refused_naming_the_variable():
    s = _plant_slave()
    s.F = float("nan")
    assert s.do_step(0.0, 1e-3) is False
    assert "input F = nan is not finite" in _messages(s)
    s.F = 0.0
    assert s.do_step(0.0, 1e-3) is True  # the instance stays usable


def test_invalid_parameter_is_reported_at_the_first_step():
    s = _plant_slave(m_c=-5.0)
    assert "invalid parameter: m_c = -5.0 kg: must be > 0" in _messages(s)
    assert s.do_step(0.0, 1e-3) is False


def test_invalid_damper_table_string_is_reported():
    s = _plant_slave(damper_force="0 1 x")
    assert "damper_force" in _messages(s)


def test_changed_step_size_is_refused():
    s = _plant_slave()
    assert s.do_step(0.0, 1e-3)
    assert s.do_step(1e-3, 2e-3) is False
    assert "communication step changed from 0.001 s to 0.002 s" in _messages(s)


def test_road_slave_plays_back_the_road():
    from plant_fmu.roads import load_road
    from plant_fmu.slaves.road_profile import RoadProfile

    s = RoadProfile(instance_name="road")
    s.profile = "P2"
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    road = load_road("P2")
    for n in range(1, 500):
        assert s.do_step((n - 1) * 1e-3, 1e-3)
        assert (s.x_g, s.xd_g) == (road.x_g[n], road.xd_g[n])


def test_road_slave_reports_a_bad_csv(tmp_path):
    from plant_fmu.slaves.road_profile import RoadProfile

    bad = tmp_path / "r.csv"
    bad.write_text("distance,height\n0,0\n")
    s = RoadProfile(instance_name="road")
    s.profile, s.csv_path, s.speed_kmh = "csv", str(bad), 30.0
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert "lack 'distance,elevation'" in _messages(s)
    assert s.do_step(0.0, 1e-3) is False


# --- the built FMUs -------------------------------------------------------------------

@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_committed_fmu_is_fresh(slave):
    fmu = fmu_path(slave.model)
    assert fmu.is_file(), f"{fmu} missing: run 'suspension build-fmus'"
    assert stale_files(fmu) == [], "stale FMU: run 'suspension build-fmus' and commit fmus/"


def test_loading_an_fmu_compiles_nothing_and_an_edited_source_still_takes_effect(tmp_path):
    """Every .py in the FMU's resources carries a checked-hash pyc: a fresh interpreter
    that loads the FMU, writing bytecode, writes none and rewrites none; a .py edited after the
    build is compiled from the edit (its pyc no longer matches), and the check names the pyc."""
    import os
    import subprocess
    import sys

    from orchestrator.fmubuild.bytecode import bytecode_problems

    fmu = fmu_path("RoadProfile")
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "fmu")
        resources = {n[len("resources/"):]: z.read(n) for n in z.namelist()
                     if n.startswith("resources/") and not n.endswith("/")}
    private = next(k.split("/")[0] for k in resources if k.startswith("_RoadProfile_"))
    sources = [k for k in resources if k.endswith(".py")]
    pycs = {k: v for k, v in resources.items() if k.endswith(".pyc")}
    assert len(pycs) == len(sources) > 5 and bytecode_problems(fmu.name, resources) == []
    code = f"""
import sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
d = {str(tmp_path / "fmu")!r}
md = read_model_description(d + "/modelDescription.xml")
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="RoadProfile", instanceName="road")
s.instantiate(); s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
s.doStep(0.0, 1e-3)
print(sorted(m.__cached__ for k, m in sys.modules.items() if k.startswith("{private}.") and
             getattr(m, "__file__", "").endswith(".py")))
"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    before = {p: p.read_bytes() for p in (tmp_path / "fmu").rglob("*.pyc")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    after = {p: p.read_bytes() for p in (tmp_path / "fmu").rglob("*.pyc")}
    assert after == before  # nothing compiled, nothing rewritten
    assert "__pycache__" in out
    edited = tmp_path / "fmu" / "resources" / private / "fmu_glue" / "declarations.py"
    edited.write_text(edited.read_text() + "\nEDITED_AFTER_THE_BUILD = 1\n")
    resources[f"{private}/fmu_glue/declarations.py"] = edited.read_bytes()
    assert bytecode_problems(fmu.name, resources) == [
        f"{private}/fmu_glue/__pycache__/declarations.{sys.implementation.cache_tag}.pyc: compiled from another "
        f"source than the bundled {private}/fmu_glue/declarations.py"]
    probe = code.replace("print(sorted(", "print(sys.modules['" + private + ".fmu_glue.declarations']"
                         ".EDITED_AFTER_THE_BUILD, sorted(")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True).stdout
    assert out.startswith("1 ")


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_fmu_bundles_only_standard_library_code(slave):
    fmu = fmu_path(slave.model)
    assert foreign_imports(fmu) == []
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist() if n.startswith("resources/") and not n.startswith("resources/pythonfmu/")]
    assert not any("orchestrator" in n for n in names)
    if slave.model != "RoadProfile":  # the road module is the road FMU's alone
        assert not any(n.endswith("/roads.py") for n in names)
    if slave.model not in ("SuspensionEstimator",):
        assert not any(n.endswith("/estimator.py") for n in names)


def test_bundle_follows_the_slave_imports(tmp_path):
    """A module the slave script stops importing leaves the bundle; one it starts importing joins it."""
    import shutil

    from orchestrator.fmubuild.build import FMU_PACKAGES, SlaveScript, bundle_modules, plan

    for pkg in FMU_PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    script = tmp_path / "plant_fmu" / "slaves" / "quarter_car_plant.py"
    base = {p.relative_to(tmp_path).as_posix() for p in bundle_modules(script, tmp_path)}
    assert "plant_fmu/model.py" in base and "controller_fmu/gains.py" not in base
    script.write_text(script.read_text() + "\n\ndef _extra():\n    from controller_fmu import gains  # noqa: F401\n")
    grown = {p.relative_to(tmp_path).as_posix() for p in bundle_modules(script, tmp_path)}
    assert grown - base == {"controller_fmu/__init__.py", "controller_fmu/gains.py", "plant_fmu/data_files.py"}
    bundle = plan(SlaveScript("plant_fmu/slaves/quarter_car_plant.py", "QuarterCarPlant"), tmp_path)
    assert any(k.endswith("controller_fmu/data/redesigned_gains.json") for k in bundle.files)
    # every bundled import is renamed to the build's private package
    text = bundle.files[f"{bundle.module}.py"].decode()
    assert f"from {bundle.private}.controller_fmu import gains" in text
    assert "\nfrom plant_fmu" not in text


def test_fmu_side_packages_never_import_the_orchestrator():
    import ast

    from orchestrator.fmubuild.build import FMU_PACKAGES

    assert "fmu_glue" in FMU_PACKAGES
    for path in [p for pkg in FMU_PACKAGES for p in (ROOT / pkg).rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            mods = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                    [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            assert not any(m.split(".")[0] == "orchestrator" for m in mods), f"{path} imports {mods}"


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_fmpy_validates_the_fmu(slave):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_path(slave.model))) == []


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_model_description_carries_units_and_capabilities(slave):
    with zipfile.ZipFile(fmu_path(slave.model)) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    cs = root.find("CoSimulation").attrib
    assert cs["canGetAndSetFMUstate"] == "true" and cs["canSerializeFMUstate"] == "true"
    assert cs["canHandleVariableCommunicationStepSize"] == "false"
    assert float(root.find("DefaultExperiment").get("stepSize")) == 1e-3
    defined = {u.get("name") for u in root.iter("Unit")}
    physical = 0
    for sv in root.iter("ScalarVariable"):
        assert sv.get("description"), f"{sv.get('name')} has no description"
        assert sv.get("variability"), f"{sv.get('name')} has no explicit variability"
        if sv.get("causality") == "parameter":
            assert sv.get("initial") == "exact"
        if sv.get("causality") == "output":
            assert sv.get("initial") in ("exact", "calculated")
            assert (sv.get("initial") == "calculated") == (sv.find("Real").get("start") is None)
        real = sv.find("Real")
        if real is not None and real.get("unit"):
            physical += 1
            assert real.get("unit") in defined
    assert physical >= 2
    if slave.model == "QuarterCarPlant":
        units = {sv.get("name"): sv.find("Real").get("unit") for sv in root.iter("ScalarVariable")
                 if sv.find("Real") is not None}
        assert units["F_dyn"] == "N" and units["xdd_c"] == "m/s2" and units["c_w"] == "N/m"


def _open(model_name: str, name: str):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(fmu_path(model_name))
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=model_name, instanceName=name)
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr


def _drive(fmu, vr, n0: int, n1: int, force: float) -> np.ndarray:
    out = []
    for n in range(n0, n1):
        fmu.setReal([vr["xd_g"], vr["F"]], [0.2 * math.sin(0.02 * n), force])
        fmu.doStep(n * 1e-3, 1e-3)
        out.append(fmu.getReal([vr["x_cw"], vr["F_dyn"], vr["xdd_c_meas"]]))
    return np.array(out)


def test_two_instances_in_one_process_stay_independent():
    a, vra = _open("QuarterCarPlant", "a")
    b, vrb = _open("QuarterCarPlant", "b")
    try:
        for fmu, vr, m in ((a, vra, 94.38), (b, vrb, 150.0)):
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.setReal([vr["m_c"]], [m])
            fmu.exitInitializationMode()
        out_a, out_b = [], []
        for n in range(300):  # interleaved
            out_a.append(_drive(a, vra, n, n + 1, 100.0)[0])
            out_b.append(_drive(b, vrb, n, n + 1, -100.0)[0])
    finally:
        a.terminate(); a.freeInstance()  # noqa: E702
        b.terminate(); b.freeInstance()  # noqa: E702
    ref_a = _plant_slave()
    ref_b = _plant_slave(m_c=150.0)
    for ref, out, force in ((ref_a, out_a, 100.0), (ref_b, out_b, -100.0)):
        for n in range(300):
            ref.xd_g, ref.F = 0.2 * math.sin(0.02 * n), force
            ref.do_step(n * 1e-3, 1e-3)
            assert out[n][0] == ref.x_cw and out[n][1] == ref.F_dyn


def test_fmu_state_restores_the_whole_run_including_noise():
    fmu, vr = _open("QuarterCarPlant", "p")
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setBoolean([vr["sensor_noise"]], [True])
        fmu.exitInitializationMode()
        _drive(fmu, vr, 0, 500, 80.0)
        state = fmu.getFMUstate()
        first = _drive(fmu, vr, 500, 1000, 80.0)
        fmu.setFMUstate(state)
        again = _drive(fmu, vr, 500, 1000, 80.0)
        serial = fmu.serializeFMUstate(state)
        fmu.setFMUstate(fmu.deSerializeFMUstate(serial))
        third = _drive(fmu, vr, 500, 1000, 80.0)
        fmu.freeFMUstate(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    assert np.array_equal(first, again) and np.array_equal(first, third)
    assert np.std(first[:, 2]) > 0  # the noisy channel really is noisy


def test_two_actuators_and_two_roads_stay_independent():
    from plant_fmu.linear import actuator_zoh
    from plant_fmu.parameters import ActuatorParameters
    from plant_fmu.roads import load_road

    acts = [_open("LinearMotorActuator", n) for n in ("act_a", "act_b")]
    roads_ = [_open("RoadProfile", n) for n in ("road_a", "road_b")]
    try:
        for (fmu, vr), profile in zip(roads_, ("bump", "P2")):
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.setString([vr["profile"]], [profile])
            fmu.exitInitializationMode()
        for fmu, _ in acts:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        got = {k: [] for k in ("act_a", "act_b", "road_a", "road_b")}
        for n in range(1000):
            for (fmu, vr), name, u in zip(acts, ("act_a", "act_b"), (1.0, -0.5)):
                fmu.setReal([vr["u_v"]], [u])
                fmu.doStep(n * 1e-3, 1e-3)
                got[name].append(fmu.getReal([vr["F"]])[0])
            for (fmu, vr), name in zip(roads_, ("road_a", "road_b")):
                fmu.doStep(n * 1e-3, 1e-3)
                got[name].append(fmu.getReal([vr["x_g"]])[0])
    finally:
        for fmu, _ in acts + roads_:
            fmu.terminate()
            fmu.freeInstance()
    act = ActuatorParameters()
    phi, a = actuator_zoh(act, 1e-3), act.to_vector()
    for name, u in (("act_a", 1.0), ("act_b", -0.5)):
        z = (0.0, 0.0)
        for n in range(1000):
            z = model.actuator_step(*z, u, phi)
            assert got[name][n] == pytest.approx(model.actuator_force(*z, a), rel=1e-14, abs=1e-12)
    assert got["road_a"] == list(load_road("bump").x_g[1:1001])
    assert got["road_b"] == list(load_road("P2").x_g[1:1001])


def test_a_road_fed_as_x_g_alone_is_warned_of():
    """The dynamics run on the road velocity xd_g; x_g alone moves nothing but the absolute positions."""
    s = _plant_slave()
    for n in range(5):
        s.x_g = 0.01 * n
        assert s.do_step(n * 1e-3, 1e-3)
    warnings = [m.msg for m in s.log_queue if "xd_g has stayed 0" in m.msg]
    assert len(warnings) == 1 and "x_g moves (0.0 m, now 0.01 m at t = 0.001 s)" in warnings[0]
    assert s.x_cw == 0.0  # the rig stays at rest: nothing drove it
    s = _plant_slave()  # a normal road: x_g and xd_g move together; no warning
    for n in range(5):
        s.x_g, s.xd_g = 0.01 * n, 10.0
        assert s.do_step(n * 1e-3, 1e-3)
    assert not [m for m in s.log_queue if "xd_g has stayed 0" in m.msg]
