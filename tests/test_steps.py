"""Communication steps a host picks, roads that end, and the sample at t = 0 (SPEC "Communication
steps", "Road inputs"): each FMU at any whole multiple of its model step equals its run at the model
step with the same held inputs; a road's end behaviour; stop times past a road refused before a run."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from array import array
from pathlib import Path

import numpy as np
import pytest
from helpers import started_slave

from controller_fmu.slaves.adaptive_suspension_controller import AdaptiveSuspensionController
from controller_fmu.slaves.suspension_estimator import SuspensionEstimator
from orchestrator.fmubuild.build import SLAVES, fmu_path
from plant_fmu import roads
from plant_fmu.slaves.linear_motor_actuator import LinearMotorActuator
from plant_fmu.slaves.quarter_car_plant import QuarterCarPlant
from plant_fmu.slaves.road_profile import RoadProfile

pytestmark = pytest.mark.fmu

MODELS = [s.model for s in SLAVES]
#: fmpy's step for a 60 s co-simulation with a 1 ms default experiment: doubled until <= 1000 points
FMPY_STEP = 0.064

#: Constant inputs (given as start values, so held over every step of both runs) that move each model.
CONSTANT_INPUTS = {
    "RoadProfile": {},
    "QuarterCarPlant": {"xd_g": 0.01, "F": 500.0},
    "LinearMotorActuator": {"u_v": 1.5},
    "SuspensionEstimator": {"xdd_c_meas": 0.5, "xdd_w_meas": -2.0, "x_cw_meas": 0.004, "i_act_meas": 0.8},
    "AdaptiveSuspensionController": {"x_cw_hat": 0.01, "xd_c_hat": 0.05, "x_wg_hat": -1e-3, "xd_w_hat": 0.2,
                                     "F_dyn_hat": 900.0, "v_d_hat": 0.1, "x_cw_meas": 0.012},
}


@pytest.mark.parametrize("inputs", ["defaults", "constant inputs"])
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_with_its_defaults_gets_60_s_from_every_fmu(model, inputs):
    import fmpy

    fmu = str(fmu_path(model))
    start = {} if inputs == "defaults" else CONSTANT_INPUTS[model]
    coarse = fmpy.simulate_fmu(fmu, stop_time=60, start_values=start)  # fmpy picks 64 ms
    n = math.floor(60 / FMPY_STEP)  # 937 steps: fmpy stops before a step past the stop time
    assert len(coarse) == n + 1 and coarse["time"][-1] == pytest.approx(n * FMPY_STEP, abs=1e-9)
    fine = fmpy.simulate_fmu(fmu, stop_time=60, start_values=start, output_interval=1e-3)
    assert len(fine) == 60001 and fine["time"][-1] == pytest.approx(60.0, abs=1e-9)
    at = np.arange(n + 1) * 64  # the communication points of the coarse run among the fine run's ticks
    np.testing.assert_allclose(fine["time"][at], coarse["time"], rtol=0, atol=1e-9)
    moved = 0
    for name in coarse.dtype.names[1:]:
        np.testing.assert_array_equal(coarse[name], fine[name][at], err_msg=f"{model}.{name}")
        moved += bool(np.ptp(coarse[name]) > 0)
    if model == "RoadProfile" or inputs == "constant inputs":  # not a run at rest: something must move
        assert moved >= 1


# --- inputs that change at every communication point, through the built FMUs ----------------------

SIGNALS = {  # inputs as functions of the communication point m
    "QuarterCarPlant": {"x_g": lambda m: 0.01 * math.sin(0.3 * m), "xd_g": lambda m: 0.05 * math.cos(0.3 * m),
                        "F": lambda m: 300.0 * math.sin(0.7 * m)},
    "LinearMotorActuator": {"u_v": lambda m: 2.0 * math.sin(0.5 * m)},
    "SuspensionEstimator": {"xdd_c_meas": lambda m: math.sin(0.2 * m), "xdd_w_meas": lambda m: 5 * math.cos(0.3 * m),
                            "x_cw_meas": lambda m: 0.01 * math.sin(0.1 * m),
                            "i_act_meas": lambda m: 0.3 * math.sin(0.4 * m)},
    "AdaptiveSuspensionController": {"x_cw_hat": lambda m: 0.02 * math.sin(0.1 * m),
                                     "xd_c_hat": lambda m: 0.1 * math.cos(0.2 * m),
                                     "x_wg_hat": lambda m: 1e-3 * math.sin(0.3 * m),
                                     "xd_w_hat": lambda m: 0.3 * math.cos(0.5 * m),
                                     "F_dyn_hat": lambda m: 1100 * math.sin(0.1 * m),
                                     "v_d_hat": lambda m: 0.2 * math.sin(0.5 * m),
                                     "x_cw_meas": lambda m: 0.03 * math.sin(0.1 * m)},
    "RoadProfile": {},
}
NOISE = {"QuarterCarPlant": True, "LinearMotorActuator": True}


def _fmu_run(model: str, tmp_path: Path, k: int, h: float, n_points: int, params: dict | None = None):
    """Outputs at the communication points of a run with steps of ``k h``, the inputs set at each point."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = str(fmu_path(model))
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    inst = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, str(tmp_path / f"{model}-{k}")),
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"{model}{k}")
    inst.instantiate()
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    if model in NOISE:
        inst.setBoolean([vr["sensor_noise"]], [True])
    for name, value in (params or {}).items():
        inst.setReal([vr[name]], [value])
    inst.exitInitializationMode()
    rows = [inst.getReal(outs)]
    signals = SIGNALS[model]
    for m in range(n_points):
        if signals:
            inst.setReal([vr[n] for n in signals], [f(m) for f in signals.values()])
        inst.doStep(m * k * h, k * h)
        rows.append(inst.getReal(outs))
    inst.terminate()
    inst.freeInstance()
    return np.array(rows)


