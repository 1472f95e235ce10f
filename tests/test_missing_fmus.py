"""A missing FMU gets the same message and hint on every path; the reference engines need no FMU files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestrator.cosim import fmu_lookup, master
from plant_fmu.errors import InputError

HINT = ("run from the project folder, set SUSPENSION_FMU_DIR, or 'suspension build-fmus --dest DIR'")
SPECS = Path(__file__).resolve().parents[1] / "orchestrator" / "data" / "sweeps"


@pytest.fixture
def no_fmus(tmp_path, monkeypatch):
    """A machine where the bundle's FMU files are nowhere to be found."""
    empty = tmp_path / "no-fmus"
    empty.mkdir()
    monkeypatch.setattr(fmu_lookup, "fmu_dirs", lambda: [empty])
    monkeypatch.setattr(fmu_lookup, "FMU_DIR", empty)
    return empty


def test_the_shipped_reference_specs_check_without_fmu_files(no_fmus):
    from orchestrator.sweep.spec import load_spec

    for name in ("sag", "ordering"):
        spec = load_spec(SPECS / f"{name}.json")
        assert spec.points() and set(spec.types.values()) <= {"Real", "Integer", "Boolean", "String"}
    om = load_spec(SPECS / "operating_map.json")
    assert om.types == {"road.profile": "String", "road.duration": "Real", "road.road_class": "String",
                        "road.speed_kmh": "Real", "plant.m_c": "Real", "controller.law": "String",
                        "controller.gain_set": "String", "controller.k_lqr_1": "Real", "controller.k_lqr_2": "Real",
                        "controller.k_lqr_3": "Real", "controller.k_lqr_4": "Real", "road.seed": "Integer"}
    assert len(om.points()) == 5 * 4 * 3 * 11 * 2


def test_the_reference_engine_types_its_settings_as_the_fmus_declare_them(tmp_path):
    """The model code's declarations and the built FMU's model description agree."""
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.sweep.engines import REFERENCE_PARAMETERS, reference_variable_type

    system = load_scenario("ideal-bump").system
    for inst, names in REFERENCE_PARAMETERS.items():
        for name in sorted(names):
            assert reference_variable_type(inst, name, name) == master.variable_type(system, inst, name, name), name
    with pytest.raises(InputError, match="plant has no parameter 'm_cc'; did you mean m_c"):
        reference_variable_type("plant", "m_cc", "grid.plant.m_cc")


def test_a_cosim_spec_names_the_missing_fmu_not_the_spec_field(tmp_path, no_fmus):
    from orchestrator.sweep.spec import load_spec

    spec = tmp_path / "cosim.json"
    spec.write_text(json.dumps({"scenario": "ideal-bump", "grid": {"plant.m_c": [90.0, 100.0], "plant.m_w": [25.0],
                                                                   "controller.law": ["passive"]}}))
    with pytest.raises(InputError) as err:
        load_spec(spec)
    lines = str(err.value).splitlines()
    assert len(lines) == 2  # once per missing FMU (plant, controller), not once per setting
    for line in lines:
        assert HINT in line and "instances." in line and "controlled_rig_ideal.json" in line, line
        assert not line.startswith(str(spec)) and "field 'grid" not in line
    assert "QuarterCarPlant.fmu not found" in lines[0] + lines[1]


def test_set_and_upload_give_the_same_hint(no_fmus):
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.cosim.values import apply_settings
    from orchestrator.sweep.upload import upload_payload

    sc = load_scenario("passive-bump")
    with pytest.raises(master.MissingFMUError) as a:
        apply_settings(sc.system, {"plant.m_c": "100"})
    with pytest.raises(master.MissingFMUError) as b:
        upload_payload("passive-bump")
    problems, _ = master.check_system(sc.system)
    plant = next(p for p in problems if "instances.plant:" in p)
    road = next(p for p in problems if "instances.road:" in p)
    for message in (str(a.value), str(b.value), plant, road):
        assert HINT in message and str(no_fmus) in message, message
    assert str(a.value) == plant and str(b.value) == f"--upload: {road}"  # the one helper's words
