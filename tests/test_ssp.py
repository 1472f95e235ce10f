"""SSP 1.0 export and import: libcosim runs our .ssp like our master; load_ssp reads it back."""

from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from orchestrator.cosim.exchange.ssp import OSP, SSC, SSD, SSV, load_ssp, write_ssp
from orchestrator.cosim.master import Execution
from orchestrator.cosim.scenarios import load_scenario
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

SIGNALS = ("x_cw", "F_dyn", "xdd_c")


def _libcosim_run(path: Path, stop: float, step: float, instance: str = "plant", names=SIGNALS):
    """Run an .ssp in libcosim; ``(time points in s, step numbers, {name: values})`` of steps 1..n."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    n = round(stop / step)
    ex = CosimExecution.from_ssp_file(str(path))
    obs = CosimObserver.create_time_series(buffer_size=n + 1)  # the default buffer keeps 10000 samples
    ex.add_observer(obs)
    idx = ex.slave_index_from_instance_name(instance)
    vrs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    for name in names:
        obs.start_time_series(idx, vrs[name], CosimVariableType.REAL)
    assert ex.simulate_until(round(stop * 1e9)), f"libcosim stopped at {ex.status().current_time * 1e-9} s"
    values = {}
    for name in names:
        times, steps, values[name] = obs.time_series_real_samples(idx, vrs[name], 1, n)
    return np.array(times) * 1e-9, np.array(steps), {k: np.array(v) for k, v in values.items()}


def _ours(system, stop: float) -> pd.DataFrame:
    system.algorithm = "jacobi"  # libcosim's fixed-step algorithm
    return Execution(system).run(stop).data


def _assert_same(times, steps, values, ours: pd.DataFrame, n: int) -> None:
    assert len(steps) == n and steps[-1] == n, f"libcosim recorded {len(steps)} of {n} steps"
    np.testing.assert_allclose(times, ours["time"].to_numpy()[steps], rtol=0, atol=1e-12)
    for name, got in values.items():
        ref = ours[f"plant.{name}"].to_numpy()[steps]
        assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref)), name


@pytest.mark.parametrize("name", ["passive-P1", "ideal-bump", "est-bump"])
def test_libcosim_runs_our_ssp_like_our_jacobi_master(tmp_path, name):
    sc = load_scenario(name)
    path = write_ssp(sc.system, tmp_path, name=name, stop_time=sc.stop_time)
    assert path == tmp_path / f"{name}.ssp"
    n = round(sc.stop_time / sc.system.step)
    times, steps, values = _libcosim_run(path, sc.stop_time, sc.system.step)
    _assert_same(times, steps, values, _ours(sc.system, sc.stop_time), n)
    if name == "passive-P1":
        assert sc.stop_time == 60.0 and n == 60000  # the whole road, past the 8 s the slaves once refused


def test_the_step_reaches_libcosim(tmp_path):
    sc = load_scenario("passive-bump")
    sc.system.step = 2e-3
    sc.system.instances["road"].parameters["dt"] = 2e-3  # the road samples at its own dt
    path = write_ssp(sc.system, tmp_path, stop_time=1.0)
    times, steps, values = _libcosim_run(path, 1.0, 2e-3)
    np.testing.assert_allclose(np.diff(times), 2e-3, rtol=0, atol=1e-15)
    _assert_same(times, steps, values, _ours(sc.system, 1.0), 500)


def test_parameters_reach_the_fmus_in_libcosim(tmp_path):
    stop = 3.0
    default = load_scenario("passive-bump")
    heavy = load_scenario("passive-bump")
    heavy.system.instances["plant"].parameters["m_c"] = 150.0
    t0, s0, v0 = _libcosim_run(write_ssp(default.system, tmp_path / "default", stop_time=stop), stop, 1e-3)
    t1, s1, v1 = _libcosim_run(write_ssp(heavy.system, tmp_path / "heavy", stop_time=stop), stop, 1e-3)
    assert np.max(np.abs(v1["x_cw"] - v0["x_cw"])) > 0.1 * np.max(np.abs(v0["x_cw"]))
    _assert_same(t1, s1, v1, _ours(heavy.system, stop), 3000)


def test_the_ssd_holds_what_libcosim_reads(tmp_path):
    sc = load_scenario("passive-bump")
    sc.system.instances["road"].parameters["speed_kmh"] = 40.0
    path = write_ssp(sc.system, tmp_path, name="rig", stop_time=3.0)
    with zipfile.ZipFile(path) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd", "resources/LinearMotorActuator.fmu",
                                         "resources/QuarterCarPlant.fmu", "resources/RoadProfile.fmu",
                                         "resources/rig.ssv"]
        text = zf.read("SystemStructure.ssd").decode()
        ssv = ET.fromstring(zf.read("resources/rig.ssv"))
    for prefix in ("ssd", "ssc", "ssv", "osp"):  # libcosim reads names with these prefixes, not namespaces
        assert f'xmlns:{prefix}="' in text.split("\n")[1]
    root = ET.fromstring(text)
    step = root.find(f"{{{SSD}}}DefaultExperiment/{{{SSD}}}Annotations/{{{SSC}}}Annotation/{{{OSP}}}Algorithm/"
                     f"{{{OSP}}}FixedStepAlgorithm")
    assert step.get("baseStepSize") == "0.001"
    assert root.find(f"{{{SSD}}}DefaultExperiment").get("stopTime") == "3.0"
    units = {u.get("name"): u.find(f"{{{SSC}}}BaseUnit").attrib for u in root.iter(f"{{{SSC}}}Unit")}
    assert units["N"] == {"kg": "1", "m": "1", "s": "-2"}
    assert units["V"] == {"kg": "1", "m": "2", "s": "-3", "A": "-1"}
    assert units["km/h"]["m"] == "1" and float(units["km/h"]["factor"]) == pytest.approx(1 / 3.6)
    system = root.find(f"{{{SSD}}}System")
    assert system.find(f"{{{SSD}}}ParameterBindings/{{{SSD}}}ParameterBinding").get("source") == "resources/rig.ssv"
    road = system.find(f"{{{SSD}}}Elements/{{{SSD}}}Component[@name='road']")
    assert road.get("source") == "resources/RoadProfile.fmu"
    kinds = {c.get("name"): c.get("kind") for c in road.iter(f"{{{SSD}}}Connector")}
    assert kinds == {"profile": "parameter", "speed_kmh": "parameter", "x_g": "output", "xd_g": "output"}
    assert road.find(f".//{{{SSD}}}Connector[@name='speed_kmh']/{{{SSC}}}Real").get("unit") == "km/h"
    inline = {p.get("name"): p[0].get("value") for p in road.iter(f"{{{SSV}}}Parameter")}
    assert inline == {"profile": "bump", "speed_kmh": "40.0"}  # bare names on the component, for libcosim
    hierarchical = {p.get("name"): (p[0].tag.rpartition("}")[2], p[0].get("value"))
                    for p in ssv.iter(f"{{{SSV}}}Parameter")}
    assert hierarchical == {"road.profile": ("String", "bump"), "road.speed_kmh": ("Real", "40.0"),
                            "actuator.u_v": ("Real", "0.0")}


def _with_unit(src: Path, dest: Path, variable: str, unit: str, definition: dict[str, str]) -> Path:
    """A copy of an FMU whose ``variable`` is declared in ``unit`` (added to its UnitDefinitions)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                defs = root.find("UnitDefinitions")
                ET.SubElement(ET.SubElement(defs, "Unit", {"name": unit}), "BaseUnit", definition)
                next(v for v in root.iter("ScalarVariable") if v.get("name") == variable).find("Real").set("unit", unit)
                data = ET.tostring(root, encoding="utf-8", xml_declaration=True)
            zout.writestr(item, data)
    return dest