@pytest.mark.parametrize("k", [3, 64])
@pytest.mark.parametrize("model", MODELS)
def test_a_whole_multiple_of_the_model_step_equals_the_model_step_with_held_inputs(model, k, tmp_path):
    coarse = _fmu_run(model, tmp_path, k, 1e-3, 60)
    fine = []
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = str(fmu_path(model))
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    inst = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, str(tmp_path / "fine")),
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fine")
    inst.instantiate()
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    if model in NOISE:
        inst.setBoolean([vr["sensor_noise"]], [True])
    inst.exitInitializationMode()
    fine.append(inst.getReal(outs))
    signals = SIGNALS[model]
    for m in range(60):
        if signals:  # set once per communication point, held over its k model steps
            inst.setReal([vr[n] for n in signals], [f(m) for f in signals.values()])
        for j in range(k):
            inst.doStep((m * k + j) * 1e-3, 1e-3)
        fine.append(inst.getReal(outs))
    inst.terminate()
    inst.freeInstance()
    np.testing.assert_array_equal(coarse, np.array(fine))  # bit for bit: the same arithmetic
    assert np.ptp(coarse, axis=0).max() > 0


def test_the_model_step_is_a_parameter(tmp_path):
    # dt = 2 ms: a 4 ms step is two model steps of 2 ms, whatever the 1 ms default would give
    two = _fmu_run("QuarterCarPlant", tmp_path / "a", 2, 2e-3, 50, {"dt": 2e-3})
    one = _fmu_run("QuarterCarPlant", tmp_path / "b", 1, 4e-3, 50, {"dt": 4e-3})
    default = _fmu_run("QuarterCarPlant", tmp_path / "c", 4, 1e-3, 50)
    assert np.max(np.abs(two - default)) > 0 and np.max(np.abs(one - two)) > 0  # each step its own model


# --- refusals, slave classes called directly --------------------------------------------------

_slave = started_slave


def _last(slave) -> str:
    return slave.log_queue[-1].msg


ALL = [RoadProfile, QuarterCarPlant, LinearMotorActuator, SuspensionEstimator, AdaptiveSuspensionController]


@pytest.mark.parametrize("cls", ALL, ids=lambda c: c.__name__)
def test_a_step_that_is_not_a_whole_multiple_is_refused_naming_the_allowed_steps(cls):
    s = _slave(cls)
    assert s.do_step(0.0, 1.5e-3) is False
    assert ("communication step 0.0015 s is not a whole multiple of the model step dt = 0.001 s: use k * 0.001 s "
            "(0.001, 0.002, 0.003, ... s") in _last(s)
    assert s.do_step(0.0, 5e-4) is False and "0.0005 s is not a whole multiple" in _last(s)
    assert s.do_step(0.0, 4e-3 * (1 + 1e-10)) is True  # within the relative 1e-9 of 4 ms
    assert s._port.k == (1 if cls is RoadProfile else 4)


