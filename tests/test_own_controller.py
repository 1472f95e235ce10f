"""A controller FMU of your own in the controller's place: the map, the report, run, sweep, plugin, exports.

The C FMU is the worked example's ``CSkyhook.fmu`` (examples/own-controller/skyhook.c), compiled
here; our own controller FMU passed back in as a "user" FMU is the reference that must change
nothing. Runs are on the bump (3 s) or shorter.
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pandas as pd
import pytest

from orchestrator.cli import main
from orchestrator.cosim.controller_map import OwnController, own_controller, place_controller
from orchestrator.cosim.master import Execution, system_from_dict
from orchestrator.cosim.scenarios import load_scenario, replace_controller, run_scenario
from plant_fmu.errors import InputError
from plant_fmu.parameters import ActuatorParameters

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own-controller"
OURS = ROOT / "fmus" / "AdaptiveSuspensionController.fmu"
#: The example's map of its C skyhook (the estimated chassis velocity in, a force in N out).
SKYHOOK_MAP = json.loads((EXAMPLE / "c_skyhook.map.json").read_text(encoding="utf-8"))


def _example_build():
    spec = importlib.util.spec_from_file_location("own_controller_example_build", EXAMPLE / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def skyhook(tmp_path_factory) -> Path:
    """The example's C skyhook, compiled (and valid by fmpy's checks)."""
    from fmpy.validation import validate_fmu

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    fmu = _example_build().compile_c_skyhook(tmp_path_factory.mktemp("cskyhook"))
    assert validate_fmu(str(fmu)) == []
    return fmu


def _write(path: Path, data) -> Path:
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def _with_unit(src: Path, dest: Path, variable: str, unit: str, base: dict) -> Path:
    """A copy of the C FMU whose ``variable`` is declared in ``unit`` (with its definition)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                root = ElementTree.fromstring(data)
                u = ElementTree.SubElement(root.find("UnitDefinitions"), "Unit", {"name": unit})
                ElementTree.SubElement(u, "BaseUnit", {k: str(v) for k, v in base.items()})
                next(v for v in root.iter("ScalarVariable") if v.get("name") == variable).find("Real").set("unit", unit)
                data = ElementTree.tostring(root, encoding="utf-8", xml_declaration=True)
            zout.writestr(item, data)
    return dest


# --- the report: the acceptance case -------------------------------------------------------------

@pytest.fixture(scope="module")
def report(skyhook, tmp_path_factory):
    """One bump report with the C skyhook and our own controller FMU passed in as a user's, figures watched."""
    import orchestrator.report.paper_figures as pf

    tmp = tmp_path_factory.mktemp("report")
    sky_map = _write(tmp / "sky.map.json", SKYHOOK_MAP)
    mine = tmp / "Mine.fmu"
    shutil.copy2(OURS, mine)
    mine_map = _write(tmp / "mine.map.json", {"parameters": {"law": "adaptive-lqr"}})  # mapped by name
    labels: dict[str, set[str]] = {}
    save = pf.save_figure

    def watching(fig, path):
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
        # a legend entry is the run's name, followed by " ✗ <bounds>" where it breaks one
        texts = {t.get_text().split(" ✗ ")[0] for lg in legends for t in lg.get_texts()}
        labels[Path(path).name] = texts | {ln.get_label() for ax in fig.axes for ln in ax.get_lines()}
        return save(fig, path)

    mp = pytest.MonkeyPatch()
    mp.setattr(pf, "save_figure", watching)
    try:
        code = main(["report", "--roads", "bump", "--controllers", "passive,adaptive/paper", "--jobs", "1",
                     "--controller", str(skyhook), "--map", str(sky_map),
                     "--controller", f"{mine}=ours-again", "--map", str(mine_map), "--out", str(tmp / "out")])
    finally:
        mp.undo()
    assert code == 0
    return {"dir": tmp / "out", "labels": labels, "skyhook": skyhook, "map": sky_map, "tmp": tmp}