def test_unit_conversions_travel_as_linear_transformations(tmp_path):
    """The road's xd_g declared in mm/s: the master converts mm/s -> m/s (x 0.001); libcosim
    converts no units, so the .ssp spells the conversion out, and load_ssp accepts exactly that."""
    sc = load_scenario("passive-bump")
    road = sc.system.instances["road"]
    road.fmu = _with_unit(road.fmu, tmp_path / road.fmu.name, "xd_g", "mm/s", {"m": "1", "s": "-1",
                                                                                "factor": "0.001"})
    path = write_ssp(sc.system, tmp_path / "ssp", stop_time=1.0)
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    conn = root.find(f".//{{{SSD}}}Connection[@startConnector='xd_g']")
    assert conn.get("suppressUnitConversion") == "true"
    assert conn.find(f"{{{SSC}}}LinearTransformation").attrib == {"factor": "0.001", "offset": "0.0"}
    assert root.find(f".//{{{SSD}}}Connection[@startConnector='x_g']").find(f"{{{SSC}}}LinearTransformation") is None
    ours = _ours(sc.system, 1.0)
    times, steps, values = _libcosim_run(path, 1.0, 1e-3)
    _assert_same(times, steps, values, ours, 1000)
    plain = _ours(load_scenario("passive-bump").system, 1.0)["plant.x_cw"]
    assert np.max(np.abs(ours["plant.x_cw"] - plain)) > 0.5 * np.max(np.abs(plain))  # the conversion matters
    pd.testing.assert_frame_equal(Execution(load_ssp(path)).run(1.0).data, ours, check_exact=True)
    # what the file does not say is refused: no conversion where the units differ, a transformation on top
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    for old, new, message in [
        ('<ssc:LinearTransformation factor="0.001" offset="0.0" />', "",
         "transforms x 1 + 0, but the units convert mm/s -> m/s by x 0.001"),
        (' suppressUnitConversion="true"', "", "an ssc:LinearTransformation on top of the automatic conversion mm/s"),
    ]:
        bad = _pack(tmp_path / "bad.ssp", members, ssd=_edit(old, new))
        with pytest.raises(InputError, match=r"Connection 2 \(road\.xd_g -> plant\.xd_g\): " + re.escape(message)):
            load_ssp(bad)
    without = _pack(tmp_path / "auto.ssp", members, ssd=lambda t: _edit(' suppressUnitConversion="true"', "")(
        _edit('<ssc:LinearTransformation factor="0.001" offset="0.0" />', "")(t)))
    assert load_ssp(without).connections == sc.system.connections  # SSP's automatic conversion: the same
    # another factor, stated with suppressUnitConversion, is the connection's own transformation
    other = load_ssp(_pack(tmp_path / "other.ssp", members, ssd=_edit('<ssc:LinearTransformation factor="0.001"',
                                                                       '<ssc:LinearTransformation factor="0.002"')))
    assert next(c for c in other.connections if c.source == ("road", "xd_g")).transform == (0.002, 0.0)