def test_a_model_step_far_below_the_communication_step_is_refused_not_run_for_ever():
    s = _slave(LinearMotorActuator, dt=1e-6)  # the smallest plausible model step
    assert s.do_step(0.0, 1.0) is False
    assert "communication step 1.0 s is 1000000 model steps of dt = 1e-06 s; at most 100000" in _last(s)


def test_canhandlevariablestep_stays_false_and_the_default_experiment_1_ms():
    import zipfile
    from xml.etree import ElementTree

    for model in MODELS:
        with zipfile.ZipFile(fmu_path(model)) as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
        assert root.find("CoSimulation").get("canHandleVariableCommunicationStepSize") == "false"
        assert float(root.find("DefaultExperiment").get("stepSize")) == 1e-3
        dt = next(v for v in root.iter("ScalarVariable") if v.get("name") == "dt")
        assert float(dt.find("Real").get("start")) == 1e-3 and dt.find("Real").get("unit") == "s"


def test_a_model_step_too_coarse_for_the_plant_is_refused_at_initialisation():
    s = _slave(QuarterCarPlant, dt=0.1)
    assert "model step dt = 0.1 s with n_sub = 3 is too coarse for the wheel mode" in s.log_queue[-1].msg
    assert "use n_sub >= 13 or a smaller dt" in s.log_queue[-1].msg
    assert s.do_step(0.0, 0.1) is False
    assert _slave(QuarterCarPlant, dt=0.1, n_sub=13).do_step(0.0, 0.1) is True


# --- roads that end -------------------------------------------------------------------------------

def _played(s, n_points: int, h: float, t0: float = 0.0) -> np.ndarray:
    rows = [(s.x_g, s.xd_g)]
    for m in range(n_points):
        assert s.do_step(t0 + m * h, h) is True, _last(s)
        rows.append((s.x_g, s.xd_g))
    return np.array(rows)


def test_the_default_end_refuses_the_step_past_the_road_naming_its_length_and_the_time():
    s = _slave(RoadProfile, profile="bump")
    _played(s, 30, 0.1)  # 3.0 s: the whole bump road, the last step ends on it
    assert s.do_step(3.0, 0.1) is False
    assert ("fmi2DoStep at t = 3 s: road 'bump' ends at 3 s (its length); t = 3.1 s lies past it: use end=hold"
            in _last(s))
    assert s.do_step(3.0, 0.1) is False and s._samples.n == 3000  # refused, nothing moved


def test_hold_stays_at_the_last_height_with_zero_velocity():
    road = roads.iso8608_road(road_class="C", duration=2.0, seed=4)
    s = _slave(RoadProfile, profile="iso8608", road_class="C", duration=2.0, seed=4, end="hold")
    got = _played(s, 40, 0.1)
    np.testing.assert_array_equal(got[:20, 0], road.x_g[:2000:100])
    assert np.all(got[20:, 0] == road.x_g[-1]) and np.all(got[20:, 1] == 0.0)


def test_repeat_fades_in_on_the_first_lap_only_and_joins_the_laps_without_a_step():
    """An ISO road loops as the periodic sum of cosines it is: the laps after the first are the road
    without its fade-in, bit for bit, so the join has no step in height or velocity (P1's 0.5 s
    fade-in played at every lap made the road calm for 0.5 s each minute)."""
    road = roads.iso8608_road(road_class="C", duration=2.0, seed=4)  # fade-in 0.5 s: x_g[0] = 0
    whole = roads.iso8608_road(road_class="C", duration=2.0, seed=4, fade_in=0.0)
    assert road.x_g[0] == 0.0 and abs(whole.x_g[0]) > 1e-4 and road.x_g[-1] == whole.x_g[-1] == whole.x_g[0]
    s = _slave(RoadProfile, profile="iso8608", road_class="C", duration=2.0, seed=4, end="repeat")
    got = _played(s, 7000, 1e-3)  # 3.5 laps
    n = road.n_steps
    np.testing.assert_array_equal(got[:n, 0], np.asarray(road.x_g)[:n])  # the first lap: the record, faded in
    np.testing.assert_array_equal(got[:n, 1], np.asarray(road.xd_g)[:n])
    for lap in (1, 2, 3):
        j = np.arange(0, min(n, 7001 - lap * n))
        np.testing.assert_array_equal(got[lap * n + j, 0], np.asarray(whole.x_g)[j])
        np.testing.assert_array_equal(got[lap * n + j, 1], np.asarray(whole.xd_g)[j])
    # the join: the velocity changes by no more than it does from one step to the next inside a lap
    dv = np.abs(np.diff(got[:, 1]))
    assert dv[n - 1] <= np.max(dv[n:2 * n - 1])
    # the velocities held over each tick carry the played position on without drift
    assert np.max(np.abs(got[0, 0] + np.cumsum(got[:-1, 1]) * 1e-3 - got[1:, 0])) < 1e-12


