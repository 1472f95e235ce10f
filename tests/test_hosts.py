"""The FMUs in hosts other than our master, beside other FMUs and other versions of
themselves, and FMUs from other tools swapped into our systems."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from helpers import foreign_build

from orchestrator.cosim.master import CoSimulationError, Execution, system_from_dict
from orchestrator.fmubuild.build import FMU_PACKAGES, ROOT, SLAVES, build_one, fmu_path
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

FMUS = ROOT / "fmus"


def _simulate(fmu: Path, stop: float, **kw):
    from fmpy import simulate_fmu

    return simulate_fmu(str(fmu), stop_time=stop, step_size=1e-3, output_interval=1e-3, **kw)


# --- fixed-step hosts ---------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_fmpy_simulate_fmu_runs_each_fmu_alone_for_60_s(slave):
    """fmpy passes next_time - time as the step: it drifts by about 1e-12 after 8 s."""
    r = _simulate(fmu_path(slave.model), 60.0)
    assert len(r) == 60001
    assert r["time"][-1] == 60.0


# --- code isolation -----------------------------------------------------------------------

def _patched_copy(src: Path, dest: Path, factor: float = 2.0) -> Path:
    """A copy of ``src`` whose bundled damper force is multiplied by ``factor`` (same names)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename.endswith("/plant_fmu/model.py"):
                text = data.decode()
                head = "def damper_force(v_d, v_tab, f_tab):"
                assert head in text
                text = text.replace(head, f"{head}\n    return {factor!r} * _damper_force_1(v_d, v_tab, f_tab)\n\n\n"
                                          "def _damper_force_1(v_d, v_tab, f_tab):", 1)
                data = text.encode()
            zout.writestr(item, data)
    return dest


def _passive_bump_system(plant_fmu: Path) -> dict:
    system = json.loads((ROOT / "orchestrator/data/systems/passive_rig.json").read_text())
    system["instances"]["plant"]["fmu"] = str(plant_fmu)
    system["instances"]["road"]["parameters"] = {"profile": "bump"}
    return system


def test_modified_copy_of_an_fmu_runs_its_own_code_in_our_master(tmp_path):
    original = Execution(system_from_dict(_passive_bump_system(FMUS / "QuarterCarPlant.fmu"))).run(1.0).data
    copy = _patched_copy(FMUS / "QuarterCarPlant.fmu", tmp_path / "QuarterCarPlant.fmu")
    patched = Execution(system_from_dict(_passive_bump_system(copy))).run(1.0).data
    again = Execution(system_from_dict(_passive_bump_system(FMUS / "QuarterCarPlant.fmu"))).run(1.0).data
    assert np.array_equal(original["plant.x_cw"], again["plant.x_cw"])
    # twice the damper force: visibly less deflection on the bump, and F_d doubled at equal v_d
    assert np.max(np.abs(patched["plant.x_cw"])) < 0.9 * np.max(np.abs(original["plant.x_cw"]))
    i = int(np.argmax(np.abs(patched["plant.v_d"].to_numpy())))
    from plant_fmu.model import damper_force
    from plant_fmu.parameters import QuarterCarParameters

    d = QuarterCarParameters().damper
    assert patched["plant.F_d"][i] == pytest.approx(2 * damper_force(patched["plant.v_d"][i], tuple(d.velocity),
                                                                     tuple(d.force)), rel=1e-12)


def test_modified_copy_changes_the_result_of_suspension_run(tmp_path):
    copy = _patched_copy(FMUS / "QuarterCarPlant.fmu", tmp_path / "QuarterCarPlant.fmu")
    (tmp_path / "rig.json").write_text(json.dumps(_passive_bump_system(copy)))
    (tmp_path / "mine.json").write_text(json.dumps({"system": "rig.json", "road": "bump"}))
    kpis = {}
    for name in ("passive-bump", str(tmp_path / "mine.json")):
        out = tmp_path / ("orig" if name == "passive-bump" else "copy")
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", name, "--out", str(out)],
                              capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        side = next(out.glob("*.json"))
        kpis[name] = json.loads(side.read_text())["kpis"]
    a, b = kpis["passive-bump"], kpis[str(tmp_path / "mine.json")]
    assert b["x_cw_max_abs"] < 0.9 * a["x_cw_max_abs"]