def test_writing_is_atomic_and_reproducible(tmp_path):
    system = load_scenario("passive-bump").system
    (tmp_path / "passive-rig.ssp").write_bytes(b"old")
    first = write_ssp(system, tmp_path).read_bytes()
    second = write_ssp(system, tmp_path).read_bytes()
    assert first == second and first != b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["passive-rig.ssp"]  # no temporary file left


def test_an_fmu_used_twice_is_copied_once_and_names_must_not_clash(tmp_path):
    from orchestrator.cosim.master import InstanceSpec

    system = load_scenario("passive-bump").system
    road = system.instances["road"]
    system.instances["road2"] = InstanceSpec("road2", road.fmu.parent / ".." / road.fmu.parent.name / road.fmu.name,
                                             {"profile": "P1"})
    system.order.append("road2")
    with zipfile.ZipFile(write_ssp(system, tmp_path / "ok")) as zf:
        assert [n for n in zf.namelist() if n.endswith(".fmu")].count("resources/RoadProfile.fmu") == 1
    assert load_ssp(tmp_path / "ok" / "passive-rig.ssp").instances["road2"].parameters == {"profile": "P1"}
    other = tmp_path / "other" / road.fmu.name
    other.parent.mkdir()
    shutil.copy2(system.instances["plant"].fmu, other)  # a different FMU under the same file name
    system.instances["road2"].fmu = other
    with pytest.raises(InputError, match="differ but share the name RoadProfile.fmu"):
        write_ssp(system, tmp_path / "clash")


