"""A controller map's ``units``: the units a pythonfmu controller cannot declare, checked, converted as
declared ones; the warnings a run with such a controller gives (one line at most, no path)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.cosim.controller_map import own_controller, place_controller
from orchestrator.cosim.scenarios import load_scenario
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own-controller"
INPUTS = {"xd_c_hat": "estimator.xd_c_hat", "F_dyn_hat": "estimator.F_dyn_hat"}
UNITS = {"xd_c_hat": "m/s", "F_dyn_hat": "N", "F_act": "N"}


@pytest.fixture(scope="module")
def guarded(tmp_path_factory) -> Path:
    """The example's pythonfmu controller, built as the chapter says: ``pythonfmu build -f ... -d build``."""
    work = tmp_path_factory.mktemp("guarded")
    shutil.copy(EXAMPLE / "guarded_skyhook_slave.py", work)
    pythonfmu = Path(sys.executable).with_name("pythonfmu")
    subprocess.run([str(pythonfmu), "build", "-f", "guarded_skyhook_slave.py", "-d", "build"], cwd=work, check=True,
                   capture_output=True)
    return work / "build" / "GuardedSkyhook.fmu"


def _map(tmp_path: Path, name: str, **fields) -> Path:
    data = {"inputs": INPUTS, "output": {"variable": "F_act", "as": "force"}, **fields}
    path = tmp_path / f"{name}.map.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def _run(tmp_path: Path, fmu: Path, map_file: Path, capsys, *extra: str) -> tuple[dict, str]:
    out = tmp_path / map_file.stem
    assert main(["run", "est-bump", "--stop-time", "1", "--controller", str(fmu), "--map", str(map_file),
                 "--out", str(out), *extra]) == 0
    err = capsys.readouterr().err
    return json.loads(next(out.glob("*.json")).read_text()), err


def test_without_units_one_short_warning_with_units_none_and_the_same_run(guarded, tmp_path, capsys):
    bare, err_bare = _run(tmp_path, guarded, _map(tmp_path, "bare"), capsys)
    lines = [x for x in err_bare.splitlines() if x.strip()]
    assert len(lines) == 1, lines
    assert lines[0] == ("suspension: warning: GuardedSkyhook.fmu (map bare.map.json): no unit for xd_c_hat, "
                        "F_dyn_hat: values passed as they are (state them in the map's \"units\")")
    assert bare["warnings"] == [lines[0].removeprefix("suspension: warning: ")]
    stated, err_stated = _run(tmp_path, guarded, _map(tmp_path, "stated", units=UNITS), capsys)
    assert err_stated.strip() == "" and stated["warnings"] == []
    assert stated["kpis"] == bare["kpis"]  # the rig's own units: nothing converted, bit for bit


def test_a_stated_unit_is_converted_as_a_declared_one(guarded, tmp_path, capsys):
    # the map says the controller reads the chassis velocity in km/h: it gets 3.6 times the value, so a
    # damping 3.6 times smaller gives the same force (to rounding)
    base, _ = _run(tmp_path, guarded, _map(tmp_path, "ms", units=UNITS, parameters={"d_sky": 2500.0}), capsys)
    kmh, err = _run(tmp_path, guarded, _map(tmp_path, "kmh", units={**UNITS, "xd_c_hat": "km/h"},
                                            parameters={"d_sky": 2500.0 / 3.6}), capsys)
    assert err.strip() == ""
    for k, v in base["kpis"].items():
        assert kmh["kpis"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert kmh["kpis"]["F_rms"] > 10.0  # the controller acts: the comparison is not of zeros


def test_the_map_units_are_checked_and_each_problem_named(guarded, tmp_path):
    sc = load_scenario("est-bump")
    bad = _map(tmp_path, "bad", units={"xd_c_hat": "mm/s", "d_sky": "N.s/m", "ghost": "N", "F_act": "V"})
    with pytest.raises(InputError) as err:
        place_controller(sc.system, own_controller(str(guarded), bad))
    text = str(err.value)
    assert f"{bad}: units.xd_c_hat: unit 'mm/s' is not one the rig knows; did you mean m/s" in text
    assert "units.d_sky: d_sky is a parameter Real of GuardedSkyhook.fmu" in text
    assert "units.ghost: GuardedSkyhook.fmu has no variable 'ghost'" in text
    # F_act stated in V but said to be a force
    assert "output: F_act is in V, which does not convert to a force [N]" in text
    not_object = _map(tmp_path, "list", units=["m/s"])
    with pytest.raises(InputError, match=r"units: must be an object of input or output: \"unit\""):
        place_controller(sc.system, own_controller(str(guarded), not_object))


def test_a_unit_the_fmu_declares_and_another_in_the_map_is_refused_naming_both(tmp_path):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    import importlib.util

    spec = importlib.util.spec_from_file_location("own_controller_example_build", EXAMPLE / "build.py")
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    fmu = build.compile_c_skyhook(tmp_path)
    m = tmp_path / "c.map.json"
    m.write_text(json.dumps({"inputs": {"xd_c": "estimator.xd_c_hat"}, "output": "F_cmd",
                             "units": {"xd_c": "km/h", "F_cmd": "N"}}), encoding="utf-8")
    with pytest.raises(InputError) as err:
        place_controller(load_scenario("est-bump").system, own_controller(str(fmu), m))
    assert str(err.value) == (f"{m}: units.xd_c: the map says km/h but CSkyhook.fmu declares xd_c in m/s; "
                              "leave it out of the map, or make them agree")
