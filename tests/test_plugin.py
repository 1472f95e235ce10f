"""The pytest plugin of the bundle (orchestrator/checks): cosim fixture, scenario files as tests.

Each test writes a user's folder with pytest's ``pytester`` (a temporary folder without a
``conftest.py``) and runs pytest in it: in this process (fast), or in a fresh one where it
matters that installing the project is what registers the plugin.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

# Modules the inline pytest runs use are imported here first: pytester restores sys.modules after
# each inline run, and numpy, pandas or matplotlib must not be imported a second time in one process.
import fmpy  # noqa: F401
import numpy as np
import pandas as pd
import pytest

import orchestrator.checks.golden  # noqa: F401
import orchestrator.checks.runner  # noqa: F401
from orchestrator.checks.spec import Bound
from orchestrator.checks.workspace import Workspace, worker_id
from orchestrator.report.figures import pyplot

pyplot()

pytest_plugins = ["pytester"]
pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
PASSIVE = {"system": "passive_rig.json", "road": "bump"}
ADAPTIVE = {"system": "controlled_rig_ideal.json", "road": "bump"}
DEFAULT_DAMPER = "-720 -450 -225 -90 -45 0 40 75 160 300 547.5"
SOFTER_DAMPER = "-648 -405 -202.5 -81 -40.5 0 36 67.5 144 270 492.75"  # 10 % softer


def _scenario(pytester: pytest.Pytester, name: str, data: dict) -> Path:
    path = pytester.path / f"{name}.scenario.json"
    path.write_text(json.dumps(data, indent=1), encoding="utf-8")
    return path


def _run(pytester: pytest.Pytester, *args: str) -> pytest.RunResult:
    return pytester.runpytest("--strict-markers", "-p", "no:cacheprovider", "-ra", *args)


def test_one_bound_that_cannot_hold_is_the_one_failure(pytester):
    _scenario(pytester, "holds", {**PASSIVE, "expect": {"F_dyn_rms": {"max": 386.8}}})
    _scenario(pytester, "cannot", {**PASSIVE, "expect": {"xdd_c_comf_rms": {"max": 0.5}}})
    pytester.makepyfile(test_mine="""
        def test_a_heavier_car_stays_within_the_travel(cosim):
            res = cosim.run("passive-bump", set={"plant.m_c": "120"})
            assert res.scenario.system.instances["plant"].parameters["m_c"] == 120.0
            assert res.kpis["x_cw_max_abs"] < 0.05 and len(res.data) == 3001 and res.meta["step"] == 1e-3
    """)
    result = _run(pytester)
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["cannot: xdd_c_comf_rms = 1.0096* m/s2 > max 0.5 m/s2",
                                 "FAILED cannot.scenario.json::xdd_c_comf_rms[[]max[]] - Failed: cannot: *"])
    assert not (pytester.path / ".pytest_cache").exists()  # -p no:cacheprovider: nothing needs it
    # the marker is registered (--strict-markers) and selects the scenario items
    only = _run(pytester, "-m", "not suspension")
    only.assert_outcomes(passed=1, deselected=2)


@pytest.mark.slow
def test_a_fresh_pytest_process_finds_the_plugin_by_its_entry_point(pytester):
    _scenario(pytester, "holds", {**PASSIVE, "stop_time": 1.0, "expect": {"x_cw_max_abs": {"max": 0.05}}})
    _scenario(pytester, "cannot", {**PASSIVE, "stop_time": 1.0, "expect": {"F_dyn_rms": {"max": 10.0}}})
    pytester.makepyfile(test_mine="""
        def test_uses_the_fixture(cosim):
            assert cosim.run("passive-bump", stop_time=0.5).kpis["F_dyn_rms"] == 0.0  # flat until the bump
    """)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--strict-markers")
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["cannot: F_dyn_rms = * N > max 10 N"])


@pytest.mark.slow
def test_the_plugin_runs_under_xdist_with_two_workers(pytester):
    pytest.importorskip("xdist")
    _scenario(pytester, "within", {**PASSIVE, "stop_time": 1.0, "expect": {"x_cw_max_abs": {"max": 0.05}}})
    _scenario(pytester, "cannot", {**PASSIVE, "stop_time": 1.0, "expect": {"F_dyn_rms": {"max": 10.0}}})
    pytester.makepyfile(test_mine="""
        import os

        def test_each_worker_runs_in_its_own_workspace(cosim):
            worker = os.environ["PYTEST_XDIST_WORKER"]
            assert worker.startswith("gw") and worker in cosim.workspace.root.name
            res = cosim.run("passive-bump", set={"plant.m_c": "100"}, stop_time=0.5)
            assert res.meta["set"] == {"plant.m_c": 100.0} and len(res.data) == 501
    """)
    result = pytester.runpytest_subprocess("-n", "2", "-p", "no:cacheprovider", "--strict-markers")
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["*2 workers*", "*cannot: F_dyn_rms = * N > max 10 N*"])


@pytest.mark.slow
def test_suspension_fmi_3_runs_the_checks_on_the_fmi3_fmus_against_a_reference_of_the_fmi2_ones(pytester,
                                                                                                 monkeypatch):
    """A golden reference recorded on the FMI 2 FMUs holds with tolerance 0 on the FMI 3 ones
    (``--suspension-fmi 3``, in this process and on two xdist workers); the fixture's runs load ``fmus/fmi3/``
    there and only there; ``SUSPENSION_FMI`` is as before once the session is done."""
    pytest.importorskip("xdist")
    monkeypatch.delenv("SUSPENSION_FMI", raising=False)
    ref = {"file": "ref.csv", "signals": ["plant.x_cw", "plant.F_dyn", "controller.u_v"], "rtol": 0, "atol": 0}
    _scenario(pytester, "golden", {**ADAPTIVE, "stop_time": 1.0, "reference": ref})
    pytester.makepyfile(test_mine="""
        from pathlib import Path

        def test_the_fmus_are_the_fmi3_ones(cosim):
            res = cosim.run("est-bump", stop_time=0.2)
            assert {Path(f["file"]).parent.name for f in res.meta["fmus"].values()} == {"fmi3"}
            assert len(res.meta["fmus"]) == 5
    """)
    _run(pytester, "--suspension-update-references", "golden.scenario.json").assert_outcomes(passed=1)
    assert len(pd.read_csv(pytester.path / "ref.csv")) == 1001
    three = _run(pytester, "--suspension-fmi", "3")
    three.assert_outcomes(passed=2)
    three.stdout.fnmatch_lines(["suspension: FMI 3.0 FMUs (fmus/fmi3/)"])
    assert "SUSPENSION_FMI" not in os.environ
    two = _run(pytester)  # the FMI 2 FMUs: the reference holds, the FMUs are not the FMI 3 ones
    two.assert_outcomes(passed=1, failed=1)
    assert "suspension: FMI 3.0" not in two.stdout.str()
    workers = pytester.runpytest_subprocess("-n", "2", "-p", "no:cacheprovider", "--strict-markers",
                                            "--suspension-fmi", "3")
    workers.assert_outcomes(passed=2)
    bad = _run(pytester, "--suspension-fmi", "4")
    assert bad.ret == pytest.ExitCode.USAGE_ERROR
    bad.stderr.fnmatch_lines(["*--suspension-fmi: invalid choice: '4' (choose from *2*3*)"])


@pytest.mark.parametrize(("change", "field"), [
    ({"expect": {"F_dyn_rmss": {"max": 1}}}, "expect.F_dyn_rmss: unknown KPI 'F_dyn_rmss'; did you mean 'F_dyn_rms'?"),
    ({"expect": {"F_dyn_rms": {"maximum": 1}}}, "expect.F_dyn_rms.maximum: unknown key 'maximum'"),
    ({"expect": {"F_dyn_rms": {"max": "high"}}}, 'expect.F_dyn_rms.max: "high" is not a finite number'),
    ({"expect": {"F_dyn_rms": {"max": True}}}, "expect.F_dyn_rms.max: true is not a finite number"),
    ({"expect": {"F_dyn_rms": {"min": 5, "max": 1}}}, "expect.F_dyn_rms: min 5 > max 1"),
    ({"expect": {"F_dyn_rms": {"better_than": "passive-moon"}}},
     "expect.F_dyn_rms.better_than: scenario 'passive-moon' not found"),
    ({"expect": {"F_dyn_rms": {"better_than": "passive-bump", "margin": 1.5}}},
     "expect.F_dyn_rms.margin: 1.5 must be a number in [0, 1)"),
    ({"expect": {"F_dyn_rms": {"better_than": "passive-bump", "margin": "5%"}}}, "expect.F_dyn_rms.margin: \"5%\""),
    ({"expect": {"F_dyn_rms": {"margin": 0.1}}}, "expect.F_dyn_rms.margin: a margin needs \"better_than\""),
    ({"stop_time": 1.0, "expect": {"F_dyn_rms": {"better_than": "passive-bump"}}},
     "expect.F_dyn_rms.better_than: passive-bump runs 3 s, this scenario 1 s"),
    ({"expect": {}}, "expect: must be an object of KPI"),
    ({"reference": {"file": "r.csv", "signals": []}}, "reference.signals: must be a non-empty list"),
    ({"reference": {"file": "r.csv", "signals": ["plant.x_cw"], "rtol": -1}}, "reference.rtol: -1 must be"),
    ({"reference": {"file": "r.csv", "signals": ["plant.x_cw"], "tol": 1}}, "reference.tol: unknown key 'tol'"),
    ({"expect": {"F_dyn_rms": {"max": 1}}, "build": ["nothere.py"]}, "build[0].script: "),
    ({"expect": {"F_dyn_rms": {"max": 1}}, "expct": {}}, "unknown field(s) ['expct']"),
    ({"expect": {"F_dyn_rms": {"max": 1}}, "road": "moon"}, "road 'moon' is not a named road"),
])
def test_a_malformed_scenario_file_is_a_collection_error_naming_file_and_field(pytester, change, field):
    path = _scenario(pytester, "bad", {**PASSIVE, **change})
    result = _run(pytester)
    result.assert_outcomes(errors=1)
    out = result.stdout.str()
    assert f"{path}: {field}" in out, out
    assert "Traceback" not in out


def test_better_than_with_a_margin_passes_and_fails_as_measured(pytester):
    # the adaptive controller gains 38.1 % comfort over passive on the bump
    _scenario(pytester, "gains-30", {**ADAPTIVE, "expect": {"xdd_c_comf_rms": {"better_than": "passive-bump",
                                                                                "margin": 0.3}}})
    _scenario(pytester, "gains-45", {**ADAPTIVE, "expect": {"xdd_c_comf_rms": {"better_than": "passive-bump",
                                                                                "margin": 0.45}}})
    result = _run(pytester)
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines([
        "gains-45: xdd_c_comf_rms = 0.6244* m/s2 is not better than passive-bump's 1.0096* m/s2 by the margin 0.45: "
        "better means smaller in magnitude, |xdd_c_comf_rms| <= (1 - 0.45) x |1.0096*| = 0.5553* m/s2; "
        "the gain is 38.1%, at least 45.0% needed"])


def test_better_means_smaller_in_magnitude():
    # non-negative KPIs: the smaller value; F_dyn_min and x_cw_min (negative): the one nearer zero
    rms = Bound("F_dyn_rms", "better_than", other="passive", margin=0.1)
    assert rms.check("s", 89.0, "N", 100.0) is None
    assert "the gain is 9.0%, at least 10.0% needed" in rms.check("s", 91.0, "N", 100.0)
    lowest = Bound("F_dyn_min", "better_than", other="passive", margin=0.1)
    assert lowest.check("s", -850.0, "N", -1000.0) is None
    assert "is not better than passive's -1000 N" in lowest.check("s", -950.0, "N", -1000.0)
    assert Bound("x", "max", limit=1.0).check("s", float("nan")).endswith("(not a finite number: did the run diverge?)")
    assert Bound("x", "min", limit=1.0).check("s", 1.0) is None and Bound("x", "max", limit=1.0).check("s", 1.0) is None


def test_a_reference_with_a_text_cell_fails_in_one_line(pytester):
    """The failure names the file, line and column once: no "During handling of the above
    exception" with the same message twice."""
    ref = {"file": "ref.csv", "signals": ["plant.x_cw"]}
    _scenario(pytester, "texty", {**PASSIVE, "stop_time": 0.01, "reference": ref})
    csv = pytester.path / "ref.csv"
    csv.write_text("time,plant.x_cw\n0,0\n0.001,abc\n", encoding="utf-8")
    result = _run(pytester)
    result.assert_outcomes(failed=1)
    out = result.stdout.str()
    line = f"texty: {csv}: line 3, column 'plant.x_cw': 'abc' is not a number"
    result.stdout.fnmatch_lines([line])
    assert "During handling" not in out and "InputError" not in out and "Traceback" not in out
    failure = out[out.index("FAILURES"):out.index("short test summary")]  # the summary may repeat it (CI=true)
    assert failure.count(f"{csv}: line 3, column 'plant.x_cw'") == 1