@pytest.mark.parametrize("name", ["passive-bump", "est-bump"])
def test_round_trip(tmp_path, name):
    sc = load_scenario(name)
    original = sc.system
    loaded = load_ssp(write_ssp(original, tmp_path, stop_time=sc.stop_time))
    assert {n: (i.fmu.name, i.parameters) for n, i in loaded.instances.items()} == \
        {n: (i.fmu.name, i.parameters) for n, i in original.instances.items()}
    assert loaded.connections == original.connections
    assert loaded.inputs == original.inputs
    assert loaded.step == original.step
    assert (loaded.algorithm, loaded.order) == ("jacobi", list(original.instances))
    assert loaded.source == str(tmp_path / f"{original.name}.ssp")
    assert all(i.fmu.is_file() for i in loaded.instances.values())  # the extraction outlives the call
    pd.testing.assert_frame_equal(Execution(loaded).run(sc.stop_time).data, _ours(original, sc.stop_time),
                                  check_exact=True)


def test_loading_twice_reuses_the_extraction(tmp_path):
    path = write_ssp(load_scenario("passive-bump").system, tmp_path)
    first, second = load_ssp(path), load_ssp(path)
    assert first.instances["plant"].fmu == second.instances["plant"].fmu
    assert load_ssp(str(path)).step == 1e-3


HAND_WRITTEN = """<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues" name="hand" version="1.0">
  <System name="hand-rig">
    <ParameterBindings>
      <ParameterBinding prefix="road.">
        <ParameterValues>
          <v:ParameterSet version="1.0" name="road"><v:Parameters>
            <v:Parameter name="profile"><v:String value="bump"/></v:Parameter>
          </v:Parameters></v:ParameterSet>
        </ParameterValues>
      </ParameterBinding>
    </ParameterBindings>
    <Elements>
      <Component name="road" source="../fmus/RoadProfile.fmu">
        <Connectors>
          <Connector name="x_g" kind="output"><c:Real/></Connector>
          <Connector name="xd_g" kind="output"><c:Real/></Connector>
        </Connectors>
        <ParameterBindings><ParameterBinding source="road.ssv"/></ParameterBindings>
      </Component>
      <Component name="plant" source="../fmus/QuarterCarPlant.fmu">
        <Connectors>
          <Connector name="x_g" kind="input"><c:Real/></Connector>
          <Connector name="xd_g" kind="input"><c:Real/></Connector>
          <Connector name="F" kind="input"><c:Real/></Connector>
        </Connectors>
        <ParameterBindings><ParameterBinding source="plant.ssv"/></ParameterBindings>
      </Component>
      <Component name="actuator" source="../fmus/LinearMotorActuator.fmu">
        <Connectors><Connector name="F" kind="output"><c:Real/></Connector></Connectors>
        <ParameterBindings><ParameterBinding><ParameterValues>
          <v:ParameterSet version="1.0" name="a"><v:Parameters>
            <v:Parameter name="u_v"><v:Real value="0"/></v:Parameter>
          </v:Parameters></v:ParameterSet>
        </ParameterValues></ParameterBinding></ParameterBindings>
      </Component>
    </Elements>
    <Connections>
      <Connection startElement="road" startConnector="x_g" endElement="plant" endConnector="x_g"/>
      <Connection startElement="plant" startConnector="xd_g" endElement="road" endConnector="xd_g"/>
      <Connection startElement="actuator" startConnector="F" endElement="plant" endConnector="F"/>
    </Connections>
  </System>
</SystemStructureDescription>
"""