ISOLATION_SCRIPT = """
import sys
from fmpy import simulate_fmu
out = []
for name in sys.argv[1:]:
    r = simulate_fmu(name, stop_time=2.0, step_size=1e-3, output_interval=1e-3,
                     start_values={"F": 500.0} if name.endswith("QuarterCarPlant.fmu") else {})
    out.append((len(r), float(r[r.dtype.names[1]][-1])))
print(out, flush=True)
"""


def test_fmus_of_the_bundle_run_one_after_another_in_one_process(tmp_path):
    names = ["QuarterCarPlant", "SuspensionEstimator", "AdaptiveSuspensionController", "QuarterCarPlant"]
    proc = subprocess.run([sys.executable, "-c", ISOLATION_SCRIPT, *(str(FMUS / f"{n}.fmu") for n in names)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = eval(proc.stdout.strip().splitlines()[-1])  # noqa: S307 - our own script's output
    assert [n for n, _ in rows] == [2001] * 4
    assert rows[0] == rows[3]  # the plant again: same result after the others ran


def test_two_builds_with_different_code_each_run_their_own_code(tmp_path):
    plant = next(s for s in SLAVES if s.model == "QuarterCarPlant")
    built = {}
    for tag, factor in (("a", 1.0), ("b", 2.0)):
        root = tmp_path / tag
        for pkg in FMU_PACKAGES:
            shutil.copytree(ROOT / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
        model = root / "plant_fmu" / "model.py"
        if factor != 1.0:
            text = model.read_text()
            model.write_text(text.replace("def damper_force(v_d, v_tab, f_tab):",
                                          "def damper_force(v_d, v_tab, f_tab):\n"
                                          f"    return {factor!r} * _damper_force_1(v_d, v_tab, f_tab)\n\n\n"
                                          "def _damper_force_1(v_d, v_tab, f_tab):", 1))
        built[tag] = build_one(plant, tmp_path / f"out_{tag}", root)
    with zipfile.ZipFile(built["a"]) as za, zipfile.ZipFile(built["b"]) as zb:
        ma, mb = za.read("resources/slavemodule.txt"), zb.read("resources/slavemodule.txt")
    assert ma != mb
    runs = {tag: _simulate(built[tag], 1.0, start_values={"F": 500.0}) for tag in ("a", "b", "a")}
    runs["b2"] = _simulate(built["b"], 1.0, start_values={"F": 500.0})
    assert np.array_equal(runs["b"]["F_d"], runs["b2"]["F_d"])
    assert not np.allclose(runs["a"]["x_cw"], runs["b"]["x_cw"], rtol=1e-3)
    committed = _simulate(FMUS / "QuarterCarPlant.fmu", 1.0, start_values={"F": 500.0})
    assert np.array_equal(committed["x_cw"], runs["a"]["x_cw"])  # a is the current code


# --- honest model descriptions ------------------------------------------------------------

def _md_root(fmu: Path):
    with zipfile.ZipFile(fmu) as z:
        return ElementTree.fromstring(z.read("modelDescription.xml"))


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_exact_outputs_hold_their_start_after_initialisation_with_nonzero_inputs(slave, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = fmu_path(slave.model)
    md = read_model_description(str(fmu))
    root = _md_root(fmu)
    initial = {sv.get("name"): sv.get("initial") for sv in root.iter("ScalarVariable")}
    inst = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / "x")),
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    inst.instantiate()
    try:
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
        ins = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        for k, v in enumerate(ins):  # plausible non-zero inputs: 500 N, 0.01 m, 0.1 m/s, ...
            inst.setReal([v.valueReference], [{"N": 500.0, "m": 0.01}.get(v.unit, 0.1) * (1 + 0.1 * k)])
        inst.exitInitializationMode()
        outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        values = dict(zip([v.name for v in outs], inst.getReal([v.valueReference for v in outs])))
    finally:
        inst.terminate()
        inst.freeInstance()
    for v in outs:
        assert math.isfinite(values[v.name]), v.name
        if initial[v.name] == "exact":
            assert values[v.name] == float(v.start), f"{v.name} is declared exact with start {v.start}"
    if slave.model == "QuarterCarPlant":  # F = 500 N set at initialisation acts from t = 0 on: the sample at
        assert initial["xdd_c"] == "calculated" and values["xdd_c"] == 0.0  # t = 0 is the rig at rest before it


@pytest.mark.parametrize("slave", SLAVES, ids=lambda s: s.model)
def test_model_structure_has_no_direct_feedthrough_and_physical_ranges(slave):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path(slave.model)))
    assert md.outputs and all(u.dependencies == [] for u in md.outputs)
    calculated = {v.name for v in md.modelVariables if v.causality == "output" and v.initial == "calculated"}
    assert {u.variable.name for u in md.initialUnknowns} == calculated
    parameters = {v.name for v in md.modelVariables if v.causality == "parameter"}
    for u in md.initialUnknowns:  # the outputs at t = 0 depend on parameters only: any order of initialisation
        assert {d.name for d in u.dependencies} == parameters, u.variable.name
    ranges = {v.name: (v.min, v.max) for v in md.modelVariables}
    if slave.model == "QuarterCarPlant":
        assert float(ranges["m_c"][0]) == 0.0 and float(ranges["c_w"][0]) == 0.0 and int(ranges["n_sub"][0]) == 1
    if slave.model == "AdaptiveSuspensionController":
        assert (float(ranges["wheel_dead_zone"][0]), float(ranges["wheel_dead_zone"][1])) == (0.0, 1.0)


