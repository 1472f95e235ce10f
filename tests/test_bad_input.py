"""Bad input and faults: every case gets a clear error, nothing crashes, no result is lost.

One test per finding of the hostile-user review (a % in a message, concurrent runs, --set
parsing, destroyed results, divergence, FMU-level faults, interrupts)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import hold_env, sigint_as_at_a_terminal, started_slave, wait_for, wait_for_hold

from orchestrator.cosim.scenarios import SYSTEM_DIR
from orchestrator.fmubuild.build import ROOT
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu
FMUS = ROOT / "fmus"


def _cli(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _no_traceback(proc: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode in (0, 1, 2, 130), (proc.returncode, proc.stderr)  # never a signal (-11, -6)


# --- 1. a % in any text that reaches an FMU message ------------------------------------------

def test_percent_in_a_parameter_gives_a_message_not_a_crash(tmp_path):
    # refused before anything runs: a control law is one of the laws
    proc = _cli("run", "ideal-bump", "--set", "controller.law=%s%n%d%x", "--stop-time", "0.1",
                "--out", str(tmp_path), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2
    assert "'%s%n%d%x': is not one of passive" in proc.stderr  # printed as typed, no stack values
    # refused by the FMU: its message goes through the FMI logger
    proc = _cli("run", "ideal-bump", "--set", "plant.damper_velocity=%s%n%d%x", "--stop-time", "0.1",
                "--out", str(tmp_path), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1
    assert "'%s%n%d%x' is not a list of numbers" in proc.stderr


def test_percent_in_a_csv_road_path_runs(tmp_path):
    folder = tmp_path / "100% real %s road"
    folder.mkdir()
    road = folder / "r%d.csv"
    road.write_text("time,x_g\n" + "".join(f"{i * 1e-3},{0.01 * np.sin(i * 1e-2)}\n" for i in range(600)))
    system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    system["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])} for k, v in system["instances"].items()}
    system["instances"]["road"]["parameters"] = {"profile": "csv", "csv_path": str(road), "speed_kmh": 0.0}
    (tmp_path / "rig.json").write_text(json.dumps(system))
    (tmp_path / "sc.json").write_text(json.dumps({"system": "rig.json", "stop_time": 0.5}))
    proc = _cli("run", str(tmp_path / "sc.json"), "--out", str(tmp_path / "out"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 0, proc.stderr
    d = pd.read_csv(tmp_path / "out" / "sc.csv")
    assert d["road.x_g"].iloc[300] == pytest.approx(0.01 * np.sin(3.0), rel=1e-9)
    missing = folder / "nope%s.csv"
    system["instances"]["road"]["parameters"]["csv_path"] = str(missing)
    (tmp_path / "rig.json").write_text(json.dumps(system))
    proc = _cli("run", str(tmp_path / "sc.json"), "--out", str(tmp_path / "out2"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2 and f"{missing}: no such file" in proc.stderr  # found before the run


# --- 2. concurrent runs into one folder ------------------------------------------------------

def test_concurrent_runs_into_one_folder_never_mix(tmp_path):
    out = tmp_path / "out"
    hold, lock = tmp_path / "hold", out / "passive-P1.csv.lock"
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", "passive-P1", "--stop-time", "6", "--out", str(out)]
    first = subprocess.Popen([*cmd, "--set", "plant.m_c=90"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=tmp_path, env=hold_env(hold, 1000))
    try:  # the first holds the lock, held at tick 1000 until the hold file goes, however long the second takes
        wait_for_hold(hold, first)
        second = subprocess.run([*cmd, "--set", "plant.m_c=100"], capture_output=True, text=True, cwd=tmp_path,
                                timeout=300)
    finally:
        hold.unlink(missing_ok=True)
    first_err = first.communicate(timeout=300)[1]
    assert first.returncode == 0, first_err
    assert second.returncode == 2 and "another run" in second.stderr and "is writing" in second.stderr
    side = json.loads((out / "passive-P1.csv.json").read_text())
    assert side["set"] == {"plant.m_c": 90.0} and side["stop_time"] == 6.0
    assert len(pd.read_csv(out / "passive-P1.csv")) == 6001
    assert not lock.exists()
    # after the first is done, the second may run: the result is replaced whole, with its own record
    again = _cli("run", "passive-P1", "--stop-time", "2", "--set", "plant.m_c=100", "--out", str(out), cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    side = json.loads((out / "passive-P1.csv.json").read_text())
    assert side["set"] == {"plant.m_c": 100.0} and len(pd.read_csv(out / "passive-P1.csv")) == 2001
    assert side["command"][:3] == ["suspension", "run", "passive-P1"]


# --- 3. --set and other arguments are read as the variable's type ------------------------------

@pytest.mark.parametrize(("args", "message"), [
    (["--set", "plant.n_sub=2.7"], "--set plant.n_sub = 2.7: needs a whole number"),
    (["--set", "plant.m_c=abc"], "--set plant.m_c = 'abc': needs a number"),
    (["--set", "plant.tire_lift_off=maybe"], "needs true or false"),
    (["--set", "plant.mc=1"], "has no variable 'mc'; did you mean m_c"),
    (["--set", "nobody.m_c=1"], "no instance 'nobody'"),
    (["--set", "plant.xdd_c=1"], "plant.xdd_c is an output, not a parameter"),
    (["--stop-time", "0"], "--stop-time 0.0: needs a positive number"),
    (["--stop-time", "nan"], "--stop-time nan: needs a positive number"),
    (["--stop-time", "inf"], "--stop-time inf: needs a positive number"),
    (["--stop-time", "1e9", "--set", "road.end=hold"], "GiB, more than the"),
    (["--stop-time", "0.0005"], "is not a positive whole number of 0.001 s steps"),
])
def test_run_arguments_are_refused_in_one_line(tmp_path, args, message):
    proc = _cli("run", "passive-bump", *args, "--out", str(tmp_path), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2
    assert message in proc.stderr and proc.stderr.strip().count("\n") == 0, proc.stderr


@pytest.mark.parametrize("word", ["off", "no", "false", "0", "OFF"])
def test_boolean_words_switch_lift_off_off(tmp_path, word):
    from orchestrator.cli import main

    assert main(["run", "passive-bump", "--set", f"plant.tire_lift_off={word}", "--stop-time", "0.7",
                 "--out", str(tmp_path)]) == 0
    side = json.loads((tmp_path / "passive-bump.csv.json").read_text())
    assert side["set"] == {"plant.tire_lift_off": False}


def test_scenario_files_in_other_encodings_and_with_wrong_types(tmp_path, capsys):
    from orchestrator.cli import main

    body = {"system": str(SYSTEM_DIR / "passive_rig.json"), "road": "bump", "stop_time": 0.2,
            "description": "Straße, Ölwechsel"}
    (tmp_path / "u16.json").write_bytes(json.dumps(body, ensure_ascii=False).encode("utf-16"))
    assert main(["run", str(tmp_path / "u16.json"), "--out", str(tmp_path / "o")]) == 0
    (tmp_path / "latin.json").write_bytes(json.dumps(body, ensure_ascii=False).encode("latin-1"))
    assert main(["run", str(tmp_path / "latin.json"), "--out", str(tmp_path / "o")]) == 2
    assert "not UTF-8 text (byte 0xdf" in capsys.readouterr().err
    for field, value, words in [("stop_time", "60", "stop_time '60' must be a positive number"),
                                ("stop_time", True, "stop_time True must be a positive number"),
                                ("parameters", [], "field 'parameters' must be a dict"),
                                ("road", 3, "field 'road' must be a str")]:
        (tmp_path / "t.json").write_text(json.dumps({**body, field: value}))
        assert main(["run", str(tmp_path / "t.json"), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err, err
    (tmp_path / "p.json").write_text(json.dumps({**body, "parameters": {"plant.tire_lift_off": "false"}}))
    assert main(["run", str(tmp_path / "p.json"), "--out", str(tmp_path / "o")]) == 0
    (tmp_path / "p.json").write_text(json.dumps({**body, "parameters": {"plant.n_sub": 2.5}}))
    assert main(["run", str(tmp_path / "p.json"), "--out", str(tmp_path / "o")]) == 2
    assert "plant.n_sub = 2.5: needs a whole number" in capsys.readouterr().err


def test_a_road_too_long_for_memory_is_refused(tmp_path, capsys):
    from orchestrator.cli import main

    road = tmp_path / "long.csv"
    road.write_text("time,x_g\n0,0\n7200,0.01\n")  # two hours
    assert main(["simulate", "--csv", str(road), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "lasts 7200 s" in err and "split the road" in err


# --- 4. saved results are never destroyed -----------------------------------------------------

def test_a_failed_rerun_keeps_the_good_result_and_its_partial_beside(tmp_path, capsys):
    from orchestrator.cli import main

    assert main(["run", "passive-bump", "--stop-time", "1", "--out", str(tmp_path)]) == 0
    good, side = tmp_path / "passive-bump.csv", tmp_path / "passive-bump.csv.json"
    before = (_sha(good), _sha(side))
    assert main(["run", "passive-bump", "--set", "plant.m_c=1e-3", "--out", str(tmp_path)]) == 1
    assert (_sha(good), _sha(side)) == before
    partial = pd.read_csv(tmp_path / "passive-bump.partial.csv")
    meta = json.loads((tmp_path / "passive-bump.partial.csv.json").read_text())
    assert meta["partial"] and meta["set"] == {"plant.m_c": 0.001}
    assert len(partial) == round(meta["failed_at_s"] / 1e-3) + 1
    assert np.isfinite(partial.drop(columns="time").to_numpy()).all()


def test_out_equal_to_an_input_is_refused_and_the_input_kept(tmp_path, capsys):
    from orchestrator.cli import main

    road = tmp_path / "road.csv"
    road.write_text("time,x_g\n0,0\n1,0.01\n")
    before = _sha(road)
    assert main(["simulate", "--csv", str(road), "--out", str(road)]) == 2
    assert "would overwrite the input file" in capsys.readouterr().err
    assert _sha(road) == before


def test_an_unwritable_output_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    from orchestrator.cli import main
    from orchestrator.cosim import scenarios

    def never(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(scenarios, "run_scenario", never)  # refused up front: no run begins
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", "passive-P1", "--out", str(blocker / "sub")]) == 2
    assert "cannot write results to" in capsys.readouterr().err


def test_a_write_that_fails_half_way_leaves_the_old_file(tmp_path):
    from orchestrator.results import atomic_write, write_csv

    target = write_csv(tmp_path / "r.csv", pd.DataFrame({"time": [0.0, 1.0]}))
    before = _sha(target)

    def dies(p: Path) -> None:
        p.write_text("time\n0\n")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        atomic_write(target, dies)
    assert _sha(target) == before
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]  # no temporary left behind


# --- 5. divergence is an error ------------------------------------------------------------------

def test_divergence_of_the_passive_rig_stops_with_the_time(tmp_path):
    proc = _cli("run", "passive-bump", "--set", "plant.m_c=1e-3", "--out", str(tmp_path), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1
    assert "the model diverged" in proc.stderr and "co-simulation stopped" in proc.stderr
    line = next(x for x in proc.stderr.splitlines() if "the model diverged" in x)
    assert line.count(" t = ") == 1, line  # one time: the slave's, when the state left the plausible range
    assert "plant: plant:" not in line and line.count("plant: ") == 1, line


def test_a_step_too_coarse_for_the_plant_is_refused(tmp_path):
    system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    system["step"] = 0.1
    system["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])} for k, v in system["instances"].items()}
    for inst in system["instances"].values():  # every model at a 0.1 s model step
        inst["parameters"] = {**inst.get("parameters", {}), "dt": 0.1}
    (tmp_path / "rig.json").write_text(json.dumps(system))
    (tmp_path / "sc.json").write_text(json.dumps({"system": "rig.json", "stop_time": 3.0}))
    proc = _cli("run", str(tmp_path / "sc.json"), "--out", str(tmp_path / "o"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1 and "model step dt = 0.1 s with n_sub = 3 is too coarse for the wheel mode" in (
        proc.stderr) and "n_sub >= 13" in proc.stderr


def test_kpis_refuse_a_sample_time_the_comfort_filter_cannot_represent():
    from orchestrator.analysis.kpis import comfort_filter_sos

    with pytest.raises(InputError, match="comfort filter"):
        comfort_filter_sos(0.1)


# --- 6. FMU level ---------------------------------------------------------------------------

def _instance(model: str, tmp_path: Path, name: str = "probe"):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = FMUS / f"{model}.fmu"
    md = read_model_description(str(fmu))
    inst = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / name)),
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    log: list[str] = []
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE  # noqa: F401 - the default logger prints; ours records

    inst.instantiate(loggingOn=True)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return inst, vr, log


def _status(call, *args) -> int:
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
        return 0
    except FMICallException as exc:
        return exc.status


def test_many_refused_calls_leave_the_instance_usable(tmp_path):
    """Each of these used to escape as a Python exception (fmi2Fatal; a segfault after a few)."""
    inst, vr, _ = _instance("RoadProfile", tmp_path)
    assert _status(inst.doStep, 0.0, 1e-3) == 3  # doStep before initialisation: fmi2Error, not Fatal
    for _ in range(20):
        assert _status(inst.setReal, [9999], [1.0]) == 3  # unknown value reference: fmi2Error, ignored
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.setInteger([vr["seed"]], [-5])  # a negative seed used to raise in numpy
    assert _status(inst.exitInitializationMode) == 3
    assert _status(inst.doStep, 0.0, 1e-3) == 3
    inst.terminate()
    inst.freeInstance()
    inst, vr, _ = _instance("RoadProfile", tmp_path, "again")
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    assert all(_status(inst.doStep, n * 1e-3, 1e-3) == 0 for n in range(100))  # the process is fine
    inst.terminate()
    inst.freeInstance()


@pytest.mark.parametrize(("model", "name", "kind", "value"), [
    ("RoadProfile", "gd_n0", "real", float("nan")),
    ("RoadProfile", "gd_n0", "real", -1.0),
    ("RoadProfile", "dt", "real", 0.0),
    ("QuarterCarPlant", "sigma_xdd_c", "real", float("nan")),
    ("QuarterCarPlant", "m_c", "real", float("inf")),
    ("QuarterCarPlant", "n_sub", "integer", 0),
    ("LinearMotorActuator", "noise_seed", "integer", -1),
    ("SuspensionEstimator", "wheel_q_road", "real", 1e300),
    ("AdaptiveSuspensionController", "wheel_dead_zone", "real", 1.5),
])
def test_invalid_parameters_are_refused_by_name_never_replaced(tmp_path, model, name, kind, value):
    inst, vr, _ = _instance(model, tmp_path)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    (inst.setReal if kind == "real" else inst.setInteger)([vr[name]], [value])
    # fmi2Error, and no step after it; the estimator designs its filters for the step size, at the first step
    assert _status(inst.exitInitializationMode) == (0 if name == "wheel_q_road" else 3)
    assert _status(inst.doStep, 0.0, 1e-3) == 3
    inst.terminate()
    inst.freeInstance()


def test_implausible_inputs_are_refused_like_nan(tmp_path):
    inst, vr, _ = _instance("AdaptiveSuspensionController", tmp_path)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    inst.setReal([vr["F_dyn_hat"]], [1e300])
    assert _status(inst.doStep, 0.0, 1e-3) == 3
    inst.setReal([vr["F_dyn_hat"]], [100.0])
    for n in range(200):  # one refused sample leaves nothing behind: q recovers, e_s finite
        assert _status(inst.doStep, n * 1e-3, 1e-3) == 0
    e_s, q = inst.getReal([vr["e_s_fdyn"], vr["q_fdyn"]])
    assert np.isfinite(e_s) and q < 1.0
    inst.terminate()
    inst.freeInstance()


def test_a_fixed_parameter_set_after_initialisation_is_an_error_at_that_call(tmp_path):
    inst, vr, _ = _instance("QuarterCarPlant", tmp_path)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    assert _status(inst.doStep, 0.0, 1e-3) == 0
    assert _status(inst.setReal, [vr["m_c"]], [200.0]) == 3  # refused, the value ignored
    assert _status(inst.doStep, 1e-3, 1e-3) == 0
    inst.terminate()
    inst.freeInstance()


def test_garbage_fmu_state_is_refused_before_use(tmp_path):
    from fmu_glue.slave import STATE_VERSION

    inst, vr, _ = _instance("QuarterCarPlant", tmp_path)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    for n in range(10):
        inst.doStep(n * 1e-3, 1e-3)
    good = inst.serializeFMUstate(inst.getFMUstate())
    x_before = inst.getReal([vr["x_cw"]])
    for garbage in (b"", b"\x00" * 64, b"{not json", json.dumps([1, 2]).encode(),
                    good.replace(b'"_x": {"__tuple__": [', b'"_x": {"__tuple__": [NaN, ') if b'"_x"' in good else b"{}",
                    good.replace(b'"__version__": %d' % STATE_VERSION, b'"__version__": %d' % (STATE_VERSION - 1))):
        state = inst.deSerializeFMUstate(garbage)
        assert _status(inst.setFMUstate, state) == 3, garbage[:40]
        inst.freeFMUstate(state)
        assert inst.getReal([vr["x_cw"]]) == x_before  # unchanged
    state = inst.deSerializeFMUstate(good)  # a good state is taken
    inst.setFMUstate(state)
    inst.freeFMUstate(state)
    assert _status(inst.doStep, 10e-3, 1e-3) == 0
    inst.terminate()
    inst.freeInstance()


#: An hour of P1 (its 60 s of road, looped): a run no machine finishes before the signal that ends it.
LONG_RUN = ["run", "est-P1", "--stop-time", "3600", "--set", "road.end=repeat"]


def test_ctrl_c_reports_the_time_and_keeps_the_ticks(tmp_path):
    out, hold = tmp_path / "out", tmp_path / "hold"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *LONG_RUN, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=hold_env(hold, 5000), preexec_fn=sigint_as_at_a_terminal)
    _, tick = wait_for_hold(hold, proc)  # held at a known tick: Ctrl-C comes while it runs, whatever its speed
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert f"interrupted at t = {tick * 1e-3:.6g} s" in err and "Traceback" not in err and "fatal" not in err
    part = pd.read_csv(out / "est-P1.partial.csv")
    meta = json.loads((out / "est-P1.partial.csv.json").read_text())
    assert len(part) == tick + 1 == meta["ticks"] and meta["failed_at_s"] == pytest.approx(tick * 1e-3)
    assert part["time"].iloc[-1] == pytest.approx(tick * 1e-3) and part.notna().all().all()
    assert sorted(p.name for p in out.iterdir()) == ["est-P1.partial.csv", "est-P1.partial.csv.json"]


def test_fmu_zip_with_a_percent_in_its_name_loads(tmp_path):
    import shutil

    from orchestrator.cosim.master import Execution, system_from_dict

    system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    for name in ("RoadProfile", "QuarterCarPlant", "LinearMotorActuator"):
        shutil.copy(FMUS / f"{name}.fmu", tmp_path / f"{name}%s.fmu")
    system["instances"] = {k: {**v, "fmu": str(tmp_path / v["fmu"].replace(".fmu", "%s.fmu"))}
                           for k, v in system["instances"].items()}
    res = Execution(system_from_dict(system, "pct.json")).run(0.1)
    assert len(res.data) == 101
    with zipfile.ZipFile(tmp_path / "QuarterCarPlant%s.fmu") as z:
        assert "modelDescription.xml" in z.namelist()


# --- FMU-side inputs: road files and values, parameters, time ------------------------------------

@pytest.mark.parametrize("value", ["1e300", "1e154", "-250"])
@pytest.mark.parametrize("command", ["compare", "simulate", "run"])
def test_an_elevation_beyond_plausibility_is_refused_by_file_and_line(tmp_path, command, value):
    road = tmp_path / "road.csv"
    road.write_text(f"distance,elevation\n0,0\n1,0.01\n2,{value}\n3,0\n")
    args = {"compare": ["compare", "--csv", str(road), "--speed", "30"],
            "simulate": ["simulate", "--csv", str(road), "--speed", "30", "--out", str(tmp_path / "o.csv")],
            "run": ["run", "passive-bump", "--set", "road.profile=csv", "--set", f"road.csv_path={road}",
                    "--set", "road.speed_kmh=30", "--out", str(tmp_path / "o")]}[command]
    proc = _cli(*args, cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2, proc.stderr
    assert f"{road} line 4: column 'elevation' is '{value}' m, beyond the plausible |elevation| <= 100 m" in proc.stderr
    assert "inf" not in proc.stdout


def test_the_road_loader_refuses_values_whose_squares_overflow():
    from plant_fmu.roads import RoadSignal

    with pytest.raises(InputError, match=r"x_g = 1e\+154 m at t = 0.002 s is beyond the plausible"):
        RoadSignal("r", [0.0, 0.0, 1e154])
    with pytest.raises(InputError, match="rises by 5.0 m in one 0.001 s step at t = 0 s"):
        RoadSignal("r", [0.0, 5.0])  # 5 km/s
    with pytest.raises(InputError, match="not finite"):
        RoadSignal("r", [0.0, float("nan")])


@pytest.mark.parametrize(("path", "what"), [("adir", "is a folder"), ("/dev/null", "is a character device")])
def test_a_folder_or_a_device_given_as_a_road_csv_is_named_for_what_it_is(tmp_path, path, what):
    (tmp_path / "adir").mkdir()
    proc = _cli("compare", "--csv", path, "--speed", "30", cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2 and f"{path}: {what}, not a CSV file of a road profile" in proc.stderr
    assert "no such file" not in proc.stderr


def test_an_iso_road_shorter_than_one_step_is_a_bad_duration_not_fade_in(tmp_path):
    proc = _cli("run", "passive-bump", "--set", "road.profile=iso8608", "--set", "road.duration=0.0005",
                "--out", str(tmp_path / "o"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2
    assert "duration 0.0005 s is shorter than one 0.001 s step" in proc.stderr and "fade_in" not in proc.stderr


def test_a_huge_road_scale_names_the_parameter_not_divergence(tmp_path):
    proc = _cli("run", "passive-bump", "--set", "road.scale=1e300", "--out", str(tmp_path / "o"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2 and "scale = 1e+300: road 'bump' would reach |x_g| = 4.5e+298 m" in proc.stderr
    assert "diverged" not in proc.stderr
    s = _road_slave(scale=1e300)  # the FMU says the same to any host
    assert "invalid road: scale = 1e+300" in s.log_queue[-1].msg and s.do_step(0.0, 1e-3) is False


def test_a_kalman_covariance_that_breaks_the_filter_design_is_named(tmp_path):
    proc = _cli("run", "est-bump", "--set", "estimator.chassis_q_road=1e300", "--stop-time", "0.1",
                "--out", str(tmp_path / "o"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1
    assert ("invalid parameter: chassis_q_road = 1e+300: the chassis Kalman filter cannot be designed with it"
            in proc.stderr)
    assert "Traceback" not in proc.stderr and "SingularMatrixError: the matrix is singular" in proc.stderr


def _road_slave(**params):
    from plant_fmu.slaves.road_profile import RoadProfile

    return started_slave(RoadProfile, "road", **params)


def test_road_errors_name_the_file_the_user_gave_never_the_fmus_folder(tmp_path):
    missing = tmp_path / "my_road.csv"
    proc = _cli("run", "passive-bump", "--set", "road.profile=csv", "--set", f"road.csv_path={missing}",
                "--out", str(tmp_path / "o"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 2 and f"road: {missing}: no such file" in proc.stderr
    proc = _cli("run", "passive-bump", "--set", "road.profile=P3", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert proc.returncode == 2 and "road.profile = 'P3': is not one of bump, P1" in proc.stderr
    assert "suspension-cosim" not in proc.stderr
    # inside an FMU (any host, here our master without its check before the run): the user's path, and the
    # FMU's own data file by name, not the folder the host extracted it to
    from orchestrator.cosim.master import CoSimulationError, Execution
    from orchestrator.cosim.scenarios import load_scenario

    for setting, said in (({"profile": "P3"}, "road 'P3' is not defined in the named roads of this FMU (roads.json)"),
                          ({"profile": "csv", "csv_path": str(missing), "speed_kmh": 30.0},
                           f"invalid road: {missing}: no such file")):
        system = load_scenario("passive-bump").system
        system.instances["road"].parameters.update(setting)
        with pytest.raises(CoSimulationError) as err:
            Execution(system).run(0.01)
        assert said in str(err.value) and "suspension-cosim" not in str(err.value)


@pytest.mark.parametrize("model", ["RoadProfile", "QuarterCarPlant", "LinearMotorActuator", "SuspensionEstimator",
                                   "AdaptiveSuspensionController"])
def test_a_step_that_jumps_or_goes_back_in_time_is_refused_by_every_fmu(tmp_path, model):
    inst, vr, _ = _instance(model, tmp_path)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    assert _status(inst.doStep, 0.5, 1e-3) == 3  # the first step starts at the start time
    assert all(_status(inst.doStep, n * 1e-3, 1e-3) == 0 for n in range(5))
    assert _status(inst.doStep, 0.010, 1e-3) == 3  # skips 5 ms
    assert _status(inst.doStep, 0.002, 1e-3) == 3  # back
    assert _status(inst.doStep, 0.005, 1e-3) == 0  # where the last step ended: runs on
    inst.terminate()
    inst.freeInstance()


@pytest.mark.parametrize("cls_path", ["plant_fmu.slaves.road_profile:RoadProfile",
                                      "plant_fmu.slaves.quarter_car_plant:QuarterCarPlant",
                                      "plant_fmu.slaves.linear_motor_actuator:LinearMotorActuator",
                                      "controller_fmu.slaves.suspension_estimator:SuspensionEstimator",
                                      "controller_fmu.slaves.adaptive_suspension_controller:"
                                      "AdaptiveSuspensionController"])
def test_a_refused_time_names_the_expected_time(cls_path):
    import importlib

    module, name = cls_path.split(":")
    s = getattr(importlib.import_module(module), name)(instance_name="x")
    s.setup_experiment(2.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert s.do_step(0.0, 1e-3) is False
    assert "fmi2DoStep at t = 0 s: expected t = 2 s" in s.log_queue[-1].msg
    assert s.do_step(2.0, 1e-3) is True and s.do_step(2.001, 1e-3) is True
    assert s.do_step(2.004, 1e-3) is False
    assert "expected t = 2.002 s" in s.log_queue[-1].msg and "skips ahead" in s.log_queue[-1].msg
    assert s.do_step(2.001, 1e-3) is False and "goes back" in s.log_queue[-1].msg
    # the refusals changed nothing; where the port's fast path runs (all but the plant watching x_g) it checks too
    assert s.do_step(2.002, 1e-3) is True and s.do_step(2.0, 1e-3) is False and "expected t = 2.003" in (
        s.log_queue[-1].msg)


def test_a_start_time_or_a_step_that_is_not_a_number_is_refused_as_what_it_is():
    """A NaN start time would let any first step through, a NaN step matches no expected time: each is refused
    for itself (not as a time that skips ahead); a right step after a refused one runs on. (A refused set-up is
    the next doStep's Discard under pythonfmu's binary, as here: the FMI 3 face answers it at that call.)"""
    from plant_fmu.slaves.quarter_car_plant import QuarterCarPlant

    for bad in (float("nan"), float("inf"), "soon"):
        s = QuarterCarPlant(instance_name="x")
        s.setup_experiment(bad)
        said = (f"x: fmi2SetupExperiment: start time {bad!r} s is not a finite number" if isinstance(bad, float)
                else f"x: fmi2SetupExperiment: start time {bad!r} is not a number")
        assert s.log_queue[-1].msg == said
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        assert s.do_step(0.0, 1e-3) is False and s.log_queue[-1].msg == said
    s = QuarterCarPlant(instance_name="x")
    s.setup_experiment(0.5)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert s.do_step(0.0, 1e-3) is False and "expected t = 0.5 s" in s.log_queue[-1].msg
    for h in (float("nan"), 0.0, -1e-3, float("inf")):
        assert s.do_step(0.5, h) is False
        assert s.log_queue[-1].msg == f"x: fmi2DoStep at t = 0.5 s: communication step {h!r} s is not a positive number"
    assert s.do_step(0.5, 1e-3) is True and s.do_step(0.501, float("nan")) is False
    assert "communication step nan s is not a positive number" in s.log_queue[-1].msg
    assert s.do_step(0.501, 1e-3) is True


# --- 7. writing commands, sample times, reference files, sweep folders, SSP archives, signals ----

@pytest.mark.parametrize(("args", "main_file"), [
    (["compare", "--road", "bump", "--controllers", "passive", "--no-plots"], "comparison.csv"),
    (["report"], "report.md"),
    (["study", "passive-front"], "README.md"),
    (["design", "--from-search", "nowhere.json"], "design.json"),
    (["stability"], "circle_paper.png"),
    (["interpolation", "--levels", "2"], "interpolation_redesigned.csv"),
    (["export", "passive-bump"], "passive-bump.ssp"),
])
def test_every_writing_command_takes_the_lock_of_its_folder(tmp_path, capsys, args, main_file):
    """A second command into a folder another one writes is refused before any work (the compare of two
    runs into one --out used to report success twice, one table lost)."""
    import os

    from orchestrator.cli import main
    from orchestrator.results import claim

    out = tmp_path / "out"
    with claim(out / main_file) as lock:
        assert main([*args, "--out", str(out)]) == 2
        assert sorted(p.name for p in out.iterdir()) == [lock.name]  # nothing written, nothing run
    err = capsys.readouterr().err
    assert f"another run (process {os.getpid()}) is writing {out / main_file}" in err
    assert err.strip().count("\n") == 0, err


@pytest.mark.parametrize("args", [["report"], ["compare", "--no-plots"], ["study", "operating-map"],
                                  ["export", "passive-bump"], ["run", "passive-P1"], ["design"]])
def test_every_out_is_checked_before_any_work(tmp_path, capsys, args):
    from orchestrator.cli import main

    assert main([*args, "--out", "/proc/nope"]) == 2
    captured = capsys.readouterr()
    assert "cannot write results to /proc/nope" in captured.err and captured.err.strip().count("\n") == 0
    assert "co-simulations" not in captured.out and "NSGA-II" not in captured.out  # refused before the work


def test_a_system_step_too_coarse_for_the_comfort_filter_writes_the_signals_without_that_kpi(tmp_path, capsys):
    from orchestrator.cli import main

    for step in (0.01, 0.02):
        system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
        system["step"] = step
        system["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])} for k, v in system["instances"].items()}
        system["instances"]["road"]["parameters"] = {"dt": step}
        system["instances"]["plant"]["parameters"] = {"n_sub": 20}
        (tmp_path / "rig.json").write_text(json.dumps(system))
        (tmp_path / "sc.json").write_text(json.dumps({"system": "rig.json", "road": "bump", "stop_time": 3.0}))
        assert main(["run", str(tmp_path / "sc.json"), "--out", str(tmp_path / "o")]) == 0
        err = capsys.readouterr().err
        assert f"step {step:g} s: the comfort filter (6) needs samples at least every 5 ms" in err
        side = json.loads((tmp_path / "o" / "sc.csv.json").read_text())
        assert "xdd_c_comf_rms" not in side["kpis"] and side["kpis"]["x_cw_max_abs"] > 0.01
        assert any("xdd_c_comf_rms is left out" in w for w in side["warnings"])
        data = pd.read_csv(tmp_path / "o" / "sc.csv")
        assert len(data) == round(3.0 / step) + 1 and data["time"].iloc[-1] == pytest.approx(3.0)


def test_a_reference_csv_with_text_is_one_line_naming_file_line_and_column(tmp_path):
    from orchestrator.checks.golden import read_reference

    ref = tmp_path / "ref.csv"
    ref.write_text("time,plant.x_cw\n0,0\n0.001,1e-3\n\n0.002,abc\n0.003,0\n")
    with pytest.raises(InputError) as info:
        read_reference(ref)
    assert str(info.value) == f"{ref}: line 5, column 'plant.x_cw': 'abc' is not a number"
    ref.write_text("time,plant.x_cw\n0,0\nzero,1e-3\n")
    with pytest.raises(InputError, match=r"line 3, column 'time': 'zero' is not a number"):
        read_reference(ref)
    # a decimal comma: the first row one cell longer (pandas would make its first cell the index, shifted)
    for text, line in (("time,plant.x_cw\n0,1,5\n0.001,2\n", 2), ("time,plant.x_cw\n0,1\n0.001,2,5\n", 3)):
        ref.write_text(text)
        with pytest.raises(InputError) as info:
            read_reference(ref)
        assert str(info.value) == f"{ref}: line {line} has 3 cells, the header 2"


def test_a_sweep_part_without_point_id_is_skipped_like_a_damaged_one(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from orchestrator.sweep import store

    parts = tmp_path / "parts"
    parts.mkdir()
    pq.write_table(pa.table({"x": [1.0, 2.0]}), parts / "part-0-1-00001.parquet")  # readable, not ours
    (parts / "part-0-1-00002.parquet").write_bytes(b"PAR1 not really")  # damaged
    assert store.read_parts(tmp_path).empty and store.done_ids(store.read_parts(tmp_path)) == set()
    store.write_part(tmp_path, [{"point_id": "a" * 16, "error": None, "F_dyn_rms": 1.0}])
    rows = store.read_parts(tmp_path)
    assert list(rows["point_id"]) == ["a" * 16] and store.done_ids(rows) == {"a" * 16}
    assert list(store.consolidate(tmp_path, ["b" * 16, "a" * 16])["point_id"]) == ["a" * 16]


def test_a_sweep_of_ten_million_points_is_refused_from_its_axis_lengths(tmp_path, monkeypatch):
    from orchestrator.cosim import master
    from orchestrator.sweep.spec import spec_from_dict

    typed = []
    real = master.variable_type
    monkeypatch.setattr(master, "variable_type", lambda *a: typed.append(a) or real(*a))
    grid = {f"plant.{k}": list(range(1, 11)) for k in ("m_c", "m_w", "c_c", "c_w", "d_w", "n_sub", "noise_seed")}
    with pytest.raises(InputError) as info:
        spec_from_dict({"scenario": "passive-bump", "grid": grid}, "big.json")
    assert str(info.value).startswith("big.json: the sweep has 10,000,000 points (10 x 10 x 10 x 10 x 10 x 10 x 10)")
    assert typed == []  # counted from the axis lengths: no value typed, no point expanded
    zipped = spec_from_dict({"scenario": "passive-bump", "grid": {"plant.m_c": [90.0, 100.0],
                                                                  "plant.m_w": [20.0, 25.0]},
                             "zip": [["plant.m_c", "plant.m_w"]], "seeds": [1, 2, 3],
                             "seed_parameter": "plant.noise_seed"}, "z.json")
    assert len(zipped.points()) == 6 and typed  # a zip group is one axis


def _ssp(tmp_path: Path) -> Path:
    from orchestrator.cosim.exchange.ssp import write_ssp
    from orchestrator.cosim.scenarios import load_scenario

    sc = load_scenario("passive-bump")
    return write_ssp(sc.system, tmp_path, name="rig", stop_time=1.0)


@pytest.fixture
def ssp_cache(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    from orchestrator.cosim.exchange.ssp import ssp_cache

    return ssp_cache()


def test_an_ssp_with_a_corrupt_deflate_stream_is_a_broken_archive(tmp_path, ssp_cache):
    from orchestrator.cosim.exchange.ssp import load_ssp

    good = _ssp(tmp_path)
    with zipfile.ZipFile(good) as zf:
        info = zf.getinfo("SystemStructure.ssd")
    data = bytearray(good.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for i in range(start + 10, start + 40):  # inside the deflated data, headers intact
        data[i] ^= 0x5A
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(bytes(data))
    with pytest.raises(InputError) as exc:
        load_ssp(bad)
    assert str(exc.value).startswith(f"{bad}: broken zip archive (")
    assert not any(p.name.startswith(".") for p in ssp_cache.iterdir())  # no half extraction left


def test_the_ssp_cache_bounds_checks_and_prunes(tmp_path, ssp_cache, monkeypatch):
    import os as _os

    from orchestrator.cosim.exchange.ssp import archive as ssp_archive
    from orchestrator.cosim.exchange.ssp import load_ssp, write_ssp
    from orchestrator.cosim.scenarios import load_scenario

    # a zip bomb: 8 MiB of zeros in a few kB, refused over a 4 MiB bound before anything is extracted
    bomb = tmp_path / "bomb.ssp"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", "<x/>")
        zf.writestr("resources/big.bin", b"\0" * (8 << 20))
    monkeypatch.setattr(ssp_archive, "MAX_SSP_BYTES", 4 << 20)
    with pytest.raises(InputError, match=r"bomb.ssp: its members unpack to 8 MiB, more than the 4 MiB allowed"):
        load_ssp(bomb)
    assert not ssp_cache.exists() or not any(ssp_cache.iterdir())
    monkeypatch.setattr(ssp_archive, "MAX_SSP_BYTES", 512 << 20)
    # a damaged cached FMU (same size, other bytes) is extracted again from the archive
    good = _ssp(tmp_path)
    system = load_ssp(good)
    fmu = system.instances["plant"].fmu
    original = fmu.read_bytes()
    fmu.write_bytes(bytes(b ^ 0xFF for b in original[:64]) + original[64:])
    again = load_ssp(good)
    assert again.instances["plant"].fmu == fmu and fmu.read_bytes() == original
    # old entries are pruned: at most CACHE_ENTRIES, none older than CACHE_MAX_AGE_S; fresh ones stay
    now = time.time()
    for i in range(ssp_archive.CACHE_ENTRIES + 5):
        d = ssp_cache / f"{i:064x}"
        d.mkdir()
        _os.utime(d, (now - 7200 - i, now - 7200 - i))
    ancient = ssp_cache / ("f" * 64)
    ancient.mkdir()
    _os.utime(ancient, (now - 30 * 86400,) * 2)
    fresh = ssp_cache / ("e" * 64)
    fresh.mkdir()
    second = write_ssp(load_scenario("passive-bump").system, tmp_path, name="rig2", stop_time=2.0)
    load_ssp(second)  # a new archive: extracted, then the cache pruned
    left = {p.name for p in ssp_cache.iterdir()}
    assert len(left) == ssp_archive.CACHE_ENTRIES  # the 16 used last (among them the fresh one and the two archives)
    assert "f" * 64 not in left and "e" * 64 in left
    assert {_sha(good), _sha(second)} <= left  # the archives just used


def test_coupling_study_refuses_a_step_that_is_not_positive(capsys):
    from orchestrator.cli import main

    for steps, word in (("0", "0"), ("1,-0.5", "-0.5"), ("nan", "nan")):
        assert main(["coupling-study", "--steps", steps]) == 2
        assert f"--steps {steps}: {word} ms is not a positive step" in capsys.readouterr().err


@pytest.mark.parametrize("content", ["-1", "0", "", "garbage", "-99999"])
def test_a_lock_file_without_a_live_positive_pid_is_stale(tmp_path, capsys, content):
    from orchestrator.cli import main

    lock = tmp_path / "passive-bump.csv.lock"
    lock.write_text(content + "\n")
    assert main(["run", "passive-bump", "--stop-time", "0.1", "--out", str(tmp_path)]) == 0, capsys.readouterr().err
    assert not lock.exists() and len(pd.read_csv(tmp_path / "passive-bump.csv")) == 101


@pytest.mark.parametrize(("signame", "code", "says"), [("SIGTERM", 143, "terminated at t = "),
                                                      ("SIGHUP", 129, "terminated (SIGHUP) at t = ")])
def test_sigterm_mid_run_keeps_the_ticks_and_removes_temporaries_and_lock(tmp_path, signame, code, says):
    """SIGTERM (``kill``) and SIGHUP (a closed terminal, a dropped ssh connection) while the run
    steps: the ticks so far kept as the partial result; no temporary file, lock or extraction
    folder left."""
    out, hold, tmp = tmp_path / "out", tmp_path / "hold", tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *LONG_RUN, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=hold_env(hold, 5000, TMPDIR=str(tmp)), preexec_fn=sigint_as_at_a_terminal)
    _, tick = wait_for_hold(hold, proc)
    assert list(out.glob(".est-P1.csv.*.tmp")) and list(tmp.glob("suspension-cosim-*"))  # streaming, extracted
    hold.unlink()  # on it goes, with an hour to run: the signal lands while it steps
    proc.send_signal(getattr(signal, signame))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == code, err
    assert says in err and "kept the" in err and "Traceback" not in err
    part = pd.read_csv(out / "est-P1.partial.csv")
    meta = json.loads((out / "est-P1.partial.csv.json").read_text())
    assert tick + 1 <= len(part) == round(meta["failed_at_s"] / 1e-3) + 1 == meta["ticks"] < 3_600_001
    assert sorted(p.name for p in out.iterdir()) == ["est-P1.partial.csv", "est-P1.partial.csv.json"]
    assert list(tmp.iterdir()) == []


def test_a_run_started_under_nohup_keeps_sighup_ignored(tmp_path):
    """``nohup suspension run ...``: a closed terminal does not end it. SIGHUP and SIGINT reach the
    held run: it ends as on Ctrl-C alone (taken, SIGHUP would make it 129, whichever came first)."""
    import os

    out, hold = tmp_path / "out", tmp_path / "hold"

    def as_nohup() -> None:
        sigint_as_at_a_terminal()
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *LONG_RUN, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=hold_env(hold, 1000), preexec_fn=as_nohup)
    pid, tick = wait_for_hold(hold, proc)
    os.kill(pid, signal.SIGHUP)
    os.kill(pid, signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert f"interrupted at t = {tick * 1e-3:.6g} s" in err and "SIGHUP" not in err


def test_the_next_run_removes_what_a_killed_run_left_and_only_that(tmp_path):
    """SIGKILL leaves the lock, the temporary result and the extraction folder; the next run into
    the same file takes the lock over and removes those three, named for the killed writer, and
    nothing else: not a live writer's temporary file, not an unnamed one, not another folder."""
    from orchestrator.results import writer_tag

    out, hold, tmp = tmp_path / "out", tmp_path / "hold", tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *LONG_RUN, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=hold_env(hold, 5000, TMPDIR=str(tmp)))
    pid, _ = wait_for_hold(hold, proc)
    proc.kill()
    proc.communicate(timeout=300)
    assert proc.returncode == -signal.SIGKILL
    killed = [p.name for p in out.glob(f".est-P1.csv.w{pid}-*.tmp")]
    assert len(killed) == 1 and (out / "est-P1.csv.lock").is_file()
    assert len(list(tmp.glob(f"suspension-cosim-w{pid}-*"))) == 1
    live = out / f".est-P1.csv.{writer_tag()}.0123abcd.tmp"  # this process's: alive
    unnamed = out / ".est-P1.csv.89abcdef.tmp"  # an older version's: whose it is cannot be told
    for f in (live, unnamed):
        f.write_text("x")
    (tmp / "suspension-cosim-abcdefgh").mkdir()
    again = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "est-P1", "--stop-time", "0.5", "--out",
                            str(out)], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert again.returncode == 0, again.stderr
    assert (f"took over the lock {out / 'est-P1.csv.lock'} of process {pid}, which has ended; removed what it left: "
            f"{killed[0]}, suspension-cosim-w{pid}-") in again.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(["est-P1.csv", "est-P1.csv.json", live.name, unnamed.name])
    assert [p.name for p in tmp.iterdir()] == ["suspension-cosim-abcdefgh"]