def test_repeat_of_a_road_without_a_fade_in_shifts_each_lap_by_the_rise():
    """A record that does not loop by itself (a bump, a measured profile) is played again shifted
    to go on from where it ended: continuous in position, each lap with the same velocities."""
    road = roads.bump_road(duration=1.0)
    x = array("d", [v + 0.01 * k / road.n_steps for k, v in enumerate(road.x_g)])  # a record that rises 1 cm
    rising = roads.RoadSignal("rising", x, road.dt)
    xs, vs = rising.window(0, 3 * rising.n_steps + 1, "repeat")
    n = rising.n_steps
    for lap in (1, 2):
        np.testing.assert_allclose(xs[lap * n:(lap + 1) * n], np.asarray(x[:n]) + lap * 0.01, rtol=0, atol=1e-15)
        assert vs[lap * n:(lap + 1) * n] == list(rising.xd_g[:n])


@pytest.mark.parametrize("profile, end", [("bump", "hold"), ("bump", "repeat"), ("P1", "repeat")])
def test_the_reference_plays_a_road_past_its_end_as_the_fmu_does(profile, end):
    road = roads.load_road(profile)
    s = _slave(RoadProfile, profile=profile, end=end)
    steps = 7000 if profile == "bump" else road.n_steps + 1500  # past the end by 1.5 s
    got = _played(s, steps, 1e-3)
    played = road.played(steps, end)
    np.testing.assert_array_equal(got[:, 0], played.x_g)
    np.testing.assert_array_equal(got[:, 1], played.xd_g)


def test_a_road_state_past_the_end_is_restored():
    s = _slave(RoadProfile, profile="bump", end="repeat")
    _played(s, 40, 0.1)
    state = s._fmu_state_from_bytes(s._fmu_state_to_bytes(s._get_fmu_state()))
    t0 = 40 * 0.1
    after = _played(s, 5, 0.1, t0)
    assert s.do_step(t0, 0.1) is False  # not where the last step ended
    s._set_fmu_state(state)
    again = _played(s, 5, 0.1, t0)  # the state holds where the next step starts
    np.testing.assert_array_equal(again, after)


def test_an_unknown_end_behaviour_is_refused_by_name():
    s = _slave(RoadProfile, end="loop")
    assert "invalid parameter: end = 'loop': one of error, hold, repeat" in _last(s)


# --- the command line: a stop time past the road ---------------------------------------------------

def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


def test_a_stop_time_past_the_road_is_refused_before_the_run(tmp_path):
    proc = _cli("run", "est-P1", "--stop-time", "120", "--out", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "road 'P1' ends at 60 s" in proc.stderr and "--set road.end=hold" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.csv"))


def test_with_hold_the_run_goes_on_and_the_sidecar_says_so(tmp_path):
    proc = _cli("run", "passive-P1", "--stop-time", "61", "--set", "road.end=hold", "--out", str(tmp_path),
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    meta = json.loads((tmp_path / "passive-P1.csv.json").read_text())
    assert meta["roads"] == {"road": {"road": "P1", "end": "hold", "length_s": 60.0}}
    import pandas as pd

    d = pd.read_csv(tmp_path / "passive-P1.csv")
    assert len(d) == 61001
    after = d[d.time >= 60.0]
    assert np.all(after["road.xd_g"] == 0.0) and after["road.x_g"].nunique() == 1