# --- FMUs from other tools ------------------------------------------------------------------

@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    build = foreign_build()
    out = tmp_path_factory.mktemp("foreign")
    return build, build.compile_gain_fmu(out), out


def _gain_rig(gain_fmu: Path, k: float, order=("controller", "plant", "actuator", "road")) -> dict:
    return {
        "name": "gain-rig", "step": 0.001, "algorithm": "gauss-seidel", "order": list(order),
        "instances": {
            "road": {"fmu": "RoadProfile.fmu", "parameters": {"profile": "bump"}},
            "plant": {"fmu": "QuarterCarPlant.fmu"},
            "actuator": {"fmu": "LinearMotorActuator.fmu"},
            "controller": {"fmu": str(gain_fmu), "parameters": {"k": k}},
        },
        "connections": [["road.x_g", "plant.x_g"], ["road.xd_g", "plant.xd_g"], ["actuator.F", "plant.F"],
                        ["plant.x_cw", "controller.x_cw"], ["controller.u_v", "actuator.u_v"]],
    }


def test_a_c_fmu_is_swapped_in_for_the_controller_by_a_system_file(foreign, tmp_path):
    """A unitless gain block written in C replaces the controller: u_v = k x_cw, which is the
    state feedback F_des = -k1 x_cw through the actuator's DC gain; the reference agrees."""
    from orchestrator.reference.simulator import StateFeedback, simulate
    from plant_fmu.parameters import ActuatorParameters
    from plant_fmu.roads import load_road

    _, gain, _ = foreign
    k1 = 3000.0  # N/m on x_cw
    k = -k1 / ActuatorParameters().dc_gain  # V/m
    ex = Execution(system_from_dict(_gain_rig(gain, k), "gain-rig.json"))
    res = ex.run(3.0)
    warnings = "\n".join(res.meta["warnings"])
    assert "plant.x_cw -> controller.x_cw: target has no unit (m -> none)" in warnings
    assert "controller.u_v -> actuator.u_v: source has no unit (none -> V)" in warnings
    assert "input controller.spare is neither connected nor given a value: it keeps its start value" in warnings
    d = res.data
    np.testing.assert_allclose(d["controller.u_v"].to_numpy()[1:], k * d["plant.x_cw"].to_numpy()[:-1], rtol=1e-12,
                               atol=1e-15)
    ref = simulate(load_road("bump"), StateFeedback(np.array([k1, 0.0, 0.0, 0.0])), coupling="held").data
    for name in ("x_cw", "F_dyn", "xdd_c"):
        a, b = d[f"plant.{name}"].to_numpy(), ref[name].to_numpy()[: len(d)]
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b)), name


