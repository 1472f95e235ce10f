"""One way to prepare a run (orchestrator/cosim/prepare.py) and the Python API on top of it.

Counted, not timed: how often a process reads each FMU's model description and how many
executions it builds for one ``suspension run --controller … --set …`` and for sweep points;
``load_scenario`` honours every argument for every kind of scenario; ``Scenario.set`` and
``Scenario.parameters`` check as ``--set`` checks; a result's ``meta`` records what the run used;
the reference simulator honours the actuator's settings.
"""

from __future__ import annotations

import collections
import json
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cosim import execution, fmu_lookup
from orchestrator.cosim.scenarios import load_scenario, run_scenario
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
OURS = ROOT / "fmus" / "AdaptiveSuspensionController.fmu"


@pytest.fixture
def counted(monkeypatch):
    """A fresh memo of model descriptions, fmpy's reads counted by file, Execution builds counted."""
    import fmpy

    reads: collections.Counter = collections.Counter()
    builds: list[int] = []
    real_read, real_init = fmpy.read_model_description, execution.Execution.__init__

    def read(filename, *args, **kwargs):
        reads[Path(str(filename)).name] += 1
        return real_read(filename, *args, **kwargs)

    def init(self, *args, **kwargs):
        builds.append(1)
        real_init(self, *args, **kwargs)

    monkeypatch.setattr(fmu_lookup, "_DESCRIPTIONS", {})
    monkeypatch.setattr(fmpy, "read_model_description", read)
    monkeypatch.setattr(execution.Execution, "__init__", init)
    return reads, builds


def test_a_run_with_a_controller_and_settings_reads_each_model_description_once(counted, tmp_path):
    from orchestrator.cli import main

    reads, builds = counted
    own = tmp_path / "Mine.fmu"
    own.write_bytes(OURS.read_bytes())  # our controller as a user's, its force demand through the DC gain
    mapping = tmp_path / "mine.map.json"
    mapping.write_text(json.dumps({"output": "F_des"}))
    assert main(["run", "est-bump", "--stop-time", "0.2", "--controller", str(own), "--map", str(mapping),
                 "--set", "actuator.force_per_current=90", "--set", "plant.m_c=100", "--set", "controller.law=lqr",
                 "--out", str(tmp_path / "out")]) == 0
    assert dict(reads) == {"RoadProfile.fmu": 1, "QuarterCarPlant.fmu": 1, "LinearMotorActuator.fmu": 1,
                           "SuspensionEstimator.fmu": 1, "Mine.fmu": 1}
    assert len(builds) == 1  # the run's; its columns (for the disk check) come from the preparation
    side = json.loads((tmp_path / "out" / "est-bump+Mine.csv.json").read_text())
    assert side["set"] == {"actuator.force_per_current": 90.0, "plant.m_c": 100.0, "controller.law": "lqr"}
    assert side["law"] == "lqr" and side["parameters"]["plant.m_c"] == 100.0 and side["stop_time"] == 0.2


def test_sweep_points_read_each_model_description_once_per_process(counted):
    from orchestrator.sweep.point import run_point

    reads, builds = counted
    rows = [run_point({"engine": "cosim", "scenario": "est-bump", "stop_time": 0.2,
                       "settings": {"plant.m_c": m, "controller.law": "skyhook"}, "coords": {"plant.m_c": m},
                       "point_id": f"p{i}", "index": i}) for i, m in enumerate((90.0, 110.0))]
    assert [r["error"] for r in rows] == [None, None]
    assert rows[0]["F_dyn_rms"] != rows[1]["F_dyn_rms"]  # each point ran with its own mass
    assert set(reads.values()) == {1} and len(reads) == 5, reads
    assert len(builds) == 2  # one execution per point


def test_a_bad_setting_is_refused_before_anything_runs(counted, tmp_path):
    from orchestrator.cosim.prepare import prepare

    reads, builds = counted
    for settings, message in [
        ({"plant.m_c": -5.0}, "set plant.m_c = -5.0: must be > 0 kg"),
        ({"plant.n_sub": 0}, "set plant.n_sub = 0: must be >= 1"),
        ({"controller.law": "skyhok"}, "is not one of passive, skyhook, sa-skyhook, sa-adaptive, lqr, adaptive-lqr; "
                                       "did you mean 'skyhook'?"),
        ({"controller.gain_set": "mine"}, "is not one of paper, redesigned, custom"),
        ({"estimator.kind": "three"}, "is not one of two-filter, single"),
        ({"road.end": "loop"}, "set road.end = 'loop': is not one of error, hold, repeat"),
        ({"road.profile": "P3"}, "is not one of bump, P1, P2, P1+25%, iso8608, csv"),
        ({"plant.mc": 1.0}, "QuarterCarPlant.fmu has no variable 'mc'; did you mean m_c?"),
    ]:
        with pytest.raises(InputError) as err:
            prepare(load_scenario("est-bump"), settings)
        assert message in str(err.value) and str(err.value).startswith(f"set {next(iter(settings))}")
    assert builds == []