def _parameter_file(values: str) -> str:
    return ('<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            f'version="1.0" name="p"><ssv:Parameters>{values}</ssv:Parameters></ssv:ParameterSet>')


def test_load_a_hand_written_ssd_beside_the_fmus(tmp_path):
    sc = load_scenario("passive-bump")
    sc.system.instances["plant"].parameters["m_c"] = 120.0
    (tmp_path / "fmus").mkdir()
    for inst in sc.system.instances.values():
        shutil.copy2(inst.fmu, tmp_path / "fmus" / inst.fmu.name)
    folder = tmp_path / "system"
    folder.mkdir()
    (folder / "rig.ssd").write_text(HAND_WRITTEN, encoding="utf-8")
    (folder / "plant.ssv").write_text(_parameter_file('<ssv:Parameter name="m_c"><ssv:Real value="120"/>'
                                                      '</ssv:Parameter>'), encoding="utf-8")
    # the system-level binding ("road." + "profile") wins over the component's own file
    (folder / "road.ssv").write_text(_parameter_file('<ssv:Parameter name="profile"><ssv:String value="P1"/>'
                                                     '</ssv:Parameter>'), encoding="utf-8")
    system = load_ssp(folder / "rig.ssd")
    assert system.name == "hand-rig" and system.step == 1e-3 and system.order == ["road", "plant", "actuator"]
    assert system.instances["plant"].fmu == tmp_path / "fmus" / "QuarterCarPlant.fmu"
    assert system.instances["plant"].parameters == {"m_c": 120.0}
    assert system.instances["road"].parameters == {"profile": "bump"}
    assert system.inputs == {("actuator", "u_v"): 0.0}
    assert set(system.connections) == set(sc.system.connections)  # the reversed one is oriented output -> input
    pd.testing.assert_frame_equal(Execution(system).run(1.0).data, _ours(sc.system, 1.0), check_exact=True)
    assert load_ssp(tmp_path / "system" / "rig.ssd").instances.keys() == system.instances.keys()


def test_time_functions_are_refused(tmp_path):
    with pytest.raises(InputError, match=r"actuator\.u_v: is a time function.*SSP holds no time functions"):
        write_ssp(load_scenario("actuator-open-loop").system, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_problems_of_the_system_are_refused(tmp_path):
    system = load_scenario("passive-bump").system
    system.instances["plant"].parameters.update(nope=1.0, n_sub=2.5)
    with pytest.raises(InputError) as err:
        write_ssp(system, tmp_path, name="a/b", stop_time=-1.0)
    text = str(err.value)
    assert "has no variable 'nope'" in text and "SSP name 'a/b'" in text and "stop time -1.0" in text
    system.instances["plant"].parameters.pop("nope")
    with pytest.raises(InputError, match=r"plant\.n_sub = 2\.5: needs a whole number"):
        write_ssp(system, tmp_path)
    assert list(tmp_path.iterdir()) == []


# --- malformed files: one InputError naming the file and the element ---------------------------


@pytest.fixture(scope="module")
def good_members(tmp_path_factory) -> dict[str, bytes]:
    path = write_ssp(load_scenario("passive-bump").system, tmp_path_factory.mktemp("good"), name="good")
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _pack(path: Path, members: dict[str, bytes], ssd=None, drop=(), files=None) -> Path:
    """A copy of the good archive with the SSD edited by ``ssd``, members dropped or replaced."""
    members = {**{n: d for n, d in members.items() if n not in drop}, **(files or {})}
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, ssd(data.decode()).encode() if ssd and name == "SystemStructure.ssd" else data)
    return path


def _edit(old: str, new: str):
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new)
    return edit


def _ssv(values: str) -> dict[str, bytes]:
    return {"resources/good.ssv": _parameter_file(values).encode()}