def test_a_lock_that_names_no_live_writer_of_ours_is_taken_over_and_said_so(tmp_path, capsys):
    """A lock file records its holder (PID, start time, host, boot); a bare ``1`` (PID 1 is init,
    always alive) or a PID reused by another process is no writer: taken over, with a message."""
    import os
    import socket

    from orchestrator.cli import main
    from orchestrator.locks import claim, process_start, writer_record

    lock = tmp_path / "passive-bump.csv.lock"
    me = writer_record()
    cases = {
        "1": "it names process 1, which is not a run of this program",
        json.dumps({**me, "start": me["start"] + 1}): f"of process {os.getpid()}, which has ended",  # PID reused
        json.dumps({**me, "boot": "another-boot"}): f"of process {os.getpid()}, which has ended",
        "garbage": "which names no writer ('garbage')",
    }
    for content, says in cases.items():
        lock.write_text(content + "\n")
        assert main(["run", "passive-bump", "--stop-time", "0.1", "--out", str(tmp_path)]) == 0
        err = capsys.readouterr().err
        assert f"suspension: note: took over the lock {lock}" in err and says in err, (content, err)
        assert not lock.exists() and len(pd.read_csv(tmp_path / "passive-bump.csv")) == 101
    # refused: a run holding the lock (its flock), and an older version's bare PID of a live run of this program
    with claim(tmp_path / "passive-bump.csv"):
        record = json.loads(lock.read_text())
        assert record["pid"] == os.getpid() and record["host"] == socket.gethostname()
        assert record["start"] == process_start(os.getpid())
        assert main(["run", "passive-bump", "--stop-time", "0.1", "--out", str(tmp_path)]) == 2
        assert f"another run (process {os.getpid()}) is writing" in capsys.readouterr().err
    older = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()", "suspension", "run"],
                             stdin=subprocess.PIPE)
    try:
        lock.write_text(f"{older.pid}\n")
        assert main(["run", "passive-bump", "--stop-time", "0.1", "--out", str(tmp_path)]) == 2
        assert f"another run (process {older.pid}) is writing" in capsys.readouterr().err
    finally:
        older.communicate(b"")
    assert lock.read_text() == f"{older.pid}\n"  # refused: left as it was