def test_the_report_kpis_of_a_c_fmu_equal_its_direct_run_to_the_last_digit(report, capsys):
    out = report["tmp"] / "run"
    assert main(["run", "est-bump", "--controller", str(report["skyhook"]), "--map", str(report["map"]),
                 "--out", str(out)]) == 0
    capsys.readouterr()
    side = json.loads((out / "est-bump+CSkyhook.csv.json").read_text(encoding="utf-8"))
    table = pd.read_csv(report["dir"] / "kpis.csv", dtype=str)
    row = table[(table["road"] == "bump") & (table["run"] == "CSkyhook")].set_index("kpi")["value"]
    assert set(row.index) - {"lift_off_share"} == set(side["kpis"])  # the report adds the lift-off share
    for kpi, value in side["kpis"].items():
        assert row[kpi] == f"{value:.10g}", kpi  # kpis.csv writes %.10g
    assert side["controller"]["output_as"] == "force"
    assert side["controller"]["dc_gain_N_per_V"] == pytest.approx(ActuatorParameters().dc_gain, rel=1e-15)
    # the skyhook acts: more comfort than passive on the bump
    gains = pd.read_csv(report["dir"] / "kpis.csv").query("run == 'CSkyhook' and kpi == 'xdd_c_comf_rms'")
    assert gains["gain"].iloc[0] > 0.15


def test_every_controller_figure_and_table_of_the_report_shows_it(report):
    labels = report["labels"]
    for figure in ("bump_signals.png", "spider_bump.png"):
        assert {"CSkyhook", "ours-again", "adaptive/paper"} <= labels[figure], figure
    text = (report["dir"] / "report.md").read_text(encoding="utf-8")
    header = next(line for line in text.splitlines() if line.startswith("| KPI |"))
    assert "| CSkyhook |" in header and "| ours-again |" in header
    # a finding line per controller of your own, against the paper's adaptive controller
    lines = [line for line in text.splitlines() if line.startswith("| bump |") and "the paper's controller to beat"
             in line]
    assert len(lines) == 2 and any("CSkyhook:" in x and "does not beat it" in x for x in lines)
    assert "`estimator.xd_c_hat`" in text and "DC gain 317.815 N/V" in text
    signals = pd.read_csv(report["dir"] / "bump_signals.csv")
    assert {"CSkyhook", "ours-again"} <= set(signals["run"])


def test_the_report_names_a_users_files_by_name_and_checksum_not_by_their_paths(report):
    from orchestrator.cosim.fmu_lookup import file_sha256

    text = (report["dir"] / "report.md").read_text(encoding="utf-8")
    assert str(report["tmp"]) not in text and str(report["skyhook"].parent) not in text
    line = next(x for x in text.splitlines() if x.startswith("- `CSkyhook`:"))
    assert line.startswith(f"- `CSkyhook`: `CSkyhook.fmu` (SHA-256 `{file_sha256(report['skyhook'])[:16]}…`), map "
                           f"`sky.map.json` (SHA-256 `{file_sha256(report['map'])[:16]}…`)")


def test_our_controller_passed_in_as_a_user_fmu_reproduces_the_paper_row_exactly(report):
    table = pd.read_csv(report["dir"] / "kpis.csv", dtype=str)
    ours = table[table["run"] == "adaptive/paper"].set_index("kpi")[["value", "gain", "within"]]
    again = table[table["run"] == "ours-again"].set_index("kpi")[["value", "gain", "within"]]
    pd.testing.assert_frame_equal(ours, again)
    signals = pd.read_csv(report["dir"] / "bump_signals.csv")
    a = signals[signals["run"] == "adaptive/paper"].drop(columns="run").reset_index(drop=True)
    b = signals[signals["run"] == "ours-again"].drop(columns="run").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b, check_exact=True)


# --- a bad map: one line naming the entry, exit 2, nothing run -------------------------------------