def test_load_scenario_honours_stop_time_and_settings_for_every_kind_of_scenario(tmp_path):
    from orchestrator.cosim.exchange.ssp.writer import write_ssp

    named = load_scenario("est-P1", stop_time=5.0, settings={"plant.m_c": 120})
    assert named.stop_time == 5.0 and named.system.instances["plant"].parameters["m_c"] == 120.0
    assert named.settings == {"plant.m_c": 120.0}
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"system": "passive_rig.json", "road": "P1"}))
    from_file = load_scenario(path, stop_time=2.0, settings={"road.scale": 0.5})
    assert from_file.stop_time == 2.0 and from_file.system.instances["road"].parameters["scale"] == 0.5
    ssp = write_ssp(load_scenario("passive-bump").system, tmp_path / "ssp", name="rig", stop_time=1.0)
    from_ssp = load_scenario(ssp, stop_time=0.5, settings={"plant.m_c": 99})
    assert from_ssp.stop_time == 0.5 and from_ssp.system.instances["plant"].parameters["m_c"] == 99.0
    assert len(run_scenario(from_ssp).data) == 501
    # the road-end check with the settings in effect: the bump is 3 s long
    with pytest.raises(InputError, match=r"stop time 10 s: road 'bump' ends at 3 s .* --set road.end=hold"):
        load_scenario("passive-bump", stop_time=10.0)
    assert load_scenario("passive-bump", stop_time=10.0, settings={"road.end": "hold"}).stop_time == 10.0
    with pytest.raises(InputError, match=r"stop_time 0.0005 s: is not a positive whole number of 0.001 s steps"):
        load_scenario("passive-bump", stop_time=0.0005)
    with pytest.raises(InputError, match=r"stop_time -1: needs a positive number of seconds"):
        load_scenario(path, stop_time=-1)


def test_scenario_set_and_parameters_check_as_set_does_and_take_effect():
    sc = load_scenario("passive-bump", stop_time=1.5)  # the bump starts at 0.5 s
    assert sc.set("plant.m_c", "120") == 120.0  # text as --set reads it
    assert sc.system.instances["plant"].parameters["m_c"] == 120.0
    sc.parameters[("plant", "m_w")] = 30  # a pair is a name too; the write takes effect
    sc.parameters["plant.tire_lift_off"] = "off"
    assert sc.system.instances["plant"].parameters["m_w"] == 30.0
    assert sc.parameters["plant.m_w"] == 30.0 and sc.parameters["plant.tire_lift_off"] is False
    assert {"plant.m_c", "plant.m_w", "road.profile"} <= set(sc.parameters)
    for bad, message in [("plant.mc", "did you mean m_c"), ("plant.n_sub", "needs a whole number")]:
        with pytest.raises(InputError, match=message):
            sc.parameters[bad] = 2.5
    with pytest.raises(InputError, match="set plant.x_g: plant.x_g is an input fed by the connection road.x_g"):
        sc.set("plant.x_g", 0.0)
    with pytest.raises(TypeError):
        sc.inputs["actuator.u_v"] = 1.0  # read only: set an input with sc.set
    heavy = run_scenario(sc)
    del sc.parameters["plant.m_c"], sc.parameters["plant.m_w"]  # back to the FMU's start values
    light = run_scenario(sc)
    assert heavy.meta["parameters"]["plant.m_c"] == 120.0 and "plant.m_c" not in light.meta["parameters"]
    # a heavier car body answers the bump more slowly: the runs differ once the bump comes
    assert heavy.data["plant.x_cw"].iloc[:500].abs().max() == light.data["plant.x_cw"].iloc[:500].abs().max() == 0
    assert abs(heavy.data["plant.x_cw"].abs().max() / light.data["plant.x_cw"].abs().max() - 1) > 0.01


def test_a_result_records_what_the_run_used():
    sc = load_scenario("ideal-bump", stop_time=0.2, settings={"controller.law": "passive"})
    meta = run_scenario(sc).meta
    assert meta["settings"] == {"controller.law": "passive"} and meta["law"] == "passive"
    assert meta["stop_time"] == 0.2 and meta["parameters"]["road.profile"] == "bump"
    default = run_scenario(load_scenario("ideal-bump", stop_time=0.2)).meta
    assert default["settings"] == {} and default["law"] == "adaptive-lqr"  # the FMU's start value


def test_an_actuator_setting_changes_the_reference_run_as_it_changes_the_fmus():
    """The reference simulator builds the actuator from its settings as the actuator FMU does
    (one builder, orchestrator/reference/setup.py): 90 N/A instead of 100 N/A lowers the force the
    controller's voltage gives, in the FMUs and in the reference alike."""
    from orchestrator.analysis.kpis import KPI_NAMES, result_kpis
    from orchestrator.reference.setup import reference_run

    default = reference_run(load_scenario("ideal-bump"))
    sc = load_scenario("ideal-bump", settings={"actuator.force_per_current": 90.0})
    weaker = reference_run(sc)
    assert not np.allclose(weaker.data["F"], default.data["F"])
    got, want = result_kpis(run_scenario(sc).data, 1e-3), weaker.kpis()
    for k in KPI_NAMES:
        assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12), k


def test_the_slaves_and_the_reference_build_the_same_parameter_objects():
    """controller_parameters_of / actuator_parameters_of of the FMUs' start values are the models' defaults."""
    from controller_fmu.controller import ControllerParameters, controller_parameters_of
    from orchestrator.reference.setup import fmu_defaults
    from plant_fmu.parameters import ActuatorParameters, actuator_parameters_of

    assert actuator_parameters_of(fmu_defaults("actuator")).dc_gain == ActuatorParameters().dc_gain
    params = controller_parameters_of(fmu_defaults("controller"))
    ref = ControllerParameters.from_gain_set("paper")
    assert params.law == ref.law and np.array_equal(params.k_comf, ref.k_comf)
    with pytest.raises(InputError, match="k_comf_1 set while gain_set = 'paper'"):
        controller_parameters_of({**fmu_defaults("controller"), "k_comf_1": 1.0})