@pytest.fixture
def stop_signals_restored():
    """The handlers of SIGINT, SIGTERM and SIGHUP as before the test (``main`` installs its own)."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C as at a terminal
    signal.signal(signal.SIGHUP, signal.SIG_DFL)  # and SIGHUP, even where pytest was started under nohup
    yield
    for s, h in saved.items():
        signal.signal(s, h)


#: Every command that writes into --out, its arguments (the folder goes last).
WRITERS = {
    "run": ["run", "passive-bump", "--stop-time", "0.05", "--out"],
    "simulate": ["simulate", "--road", "bump", "--out", "{out}/run.csv"],
    "compare": ["compare", "--road", "bump", "--controllers", "passive", "--no-plots", "--out"],
    "report": ["report", "--controllers", "passive", "--jobs", "1", "--out"],
    "export": ["export", "passive-bump", "--out"],
    "stability": ["stability", "--out"],
    "interpolation": ["interpolation", "--levels", "2", "--out"],
    "sweep": ["sweep", "{spec}", "--out"],
    "study": ["study", "passive-front", "--out"],
}


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM", "SIGHUP"])
@pytest.mark.parametrize("command", list(WRITERS))
def test_every_writing_command_ends_on_each_stop_signal_alike_and_leaves_nothing(
        tmp_path, monkeypatch, capsys, stop_signals_restored, command, signame):
    """The signal lands while the command holds its lock: exit 128 + the signal's number, one line
    that says so, the lock gone, nothing written."""
    import contextlib
    import os

    from orchestrator import results
    from orchestrator.cli import main

    claim = results.claim
    sig = getattr(signal, signame)

    @contextlib.contextmanager
    def signalled(path, *args, **kwargs):
        with claim(path, *args, **kwargs) as lock:
            assert lock.is_file()
            os.kill(os.getpid(), sig)  # its handler runs here, in the main thread, before the work
            yield lock

    monkeypatch.setattr(results, "claim", signalled)
    out, spec = tmp_path / "out", tmp_path / "spec.json"
    spec.write_text(json.dumps({"scenario": "passive-bump", "stop_time": 0.1, "grid": {"plant.m_c": [90.0]}}))
    argv = [a.replace("{out}", str(out)).replace("{spec}", str(spec)) for a in WRITERS[command]]
    argv += [] if "{out}" in " ".join(WRITERS[command]) else [str(out)]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 128 + sig, err
    assert ("interrupted" if sig == signal.SIGINT else f"terminated ({signame})") in err and "Traceback" not in err
    assert [str(p) for p in out.rglob("*") if not p.is_dir()] == []


def _tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative name) and its SHA-256."""
    return {str(p.relative_to(folder)): _sha(p) for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize(("signame", "to_group"), [("SIGINT", True), ("SIGTERM", False), ("SIGHUP", True)])
def test_a_signal_during_a_reports_runs_stops_them_all_and_keeps_the_previous_report(tmp_path, signame, to_group):
    """Ctrl-C and a closed terminal reach the report's whole process group, ``kill`` its process
    alone: either way every run stops (the workers' too), the exit status is 128 + the signal's
    number, the previous report is as it was and nothing is left (lock, temporaries, extractions)."""
    import os

    out, hold, tmp = tmp_path / "report", tmp_path / "hold", tmp_path / "tmp"
    (out / "figures").mkdir(parents=True)
    tmp.mkdir()
    (out / "report.md").write_text("the previous report\n")
    (out / "figures" / "spider_P2.png").write_bytes(b"\x89PNG previous")
    before = _tree(out)
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "report", "--controllers",
                             "passive,sa-skyhook,lqr", "--jobs", "2", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path, env=hold_env(hold, 1000, TMPDIR=str(tmp)),
                            start_new_session=True, preexec_fn=sigint_as_at_a_terminal)
    try:
        wait_for_hold(hold, proc)  # one run of a worker held: the report cannot end before the signal
        sig = getattr(signal, signame)
        os.killpg(proc.pid, sig) if to_group else proc.send_signal(sig)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + sig, err
    assert f"the previous report {out / 'report.md'} is kept as it was" in err and "Traceback" not in err
    assert _tree(out) == before and list(tmp.iterdir()) == []
    # no worker outlives the report (the group empties: multiprocessing's resource tracker ends when it sees
    # the report's end, a moment later)
    wait_for("every process of the report's group has ended", lambda: not _group(proc.pid))