@pytest.mark.slow
def test_golden_reference_missing_recorded_compared_and_rewritten(pytester):
    ref = {"file": "bump_ref.csv", "signals": ["plant.x_cw", "plant.F_dyn"], "rtol": 1e-6, "atol": 1e-9}
    _scenario(pytester, "golden", {**PASSIVE, "stop_time": 1.0, "reference": ref})
    csv = pytester.path / "bump_ref.csv"

    missing = _run(pytester)
    missing.assert_outcomes(failed=1)
    missing.stdout.fnmatch_lines([f"golden: the reference file {csv} does not exist; record it from this run with "
                                  "pytest --suspension-update-references *golden.scenario.json"])

    recorded = _run(pytester, "--suspension-update-references")
    recorded.assert_outcomes(passed=1)
    recorded.stdout.fnmatch_lines(["*suspension: golden references*", f"wrote {csv} (1001 ticks, 2 signals)"])
    table = pd.read_csv(csv)
    assert list(table.columns) == ["time", "plant.x_cw", "plant.F_dyn"] and len(table) == 1001
    assert csv.stat().st_size < 60_000
    _run(pytester).assert_outcomes(passed=1)

    # the same run with a 10 % softer damper table against the reference of the default one
    (pytester.path / "golden.scenario.json").unlink()
    _scenario(pytester, "softer", {**PASSIVE, "stop_time": 1.0, "reference": ref,
                                   "parameters": {"plant.damper_force": SOFTER_DAMPER}})
    failed = _run(pytester)
    failed.assert_outcomes(failed=1)
    failed.stdout.fnmatch_lines([
        "softer: differs from the reference bump_ref.csv in 2 of 2 signal(s) (rtol 1e-06, atol 1e-09)",
        "worst: plant.F_dyn at t = 0.* s: run -*, reference -* (difference *, *% of the signal's peak; tolerance *)",
        "  plant.F_dyn: * of 1001 ticks outside the tolerance from t = 0.5* s; largest at t = *",
        "  plant.x_cw: * of 1001 ticks outside the tolerance from t = 0.5* s; largest at t = *",
        f"diff plot: {pytester.path / 'softer.diff.png'}",
    ])
    png = pytester.path / "softer.diff.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    before = csv.read_bytes()
    rewritten = _run(pytester, "--suspension-update-references")
    rewritten.assert_outcomes(passed=1)
    assert csv.read_bytes() != before and not png.exists()  # rewritten from the softer run; the stale plot removed
    _run(pytester).assert_outcomes(passed=1)

    # a different time grid is refused before any value is compared
    _scenario(pytester, "longer", {**PASSIVE, "stop_time": 1.5, "reference": ref})
    grids = _run(pytester, "longer.scenario.json")
    grids.assert_outcomes(failed=1)
    grids.stdout.fnmatch_lines(["longer: the time grids differ: the reference bump_ref.csv has 1001 ticks "
                                "(t = 0 .. 1 s), the run 1501 (t = 0 .. 1.5 s)*"])