@pytest.mark.parametrize("bad, entry", [
    ({"inputs": {"xd_c": "estimator.xd_c_hatt"}, "output": "F_cmd"},
     r"inputs\.xd_c: unknown signal 'estimator\.xd_c_hatt': estimator has no output 'xd_c_hatt'; did you mean xd_c"),
    ({"inputs": {"xd_c": "chassis.xd_c"}, "output": "F_cmd"},
     r"inputs\.xd_c: unknown signal 'chassis\.xd_c': the rig has no instance 'chassis'"),
    ({"inputs": {"xd_c": "estimator.x_cw_hat"}, "output": "F_cmd"},
     r"inputs\.xd_c: estimator\.x_cw_hat \[m\] cannot feed xd_c \[m/s\]: units m -> m/s are incompatible"),
    ({"inputs": {"xd_c": "estimator.xd_c_hat"}}, r"output: CSkyhook\.fmu has no output 'u_v'"),
    ({"inputs": {"xd_c": "estimator.xd_c_hat"}, "output": "F_cmdd"}, r"output: CSkyhook\.fmu has no variable "
                                                                     r"'F_cmdd'; did you mean F_cmd"),
    ({"inputs": {"xd_c": "estimator.xd_c_hat"}, "output": {"variable": "F_cmd", "as": "voltage"}},
     r"output: F_cmd is in N, which does not convert to the actuator's voltage \[V\]"),
    ({"inputs": {"v": "estimator.xd_c_hat"}, "output": "F_cmd"}, r"inputs\.v: CSkyhook\.fmu has no variable 'v'"),
    ({**SKYHOOK_MAP, "parameters": {"d_skyy": 1.0}}, r"parameters\.d_skyy: CSkyhook\.fmu has no parameter 'd_skyy'; "
                                                     r"did you mean d_sky"),
    ({**SKYHOOK_MAP, "inputz": {}}, r"unknown entry 'inputz'; did you mean inputs"),
])
def test_a_bad_map_is_one_line_naming_the_entry_exit_2_before_any_run(skyhook, tmp_path, capsys, bad, entry):
    path = _write(tmp_path / "bad.map.json", bad)
    for command in (["report", "--roads", "bump", "--out", str(tmp_path / "out")], ["run", "est-bump", "--out",
                                                                                    str(tmp_path / "out")]):
        assert main([*command, "--controller", str(skyhook), "--map", str(path)]) == 2
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and re.search(rf"^suspension: error: {re.escape(str(path))}: {entry}", lines[0]), \
            captured.err
        assert "co-simulations" not in captured.out and not (tmp_path / "out").exists()