def _group(pgid: int) -> list[str]:
    """The command lines of the live processes of the process group ``pgid``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) == pgid and fields[0] not in "ZX":
                found.append((stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"))
        except (OSError, IndexError, ValueError):
            continue
    return found


def test_a_signal_while_the_report_is_written_leaves_the_previous_report_whole(tmp_path, monkeypatch):
    import os

    from orchestrator.cosim.workarounds import Terminated, terminate_as_interrupt
    from orchestrator.report import paper_figures
    from orchestrator.report.section5 import run_all, write_report

    results = run_all(["bump"], ["passive", "sa-skyhook"], jobs=1)
    files = write_report(results, tmp_path, wall_time=1.0)
    assert files["report"] == tmp_path / "report.md" and files["kpis"].is_file()
    before = _tree(tmp_path)
    draw = paper_figures.plot_damping_conflict

    def signalled(path):
        draw(path)  # a figure of the new report is written (in the temporary folder), then SIGTERM
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(paper_figures, "plot_damping_conflict", signalled)
    previous = signal.getsignal(signal.SIGTERM)
    terminate_as_interrupt()
    try:
        with pytest.raises(Terminated):
            write_report(results[:1], tmp_path, wall_time=2.0)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert _tree(tmp_path) == before  # not one file of the new report, no temporary folder


def test_sigterm_outside_a_run_is_exit_143_and_removes_the_temporary_file(tmp_path):
    from orchestrator.cosim.master import Terminated
    from orchestrator.results import ResultWriter, claim

    target = tmp_path / "r.parquet"
    with pytest.raises(Terminated), claim(target), ResultWriter(target) as w:
        w.open(["x"], 1e-3)
        w.block(0, np.zeros((10, 1)))
        raise Terminated  # what the SIGTERM handler of the command raises mid-write
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_a_signal_while_a_finished_run_is_written_keeps_its_result_whole(tmp_path, monkeypatch, capsys, signame):
    """The signal lands inside the commit, just before the rename: it waits until the result and
    its sidecar are written whole, then ends the command as it would have (143 or 130)."""
    import os
    import signal

    from orchestrator.cli import main
    from orchestrator.results import ResultWriter

    commit = ResultWriter.commit

    def signalled(self, meta):
        os.kill(os.getpid(), getattr(signal, signame))
        return commit(self, meta)

    monkeypatch.setattr(ResultWriter, "commit", signalled)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C as at a terminal
    try:
        code = main(["run", "passive-bump", "--stop-time", "0.5", "--out", str(tmp_path)])
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err
    assert code == {"SIGTERM": 143, "SIGINT": 130}[signame], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["passive-bump.csv", "passive-bump.csv.json"]
    meta = json.loads((tmp_path / "passive-bump.csv.json").read_text())
    assert len(pd.read_csv(tmp_path / "passive-bump.csv")) == meta["ticks"] == 501 and "kpis" in meta


def test_set_on_an_input_names_the_set_item_not_the_system_file(tmp_path, capsys):
    from orchestrator.cli import main

    assert main(["run", "passive-bump", "--set", "plant.x_g=1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--set plant.x_g: plant.x_g is an input fed by the connection road.x_g -> plant.x_g" in err
    assert "passive_rig.json: instances" not in err


def test_a_missing_fmu_gets_the_hint_with_set_too(tmp_path, capsys):
    from orchestrator.cli import main

    system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    system["instances"]["plant"]["fmu"] = str(tmp_path / "gone" / "QuarterCarPlant.fmu")
    (tmp_path / "rig.json").write_text(json.dumps(system))
    (tmp_path / "sc.json").write_text(json.dumps({"system": "rig.json", "road": "bump"}))
    for extra in ([], ["--set", "plant.m_c=100"]):
        assert main(["run", str(tmp_path / "sc.json"), *extra, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert "QuarterCarPlant.fmu not found" in err and "SUSPENSION_FMU_DIR" in err and "build-fmus --dest" in err


# --- the FMI 3 face of the runtime (fmu_glue/fmi3_runtime.c), called as a C host would ---------------

@pytest.fixture(scope="module")
def plant3(tmp_path_factory):
    """The FMI 3 plant extracted, driven through ctypes (tests/helpers.py Fmi3Library): (library, token, vrs)."""
    import xml.etree.ElementTree as ET

    from helpers import Fmi3Library

    folder = tmp_path_factory.mktemp("plant3")
    with zipfile.ZipFile(FMUS / "fmi3" / "QuarterCarPlant.fmu") as z:
        z.extractall(folder)
    md = ET.parse(folder / "modelDescription.xml").getroot()
    token = md.get("instantiationToken")  # the FMU as it comes: nothing in it rewritten
    vrs = {v.get("name"): int(v.get("valueReference")) for v in md.find("ModelVariables")}
    return Fmi3Library(folder, "QuarterCarPlant"), token, vrs


def _started3(lib, token):
    inst = lib.instantiate(token)
    assert inst, lib.errors()
    assert lib.call("fmi3EnterInitializationMode", lib.inst(inst), False, 0.0, 0.0, False, 0.0) == 0
    assert lib.call("fmi3ExitInitializationMode", lib.inst(inst)) == 0
    return inst


def test_fmi3_instantiation_refuses_what_it_cannot_serve_and_takes_either_resource_path(plant3):
    lib, token, _ = plant3
    assert lib.instantiate(token, resources=None) is None
    assert "resourcePath is NULL" in lib.errors()
    assert lib.instantiate("not-the-token") is None
    assert "instantiationToken 'not-the-token' is not this FMU's" in lib.errors()
    assert lib.instantiate(token, event_mode=True) is None
    assert "no event mode" in lib.errors()
    for path in (str(lib.folder / "resources"), str(lib.folder / "resources") + "/"):
        inst = lib.instantiate(token, resources=path)
        assert inst, lib.errors()
        lib.call("fmi3FreeInstance", lib.inst(inst))
    f = lib.lib.fmi3InstantiateModelExchange
    f.restype = lib.ct.c_void_p
    f.argtypes = [lib.ct.c_char_p] * 3 + [lib.f3.fmi3Boolean] * 2 + [lib.ct.c_void_p, lib.f3.fmi3LogMessageCallback]
    assert f(b"me", token.encode(), str(lib.folder / "resources").encode(), False, False, None, lib._log) is None
    assert "co-simulation only" in lib.errors()


def test_fmi3_null_and_foreign_instances_and_out_of_order_calls_answer_error_with_the_fmi3_names(plant3):
    lib, token, vrs = plant3
    foreign = lib.ct.create_string_buffer(256)
    values = lib.float64([0.0])
    for instance in (None, lib.ct.addressof(foreign)):
        assert lib.do_step(instance, 0.0, 1e-3)[0] == 3
        assert lib.call("fmi3GetFloat64", lib.inst(instance), lib.vrs([vrs["x_cw"]]), 1, values, 1) == 3
        assert lib.call("fmi3ExitInitializationMode", lib.inst(instance)) == 3
        lib.call("fmi3FreeInstance", lib.inst(instance))  # nothing to free, nothing crashes
    inst = lib.instantiate(token)
    assert lib.call("fmi3ExitInitializationMode", lib.inst(inst)) == 3
    text = lib.errors()
    assert "fmi3ExitInitializationMode: called in the instantiated phase" in text and "fmi2" not in text
    st, event, terminate, early, last = lib.do_step(inst, 0.0, 1e-3)
    assert (st, event, terminate, early, last) == (3, False, False, False, 0.0)
    assert "fmi3DoStep at t = 0.0 s: called in the instantiated phase" in lib.errors()
    lib.call("fmi3FreeInstance", lib.inst(inst))


def test_fmi3_getters_and_setters_check_each_value_reference_its_type_and_n_values(plant3):
    lib, token, vrs = plant3
    inst = _started3(lib, token)
    i = lib.inst(inst)
    out = lib.float64([0.0] * 11)
    assert lib.call("fmi3GetFloat64", i, lib.vrs([vrs["x_cw"]]), 1, out, 2) == 3
    assert "nValues is 2, but the 1 value references hold 1 values" in lib.errors()
    assert lib.call("fmi3GetFloat64", i, lib.vrs([vrs["damper_force"]]), 1, out, 1) == 3
    assert "hold 11 values" in lib.errors()
    assert lib.call("fmi3GetFloat64", i, lib.vrs([vrs["damper_force"]]), 1, out, 11) == 0
    assert list(out)[:2] == [-720.0, -450.0]
    assert lib.call("fmi3GetFloat64", i, lib.vrs([9999]), 1, out, 1) == 3
    assert "no variable has value reference 9999" in lib.errors()
    ints = (lib.ct.c_int32 * 1)()
    assert lib.call("fmi3GetInt32", i, lib.vrs([vrs["x_cw"]]), 1, ints, 1) == 3
    assert "x_cw (value reference" in lib.errors()
    assert lib.call("fmi3GetInt32", i, lib.vrs([vrs["n_sub"]]), 1, ints, 1) == 0 and ints[0] == 3
    for name in ("fmi3GetFloat32", "fmi3GetInt8", "fmi3GetUInt64", "fmi3SetInt16"):
        assert lib.call(name, i, lib.vrs([vrs["n_sub"]]), 1, out, 1) == 3
        assert "is of type Int32, not" in lib.errors()
        assert lib.call(name, i, lib.vrs([]), 0, out, 0) == 0  # nothing asked, nothing wrong
    sizes = (lib.ct.c_size_t * 1)()
    assert lib.call("fmi3GetBinary", i, lib.vrs([vrs["x_cw"]]), 1, sizes, out, 1) == 3
    assert "not Binary" in lib.errors()
    assert lib.call("fmi3SetFloat64", i, lib.vrs([vrs["time"]]), 1, out, 1) == 3
    assert "independent variable" in lib.errors()
    # the damper table is fixed once initialised: refused at that call, and the table stays
    assert lib.call("fmi3SetFloat64", i, lib.vrs([vrs["damper_force"]]), 1, lib.float64([1.0] * 11), 11) == 3
    assert "damper_force is a fixed parameter" in lib.errors()
    assert lib.call("fmi3GetFloat64", i, lib.vrs([vrs["damper_force"]]), 1, out, 11) == 0 and out[0] == -720.0
    lib.call("fmi3FreeInstance", i)


def test_fmi3_arrays_are_set_and_read_back_exactly_before_initialisation(plant3):
    lib, token, vrs = plant3
    inst = lib.instantiate(token)
    i = lib.inst(inst)
    table = [-800.0, -450.0, -225.0, -90.0, -45.0, 0.0, 40.0, 75.0, 160.0, 300.0, 0.1 + 0.2]
    assert lib.call("fmi3SetFloat64", i, lib.vrs([vrs["damper_force"], vrs["m_c"]]), 2,
                    lib.float64([*table, 100.0]), 12) == 0, lib.errors()
    out = lib.float64([0.0] * 12)
    assert lib.call("fmi3GetFloat64", i, lib.vrs([vrs["m_c"], vrs["damper_force"]]), 2, out, 12) == 0
    assert list(out) == [100.0, *table]
    assert lib.call("fmi3SetFloat64", i, lib.vrs([vrs["damper_force"]]), 1,
                    lib.float64([*table[:10], float("nan")]), 11) == 3
    assert "nan is not a finite number" in lib.errors()
    lib.call("fmi3FreeInstance", i)


def test_fmi3_a_step_that_is_not_a_whole_multiple_of_1_ms_is_refused_and_a_right_one_goes_on(plant3):
    lib, token, vrs = plant3
    inst = _started3(lib, token)
    st, event, terminate, early, last = lib.do_step(inst, 0.0, 1.5e-3)
    assert (st, event, terminate, early, last) == (3, False, False, False, 0.0)
    assert "is not a whole multiple of the model step dt = 0.001 s" in lib.errors()
    assert lib.do_step(inst, 0.0, 1e-3) == (0, False, False, False, 1e-3)
    t = lib.float64([0.0])
    assert lib.call("fmi3GetFloat64", lib.inst(inst), lib.vrs([vrs["time"]]), 1, t, 1) == 0 and t[0] == 1e-3
    lib.call("fmi3FreeInstance", lib.inst(inst))


def test_fmi3_a_wrong_instantiation_token_is_refused_naming_both_and_the_right_one_still_serves(plant3):
    """NULL, empty, another case, another FMU's token (the controller's), the token with a space: each is
    fmi3InstantiateCoSimulation's NULL with both tokens named in FMI 3 words; the right one instantiates after."""
    import xml.etree.ElementTree as ET

    lib, token, _ = plant3
    other = ET.fromstring(zipfile.ZipFile(FMUS / "fmi3" / "AdaptiveSuspensionController.fmu")
                          .read("modelDescription.xml")).get("instantiationToken")
    assert other != token
    f = lib.lib.fmi3InstantiateCoSimulation
    resources = (str(lib.folder / "resources") + "/").encode()
    assert f(b"null", None, resources, False, False, False, False, None, 0, None, lib._log, None) is None
    said = lib.errors()
    assert f"instantiationToken '(NULL)' is not this FMU's instantiationToken {token}" in said and "guid" not in said
    for wrong in ("", token.upper(), other, token + " ", "{" + token + "}"):
        assert lib.instantiate(wrong) is None
        said = lib.errors()
        assert f"fmi3InstantiateCoSimulation: instantiationToken '{wrong}' is not this FMU's instantiationToken " \
               f"{token} (a modelDescription.xml of another build?)" in said, said
        assert "fmi2" not in said and "guid" not in said
    inst = _started3(lib, token)
    assert lib.do_step(inst, 0.0, 1e-3) == (0, False, False, False, 1e-3)
    lib.call("fmi3FreeInstance", lib.inst(inst))