def test_a_refused_step_fails_the_test_with_the_fmus_message_and_time(pytester):
    pytester.makepyfile(test_refused="""
        def test_nan_voltage(cosim):
            cosim.run("passive-bump", set={"actuator.u_v": {"kind": "step", "value": float("nan"), "time": 0.5}})

        def test_a_whole_number_for_an_integer(cosim):
            cosim.run("passive-bump", set={"plant.n_sub": 2.5})
    """)
    _scenario(pytester, "negative-mass", {**PASSIVE, "parameters": {"plant.m_c": -1.0},
                                          "expect": {"F_dyn_rms": {"max": 386.8}, "x_cw_max_abs": {"max": 0.05}}})
    result = _run(pytester)
    result.assert_outcomes(failed=4)
    out = result.stdout.str()
    result.stdout.fnmatch_lines([
        "E *Failed: cosim.run('passive-bump', set=*): co-simulation stopped: *input u_v = nan is not "
        "finite (at t = 0.5 s)*",
        "E *Failed: cosim.run('passive-bump', set={'plant.n_sub': 2.5}): set plant.n_sub = 2.5: needs a whole number",
    ])
    # each of the two items says it (the short summary may repeat it, as it does with CI=true)
    assert out.count("negative-mass: co-simulation stopped at t = 0 s: ") >= 2 and "m_c = -1.0 kg: must be > 0" in out
    assert "CoSimulationError" not in out and "During handling" not in out and "master.py" not in out


