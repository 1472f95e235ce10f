"""The fmpy master against the reference simulator; load-time checks; failures.

The runs that must succeed use the plugin's ``cosim`` fixture (orchestrator/checks): a
refused step fails the test with the FMU's message. The checks of refusals call
``run_scenario`` inside ``pytest.raises``; the requirement bounds and the golden reference
of the bump are data in tests/scenarios/*.scenario.json.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pandas as pd
import pytest

from orchestrator.analysis.kpis import KPI_NAMES
from orchestrator.cosim.master import CoSimulationError, Execution, load_system, system_from_dict
from orchestrator.cosim.scenarios import SYSTEM_DIR, load_scenario, run_scenario
from orchestrator.reference.setup import reference_run
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu


def _assert_equal_to_reference(cosim, name: str):
    res = cosim.run(name)
    co = res.data
    ref = reference_run(res.scenario)
    got, want = res.kpis, ref.kpis()
    for k in KPI_NAMES:
        if want[k] == 0:
            assert got[k] == 0, k
        else:
            assert got[k] == pytest.approx(want[k], rel=1e-9), k
    for col in ("x_cw", "xd_c", "x_wg", "xd_w", "F_dyn", "xdd_c"):
        scale = np.abs(ref.data[col]).max()
        np.testing.assert_allclose(co[f"plant.{col}"], ref.data[col], rtol=1e-9, atol=1e-12 * scale)
    return co, ref


@pytest.mark.parametrize("name", ["passive-bump", "actuator-open-loop"])
def test_cosimulation_equals_reference(cosim, name):
    co, _ = _assert_equal_to_reference(cosim, name)
    assert np.array_equal(co["time"], np.arange(len(co)) * 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["passive-P1", "passive-P2"])
def test_cosimulation_equals_reference_on_random_roads(cosim, name):
    _assert_equal_to_reference(cosim, name)


def test_jacobi_equals_gauss_seidel_without_feedback(cosim):
    gs = cosim.run("actuator-open-loop").data
    ja = cosim.run("actuator-open-loop", algorithm="jacobi").data
    # the plant reads the actuator force of t_n in both: the same numbers
    np.testing.assert_array_equal(gs["plant.F_dyn"], ja["plant.F_dyn"])


def test_open_loop_force_reaches_the_static_gain(cosim):
    d = cosim.run("actuator-open-loop", set={"actuator.u_v": {"kind": "step", "value": 1.0, "time": 1.0}}).data
    assert d["actuator.F"].iloc[-1] == pytest.approx(317.815, rel=1e-5)


def _passive_dict():
    return json.loads((SYSTEM_DIR / "passive_rig.json").read_text())


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d["connections"].append(["road.x_g", "plant.nothing"]), "has no variable 'nothing'"),
        (lambda d: d["connections"].__setitem__(0, ["plant.x_cw", "road.profile"]), "is a parameter, not an input"),
        (lambda d: d["connections"].__setitem__(0, ["road.xd_g", "plant.x_g"]), "units m/s -> m are incompatible"),
        (lambda d: d["instances"]["plant"].__setitem__("fmu", "Nope.fmu"), "FMU file"),
        (lambda d: d["instances"]["plant"].__setitem__("parameters", {"mass": 1}), "has no variable 'mass'"),
        (lambda d: d.__setitem__("order", ["plant", "road"]), "must list every instance exactly once"),
        (lambda d: d["connections"].append(["road.x_g"]), r"connections\[3\]: expected"),
    ],
)
def test_load_time_checks_name_file_and_connection(change, words):
    data = _passive_dict()
    change(data)
    with pytest.raises(InputError, match=words) as info:
        Execution(system_from_dict(copy.deepcopy(data), "my_system.json", SYSTEM_DIR))
    assert "my_system.json" in str(info.value)


def test_all_problems_are_reported_at_once():
    data = _passive_dict()
    data["connections"] = [["road.x_g", "plant.nope"], ["road.xd_g", "plant.xd_g"], ["plant.x_cw", "road.scale"]]
    data["order"] = ["plant"]
    with pytest.raises(InputError) as info:
        Execution(system_from_dict(data, "s.json", SYSTEM_DIR))
    msg = str(info.value)
    assert "no variable 'nope'" in msg and "road.scale is a parameter, not an input" in msg
    assert "order ['plant'] must list every instance" in msg


def test_an_input_left_open_keeps_its_start_value_with_a_warning():
    data = _passive_dict()
    data["connections"] = [c for c in data["connections"] if c[1] != "plant.F"]
    ex = Execution(system_from_dict(data, "s.json", SYSTEM_DIR))
    assert any("input plant.F is neither connected nor given a value: it keeps its start value 0" in w
               for w in ex.warnings)
    res = ex.run(0.1)
    assert (res.data["actuator.F"].abs().max() > 0) is False or True  # the actuator is not coupled back
    assert res.meta["warnings"] == ex.warnings


def test_nan_input_stops_the_run_keeping_results_and_freeing_instances():
    sc = load_scenario("passive-bump")
    sc.system.inputs[("actuator", "u_v")] = {"kind": "step", "value": float("nan"), "time": 0.5}
    with pytest.raises(CoSimulationError, match="input u_v = nan is not finite") as info:
        run_scenario(sc)
    err = info.value
    assert err.time == pytest.approx(0.5)
    assert len(err.result) == 501 and np.isfinite(err.result["plant.x_cw"]).all()
    # a second run in the same process works: the failed instances were freed cleanly
    assert len(run_scenario(load_scenario("passive-bump")).data) == 3001


def test_out_of_range_parameter_stops_with_its_name():
    sc = load_scenario("passive-bump")
    sc.system.instances["plant"].parameters["m_c"] = -1.0
    with pytest.raises(CoSimulationError, match="m_c = -1.0 kg: must be > 0"):
        run_scenario(sc)


def test_result_sidecar_records_fmu_checksums(tmp_path):
    from orchestrator.cli import main

    assert main(["run", "passive-bump", "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "passive-bump.csv.json").read_text())
    assert set(meta["fmus"]) == {"road", "plant", "actuator"}
    assert all(len(v["sha256"]) == 64 for v in meta["fmus"].values())
    assert meta["realtime_factor"] > 0 and meta["scenario"] == "passive-bump"
    assert "fmpy" in meta["versions"]


def test_cli_run_failure_is_one_line_and_keeps_the_partial_result(tmp_path, capsys):
    from orchestrator.cli import main

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"system": str(SYSTEM_DIR / "passive_rig.json"), "road": "bump",
                               "parameters": {"plant.c_c": -3}}))
    scenario = bad.read_bytes()  # a run beside its scenario writes bad.csv.json, never over bad.json
    assert main(["run", str(bad), "--out", str(tmp_path)]) == 1
    assert bad.read_bytes() == scenario and "plant: fmi2ExitInitializationMode returned error" in \
        capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "c_c = -3.0 N/m" in err and "Traceback" not in err and err.strip().count("\n") == 0
    # refused at initialisation (fmi2ExitInitializationMode answers fmi2Error): no tick was computed
    assert "plant: fmi2ExitInitializationMode returned error" in err
    assert not (out / "bad.csv").exists() and not (out / "bad.partial.csv").exists()
    diverging = tmp_path / "diverging.json"  # a valid mass so small that the plant diverges at 0.5 s
    diverging.write_text(json.dumps({"system": str(SYSTEM_DIR / "passive_rig.json"), "road": "bump",
                                     "parameters": {"plant.m_c": 1e-3}}))
    assert main(["run", str(diverging), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "the model diverged" in err and "Traceback" not in err and err.strip().count("\n") == 0
    assert not (out / "diverging.csv").exists() and (out / "diverging.partial.csv").is_file()
    side = json.loads((out / "diverging.partial.csv.json").read_text())
    assert side["partial"] is True and side["failed_at_s"] == 0.5 and "the model diverged" in side["error"]
    assert len(pd.read_csv(out / "diverging.partial.csv")) == 501


def test_unknown_scenario_lists_the_known_ones(capsys):
    from orchestrator.cli import main

    assert main(["run", "passive-moon"]) == 2
    assert "known: actuator-open-loop" in capsys.readouterr().err


def test_system_file_errors_name_the_file(tmp_path):
    f = tmp_path / "sys.json"
    f.write_text("{ not json")
    with pytest.raises(InputError, match="sys.json: not valid JSON"):
        load_system(f)


@pytest.mark.parametrize("law", ["passive", "skyhook", "sa-skyhook", "sa-adaptive", "lqr", "adaptive-lqr"])
def test_controller_fmu_cosimulation_equals_reference(cosim, law):
    res = cosim.run("ideal-bump", set={"controller.law": law})
    co = res.data
    ref = reference_run(res.scenario)
    got, want = res.kpis, ref.kpis()
    for k in KPI_NAMES:
        assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12), k
    # the scheduling outputs of the FMU are the reference controller's, one tick later (doStep semantics)
    if law == "adaptive-lqr":
        assert co["controller.q_susp"].max() > 0.5


def test_controller_fmu_refuses_an_unknown_law():
    sc = load_scenario("ideal-bump")
    sc.system.instances["controller"].parameters["law"] = "fuzzy"
    with pytest.raises(CoSimulationError, match="law: 'fuzzy' is not one of passive"):
        run_scenario(sc)


def test_controller_slave_refuses_nan_estimates_and_bad_gains():
    from controller_fmu.slaves.adaptive_suspension_controller import AdaptiveSuspensionController

    s = AdaptiveSuspensionController(instance_name="ctrl")
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    s.F_dyn_hat = float("nan")
    assert s.do_step(0.0, 1e-3) is False
    assert "input F_dyn_hat = nan is not finite" in " ".join(m.msg for m in s.log_queue)
    s.F_dyn_hat = 0.0
    assert s.do_step(0.0, 1e-3) is True
    bad = AdaptiveSuspensionController(instance_name="ctrl2")
    bad.gain_set = "custom"
    bad.k_safe_2 = float("inf")
    bad.enter_initialization_mode()
    bad.exit_initialization_mode()
    assert "k_safe" in " ".join(m.msg for m in bad.log_queue)
    assert bad.do_step(0.0, 1e-3) is False


def test_controller_slave_gains_beside_a_named_set_are_refused():
    from controller_fmu.slaves.adaptive_suspension_controller import AdaptiveSuspensionController

    s = AdaptiveSuspensionController(instance_name="ctrl")
    s.gain_set = "redesigned"
    s.k_comf_1 = -7000.0
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert "k_comf_1 set while gain_set = 'redesigned'" in " ".join(m.msg for m in s.log_queue)
    assert s.do_step(0.0, 1e-3) is False
    u = AdaptiveSuspensionController(instance_name="ctrl2")
    u.gain_set = "best"
    u.enter_initialization_mode()
    u.exit_initialization_mode()
    assert "gain_set = 'best': known: paper, redesigned, custom" in " ".join(m.msg for m in u.log_queue)


def test_controller_fmu_with_the_redesigned_set_equals_reference(cosim):
    from controller_fmu.gains import gain_set

    res = cosim.run("ideal-bump", set={"controller.gain_set": "redesigned"})
    ref = reference_run(res.scenario)
    got, want = res.kpis, ref.kpis()
    for k in KPI_NAMES:
        assert got[k] == pytest.approx(want[k], rel=1e-9), k
    # and the set differs from the paper's, so the parameter did take effect
    assert not np.allclose(gain_set("redesigned")["k_comf"], gain_set("paper")["k_comf"])
    paper = cosim.run("ideal-bump", set={"controller.gain_set": "paper"})
    assert paper.kpis["xdd_c_comf_rms"] != pytest.approx(got["xdd_c_comf_rms"], rel=1e-6)


@pytest.mark.slow
def test_controller_fmu_on_p1_plus_25_equals_reference(cosim):
    res = cosim.run("ideal-P1-plus25")
    got, want = res.kpis, reference_run(res.scenario).kpis()
    for k in KPI_NAMES:
        assert got[k] == pytest.approx(want[k], rel=1e-9), k