UNIT_A = '<ssc:Unit name="A">\n      <ssc:BaseUnit A="1" />\n    </ssc:Unit>'
MALFORMED = {
    "not a zip": (None, "not a zip archive"),
    "no ssd": ({"drop": ("SystemStructure.ssd",)}, "no SystemStructure.ssd at the root of the archive"),
    "broken xml": ({"ssd": _edit("</ssd:Elements>", "</ssd:Element>")},
                   "SystemStructure.ssd: not well-formed XML (mismatched tag: line"),
    "wrong root": ({"ssd": lambda t: "<SystemStructureDescription/>"},
                   "SystemStructure.ssd: root element is <SystemStructureDescription>"),
    "no source": ({"ssd": _edit(' source="resources/RoadProfile.fmu"', "")},
                  "SystemStructure.ssd: Component 'road': no 'source' attribute"),
    "missing fmu": ({"drop": ("resources/QuarterCarPlant.fmu",)},
                    "SystemStructure.ssd: Component 'plant': source 'resources/QuarterCarPlant.fmu' is not in the "
                    "archive"),
    "unknown component": ({"ssd": _edit('startElement="actuator"', 'startElement="ctrl"')},
                          "SystemStructure.ssd: Connection 3 (ctrl.F -> plant.F): no component 'ctrl'"),
    "unknown connector": ({"ssd": _edit('endConnector="F"', 'endConnector="G"')},
                          "SystemStructure.ssd: Connection 3 (actuator.F -> plant.G): component 'plant' has no "
                          "connector 'G'"),
    "output to output": ({"ssd": _edit('endElement="plant" endConnector="F"', 'endElement="plant" '
                                       'endConnector="x_cw"')},
                         "Connection 3 (actuator.F -> plant.x_cw): connects a output to a output"),
    "bad real": ({"ssd": _edit('<ssv:Real value="0.0" />', '<ssv:Real value="zero" />')},
                 "SystemStructure.ssd: Component 'actuator': ParameterBinding 1: ParameterValues: Parameter 'u_v': "
                 "ssv:Real value 'zero' is not a number"),
    "bad integer in the .ssv": ({"files": _ssv('<ssv:Parameter name="plant.n_sub"><ssv:Integer value="3.5"/>'
                                               '</ssv:Parameter>')},
                                "x.ssp: resources/good.ssv: Parameter 'plant.n_sub': ssv:Integer value '3.5' is not "
                                "a whole number"),
    "ssv names no component": ({"files": _ssv('<ssv:Parameter name="car.m_c"><ssv:Real value="1"/></ssv:Parameter>')},
                               "x.ssp: resources/good.ssv: Parameter 'car.m_c': no component 'car'"),
    "broken ssv": ({"files": {"resources/good.ssv": b"<ssv:ParameterSet"}},
                   "x.ssp: resources/good.ssv: not well-formed XML"),
    "missing ssv": ({"drop": ("resources/good.ssv",)},
                    "SystemStructure.ssd: System: ParameterBinding 1: source 'resources/good.ssv' is not in the "
                    "archive"),
    "unknown unit attribute": ({"ssd": _edit('<ssc:BaseUnit m="1" />', '<ssc:BaseUnit meter="1" />')},
                               "SystemStructure.ssd: Unit 'm': ssc:BaseUnit has an unknown attribute 'meter'"),
    "unknown unit element": ({"ssd": _edit(UNIT_A, UNIT_A.replace("ssc:Unit", "ssc:Unitt"))},
                             "SystemStructure.ssd: Units: unknown element <ssc:Unitt> (expected ssc:Unit)"),
    "undefined unit": ({"ssd": _edit('<ssc:Real unit="V" />', '<ssc:Real unit="Volt" />')},
                       "SystemStructure.ssd: Component 'actuator': Connector 'u_v': unit 'Volt' is not defined"),
    "connector without type": ({"ssd": _edit('<ssc:Real unit="V" />', "")},
                               "Component 'actuator': Connector 'u_v': no type element"),
    "bad step": ({"ssd": _edit('baseStepSize="0.001"', 'baseStepSize="fast"')},
                 "SystemStructure.ssd: DefaultExperiment: OSP annotation: osp:FixedStepAlgorithm baseStepSize 'fast'"),
    "nested system": ({"ssd": _edit("</ssd:Elements>", '<ssd:System name="sub"/></ssd:Elements>')},
                      "SystemStructure.ssd: Elements: <ssd:System> 'sub' is not supported"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_files_give_one_error_naming_file_and_element(tmp_path, good_members, case):
    spec, expected = MALFORMED[case]
    path = tmp_path / "x.ssp"
    if spec is None:
        path.write_text("SystemStructure.ssd, honestly", encoding="utf-8")
    else:
        _pack(path, good_members, **spec)
    with pytest.raises(InputError) as err:
        load_ssp(path)
    message = str(err.value)
    assert message.startswith(f"{path}: "), message
    assert expected in message, message


def test_a_file_with_three_problems_lists_all_three(tmp_path, good_members):
    def three(text: str) -> str:
        text = _edit('startElement="actuator"', 'startElement="ctrl"')(text)
        text = _edit(' source="resources/RoadProfile.fmu"', "")(text)
        return _edit('<ssv:Real value="0.0" />', '<ssv:Real value="zero" />')(text)

    path = _pack(tmp_path / "x.ssp", good_members, ssd=three)
    with pytest.raises(InputError) as err:
        load_ssp(path)
    lines = str(err.value).splitlines()
    assert len(lines) == 3, lines
    assert all(line.startswith(f"{path}: SystemStructure.ssd: ") for line in lines)
    assert any("Component 'road': no 'source'" in line for line in lines)
    assert any("Parameter 'u_v': ssv:Real value 'zero'" in line for line in lines)
    assert any("Connection 3 (ctrl.F -> plant.F): no component 'ctrl'" in line for line in lines)


def test_bare_ssd_problems_name_the_file(tmp_path):
    bad = tmp_path / "rig.ssd"
    bad.write_text(HAND_WRITTEN.replace("</Connections>", "</Connection>"), encoding="utf-8")
    with pytest.raises(InputError, match=rf"^{bad}: not well-formed XML"):
        load_ssp(bad)
    bad.write_text(HAND_WRITTEN, encoding="utf-8")  # no FMUs, no .ssv files beside it
    with pytest.raises(InputError) as err:
        load_ssp(bad)
    lines = str(err.value).splitlines()
    assert len(lines) == 5 and all(line.startswith(f"{bad}: Component '") for line in lines), lines
    with pytest.raises(InputError, match="no such file"):
        load_ssp(tmp_path / "missing.ssp")


def test_libcosim_and_our_jacobi_master_agree_from_t_0_on_the_closed_loop(tmp_path):
    """est-P1 for 60 s, every output of every FMU at every step from t = 0: bit for bit. The road moves at
    t = 0 (its velocity over the first step is -8.0e-5 m/s); the outputs at t = 0 depend on no input, so the
    order in which a host initialises the FMUs and passes their values on changes nothing."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    sc = load_scenario("est-P1")
    n = round(sc.stop_time / sc.system.step)
    assert n == 60000
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(str(write_ssp(sc.system, tmp_path, name="est-P1", stop_time=sc.stop_time)))
    obs = CosimObserver.create_time_series(buffer_size=n + 1)
    ex.add_observer(obs)
    series = []
    for inst in sc.system.instances:
        idx = ex.slave_index_from_instance_name(inst)
        for v in ex.slave_variables(idx):
            if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value:
                obs.start_time_series(idx, v.reference, CosimVariableType.REAL)
                series.append((inst, v.name.decode(), idx, v.reference))
    assert len(series) == 41
    assert ex.simulate_until(round(sc.stop_time * 1e9))
    ours = _ours(sc.system, sc.stop_time)
    assert ours["road.xd_g"].iloc[0] != 0.0 and ours["plant.F_dyn"].iloc[0] == 0.0  # at rest before the start
    for inst, name, idx, vr in series:
        _, steps0, head = obs.time_series_real_samples(idx, vr, 0, n + 1)  # libcosimpy: one sample less
        _, steps1, tail = obs.time_series_real_samples(idx, vr, 1, n)
        steps = np.r_[steps0, steps1[-1:]]
        got = np.r_[head, tail[-1:]]
        assert list(steps) == list(range(n + 1))
        np.testing.assert_array_equal(got, ours[f"{inst}.{name}"].to_numpy(), err_msg=f"{inst}.{name}")
