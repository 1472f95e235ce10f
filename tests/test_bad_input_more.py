"""Bad input and faults, continued (docs/bad-input.md): a sidecar for every data file, a result
replaced with a word, damaged FMUs and absurd values refused with the name of what is wrong, refusals
before the run instead of at its first step, instances that go when they are freed, and a refused
step that every host ends on."""

from __future__ import annotations

import gc
import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from helpers import Fmi3Library, started_slave

from controller_fmu.slaves.adaptive_suspension_controller import AdaptiveSuspensionController
from controller_fmu.slaves.suspension_estimator import SuspensionEstimator
from orchestrator.cli import main
from orchestrator.fmubuild.build import ROOT
from orchestrator.results import read_result_meta, write_result
from plant_fmu.errors import InputError
from plant_fmu.slaves.linear_motor_actuator import LinearMotorActuator
from plant_fmu.slaves.quarter_car_plant import QuarterCarPlant
from plant_fmu.slaves.road_profile import RoadProfile

pytestmark = pytest.mark.fmu
FMUS = ROOT / "fmus"
MODELS = ("RoadProfile", "QuarterCarPlant", "LinearMotorActuator", "SuspensionEstimator",
          "AdaptiveSuspensionController")
SLAVES = (RoadProfile, QuarterCarPlant, LinearMotorActuator, SuspensionEstimator, AdaptiveSuspensionController)
FMUSIM = ROOT.parent / "shared" / "tools" / "fmusim" / "fmusim"