def test_the_system_resolves_beside_the_original_file_first(tmp_path):
    from orchestrator.checks.runner import load_check_scenario
    from orchestrator.cosim.scenarios import SYSTEM_DIR
    from plant_fmu.errors import InputError

    local = json.loads((SYSTEM_DIR / "passive_rig.json").read_text())
    (tmp_path / "passive_rig.json").write_text(json.dumps({**local, "name": "my-local-rig"}))
    path = tmp_path / "mine.scenario.json"
    path.write_text(json.dumps({**PASSIVE, "expect": {"F_dyn_rms": {"max": 386.8}}}))
    sc, spec = load_check_scenario(path)
    assert sc.system.name == "my-local-rig" and sc.name == "mine" and sc.source == str(path)
    assert [b.name for b in spec.bounds] == ["F_dyn_rms[max]"]
    (tmp_path / "passive_rig.json").unlink()
    assert load_check_scenario(path)[0].system.name == "passive-rig"  # then the bundle's
    path.write_text(json.dumps({**PASSIVE, "stop_time": -1, "expect": {"F_dyn_rms": {"max": 386.8}}}))
    with pytest.raises(InputError, match=r"mine\.scenario\.json: stop_time -1 must be a positive number"):
        load_check_scenario(path)  # the error names the user's file, not the stripped copy