def test_command_line_mistakes_are_named(skyhook, tmp_path, capsys):
    m = _write(tmp_path / "m.json", SKYHOOK_MAP)
    cases = [
        (["report", "--map", str(m)], "--map " + str(m) + ": give it after the --controller FILE.fmu it maps"),
        (["report", "--controller", str(skyhook), "--map", str(m), "--map", str(m)], "has a map already"),
        (["report", "--controller", f"{skyhook}=passive", "--map", str(m)], "'passive' is the name of one of ours"),
        (["report", "--controller", f"{skyhook}=a", "--controller", f"{skyhook}=a"], "the name 'a' is given twice"),
        (["report", "--controller", f"{skyhook}=a b"], "name 'a b' may hold letters, digits"),
        (["report", "--controller", str(tmp_path / "none.fmu")], "none.fmu not found"),
        (["run", "est-bump", "--controller", str(skyhook), "--controller", str(skyhook)], "runs one controller"),
        (["run", "passive-bump", "--controller", str(skyhook), "--map", str(m)], "has no instance 'controller'"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, (argv, err)


# --- the map's semantics ----------------------------------------------------------------------------

def test_a_force_in_kilonewtons_drives_the_actuator_as_the_same_force_in_newtons(skyhook, tmp_path):
    kn = _with_unit(skyhook, tmp_path / "CSkyhookKN.fmu", "F_cmd", "kN", {"kg": 1, "m": 1, "s": -2, "factor": 1000})
    sc = load_scenario("est-bump")
    newton = place_controller(sc.system, OwnController("n", skyhook, None, SKYHOOK_MAP))
    # the same law in kN: the demand is a thousandth, the connection multiplies by 1000 / dc_gain
    kilo = place_controller(sc.system, OwnController("kn", kn, None, {**SKYHOOK_MAP, "parameters": {
        "d_sky": 2.0, "F_max": 4.0}}))
    dc = ActuatorParameters().dc_gain
    assert newton.system.connections[-1].transform == pytest.approx((1 / dc, 0.0), rel=1e-15)
    assert kilo.system.connections[-1].transform == pytest.approx((1000 / dc, 0.0), rel=1e-15)
    a, b = Execution(newton.system).run(1.0).data, Execution(kilo.system).run(1.0).data
    assert np.abs(a["controller.F_cmd"]).max() > 50.0
    np.testing.assert_allclose(b["controller.F_cmd"] * 1000.0, a["controller.F_cmd"], rtol=1e-12, atol=1e-12)
    for col in ("actuator.F", "plant.x_cw"):
        np.testing.assert_allclose(b[col], a[col], rtol=1e-9, atol=1e-12 * np.abs(a[col]).max())


def test_a_force_output_through_the_dc_gain_equals_the_controllers_own_voltage():
    """Our controller computes u_v = F_des / 317.815 itself: mapping its F_des as a force gives the same loop."""
    sc = load_scenario("est-bump")
    force = place_controller(sc.system, OwnController("f", OURS, None, {"output": "F_des"}))
    assert (force.kind, force.output) == ("force", "F_des")
    a, b = Execution(sc.system).run(3.0).data, Execution(force.system).run(3.0).data
    for col in ("plant.x_cw", "plant.F_dyn", "actuator.F"):
        scale = np.abs(a[col]).max()
        assert scale > 0 and np.abs(b[col] - a[col]).max() <= 1e-12 * scale, col


def test_a_force_output_follows_the_actuator_gain_set_after_placement(skyhook, tmp_path):
    """An actuator setting made after the controller is placed (``--set``, a sweep axis) changes the
    DC gain: the force link follows it, so the actuator still delivers the commanded force (its
    static force per volt times the voltage the link gives). Stale, the force would double."""
    from orchestrator.cli import main
    from orchestrator.cosim.system_check import check_system
    from orchestrator.cosim.values import coupling

    dc0, dc = ActuatorParameters().dc_gain, ActuatorParameters(force_per_current=200.0).dc_gain
    assert dc == pytest.approx(2 * dc0, rel=1e-12)
    sc = replace_controller(load_scenario("est-bump"), OwnController("sky", skyhook, None, SKYHOOK_MAP))
    sc.system.instances["actuator"].parameters["force_per_current"] = 200.0
    link = sc.system.connections[-1]  # the factor that runs: the one every run and export takes
    assert coupling(sc.system, check_system(sc.system)[1])[2][link] == pytest.approx((1 / dc, 0.0), rel=1e-15)
    map_file = _write(tmp_path / "sky.map.json", SKYHOOK_MAP)
    ratio = {}
    for name, extra in (("default", []), ("doubled", ["--set", "actuator.force_per_current=200"])):
        out = tmp_path / name
        assert main(["run", "est-bump", "--stop-time", "3", "--controller", str(skyhook), "--map", str(map_file),
                     *extra, "--out", str(out)]) == 0
        side = json.loads(next(out.glob("*.json")).read_text())
        assert side["controller"]["dc_gain_N_per_V"] == pytest.approx(dc if extra else dc0, rel=1e-12)
        data = pd.read_csv(next(out.glob("*.csv")))
        cmd, force = data["controller.F_cmd"].to_numpy(), data["actuator.F"].to_numpy()
        ratio[name] = float(np.dot(force, cmd) / np.dot(cmd, cmd))  # the actuator's force per commanded newton
    assert 0.8 < ratio["default"] < 1.2 and ratio["doubled"] == pytest.approx(ratio["default"], rel=0.05)
    # a sweep's actuator axis: the point runs what the command line ran
    from orchestrator.cli.sweep import spec_with_controller
    from orchestrator.sweep.point import run_point

    spec_file = _write(tmp_path / "sweep.json", {"scenario": "est-bump", "stop_time": 3.0,
                                                 "grid": {"actuator.force_per_current": [200.0]}})
    spec = spec_with_controller(spec_file, OwnController("sky", skyhook, None, SKYHOOK_MAP), tmp_path / "sweep")
    p = spec.points()[0]
    row = run_point({"engine": "cosim", "scenario": spec.scenario, "stop_time": 3.0, "settings": p.settings,
                     "coords": p.coords, "point_id": p.point_id, "index": p.index})
    side = json.loads(next((tmp_path / "doubled").glob("*.json")).read_text())
    assert row["error"] is None and row["F_rms"] == side["kpis"]["F_rms"]


def test_with_true_states_the_estimator_signals_come_from_the_plant(tmp_path):
    sc = load_scenario("ideal-bump")
    feeds = {"x_cw_hat": "estimator.x_cw_hat", "xd_c_hat": "estimator.xd_c_hat", "x_wg_hat": "estimator.x_wg_hat",
             "xd_w_hat": "estimator.xd_w_hat", "F_dyn_hat": "estimator.F_dyn_hat", "v_d_hat": "estimator.v_d_hat",
             "x_cw_meas": "plant.x_cw_meas"}
    placed = place_controller(sc.system, OwnController("mine", OURS, None, {"inputs": feeds}))
    assert placed.inputs["F_dyn_hat"] == "plant.F_dyn" and placed.inputs["x_cw_hat"] == "plant.x_cw"
    assert any("reads plant.xd_c in place of estimator.xd_c_hat" in n for n in placed.notes)
    pd.testing.assert_frame_equal(Execution(placed.system).run(3.0).data, Execution(sc.system).run(3.0).data,
                                  check_exact=True)
    with pytest.raises(InputError, match=r"inputs\.x_cw_hat: unknown signal 'estimator\.innov_x_cw': the rig has no "
                                         r"instance 'estimator'"):
        place_controller(sc.system, OwnController("mine", OURS, Path("m.json"),
                                                  {"inputs": {"x_cw_hat": "estimator.innov_x_cw"}}))


def test_a_true_state_read_in_the_estimated_rig_is_noted(skyhook):
    placed = place_controller(load_scenario("est-bump").system,
                              OwnController("s", skyhook, None, {**SKYHOOK_MAP, "inputs": {"xd_c": "plant.xd_c"}}))
    assert placed.notes == ["xd_c reads plant.xd_c, a true state that the rig does not measure"]


def test_own_controller_names_and_files():
    assert own_controller(str(OURS)).name == "AdaptiveSuspensionController"
    assert own_controller(f"{OURS}=mine").name == "mine"
    with pytest.raises(InputError, match="expected FILE.fmu or FILE.fmu=NAME"):
        own_controller("mine.json")
    with pytest.raises(InputError, match="the name after '=' is empty"):
        own_controller(f"{OURS}=")


# --- a connection's own transformation, in system files and exports --------------------------------

def _gain_rig() -> dict:
    system = json.loads((ROOT / "orchestrator/data/systems/controlled_rig_ideal.json").read_text(encoding="utf-8"))
    system["connections"] = [c for c in system["connections"] if c[1] != "actuator.u_v"]
    system["connections"].append(["controller.F_des", "actuator.u_v", {"factor": 1 / 317.815019}])
    return system


def test_a_system_file_states_a_transformation_and_bad_ones_are_named():
    base = ROOT / "orchestrator" / "data" / "systems"
    system = system_from_dict(_gain_rig(), "rig.json", base)
    assert system.connections[-1].transform == (1 / 317.815019, 0.0)
    ex = Execution(system)
    assert any("controller.F_des -> actuator.u_v: transformed x 0.003146" in w for w in ex.warnings)
    for third, message in [({"offset": 1.0}, "needs a 'factor'"), ({"factor": "x"}, "factor 'x' is not a finite"),
                           ({"factor": 1, "gain": 2}, r"unknown key\(s\) \['gain'\]")]:
        data = _gain_rig()
        data["connections"][-1] = ["controller.F_des", "actuator.u_v", third]
        with pytest.raises(InputError, match=r"rig.json: connections\[\d+\]: .*" + message):
            system_from_dict(data, "rig.json", base)


def test_a_placed_controller_travels_through_ssp_and_osp(skyhook, tmp_path):
    """The force-to-voltage connection is an ssc:LinearTransformation in the .ssp (read back the same) and an OSP
    LinearTransformation function; libcosim runs both as our master does in Jacobi mode."""
    from orchestrator.cosim.exchange.osp import write_osp_structure
    from orchestrator.cosim.exchange.ssp import load_ssp, write_ssp

    sc = replace_controller(load_scenario("est-bump"), OwnController("s", skyhook, None, SKYHOOK_MAP))
    sc.system.algorithm = "jacobi"
    path = write_ssp(sc.system, tmp_path / "ssp", name="sky", stop_time=1.0)
    loaded = load_ssp(path)
    assert loaded.connections == sc.system.connections
    ours = Execution(sc.system).run(1.0).data
    pd.testing.assert_frame_equal(Execution(loaded).run(1.0).data[ours.columns], ours, check_exact=True)
    libcosim = pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    osp = write_osp_structure(sc.system, tmp_path / "osp")
    for ex in (libcosim.CosimExecution.from_ssp_file(str(path), step_size=1_000_000),
               libcosim.CosimExecution.from_osp_config_file(str(osp.parent))):
        obs = CosimObserver.create_time_series()
        ex.add_observer(obs)
        act = ex.slave_index_from_instance_name("actuator")
        vr = {v.name.decode(): v.reference for v in ex.slave_variables(act)}["F"]
        obs.start_time_series(act, vr, CosimVariableType.REAL)
        assert ex.simulate_until(int(1e9))
        _, steps, values = obs.time_series_real_samples(act, vr, 1, 999)
        ref = ours["actuator.F"].to_numpy()[steps]
        assert np.abs(ref).max() > 10.0
        np.testing.assert_allclose(values, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())


# --- sweep and plugin --------------------------------------------------------------------------------

def test_a_sweep_runs_the_spec_with_its_controller_replaced(skyhook, tmp_path):
    from orchestrator.cli.sweep import spec_with_controller
    from orchestrator.sweep.point import run_point
    from orchestrator.sweep.spec import load_spec
    from orchestrator.sweep.upload import upload_payload

    spec_file = _write(tmp_path / "sweep.json", {"scenario": "est-bump", "stop_time": 1.0,
                                                 "grid": {"controller.F_max": [100.0, 3000.0]}})
    with pytest.raises(InputError, match="AdaptiveSuspensionController.fmu has no variable 'F_max'"):
        load_spec(spec_file)  # our controller has no d_sky: the spec is checked against the replaced one
    own = OwnController("sky", skyhook, None, SKYHOOK_MAP)
    spec = spec_with_controller(spec_file, own, tmp_path / "out")
    assert Path(spec.scenario).parent == tmp_path / "out" and own.digest() in Path(spec.scenario).name
    p = spec.points()[1]
    row = run_point({"engine": "cosim", "scenario": spec.scenario, "stop_time": 1.0, "settings": p.settings,
                     "coords": p.coords, "point_id": p.point_id, "index": p.index})
    assert row["error"] is None and np.isnan(row["q_fdyn_mean"])
    sc = replace_controller(load_scenario("est-bump", stop_time=1.0), own)
    sc.stop_time = 1.0
    sc.system.instances["controller"].parameters["F_max"] = 3000.0
    direct = run_scenario(sc)
    from orchestrator.analysis.kpis import result_kpis

    assert row["xdd_c_comf_rms"] == result_kpis(direct.data, 1e-3)["xdd_c_comf_rms"]
    # an upload carries the FMU and the map inline; the worker's copy places it the same way
    files = upload_payload(spec.scenario)
    assert files["CSkyhook.fmu"] == skyhook.read_bytes()
    assert json.loads(files["scenario.json"])["controller"] == {"fmu": "CSkyhook.fmu", "name": "sky",
                                                                "map": SKYHOOK_MAP}


def test_the_plugin_checks_a_controller_of_your_own_against_the_papers(skyhook, tmp_path):
    """F_dyn_rms holds against est-bump (the paper's adaptive controller), comfort does not: one pass, one
    failure naming est-bump's value; the pythonfmu controller is built from the file's build script."""
    import subprocess
    import sys

    shutil.copy2(skyhook, tmp_path / "CSkyhook.fmu")
    shutil.copy2(EXAMPLE / "guarded_skyhook_slave.py", tmp_path / "guarded_skyhook_slave.py")
    shutil.copy2(EXAMPLE / "guarded_skyhook.map.json", tmp_path / "guarded.map.json")
    _write(tmp_path / "sky.map.json", SKYHOOK_MAP)
    rig = {"system": "controlled_rig_estimated.json", "road": "bump"}
    _write(tmp_path / "sky.scenario.json", {**rig, "controller": {"fmu": "CSkyhook.fmu", "map": "sky.map.json"},
                                            "expect": {"F_dyn_rms": {"better_than": "est-bump"},
                                                       "xdd_c_comf_rms": {"better_than": "est-bump"}}})
    _write(tmp_path / "guarded.scenario.json", {**rig, "build": ["guarded_skyhook_slave.py"],
                                                "controller": {"fmu": "GuardedSkyhook.fmu", "map": "guarded.map.json"},
                                                "expect": {"F_dyn_min": {"better_than": "est-bump"}}})
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    out = proc.stdout
    assert proc.returncode == 1 and "1 failed, 2 passed" in out, out + proc.stderr
    assert re.search(r"sky: xdd_c_comf_rms = 0\.751\d* m/s2 is not better than est-bump's 0\.6158\d* m/s2", out), out


def test_a_controller_that_refuses_to_run_stops_the_report_naming_the_run(skyhook, tmp_path, capsys):
    import pickle

    from orchestrator.cosim.master import CoSimulationError

    bad = _write(tmp_path / "bad.map.json", {**SKYHOOK_MAP, "parameters": {"F_max": -1.0}})  # refused by the FMU
    assert main(["report", "--jobs", "1", "--controllers", "passive", "--controller", f"{skyhook}=sky", "--map",
                 str(bad), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("suspension: error: bump, sky: co-simulation stopped at t = 0 s") and \
        "F_max must be a finite number > 0 N" in err, err
    # from a worker process the error arrives whole (a custom exception must pickle with its arguments)
    exc = pickle.loads(pickle.dumps(CoSimulationError("bump, sky: stopped", 0.25, pd.DataFrame({"time": [0.0]}))))
    assert (type(exc), str(exc), exc.time, exc.result) == (CoSimulationError, "bump, sky: stopped", 0.25, None)


def test_the_c_skyhook_on_true_states_agrees_with_the_reference_simulator(skyhook):
    """The same law as a reference-simulator callback (F_des = -d_sky xd_c, turned into volts by the simulator's
    actuator model): the C FMU, its force through the connection's DC gain and the master agree with it."""
    from orchestrator.analysis.kpis import compute_kpis, result_kpis
    from orchestrator.reference.simulator import simulate
    from plant_fmu.roads import load_road

    sc = replace_controller(load_scenario("ideal-bump"), OwnController("sky", skyhook, None, SKYHOOK_MAP))
    ours = result_kpis(run_scenario(sc).data, 1e-3)
    ref = simulate(load_road("bump"), lambda t, s: -2000.0 * s["xd_c"], coupling="held").data
    want = compute_kpis({k: ref[k].to_numpy() for k in ("xdd_c", "F_dyn", "x_cw", "F", "v_act")}, 1e-3)
    passive = simulate(load_road("bump"), lambda t, s: 0.0, coupling="held").data
    assert ours["xdd_c_comf_rms"] < 0.8 * compute_kpis({k: passive[k].to_numpy() for k in (
        "xdd_c", "F_dyn", "x_cw", "F", "v_act")}, 1e-3)["xdd_c_comf_rms"]  # the skyhook acts: over 20 % better
    for k, v in want.items():
        assert ours[k] == pytest.approx(float(v), rel=1e-9, abs=1e-12), k