def _cli(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _last(slave) -> str:
    """The slave's last logged message."""
    return str(slave._get_log_queue()[-1].msg)


# --- 1. one sidecar for every data file ------------------------------------------------------------

def test_a_csv_and_a_parquet_result_of_one_name_keep_a_sidecar_each(tmp_path, capsys):
    out = tmp_path / "o"
    run = ["run", "passive-bump", "--stop-time", "0.5", "--out", str(out)]
    assert main([*run, "--set", "plant.m_c=100"]) == 0
    assert main([*run, "--set", "plant.m_c=150", "--format", "parquet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["passive-bump.csv", "passive-bump.csv.json",
                                                     "passive-bump.parquet", "passive-bump.parquet.json"]
    for fmt, m_c in (("csv", 100.0), ("parquet", 150.0)):
        side = json.loads((out / f"passive-bump.{fmt}.json").read_text())
        assert side["format"] == fmt and side["set"] == {"plant.m_c": m_c}
        assert read_result_meta(out / f"passive-bump.{fmt}") == side
    assert "wrote " + str(out / "passive-bump.parquet") + " and " + str(out / "passive-bump.parquet.json") in \
        capsys.readouterr().out


def test_a_sidecar_of_an_earlier_version_is_still_read_and_replaced_with_its_file(tmp_path):
    data = pd.DataFrame({"time": [0.0, 1e-3], "plant.x_cw": [0.0, 1.5]})
    path = tmp_path / "r.csv"
    write_result(data, path, {"scenario": "old"}, say=False)
    (tmp_path / "r.csv.json").rename(tmp_path / "r.json")  # where versions before 0.9 put it
    assert read_result_meta(path)["scenario"] == "old"
    (tmp_path / "r.json").write_text(json.dumps({"versions": {}, "format": "parquet"}))  # another file's
    with pytest.raises(InputError, match="no sidecar r.csv.json"):
        read_result_meta(path)
    (tmp_path / "r.json").write_text(json.dumps({"versions": {}, "format": "csv", "scenario": "old"}))
    said: list[str] = []
    write_result(data, path, {"scenario": "new"}, say=said.append)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.csv.json"]  # the old description went
    assert read_result_meta(path)["scenario"] == "new"
    assert said == [f"replaced {path} (it held scenario old)"]


# --- 2. a result replaced says so; --name keeps results apart --------------------------------------

def test_a_rerun_says_which_result_it_replaces_and_name_keeps_both(tmp_path):
    out = tmp_path / "o"
    run = ["run", "passive-bump", "--stop-time", "0.5", "--out", str(out)]
    first = _cli(*run, "--set", "plant.m_c=100", cwd=tmp_path)
    assert first.returncode == 0 and "replaced" not in first.stderr, first.stderr
    again = _cli(*run, "--set", "plant.m_c=120", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    line = next(x for x in again.stderr.splitlines() if "replaced" in x)
    assert line.startswith(f"suspension: note: replaced {out / 'passive-bump.csv'} (it held `suspension run "
                           f"passive-bump --stop-time 0.5 --out {out} --set plant.m_c=100`, settings "
                           "plant.m_c=100.0, written 20"), line
    kept = _cli(*run, "--set", "plant.m_c=150", "--name", "heavy", cwd=tmp_path)
    assert kept.returncode == 0 and "replaced" not in kept.stderr, kept.stderr
    assert json.loads((out / "passive-bump.csv.json").read_text())["set"] == {"plant.m_c": 120.0}
    assert json.loads((out / "heavy.csv.json").read_text())["set"] == {"plant.m_c": 150.0}
    for bad in ("../x", "", "a/b", "x.csv"):
        proc = _cli(*run, "--name", bad, cwd=tmp_path)
        assert proc.returncode == 2 and f"--name {bad!r}:" in proc.stderr and "Traceback" not in proc.stderr


def test_simulate_says_which_file_it_replaces(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["simulate", "--param", "m_c=100", "--out", str(out)]) == 0
    assert "replaced" not in capsys.readouterr().err
    assert main(["simulate", "--param", "m_c=110", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"suspension: note: replaced {out} (it held `suspension" in err and ", written 20" in err
    assert json.loads((tmp_path / "r.csv.json").read_text())["parameter_overrides"] == ["m_c=110"]


def test_fmus_copy_refuses_another_file_of_the_same_name_unless_forced(tmp_path, capsys):
    dest = tmp_path / "d"
    dest.mkdir()
    stranger = dest / "QuarterCarPlant.fmu"
    stranger.write_bytes(b"my own plant, not the bundle's")
    assert main(["fmus", "--copy", str(dest)]) == 2
    err = capsys.readouterr().err
    assert f"{stranger} is another file (not a readable FMU; this one is version " in err and "--force" in err
    assert stranger.read_bytes() == b"my own plant, not the bundle's" and [p.name for p in dest.iterdir()] == [
        "QuarterCarPlant.fmu"]  # nothing copied
    assert main(["fmus", "--copy", str(dest), "--force"]) == 0
    assert f"suspension: note: replaced {stranger} is another file" in capsys.readouterr().err
    assert stranger.read_bytes() == (FMUS / "QuarterCarPlant.fmu").read_bytes()
    assert main(["fmus", "--copy", str(dest)]) == 0  # the same files again: nothing to refuse
    assert "replaced" not in capsys.readouterr().err


# --- 3. a damaged FMU, a model step of 1e-320: clear messages, not internal errors ---------------------

def _without_linux_binary(tmp_path: Path) -> Path:
    out = tmp_path / "nobin.fmu"
    with zipfile.ZipFile(FMUS / "AdaptiveSuspensionController.fmu") as z, zipfile.ZipFile(out, "w") as o:
        for info in z.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                o.writestr(info, z.read(info))
    return out


def _corrupt_deflate(tmp_path: Path) -> Path:
    """The controller FMU with bytes of its largest compressed member (not the model description) flipped."""
    src = FMUS / "AdaptiveSuspensionController.fmu"
    data = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as z:
        info = max((i for i in z.infolist() if i.compress_type == zipfile.ZIP_DEFLATED
                    and i.filename != "modelDescription.xml"), key=lambda i: i.compress_size)
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for k in range(start + info.compress_size // 3, start + info.compress_size // 3 + 64):
        data[k] ^= 0x5A
    out = tmp_path / "corrupt.fmu"
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize(("make", "said"), [
    (_without_linux_binary, "has no binary for this machine (binaries/linux64/AdaptiveSuspensionController.so is "
                            "not in it; binaries for: win64): build or export the FMU for linux64"),
    (_corrupt_deflate, "broken zip archive ("),
])
def test_a_controller_fmu_that_cannot_load_is_refused_naming_the_file(tmp_path, capsys, make, said):
    fmu = make(tmp_path)
    out = tmp_path / "o"
    assert main(["run", "ideal-bump", "--controller", str(fmu), "--stop-time", "0.1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{fmu}" in err and said in err and "internal error" not in err
    assert err.count("\n") == 1, err  # one line
    assert not out.exists() or not any(out.iterdir())  # no result, no partial, no lock


def test_a_damaged_controller_fmu_is_not_exported(tmp_path, capsys):
    fmu = _corrupt_deflate(tmp_path)
    out = tmp_path / "ssp"
    assert main(["export", "ideal-bump", "--controller", str(fmu), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{fmu}: broken zip archive (" in err and "damaged" in err
    assert not out.exists()


@pytest.mark.parametrize(("setting", "said"), [
    ("plant.dt=1e-320", "--set plant.dt = 1e-320: beyond the plausible 1e-06 ... 1 s"),
    ("plant.dt=1e308", "--set plant.dt = 1e+308: beyond the plausible 1e-06 ... 1 s"),
    ("road.dt=1e-320", "--set road.dt = 1e-320: beyond the plausible 1e-06 ... 1 s"),
    ("plant.m_w=1e-320", "--set plant.m_w = 1e-320: beyond the plausible 0.001 ... 100000 kg"),
])
def test_a_model_step_or_mass_of_1e_320_is_refused_naming_the_parameter(tmp_path, capsys, setting, said):
    assert main(["run", "passive-bump", "--set", setting, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert said in err and "OverflowError" not in err and "internal error" not in err


def test_a_road_of_a_model_step_of_1e_320_is_refused_by_the_road_itself():
    from plant_fmu.roads import bump_road, iso8608_road

    with pytest.raises(InputError, match=r"bump road: 3.0 s at dt = 1e-320 s is inf samples; a run takes at most"):
        bump_road(dt=1e-320)
    with pytest.raises(InputError, match="shorter than one 1e\\+308 s step"):
        iso8608_road(road_class="A", dt=1e308)


# --- 4. every physical parameter within a plausible range, at the FMU and before the run ---------------

ABSURD = [
    (QuarterCarPlant, "m_c", 1e308), (QuarterCarPlant, "m_w", 1e308), (QuarterCarPlant, "m_w", 1e-320),
    (QuarterCarPlant, "c_c", 1e308), (QuarterCarPlant, "d_w", 1e308),
    (QuarterCarPlant, "g", 1e308), (QuarterCarPlant, "friction_chassis_force", 1e308),
    (QuarterCarPlant, "friction_relative_force", 1e308), (QuarterCarPlant, "friction_chassis_scaling", 1e308),
    (QuarterCarPlant, "friction_relative_scaling", 1e308), (QuarterCarPlant, "sigma_xdd_c", 1e308),
    (QuarterCarPlant, "sigma_xdd_w", 1e308), (QuarterCarPlant, "sigma_x_cw", 1e308),
    (LinearMotorActuator, "a21", 1e308), (LinearMotorActuator, "a21", -1e308), (LinearMotorActuator, "b1", 1e308),
    (LinearMotorActuator, "b2", -1e308), (LinearMotorActuator, "c1", 1e308), (LinearMotorActuator, "c2", -1e308),
    (LinearMotorActuator, "force_per_current", 1e308), (LinearMotorActuator, "sigma_i_act", 1e308),
    (RoadProfile, "gd_n0", 1e308), (RoadProfile, "dt", 1e-320),
    (SuspensionEstimator, "force_per_current", 1e308), (SuspensionEstimator, "m_c", 1e308),
    (SuspensionEstimator, "m_c", 1e-300), (SuspensionEstimator, "m_w", 1e-300), (SuspensionEstimator, "c_w", 1e300),
    (AdaptiveSuspensionController, "x_bar", 1e308), (AdaptiveSuspensionController, "c_c", 1e308),
    (AdaptiveSuspensionController, "c_w", 1e308), (AdaptiveSuspensionController, "m_c", 1e-320),
    (AdaptiveSuspensionController, "friction_chassis_force", 1e308),
    (AdaptiveSuspensionController, "friction_relative_scaling", 1e308),
]


@pytest.mark.parametrize(("cls", "name", "value"), ABSURD, ids=lambda x: getattr(x, "__name__", str(x)))
def test_absurd_parameters_are_refused_by_name_at_initialisation(cls, name, value):
    s = started_slave(cls, **{name: value})
    assert s._problem is not None and s._problem.startswith(f"invalid parameter: {name} = {value!r}")
    assert "beyond the plausible" in s._problem
    assert s.do_step(0.0, 1e-3) is False and "the model diverged" not in _last(s)  # and no step after it


def _fmu2(model: str, folder: Path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = FMUS / f"{model}.fmu"
    md = read_model_description(str(fmu))
    inst = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(folder)),
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    inst.instantiate(loggingOn=True)
    return inst, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize(("model", "name", "value"), [
    ("RoadProfile", "gd_n0", 1e308), ("QuarterCarPlant", "m_c", 1e308), ("LinearMotorActuator", "c1", 1e308),
    ("SuspensionEstimator", "c_w", 1e300), ("AdaptiveSuspensionController", "m_c", 1e-320)])
def test_each_fmu_answers_an_absurd_parameter_with_fmi2error_naming_it(tmp_path, capfd, model, name, value):
    inst, vr = _fmu2(model, tmp_path / "x")
    c, dll = inst.component, inst.dll
    assert dll.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert dll.fmi2EnterInitializationMode(c) == 0
    inst.setReal([vr[name]], [value])
    assert dll.fmi2ExitInitializationMode(c) == 3  # fmi2Error
    assert dll.fmi2DoStep(c, 0.0, 1e-3, 1) == 3
    inst.freeInstance()
    said = capfd.readouterr().out  # fmpy's default logger prints every message
    assert f"invalid parameter: {name} = {value!r}" in said and "beyond the plausible" in said, said


def test_the_settings_check_refuses_what_each_fmu_refuses_from_the_same_declarations():
    """One source: for every parameter with a plausibility bound, a value past either end is refused by
    ``--set`` (apply_settings on the five-FMU system) and by the slave at initialisation, both naming it."""
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.cosim.values import apply_settings

    system = load_scenario("est-bump").system
    slaves = dict(zip(("road", "plant", "actuator", "estimator", "controller"), SLAVES))
    checked = 0
    for inst, cls in slaves.items():
        for v in cls.variables:
            if v.causality != "parameter" or v.plausible is None:
                continue
            low, high = v.plausible
            for value in (high * 10 if high > 0 else 1.0, low * 10 if low < 0 else low / 10 if low > 0 else None):
                if value is None or (v.min is not None and value < v.min):
                    continue  # below a hard limit: refused as such (tested in test_bad_input.py)
                with pytest.raises(InputError, match=f"--set {inst}.{v.name} = .*: beyond the plausible"):
                    apply_settings(system, {f"{inst}.{v.name}": value})
                s = started_slave(cls, **{v.name: value})
                assert s._problem and s._problem.startswith(f"invalid parameter: {v.name} = "), (inst, v.name)
                checked += 1
    assert checked > 60


def test_every_physical_parameter_has_a_finite_range():
    """Every Real parameter is bounded on both sides (``min``/``max`` or its plausibility bound), but the
    Kalman covariances (refused at the first step by the filter design, naming the one furthest from its
    tuning) and the road's amplitude factor (refused by the road it would make: beyond 100 m)."""
    unbounded = set()
    for cls in SLAVES:
        for v in cls.variables:
            if v.causality == "parameter" and v.kind == "real":
                low = v.plausible[0] if v.plausible else v.min
                high = v.plausible[1] if v.plausible else v.max
                if low is None or high is None or not (math.isfinite(low) and math.isfinite(high)):
                    unbounded.add(f"{cls.__name__}.{v.name}")
    covariances = {f"SuspensionEstimator.{role}_{n}" for role in ("chassis", "wheel", "single")
                   for n in ("q_road", "q_x_cw", "q_xd_c", "q_x_wg", "q_xd_w", "r_xdd_c", "r_xdd_w", "r_x_cw")}
    assert unbounded == covariances | {"RoadProfile.scale"}


@pytest.mark.parametrize("cls", SLAVES, ids=lambda c: c.__name__)
def test_a_start_time_that_is_not_finite_is_refused(cls):
    for bad in (math.nan, math.inf, -math.inf):
        s = cls(instance_name="probe")
        s.setup_experiment(bad)
        assert f"fmi2SetupExperiment: start time {bad!r} s is not a finite number" in _last(s)
        assert s._port.t_next != s._port.t_next  # not taken: the first step may start anywhere (NaN)
    s = cls(instance_name="probe")
    s.setup_experiment(0.0, stop_time=math.nan)
    assert "stop time nan is not a number >= the start time 0.0" in _last(s)


@pytest.mark.parametrize("model", MODELS)
def test_every_fmu_answers_a_start_time_of_nan_with_an_error_in_fmi2_and_fmi3(tmp_path, capfd, model):
    inst, _ = _fmu2(model, tmp_path / "x")
    c, dll = inst.component, inst.dll
    for bad in (math.nan, math.inf, -math.inf):
        assert dll.fmi2SetupExperiment(c, 0, 0.0, bad, 0, 0.0) == 3
    assert dll.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0  # then a good one is taken
    inst.freeInstance()
    assert "fmi2SetupExperiment: start time nan s is not a finite number" in capfd.readouterr().out
    lib, token = _fmi3(model, tmp_path / "x3")
    i = lib.instantiate(token)
    assert i, lib.errors()
    for bad in (math.nan, math.inf):
        assert lib.call("fmi3EnterInitializationMode", lib.inst(i), False, 0.0, bad, False, 0.0) == 3
        assert f"fmi3EnterInitializationMode: start time {bad!r} s is not a finite number" in lib.errors()
    lib.call("fmi3FreeInstance", lib.inst(i))


def _fmi3(model: str, folder: Path):
    """The FMI 3 FMU ``model`` extracted into ``folder``, driven through ctypes: (library, token)."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(FMUS / "fmi3" / f"{model}.fmu") as z:
        z.extractall(folder)
    token = ET.parse(folder / "modelDescription.xml").getroot().get("instantiationToken")
    return Fmi3Library(folder, model), token


# --- 5. messages that name the value that is wrong --------------------------------------------------

@pytest.mark.parametrize("cls", SLAVES, ids=lambda c: c.__name__)
def test_a_nan_step_is_named_as_a_step_that_is_not_a_number(cls):
    s = started_slave(cls)
    assert s.do_step(0.0, math.nan) is False
    assert "communication step nan s is not a positive number" in _last(s) and "skips ahead" not in _last(s)
    assert s.do_step(0.0, 1e-3) is True  # and the instance goes on


def _rig(tmp_path: Path, step: float, plant: dict | None = None) -> Path:
    from orchestrator.cosim.scenarios import SYSTEM_DIR

    system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    system["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])} for k, v in system["instances"].items()}
    system["step"] = step
    if plant:
        system["instances"]["plant"]["parameters"] = plant
    (tmp_path / "rig.json").write_text(json.dumps(system))
    (tmp_path / "sc.json").write_text(json.dumps({"system": "rig.json", "road": "bump", "stop_time": 0.5}))
    return tmp_path / "sc.json"


def test_a_system_step_of_1e_12_s_is_refused_as_no_multiple_of_the_model_step(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(_rig(tmp_path, 1e-12)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "step 1e-12 s is not a whole multiple of the model step of road (RoadProfile.fmu: its parameter dt " \
           "(the FMU's start value), dt = 0.001 s)" in err
    assert "GiB" not in err and not out.exists()  # not the disk's fault, and nothing begun


@pytest.mark.parametrize(("setting", "name"), [
    ("estimator.m_c=1e-300", "estimator.m_c"), ("estimator.m_w=1e-300", "estimator.m_w"),
    ("estimator.c_w=1e300", "estimator.c_w"), ("controller.m_c=1e-320", "controller.m_c"),
    ("actuator.c1=1e308", "actuator.c1"), ("actuator.a21=1e308", "actuator.a21")])
def test_an_absurd_parameter_is_blamed_on_itself(tmp_path, capsys, setting, name):
    assert main(["run", "est-bump", "--set", setting, "--stop-time", "0.1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"--set {name} = " in err and "beyond the plausible" in err
    for wrong in ("chassis_q_road", "tau_slow", "diverged"):
        assert wrong not in err


# --- 6. refused before the run, not at its first step ---------------------------------------------

def test_a_sweep_past_its_roads_end_is_refused_before_its_first_point():
    from orchestrator.sweep.spec import spec_from_dict

    with pytest.raises(InputError) as info:
        spec_from_dict({"scenario": "passive-bump", "stop_time": 5.0, "grid": {"plant.m_c": [90.0, 100.0]}}, "s.json")
    said = str(info.value)
    assert said.startswith("s.json: stop_time 5 s lies past the end of the road in 2 of 2 points (plant.m_c = 90.0 "
                           "(road 'bump' ends at 3 s); plant.m_c = 100.0 (road 'bump' ends at 3 s)): set road.end "
                           "to hold"), said
    with pytest.raises(InputError, match=r"in 1 of 2 points \(road.end = error \(road 'bump' ends at 3 s\)\)"):
        spec_from_dict({"scenario": "passive-bump", "stop_time": 5.0, "grid": {"road.end": ["error", "hold"]}}, "s")
    held = spec_from_dict({"scenario": "passive-bump", "stop_time": 5.0, "set": {"road.end": "repeat"},
                           "grid": {"plant.m_c": [90.0, 100.0]}}, "s")
    assert len(held.points()) == 2
    within = spec_from_dict({"scenario": "passive-bump", "stop_time": 3.0, "grid": {"plant.m_c": [90.0]}}, "s")
    assert within.stop_time == 3.0  # exactly the road's length is inside it


def test_the_sweep_command_refuses_it_before_it_makes_anything(tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"scenario": "passive-bump", "stop_time": 5.0, "grid": {"plant.m_c": [90.0, 100.0]}}))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "sw")]) == 2
    assert "lies past the end of the road in 2 of 2 points" in capsys.readouterr().err
    assert not any((tmp_path / "sw").iterdir())  # no point run, no part, no lock


@pytest.mark.parametrize(("step", "plant", "said"), [
    (5e-4, None, "step 0.0005 s is not a whole multiple of the model step of road"),
    (1e-3, {"dt": 2e-3}, "step 0.001 s is not a whole multiple of the model step of plant (QuarterCarPlant.fmu: "
                         "its parameter dt as set, dt = 0.002 s); use a step of k * 0.002 s"),
    (200.0, None, "step 200.0 s is 200000 model steps of road (dt = 0.001 s); an FMU takes at most 100000"),
])
def test_a_step_the_fmus_would_refuse_is_refused_by_the_system_check(tmp_path, capsys, step, plant, said):
    out = tmp_path / "o"
    assert main(["run", str(_rig(tmp_path, step, plant)), "--stop-time", str(step * 2), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert said in err and "fmi2DoStep" not in err
    assert not out.exists()  # no partial result: nothing ran


def test_the_system_check_reads_an_fmi3_fmus_fixed_internal_step():
    from orchestrator.cosim.fmu_lookup import model_description
    from orchestrator.cosim.system_check import check, model_step
    from orchestrator.cosim.system_json import system_from_dict

    fmu = ROOT.parent / "shared" / "tools" / "fmusim" / "fmi3" / "Dahlquist.fmu"
    if not fmu.is_file():
        pytest.skip("no ../shared/tools/fmusim")
    assert model_step(model_description(fmu), {}) == (0.1, "its fixedInternalStepSize")
    for step, ok in ((0.05, False), (0.2, True)):
        found = check(system_from_dict({"instances": {"d": {"fmu": str(fmu)}}, "connections": [], "step": step},
                                       "d.json"))
        problems = [p for p in found.problems if "model step" in p]
        assert (problems == []) == ok, problems


def test_simulate_into_a_full_disk_is_refused_before_it_computes(tmp_path, capsys, monkeypatch):
    import orchestrator.reference.simulator as simulator

    def computed(*args, **kwargs):
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(simulator, "simulate", computed)
    monkeypatch.setattr(shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(10**12, 10**12 - 10**4, 10**4))
    out = tmp_path / "r.csv"
    assert main(["simulate", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: 3001 ticks x " in err and "columns of csv make about" in err and "more than the 0.0 GiB" in err
    assert not out.exists()


# --- 7. an instance freed is gone: no memory kept per instantiate/free cycle ------------------------

@pytest.mark.parametrize("cls", SLAVES, ids=lambda c: c.__name__)
def test_a_freed_slave_goes_by_reference_counting_alone(cls):
    """No reference cycle holds a slave (pythonfmu's variable closures, the port, the road's windows):
    its memory goes when the host frees it, not at the garbage collector's next full pass, which a host
    that makes few Python objects reaches rarely (the road's 60 000 samples are 6 MB an instance)."""
    def cycle():
        s = started_slave(cls)
        for n in range(3):
            assert s.do_step(n * 1e-3, 1e-3)
        s.terminate()

    cycle()  # imports, caches
    gc.collect()
    gc.disable()
    try:
        cycle()
        assert gc.collect() == 0  # nothing left for the collector: every object went by its reference count
    finally:
        gc.enable()


_CYCLES = r"""
import json, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

out = {}
for fmi, folder in (("2", sys.argv[1]), ("3", sys.argv[1] + "/fmi3")):
    for model in sys.argv[2:]:
        fmu = f"{folder}/{model}.fmu"
        md = read_model_description(fmu)
        cls = FMU2Slave if fmi == "2" else FMU3Slave
        s = cls(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=model, instanceName="x")
        samples = []
        for i in range(1000):  # a long-lived host: the library stays loaded, instances come and go
            s.instantiate()
            if fmi == "2":
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
            else:
                s.enterInitializationMode(startTime=0.0)
            s.exitInitializationMode()
            for k in range(10):
                s.doStep(k * 1e-3, 1e-3)
            s.terminate()
            (s.fmi2FreeInstance if fmi == "2" else s.fmi3FreeInstance)(s.component)
            if i % 100 == 0 or i == 999:
                samples.append(rss_mb())
        out[f"{model} FMI {fmi}"] = samples
print(json.dumps(out))
"""


@pytest.mark.slow
def test_instantiating_and_freeing_each_fmu_1000_times_keeps_memory_flat(tmp_path):
    """Resident memory of one process sampled every 100 cycles; from cycle 100 on it grows by at most 5 MB
    (the road grew by 130 MB in 1 000 cycles while its freed instances waited for the collector)."""
    proc = subprocess.run([sys.executable, "-c", _CYCLES, str(FMUS), *MODELS], capture_output=True, text=True,
                          timeout=1800, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(found) == 10
    grown = {k: round(max(v[1:]) - v[1], 1) for k, v in found.items()}
    assert all(g <= 5.0 for g in grown.values()), (grown, found)


# --- 8. a refused step is one every host ends on ---------------------------------------------------

_FMPY = r"""
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))  # a host retrying for ever grows past this
import fmpy
from fmpy.fmi1 import FMICallException
for path in sys.argv[1:]:
    try:
        fmpy.simulate_fmu(path, stop_time=1.0, output_interval=1.5e-3)
        print("returned", path)
    except FMICallException as exc:
        print("raised", exc.status, exc.function, path)
"""


def test_fmpy_ends_on_a_step_the_fmus_refuse(tmp_path):
    """fmpy calls a discarded step again for ever; our FMUs answer fmi2Error (fmi3Error), and it raises."""
    paths = [str(FMUS / f"{m}.fmu") for m in MODELS] + [str(FMUS / "fmi3" / "QuarterCarPlant.fmu")]
    proc = subprocess.run([sys.executable, "-c", _FMPY, *paths], capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [x for x in proc.stdout.splitlines() if x.startswith(("raised", "returned"))]  # not fmpy's log
    assert [x.split()[:3] for x in lines] == [["raised", "3", "fmi2DoStep"]] * 5 + [["raised", "3", "fmi3DoStep"]]
    assert "communication step 0.0015 s is not a whole multiple of the model step dt = 0.001 s" in proc.stdout + \
        proc.stderr


@pytest.mark.skipif(not FMUSIM.is_file(), reason="no ../shared/tools/fmusim")
@pytest.mark.parametrize("fmu", ["QuarterCarPlant.fmu", "fmi3/QuarterCarPlant.fmu"])
def test_fmusim_ends_on_a_step_the_fmus_refuse(tmp_path, fmu):
    proc = subprocess.run([str(FMUSIM), "--interface-type", "cs", "--stop-time", "1", "--output-interval", "1.5e-3",
                           "--output-file", str(tmp_path / "out.csv"), str(FMUS / fmu)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode != 0  # an error, not a short result said to be whole
    assert "is not a whole multiple of the model step dt = 0.001 s" in proc.stdout + proc.stderr


# --- 9. the exports' temporaries are named for their writer ------------------------------------------

def test_the_ssp_writers_temporary_is_named_for_its_writer(tmp_path, monkeypatch):
    """``.<name>.w<pid>-<start>.<random>.tmp``, as results.py names its own, so that the next writer into
    the folder removes what a killed one left (orchestrator.locks._left_by)."""
    from orchestrator.cosim.exchange.ssp import writer
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.results import writer_tag

    seen: list[list[str]] = []

    def fail(self, *args, **kwargs):
        seen.append(sorted(p.name for p in tmp_path.iterdir()))
        raise OSError("disk full")

    monkeypatch.setattr(writer.zipfile.ZipFile, "writestr", fail)
    with pytest.raises(OSError, match="disk full"):
        writer.write_ssp(load_scenario("passive-bump").system, tmp_path, name="rig", stop_time=0.1)
    assert len(seen) == 1 and len(seen[0]) == 1
    name = seen[0][0]
    assert name.startswith(f".rig.ssp.{writer_tag()}.") and name.endswith(".tmp"), name
    assert list(tmp_path.iterdir()) == []  # and removed when it failed


def test_the_container_writers_folder_is_named_for_its_writer(tmp_path, monkeypatch):
    pytest.importorskip("fmu_manipulation_toolbox")
    from orchestrator.cosim.exchange import container
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.results import writer_tag

    seen: list[list[str]] = []

    def fail(*args, **kwargs):
        seen.append(sorted(p.name for p in tmp_path.iterdir()))
        raise OSError("disk full")

    monkeypatch.setattr(container, "inside", fail)
    sc = load_scenario("passive-bump")
    with pytest.raises(OSError, match="disk full"):
        container.write_container(sc.system, tmp_path, name="rig", stop_time=0.1, fmi_version=2)
    assert len(seen) == 1 and len(seen[0]) == 1
    name = seen[0][0]
    assert name.startswith(f".rig.fmu.{writer_tag()}.") and name.endswith(".tmp"), name
    assert list(tmp_path.iterdir()) == []


def test_the_results_page_lists_sighup_among_the_signals_a_run_survives():
    text = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert "SIGHUP" in text and "129" in text