def _with_unit(src: Path, dest: Path, variable: str, unit: str, definition: dict) -> Path:
    """A copy of the C FMU whose ``variable`` carries ``unit`` (with its UnitDefinition)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                root = ElementTree.fromstring(data)
                defs = ElementTree.Element("UnitDefinitions")
                u = ElementTree.SubElement(defs, "Unit", {"name": unit})
                ElementTree.SubElement(u, "BaseUnit", {k: str(v) for k, v in definition.items()})
                pos = [i for i, c in enumerate(root) if c.tag == "CoSimulation"][0] + 1
                root.insert(pos, defs)
                for sv in root.iter("ScalarVariable"):
                    if sv.get("name") == variable:
                        sv.find("Real").set("unit", unit)
                data = ElementTree.tostring(root, encoding="utf-8", xml_declaration=True)
            zout.writestr(item, data)
    return dest


def test_convertible_units_are_converted_by_factor(foreign, tmp_path):
    _, gain, _ = foreign
    mm = _with_unit(gain, tmp_path / "GainMM.fmu", "x_cw", "mm", {"m": 1, "factor": 0.001})
    k = -3000.0 / 317.815 / 1000.0  # V per mm: the same loop as in metres
    res = Execution(system_from_dict(_gain_rig(mm, k), "mm.json")).run(1.0)
    assert any("converted m -> mm (x 1000)" in w for w in res.meta["warnings"])
    d = res.data
    np.testing.assert_allclose(d["controller.u_v"].to_numpy()[1:], k * 1000.0 * d["plant.x_cw"].to_numpy()[:-1],
                               rtol=1e-12, atol=1e-15)
    metres = Execution(system_from_dict(_gain_rig(gain, k * 1000.0), "m.json")).run(1.0).data
    np.testing.assert_allclose(d["plant.x_cw"], metres["plant.x_cw"], rtol=1e-9, atol=1e-15)


def test_incompatible_units_are_refused_naming_both(foreign, tmp_path):
    _, gain, _ = foreign
    bad = _with_unit(gain, tmp_path / "GainN.fmu", "x_cw", "N", {"kg": 1, "m": 1, "s": -2})
    with pytest.raises(InputError, match=r"connection plant.x_cw -> controller.x_cw: units m -> N are incompatible"):
        Execution(system_from_dict(_gain_rig(bad, 1.0), "n.json"))


def test_c_host_runs_the_plant_and_the_controller(foreign, tmp_path):
    """A non-Python host with the old recipe (LD_PRELOAD libpython, PYTHONHOME, PYTHONPATH), which
    pythonfmu's binary needs: the bundle's runtime starts the preloaded libpython."""
    build, _, out = foreign
    host = build.compile_host(out)
    env = build.python_host_env()
    plant = build.run_host(host, FMUS / "QuarterCarPlant.fmu", 1.0, 1e-3, outputs=["x_cw", "F_dyn"],
                           inputs={"F": 500.0}, env=env)
    assert len(plant) == 1001 and plant["time"].iloc[-1] == pytest.approx(1.0, abs=1e-12)
    ours = _simulate(FMUS / "QuarterCarPlant.fmu", 1.0, start_values={"F": 500.0})
    np.testing.assert_allclose(plant["x_cw"], ours["x_cw"], rtol=1e-9, atol=1e-12)
    ctrl = build.run_host(host, FMUS / "AdaptiveSuspensionController.fmu", 1.0, 1e-3, outputs=["u_v", "q_fdyn"],
                          inputs={"x_cw_hat": 0.01, "F_dyn_hat": 200.0}, env=env)
    assert len(ctrl) == 1001 and np.all(np.isfinite(ctrl["u_v"]))
    assert ctrl["u_v"].iloc[-1] != 0.0


def test_a_refused_step_in_a_swapped_system_names_the_slave(foreign):
    _, gain, _ = foreign
    rig = _gain_rig(gain, 1.0)
    rig["instances"]["plant"]["parameters"] = {"m_c": -1.0}
    with pytest.raises(CoSimulationError,
                       match="plant: fmi2ExitInitializationMode returned error.*m_c = -1.0 kg: must be > 0"):
        Execution(system_from_dict(rig, "bad.json")).run(0.01)


LOGGER_SCRIPT = """
import gc, math, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from orchestrator.cosim.scenarios import load_scenario, run_scenario
for _ in range(3):
    sc = load_scenario("passive-bump"); sc.stop_time = 0.05; run_scenario(sc)
