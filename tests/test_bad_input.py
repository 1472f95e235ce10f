"""Bad input and faults: every case gets a clear error, nothing crashes, no result is lost.

One test per finding of the hostile-user review (a % in a message, concurrent runs, --set
parsing, destroyed results, divergence, FMU-level faults, interrupts)."""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.cosim.build import ROOT
from orchestrator.cosim.scenarios import SYSTEM_DIR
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
    proc = _cli("run", "ideal-bump", "--set", "controller.law=%s%n%d%x", "--stop-time", "0.1",
                "--out", str(tmp_path), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1
    assert "'%s%n%d%x' is not one of passive" in proc.stderr  # printed as typed, no stack values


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
    assert proc.returncode == 1 and f"{missing}: no such file" in proc.stderr


# --- 2. concurrent runs into one folder ------------------------------------------------------

def test_concurrent_runs_into_one_folder_never_mix(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", "passive-P1", "--stop-time", "6", "--out", str(out)]
    first = subprocess.Popen([*cmd, "--set", "plant.m_c=90"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=tmp_path)
    lock = out / "passive-P1.csv.lock"
    deadline = time.monotonic() + 60
    while not lock.exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    second = subprocess.run([*cmd, "--set", "plant.m_c=100"], capture_output=True, text=True, cwd=tmp_path,
                            timeout=300)
    first_err = first.communicate(timeout=300)[1]
    assert first.returncode == 0, first_err
    assert second.returncode == 2 and "another run" in second.stderr and "is writing" in second.stderr
    side = json.loads((out / "passive-P1.json").read_text())
    assert side["set"] == {"plant.m_c": 90.0} and side["stop_time"] == 6.0
    assert len(pd.read_csv(out / "passive-P1.csv")) == 6001
    assert not lock.exists()
    # after the first is done, the second may run: the result is replaced whole, with its own record
    again = _cli("run", "passive-P1", "--stop-time", "2", "--set", "plant.m_c=100", "--out", str(out), cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    side = json.loads((out / "passive-P1.json").read_text())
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
    (["--stop-time", "1e9"], "GiB, more than the"),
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
    side = json.loads((tmp_path / "passive-bump.json").read_text())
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
    good, side = tmp_path / "passive-bump.csv", tmp_path / "passive-bump.json"
    before = (_sha(good), _sha(side))
    assert main(["run", "passive-bump", "--set", "plant.m_c=1e-6", "--out", str(tmp_path)]) == 1
    assert (_sha(good), _sha(side)) == before
    partial = pd.read_csv(tmp_path / "passive-bump.partial.csv")
    meta = json.loads((tmp_path / "passive-bump.partial.json").read_text())
    assert meta["partial"] and meta["set"] == {"plant.m_c": 1e-06}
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


def test_an_unwritable_output_is_refused_before_the_run(tmp_path, capsys):
    from orchestrator.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    t0 = time.perf_counter()
    assert main(["run", "passive-P1", "--out", str(blocker / "sub")]) == 2
    assert time.perf_counter() - t0 < 5  # 60 s of P1 would take longer: refused up front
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
    proc = _cli("run", "passive-bump", "--set", "plant.m_c=1e-6", "--out", str(tmp_path), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1
    assert "the model diverged" in proc.stderr and "co-simulation stopped at t = " in proc.stderr


def test_a_step_too_coarse_for_the_plant_is_refused(tmp_path):
    system = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    system["step"] = 0.1
    system["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])} for k, v in system["instances"].items()}
    system["instances"]["road"]["parameters"] = {"dt": 0.1}
    (tmp_path / "rig.json").write_text(json.dumps(system))
    (tmp_path / "sc.json").write_text(json.dumps({"system": "rig.json", "stop_time": 3.0}))
    proc = _cli("run", str(tmp_path / "sc.json"), "--out", str(tmp_path / "o"), cwd=tmp_path)
    _no_traceback(proc)
    assert proc.returncode == 1 and "too coarse for the wheel mode" in proc.stderr and "n_sub >= 13" in proc.stderr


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
    assert _status(inst.doStep, 0.0, 1e-3) == 2  # doStep before initialisation: Discard, not Fatal
    for _ in range(20):
        assert _status(inst.setReal, [9999], [1.0]) == 3  # unknown value reference: fmi2Error, ignored
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.setInteger([vr["seed"]], [-5])  # a negative seed used to raise in numpy
    assert _status(inst.exitInitializationMode) == 3
    assert _status(inst.doStep, 0.0, 1e-3) == 2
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
    assert _status(inst.doStep, 0.0, 1e-3) == 2
    inst.terminate()
    inst.freeInstance()


def test_implausible_inputs_are_refused_like_nan(tmp_path):
    inst, vr, _ = _instance("AdaptiveSuspensionController", tmp_path)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    inst.setReal([vr["F_dyn_hat"]], [1e300])
    assert _status(inst.doStep, 0.0, 1e-3) == 2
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
    from plant_fmu.slaves._glue import STATE_VERSION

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


def test_ctrl_c_reports_the_time_and_keeps_the_ticks(tmp_path):
    out = tmp_path / "out"
    # 200 s of road (the road holds flat after its 60 s): long enough to be running when Ctrl-C comes
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "est-P1", "--stop-time", "200", "--out",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    lock = out / "est-P1.csv.lock"
    deadline = time.monotonic() + 60
    while not lock.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted at t = " in err and "Traceback" not in err and "fatal" not in err
    part = pd.read_csv(out / "est-P1.partial.csv")
    meta = json.loads((out / "est-P1.partial.json").read_text())
    assert len(part) > 100 and len(part) == round(meta["failed_at_s"] / 1e-3) + 1
    assert not (out / "est-P1.csv").exists() and not lock.exists()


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