@pytest.mark.parametrize(("first", "said"), [
    (1.5e-3, "communication step 0.0015 s is not a whole multiple of the model step dt = 0.001 s"),
    (0.5e-3, "communication step 0.0005 s is not a whole multiple of the model step dt = 0.001 s"),
    (float("nan"), "communication step nan s is not a positive number"),
    (0.0, "communication step 0.0 s is not a positive number"),
    (-1e-3, "communication step -0.001 s is not a positive number"),
    (float("inf"), "communication step inf s is not a positive number"),
])
def test_fmi3_do_step_refuses_a_step_it_cannot_take_with_an_error_and_the_last_time(plant3, first, said):
    """The first step: fmi3Error (a Discard is called again for ever by fmpy and fmusim), lastSuccessfulTime 0,
    the reason at that call; a right step (2 ms: two model steps) goes on; later a step of another size, or
    not a number, is refused the same way with lastSuccessfulTime where the last step ended, and the instance
    goes on at its own step."""
    lib, token, _ = plant3
    inst = _started3(lib, token)
    assert lib.do_step(inst, 0.0, first) == (3, False, False, False, 0.0)
    assert said in lib.errors()
    assert lib.do_step(inst, 0.0, 2e-3) == (0, False, False, False, 2e-3)
    for later, why in ((1e-3, "communication step changed from 0.002 s to 0.001 s at t = 0.002 s"),
                       (float("nan"), "communication step nan s is not a positive number"),
                       (2e-3 * (1 + 1e-6), "communication step changed from 0.002 s to 0.002000002 s")):
        assert lib.do_step(inst, 2e-3, later) == (3, False, False, False, 2e-3)
        assert why in lib.errors()
    assert lib.do_step(inst, 0.0, 2e-3) == (3, False, False, False, 2e-3)  # back to 0: refused
    assert "a step that goes back is refused" in lib.errors()
    assert lib.do_step(inst, 2e-3, 2e-3) == (0, False, False, False, 4e-3)
    lib.call("fmi3FreeInstance", lib.inst(inst))