gc.collect()
fmu = "%s"
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
for i in range(10):
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, tempfile.mkdtemp()), modelIdentifier="RoadProfile",
                  instanceName="x")
    s.instantiate(loggingOn=True); s.setupExperiment(startTime=0.0); s.enterInitializationMode()
    s.setReal([vr["gd_n0"]], [math.nan])
    for call, args in ((s.exitInitializationMode, ()), (s.doStep, (0.0, 1e-3))):
        try:  # the bundle's runtime refuses the first (fmi2Error), pythonfmu's the second (Discard)
            call(*args)
        except FMICallException:
            pass
    s.terminate(); s.freeInstance()
print("done", flush=True)
"""


def test_fmus_logging_with_fmpy_defaults_after_our_runs_do_not_crash(tmp_path):
    """Our runs used to leave fmpy's process-wide logger proxy pointing at a freed logger: the
    next message of an FMU on fmpy's default callbacks was a segfault."""
    proc = subprocess.run([sys.executable, "-c", LOGGER_SCRIPT % (FMUS / "RoadProfile.fmu")], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().endswith("done")
    assert "gd_n0 = nan" in proc.stdout  # fmpy's own printer got the FMU's message


RELEASE_SCRIPT = """
from orchestrator.cosim.master import pythonfmu_binaries_loaded, release_pythonfmu_state
from orchestrator.cosim.scenarios import load_scenario, run_scenario
sc = load_scenario("est-bump"); sc.stop_time = 0.05; run_scenario(sc)
print(pythonfmu_binaries_loaded(), release_pythonfmu_state(), release_pythonfmu_state(), flush=True)
"""


@pytest.mark.parametrize("runtime", ["native", "pythonfmu"])
def test_the_fmu_libraries_teardown_is_emptied_before_exit(tmp_path, runtime):
    """pythonfmu's exit-time teardown writes into freed memory; emptying it first is harmless
    and repeatable, and the process then ends normally (no os._exit in this script). The
    bundle's own runtime has no such teardown: nothing to empty."""
    from orchestrator.fmubuild.build import with_pythonfmu_binary

    env = dict(os.environ)
    if runtime == "pythonfmu":
        for s in SLAVES:
            with_pythonfmu_binary(FMUS / f"{s.model}.fmu", tmp_path / "fmus")
        env["SUSPENSION_FMU_DIR"] = str(tmp_path / "fmus")
    proc = subprocess.run([sys.executable, "-c", RELEASE_SCRIPT], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    loaded, first, second = (int(x) for x in proc.stdout.split())
    if runtime == "native":
        assert loaded == first == second == 0
    else:  # the libraries still mapped (dlclose unmaps most of them)
        assert loaded == first >= 1 and second == first