def test_set_values_are_typed_with_the_fmu_variables_type(cosim):
    res = cosim.run("passive-bump", set={"plant.m_c": "100", "plant.tire_lift_off": "false", "plant.n_sub": 4,
                                         "plant.d_w": np.float64(10.0)}, stop_time=0.2, algorithm="jacobi")
    params = res.scenario.system.instances["plant"].parameters
    assert params["m_c"] == 100.0 and params["tire_lift_off"] is False and params["n_sub"] == 4
    assert params["d_w"] == 10.0 and type(params["d_w"]) is float
    assert len(res.data) == 201 and set(res.kpis) >= {"F_dyn_rms", "xdd_c_comf_rms", "x_cw_max_abs"}
    # the result records what reproduces it, as 'suspension run' writes it into the sidecar
    assert res.meta["set"] == {"plant.m_c": 100.0, "plant.tire_lift_off": False, "plant.n_sub": 4, "plant.d_w": 10.0}
    assert res.meta["stop_time"] == 0.2 and res.meta["algorithm"] == "jacobi" and res.meta["scenario"] == "passive-bump"


def test_a_scenario_file_reports_all_its_problems_at_once(tmp_path):
    from orchestrator.checks.runner import load_check_scenario
    from orchestrator.checks.spec import ScenarioFileError

    path = tmp_path / "many.scenario.json"
    path.write_text(json.dumps({
        "system": "passive_rig.json", "road": "bump", "stop_time": -1, "colour": "red",
        "parameters": {"plant.m_c": 100.0, "nobody.x": 1.0},
        "expect": {"F_dyn_rmss": {"max": 1}, "F_dyn_rms": {"max": "high"}, "x_cw_max_abs": {"min": 5, "max": 1}},
        "reference": {"file": "r.csv", "signals": ["plant.x_cw"], "rtol": -1, "tol": 1},
        "build": ["nothere.py"]}))
    with pytest.raises(ScenarioFileError) as err:
        load_check_scenario(path)
    lines = str(err.value).splitlines()
    assert all(line.startswith(f"{path}: ") for line in lines), lines
    for needle in ("expect.F_dyn_rmss: unknown KPI", "expect.F_dyn_rms.max: \"high\" is not a finite number",
                   "expect.x_cw_max_abs: min 5 > max 1", "reference.rtol: -1 must be", "reference.tol: unknown key",
                   "build[0].script: ", "unknown field(s) ['colour']", "'nobody.x' is not instance.parameter",
                   "stop_time -1 must be a positive number"):
        assert sum(needle in line for line in lines) == 1, needle
    assert len(lines) == 9


def test_each_worker_writes_into_its_own_folder():
    assert worker_id(SimpleNamespace()) == "main"
    assert worker_id(SimpleNamespace(workerinput={"workerid": "gw3"})) == "gw3"
    a, b = Workspace("gw0"), Workspace("gw1")
    try:
        roots = a.root, b.root
        assert roots[0] != roots[1] and "gw0" in roots[0].name and "gw1" in roots[1].name
        assert a.folder("fmus").parent == roots[0]
    finally:
        a.cleanup()
        b.cleanup()
    assert not roots[0].exists() and not roots[1].exists()  # removed at the end of the session


@pytest.mark.slow
def test_the_user_checks_example_passes_without_a_conftest():
    example = ROOT / "examples" / "user-checks"
    assert not (example / "conftest.py").exists()
    before = sorted(p.name for p in example.iterdir())
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(example)],
                          cwd=ROOT, capture_output=True, text=True, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "14 passed" in proc.stdout
    # the skyhook FMU was built into the plugin's own folder, not beside the user's files
    assert sorted(p.name for p in example.iterdir()) == before