def test_fmi3_a_start_time_or_a_parameter_that_is_not_a_number_is_refused_and_a_right_one_runs(plant3):
    """fmi3EnterInitializationMode with a NaN (or infinite) startTime: fmi3Error at that call, the instance stays
    instantiated and takes a right start time after; a NaN start value of a parameter (m_c, set before
    initialisation): fmi3Error at fmi3ExitInitializationMode naming it, every step refused, fmi3Reset then a
    right value runs."""
    lib, token, vrs = plant3
    inst = lib.instantiate(token)
    i = lib.inst(inst)
    for bad in (float("nan"), float("inf")):
        assert lib.call("fmi3EnterInitializationMode", i, False, 0.0, bad, False, 0.0) == 3
        assert f"fmi3EnterInitializationMode: start time {bad!r} s is not a finite number" in lib.errors()
    assert lib.call("fmi3ExitInitializationMode", i) == 3  # still instantiated: nothing was entered
    assert "called in the instantiated phase" in lib.errors()
    assert lib.call("fmi3EnterInitializationMode", i, False, 0.0, 0.25, False, 0.0) == 0
    assert lib.call("fmi3ExitInitializationMode", i) == 0
    assert lib.do_step(inst, 0.0, 1e-3) == (3, False, False, False, 0.25)
    assert "expected t = 0.25 s" in lib.errors()
    assert lib.do_step(inst, 0.25, 1e-3) == (0, False, False, False, 0.251)
    lib.call("fmi3FreeInstance", i)

    inst = lib.instantiate(token)
    i = lib.inst(inst)
    m_c = lib.vrs([vrs["m_c"]])
    for bad in (float("nan"), float("inf")):
        assert lib.call("fmi3SetFloat64", i, m_c, 1, lib.float64([bad]), 1) == 0  # a start value, checked at exit
        assert lib.call("fmi3EnterInitializationMode", i, False, 0.0, 0.0, False, 0.0) == 0
        assert lib.call("fmi3ExitInitializationMode", i) == 3
        assert f"invalid parameter: m_c = {bad!r} is not a finite number" in lib.errors()
        assert lib.do_step(inst, 0.0, 1e-3) == (3, False, False, False, 0.0)
        assert f"m_c = {bad!r} is not a finite number" in lib.errors()
        assert lib.call("fmi3Reset", i) == 0
    assert lib.call("fmi3SetFloat64", i, m_c, 1, lib.float64([400.0]), 1) == 0
    assert lib.call("fmi3EnterInitializationMode", i, False, 0.0, 0.0, False, 0.0) == 0
    assert lib.call("fmi3ExitInitializationMode", i) == 0, lib.errors()
    assert lib.do_step(inst, 0.0, 1e-3) == (0, False, False, False, 1e-3)
    out = lib.float64([0.0])
    assert lib.call("fmi3GetFloat64", i, m_c, 1, out, 1) == 0 and out[0] == 400.0
    lib.call("fmi3FreeInstance", i)


def test_fmi3_unsupported_calls_dependencies_and_fmu_state(plant3):
    lib, token, vrs = plant3
    inst = _started3(lib, token)
    i = lib.inst(inst)
    for name in ("fmi3EnterEventMode", "fmi3EnterStepMode", "fmi3EnterConfigurationMode", "fmi3EvaluateDiscreteStates"):
        assert lib.call(name, i) == 3
        assert f"{name}: not supported by a co-simulation FMU without event mode" in lib.errors()
    n = lib.ct.c_size_t(7)
    assert lib.call("fmi3GetNumberOfVariableDependencies", i, vrs["F_dyn"], lib.ct.byref(n)) == 0 and n.value == 0
    assert lib.call("fmi3GetNumberOfVariableDependencies", i, vrs["m_c"], lib.ct.byref(n)) == 3
    assert "m_c (value reference 0) is not an output" in lib.errors()
    state = lib.ct.c_void_p()
    assert lib.call("fmi3GetFMUState", i, lib.ct.byref(state)) == 0
    size = lib.ct.c_size_t()
    assert lib.call("fmi3SerializedFMUStateSize", i, state, lib.ct.byref(size)) == 0 and size.value > 100
    blob = (lib.ct.c_uint8 * size.value)()
    assert lib.call("fmi3SerializeFMUState", i, state, blob, size) == 0
    assert lib.do_step(inst, 0.0, 1e-3)[0] == 0
    again = lib.ct.c_void_p()
    assert lib.call("fmi3DeserializeFMUState", i, blob, size, lib.ct.byref(again)) == 0
    assert lib.call("fmi3SetFMUState", i, again) == 0
    assert lib.do_step(inst, 0.0, 1e-3)[0] == 0  # back at t = 0: the step from 0 is the next one again
    foreign = lib.ct.create_string_buffer(64)
    assert lib.call("fmi3SetFMUState", i, lib.ct.c_void_p(lib.ct.addressof(foreign))) == 3
    assert "is not an FMU state of this instance" in lib.errors()
    for s in (state, again):
        assert lib.call("fmi3FreeFMUState", i, lib.ct.byref(s)) == 0
    lib.call("fmi3FreeInstance", i)
