"""The FMI 3.0 co-simulation FMUs of ``fmus/fmi3/``: their model descriptions against the FMI 2 ones, the
runtime's FMI 3 face (``fmu_glue/fmi3_runtime.c``) in fmpy, fmusim and a plain C host with an empty
environment, and the master running them (docs/hosts.md, "FMI 3.0"). The face's answers to bad calls are
in tests/test_bad_input.py.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import foreign_build

from orchestrator.fmubuild.build import ROOT, SLAVES
from orchestrator.fmubuild.fmi3 import (
    PLATFORM,
    carries_runtime3,
    model_description,
    runtime3_version,
    slave_class,
)
from orchestrator.fmubuild.freshness import fmi3_problems

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="x86_64-linux runtime")]

FMUS2 = ROOT / "fmus"
FMUS3 = FMUS2 / "fmi3"
MODELS = [s.model for s in SLAVES]
FMUSIM = ROOT.parent / "shared" / "tools" / "fmusim" / "fmusim"
BARE = {"PATH": "/usr/bin:/bin"}
#: Constant inputs that make each FMU move (as tests/test_runtime.py drives them).
INPUTS = {
    "QuarterCarPlant": {"F": 500.0, "x_g": 0.01, "xd_g": 0.0},
    "LinearMotorActuator": {"u_v": 2.0},
    "RoadProfile": {},
    "SuspensionEstimator": {"xdd_c_meas": 0.3, "xdd_w_meas": -1.0, "x_cw_meas": 0.01, "i_act_meas": 0.5},
    "AdaptiveSuspensionController": {"x_cw_hat": 0.01, "xd_c_hat": 0.0, "x_wg_hat": 0.0, "xd_w_hat": 0.0,
                                     "F_dyn_hat": 200.0, "v_d_hat": 0.0, "x_cw_meas": 0.01},
}


def _md(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.fixture(scope="module")
def unzipped3(tmp_path_factory):
    """Every FMI 3 FMU extracted once, as it comes (nothing in it rewritten): model -> (folder,
    instantiationToken)."""
    base = tmp_path_factory.mktemp("fmi3")
    out = {}
    for model in MODELS:
        folder = base / model
        with zipfile.ZipFile(FMUS3 / f"{model}.fmu") as z:
            z.extractall(folder)
        token = _md(FMUS3 / f"{model}.fmu").get("instantiationToken")
        out[model] = (folder, token)
    return out


def test_fmus_fmi3_holds_five_fmi3_fmus_that_fmpy_validates_and_that_carry_this_runtime():
    from fmpy.validation import validate_fmu

    assert sorted(p.stem for p in FMUS3.glob("*.fmu")) == sorted(MODELS)
    for model in MODELS:
        path = FMUS3 / f"{model}.fmu"
        assert _md(path).get("fmiVersion") == "3.0"
        assert validate_fmu(str(path)) == [], model
        assert carries_runtime3(path) == runtime3_version(), model
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
        assert f"binaries/{PLATFORM}/{model}.so" in names and "documentation/index.html" in names
        assert not any(n.startswith("binaries/linux64/") for n in names)


def test_the_committed_fmi3_fmus_are_what_the_sources_build():
    for model in MODELS:
        assert fmi3_problems(FMUS3 / f"{model}.fmu") == [], model


@pytest.mark.parametrize("model", MODELS)
def test_every_fmi2_variable_is_in_the_fmi3_description_with_its_unit_range_start_and_text(model):
    """One source of truth: each FMI 2 scalar is an FMI 3 scalar with the same value reference, or an
    element of exactly one array (the damper table, a gain vector) whose start holds its start. The FMI 3
    starts are the declared floats exactly; pythonfmu writes 16 digits (a relative 1e-16 off)."""
    md2, md3 = _md(FMUS2 / f"{model}.fmu"), _md(FMUS3 / f"{model}.fmu")
    cs = md3.find("CoSimulation")
    assert cs.get("fixedInternalStepSize") == "0.001" and cs.get("canHandleVariableCommunicationStepSize") == "false"
    assert md3.get("instantiationToken") and md3.get("version") == md2.get("version")
    v3 = {v.get("name"): v for v in md3.find("ModelVariables")}
    assert [v.get("causality") for v in v3.values()].count("independent") == 1
    cls = slave_class(next(s.script for s in SLAVES if s.model == model), model)
    members = {m: a for a in cls.arrays for m in (a.members or (a.numbers_of,))}
    for sv in md2.iter("ScalarVariable"):
        name, typed = sv.get("name"), next(iter(sv))
        if name in members:
            a = members[name]
            arr = v3[a.name]
            starts = arr.get("start").split()
            assert arr.find("Dimension").get("start") == str(len(starts))
            if a.members:
                assert float(starts[a.members.index(name)]) == pytest.approx(float(typed.get("start")), rel=1e-15)
            else:
                assert [float(x) for x in starts] == [float(x) for x in typed.get("start").split()]
            continue
        v = v3[name]
        assert v.get("valueReference") == sv.get("valueReference"), name
        assert v.tag == {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}[typed.tag]
        for key in ("causality", "variability", "initial", "description"):
            assert v.get(key) == sv.get(key), (name, key)
        for key in ("unit", "min", "max"):
            assert (v.get(key) is None) == (typed.get(key) is None), (name, key)
            if typed.get(key) is not None:
                assert v.get(key) == typed.get(key) if key == "unit" else float(v.get(key)) == float(typed.get(key))
        if typed.get("start") is not None:
            start = v.find("Start").get("value") if v.tag == "String" else v.get("start")
            if v.tag == "Float64":
                assert float(start) == pytest.approx(float(typed.get("start")), rel=1e-15), name
                assert float(start) == float(next(x.start for x in cls.variables if x.name == name)), name
            else:
                assert start == typed.get("start"), name


def test_the_model_description_is_a_function_of_the_declarations():
    cls = slave_class("plant_fmu/slaves/quarter_car_plant.py", "QuarterCarPlant")
    xml = model_description(cls, "tok", "2000-01-01T00:00:00Z")
    assert xml == model_description(cls, "tok", "2000-01-01T00:00:00Z")
    root = ET.fromstring(xml)
    damper = next(v for v in root.find("ModelVariables") if v.get("name") == "damper_force")
    assert damper.tag == "Float64" and damper.get("unit") == "N" and damper.find("Dimension").get("start") == "11"


def _fmpy(path: Path, **kw):
    from fmpy import simulate_fmu

    return simulate_fmu(str(path), **kw)


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_fmpy_runs_each_fmi3_fmu_60_s_as_the_fmi2_one_with_its_defaults_and_at_1_ms(model):
    starts = INPUTS[model]
    for kw in ({}, {"output_interval": 1e-3}):
        r3 = _fmpy(FMUS3 / f"{model}.fmu", stop_time=60.0, start_values=starts, **kw)
        r2 = _fmpy(FMUS2 / f"{model}.fmu", stop_time=60.0, start_values=starts, **kw)
        assert r3.dtype.names == r2.dtype.names
        assert len(r3) == len(r2) > 900  # fmpy's default interval: 938 rows to 59.968 s, for FMI 2 alike
        if kw:
            assert len(r3) == 60001 and r3["time"][-1] == pytest.approx(60.0)
        for name in r2.dtype.names:
            np.testing.assert_array_equal(r3[name], r2[name], err_msg=f"{model}.{name} {kw}")
    if starts:
        outs = [n for n in r3.dtype.names if n != "time"]
        assert max(np.ptp(r3[n]) for n in outs) > 0.0  # something moved


def _fmusim(path: Path, out: Path, starts: dict) -> pd.DataFrame:
    cmd = [str(FMUSIM), "--interface-type", "cs", "--stop-time", "60", "--output-interval", "1e-3"]
    for k, v in starts.items():
        cmd += ["--start-value", k, repr(v)]
    proc = subprocess.run([*cmd, "--output-file", str(out), str(path)], capture_output=True, text=True, env=BARE,
                          timeout=600, cwd=out.parent)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return pd.read_csv(out)


@pytest.mark.slow
@pytest.mark.skipif(not FMUSIM.is_file(), reason="no ../shared/tools/fmusim")
@pytest.mark.parametrize("model", MODELS)
def test_fmusim_with_an_empty_environment_runs_each_fmi3_fmu_60_s_as_the_fmi2_one(model, tmp_path):
    """The Reference-FMUs simulator, a C host, under ``env -i PATH=/usr/bin:/bin``: the FMI 3 FMU's CSV
    equals the FMI 2 FMU's, value for value."""
    d3 = _fmusim(FMUS3 / f"{model}.fmu", tmp_path / "fmi3.csv", INPUTS[model])
    d2 = _fmusim(FMUS2 / f"{model}.fmu", tmp_path / "fmi2.csv", INPUTS[model])
    assert len(d3) == 60001 and list(d3.columns) == list(d2.columns)
    np.testing.assert_array_equal(d3.to_numpy(), d2.to_numpy())


@pytest.fixture(scope="module")
def host3(tmp_path_factory):
    build = foreign_build()
    out = tmp_path_factory.mktemp("host3") / "host3"
    cc = os.environ.get("CC") or shutil.which("cc")
    subprocess.run([cc, *build.WARNINGS, "-Werror", "-O2", "-I", str(build.fmi2_headers()),
                    str(Path(build.HERE) / "host3.c"), "-o", str(out), "-ldl", "-lm"], check=True)
    return build, out


def _vr(folder: Path, name: str) -> int:
    md = ET.parse(folder / "modelDescription.xml").getroot()
    return int(next(v for v in md.find("ModelVariables") if v.get("name") == name).get("valueReference"))


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_a_plain_c_host_with_an_empty_environment_runs_each_fmi3_fmu_as_the_fmi2_host(host3, unzipped3, model,
                                                                                     tmp_path):
    """``env -i PATH=/usr/bin:/bin host3 ...`` (tests/foreign/host3.c) for 60 s at 1 ms equals the FMI 2 C host
    (host.c) making the same calls on the FMI 2 FMU, bit for bit."""
    from fmpy import extract, read_model_description

    build, exe = host3
    folder, token = unzipped3[model]
    md3 = ET.parse(folder / "modelDescription.xml").getroot()
    outs = [v.get("name") for v in md3.find("ModelVariables") if v.get("causality") == "output"]
    cmd = [str(exe), str(folder), model, token, "60.0", "0.001"]
    for k, v in INPUTS[model].items():
        cmd += ["--in", f"{_vr(folder, k)}={v!r}"]
    for n in outs:
        cmd += ["--out", f"{_vr(folder, n)}={n}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=BARE, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ours = pd.read_csv(io.StringIO(proc.stdout))
    host2 = build.compile_host(tmp_path)
    f2 = Path(extract(str(FMUS2 / f"{model}.fmu"), str(tmp_path / "fmi2")))
    md2 = read_model_description(str(FMUS2 / f"{model}.fmu"))
    theirs = build.host_command(host2, f2, md2, 60.0, 1e-3, outputs=outs, inputs=INPUTS[model])
    proc2 = subprocess.run(theirs, capture_output=True, text=True, timeout=600, env=BARE)  # the same BLAS kernel
    assert proc2.returncode == 0, proc2.stderr[-3000:]
    ref = pd.read_csv(io.StringIO(proc2.stdout))
    assert ours.shape == (60001, len(outs) + 1)
    np.testing.assert_array_equal(ours.to_numpy(), ref.to_numpy())


def test_suspension_run_with_fmi3_equals_the_fmi2_run_bit_for_bit(tmp_path):
    """The closed loop with the estimator on P1 (5 s): the FMI 3 bundle's CSV is the FMI 2 bundle's, byte for
    byte, and the sidecar names the FMI 3 files."""
    import json

    exe = Path(sys.executable).with_name("suspension")
    runs = {}
    for fmi in ("2", "3"):
        out = tmp_path / fmi
        proc = subprocess.run([str(exe), "run", "est-P1", "--fmi", fmi, "--stop-time", "5", "--out", str(out)],
                              capture_output=True, text=True, timeout=600,
                              env={k: v for k, v in os.environ.items() if k != "SUSPENSION_FMI"})
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[fmi] = ((out / "est-P1.csv").read_bytes(), json.loads((out / "est-P1.csv.json").read_text()))
    assert runs["3"][0] == runs["2"][0]
    fmus3 = runs["3"][1]["fmus"]
    assert {v["fmi_version"] for v in fmus3.values()} == {"3.0"}
    assert all(Path(v["file"]).parent.name == "fmi3" for v in fmus3.values())
    assert runs["3"][1]["master_loop"] == runs["2"][1]["master_loop"]


def test_an_fmi2_name_of_an_array_element_sets_that_element_of_the_fmi3_array(monkeypatch):
    """``controller.k_lqr_1`` (a sweep's axis, a ``--set``) is ``k_lqr[1]`` of the FMI 3 controller: the same
    controller demand as on the FMI 2 FMU, and another one than without it."""
    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import load_scenario

    def demand(fmi: str, k1: float | None) -> pd.DataFrame:
        monkeypatch.setenv("SUSPENSION_FMI", fmi)
        sc = load_scenario("ideal-bump", stop_time=2.0)
        assert Path(sc.system.instances["controller"].fmu).parent.name == ("fmi3" if fmi == "3" else "fmus")
        sc.system.instances["controller"].parameters.update({"law": "lqr", "gain_set": "custom"})
        if k1 is not None:
            sc.system.instances["controller"].parameters["k_lqr_1"] = k1
        return Execution(sc.system, record=["controller.F_des"]).run(2.0).data

    three = demand("3", -9000.0)
    np.testing.assert_array_equal(three.to_numpy(), demand("2", -9000.0).to_numpy())
    assert np.ptp(three["controller.F_des"]) > 0
    assert not np.array_equal(three.to_numpy(), demand("3", None).to_numpy())


# --- SSP, OSP and the container with the FMI 3 FMUs ---------------------------------------------------------

def _cli(*args: str, cwd: Path, env_fmi: str | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "SUSPENSION_FMI"}
    if env_fmi:
        env["SUSPENSION_FMI"] = env_fmi
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          timeout=900, cwd=cwd, env=env)


@pytest.fixture(scope="module")
def ssp3(tmp_path_factory):
    """``suspension export est-bump --format ssp --fmi 3``."""
    out = tmp_path_factory.mktemp("ssp3")
    proc = _cli("export", "est-bump", "--format", "ssp", "--fmi", "3", "--out", str(out), cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"wrote {out / 'est-bump.ssp'}" in proc.stdout and "FMI 3.0 FMUs" in proc.stdout
    return out / "est-bump.ssp"


def test_an_ssp_export_with_fmi3_packs_the_fmi3_fmus_as_ssp_1_0(ssp3):
    """Every component's FMU is the committed FMI 3 one, byte for byte; the scalars bind as SSP 1.0 (est-bump sets
    no array), the units are declared."""
    from orchestrator.cosim.exchange.ssp import SSC, SSD

    with zipfile.ZipFile(ssp3) as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
        fmus = {n: z.read(n) for n in z.namelist() if n.endswith(".fmu")}
    assert ssd.get("version") == "1.0"
    comps = list(ssd.iter(f"{{{SSD}}}Component"))
    assert len(comps) == 5 and len(fmus) == 5
    for comp in comps:
        data = fmus[comp.get("source")]
        model = Path(comp.get("source")).stem
        assert data == (FMUS3 / f"{model}.fmu").read_bytes(), model
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            assert b'fmiVersion="3.0"' in z.read("modelDescription.xml")
    assert {u.get("name") for u in ssd.iter(f"{{{SSC}}}Unit")} >= {"m", "m/s", "N"}


def test_our_master_runs_the_fmi3_ssp_as_suspension_run_with_fmi3_bit_for_bit(ssp3, tmp_path):
    """``suspension run est-bump.ssp`` (an SSP says no algorithm: Jacobi, as libcosim reads it) writes the CSV of
    ``suspension run est-bump --fmi 3 --algorithm jacobi`` byte for byte; loaded with the scenario's algorithm
    and order, the SSP's system gives ``suspension run est-bump --fmi 3``'s signals bit for bit."""
    from orchestrator.cosim.exchange.ssp import load_ssp
    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import load_scenario

    a = _cli("run", str(ssp3), "--out", str(tmp_path / "ssp"), cwd=tmp_path)
    b = _cli("run", "est-bump", "--fmi", "3", "--algorithm", "jacobi", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert a.returncode == 0 and b.returncode == 0, a.stderr[-2000:] + b.stderr[-2000:]
    ran = (tmp_path / "ssp" / "est-bump.csv").read_bytes()
    assert ran == (tmp_path / "run" / "est-bump.csv").read_bytes() and len(ran.splitlines()) == 3002
    loaded = load_ssp(ssp3)
    assert {Path(i.fmu).parent.parent.name for i in loaded.instances.values()} != {"fmus"}  # the SSP's own copies
    scenario = load_scenario(str(ROOT / "orchestrator" / "data" / "scenarios" / "est-bump.json"))
    loaded.algorithm, loaded.order = scenario.system.algorithm, scenario.system.order
    c = _cli("run", "est-bump", "--fmi", "3", "--out", str(tmp_path / "gs"), cwd=tmp_path)
    assert c.returncode == 0, c.stderr[-2000:]
    gs = pd.read_csv(tmp_path / "gs" / "est-bump.csv")
    ours = Execution(loaded).run(3.0).data
    assert list(ours.columns) == list(gs.columns)
    np.testing.assert_array_equal(ours.to_numpy(), gs.to_numpy())
    assert not np.array_equal(ours["plant.x_cw"], pd.read_csv(tmp_path / "run" / "est-bump.csv")["plant.x_cw"])


def test_an_fmi3_array_parameter_travels_as_an_ssp_2_0_array_and_reaches_the_fmu(monkeypatch, tmp_path):
    """SSP 1.0 cannot bind an element of an FMI 3 array (a parameter name must match one variable, ssv:Real holds
    one xs:double): ``controller.k_lqr_1`` (the FMI 2 name of ``k_lqr[1]``) and a whole ``plant.damper_force`` are
    written as SSP 2.0 array parameters (the whole array, ssc:Dimension of its size); load_ssp reads them back as
    the arrays' values and our master's run of it is the run of the original system, bit for bit."""
    from orchestrator.cosim.exchange.ssp import SSC, SSD, SSV, load_ssp, write_ssp
    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import load_scenario

    monkeypatch.setenv("SUSPENSION_FMI", "3")
    sc = load_scenario("ideal-bump", stop_time=1.0)
    table = [-720.0, -450.0, -225.0, -90.0, -45.0, 0.0, 40.0, 75.0, 160.0, 300.0, 500.0]
    sc.system.instances["controller"].parameters.update({"law": "lqr", "gain_set": "custom", "k_lqr_1": -9000.0})
    sc.system.instances["plant"].parameters["damper_force"] = " ".join(map(repr, table))
    path = write_ssp(sc.system, tmp_path, name="arrays", stop_time=1.0)
    with zipfile.ZipFile(path) as z:
        ssd, ssv = ET.fromstring(z.read("SystemStructure.ssd")), ET.fromstring(z.read("resources/arrays.ssv"))
    assert ssd.get("version") == "2.0" and ssv.get("version") == "2.0"
    params = {p.get("name"): p for p in ssv.iter(f"{{{SSV}}}Parameter")}
    assert "controller.k_lqr_1" not in params
    k = params["controller.k_lqr"]
    values = [float(x) for x in k.find(f"{{{SSV}}}Real").get("value").split()]
    assert k.find(f"{{{SSC}}}Dimension").get("size") == "4" and len(values) == 4 and values[0] == -9000.0
    md = ET.fromstring(zipfile.ZipFile(FMUS3 / "AdaptiveSuspensionController.fmu").read("modelDescription.xml"))
    start = next(v for v in md.find("ModelVariables") if v.get("name") == "k_lqr").get("start").split()
    assert values[1:] == [float(x) for x in start[1:]]  # the others at the FMU's start values
    assert [float(x) for x in params["plant.damper_force"].find(f"{{{SSV}}}Real").get("value").split()] == table
    connectors = {c.get("name"): c for c in ssd.iter(f"{{{SSD}}}Connector")}
    assert connectors["k_lqr"].find(f"{{{SSC}}}Dimension").get("size") == "4" and "k_lqr_1" not in connectors
    loaded = load_ssp(path)
    assert loaded.instances["controller"].parameters["k_lqr"] == values
    assert loaded.instances["plant"].parameters["damper_force"] == table
    loaded.algorithm, loaded.order = sc.system.algorithm, sc.system.order
    ran = Execution(loaded).run(1.0).data
    pd.testing.assert_frame_equal(ran, Execution(sc.system).run(1.0).data, check_exact=True)
    default = load_scenario("ideal-bump", stop_time=1.0)
    default.system.instances["controller"].parameters.update({"law": "lqr", "gain_set": "custom"})
    assert not np.array_equal(ran["controller.F_des"], Execution(default.system).run(1.0).data["controller.F_des"])
    bad = ET.tostring(ssv).replace(b'size="4"', b'size="5"')
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "p.ssv").write_bytes(bad)
    from orchestrator.cosim.exchange.ssp.archive import Source
    from orchestrator.cosim.exchange.ssp.parameters import _read_parameter_set

    src = Source.__new__(Source)
    src.problems = []
    _read_parameter_set(ET.fromstring(bad), "p.ssv", src, {})
    assert any("holds 4 values, its ssc:Dimension says 5" in p for p in src.problems), src.problems


def test_libcosim_refuses_the_fmi3_ssp_and_an_osp_export_with_fmi3_is_refused_naming_why(ssp3, tmp_path):
    """libcosim (libcosimpy 0.0.6) loads no FMI 3 FMU: the SSP of the FMI 3 FMUs gives "Unsupported FMI version";
    so ``export --format osp --fmi 3`` (a structure for libcosim) is refused in one line, exit 2, nothing written."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    with pytest.raises(AssertionError):
        CosimExecution.from_ssp_file(str(ssp3))
    assert "Unsupported FMI version" in get_last_error_message()
    for env, args in ((None, ["--fmi", "3"]), ("3", [])):
        proc = _cli("export", "est-bump", "--format", "osp", *args, "--out", str(tmp_path / "osp"), cwd=tmp_path,
                    env_fmi=env)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert "libcosim, which loads FMI 1.0 and 2.0 FMUs only" in proc.stderr
        assert "--format ssp --fmi 3" in proc.stderr
        assert not (tmp_path / "osp").exists()
    proc = _cli("export", "est-bump", "--format", "ssp", "--embed-fmi", "3", "--out", str(tmp_path / "e"), cwd=tmp_path)
    assert proc.returncode == 2 and "--embed-fmi 3: only for --format fmu" in proc.stderr


@pytest.fixture(scope="module")
def container3(tmp_path_factory):
    """``suspension export est-bump --format fmu --fmi 3`` (the FMI 3 FMUs inside), ``--embed-fmi 2`` (the FMI 2
    FMUs inside) and ``--fmi 2 --embed-fmi 3`` (an FMI 2 container of the FMI 3 FMUs)."""
    pytest.importorskip("fmu_manipulation_toolbox")
    out = tmp_path_factory.mktemp("container3")
    for folder, outside, inside in (("fmi3", "3", "3"), ("fmi2-inside", "3", "2"), ("fmi2-outside", "2", "3")):
        proc = _cli("export", "est-bump", "--format", "fmu", "--fmi", outside, "--embed-fmi", inside,
                    "--out", str(out / folder), cwd=ROOT)
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert f"(FMI {outside}.0 container of 5 FMI {inside}.0 FMUs" in proc.stdout, proc.stdout
    return out


def _embedded_versions(fmu: Path) -> dict[str, str]:
    """Each embedded FMU's FMI version as the container's container.txt names it."""
    with zipfile.ZipFile(fmu) as z:
        lines = z.read("resources/container.txt").decode().splitlines()
        count = int(lines[lines.index("# NB of embedded FMU's") + 1].split()[0])
        start = lines.index("# NB of embedded FMU's") + 2
    return dict(lines[start + 3 * k].split()[:2] for k in range(count))


def test_the_container_with_fmi3_embeds_the_fmi3_fmus_and_runs_as_our_master_bit_for_bit(container3):
    """The toolbox 2.0 embeds FMI 3 FMUs (its container.txt names each FMU's version; its runtime maps the fmi3
    functions): the container of est-bump with ``--fmi 3`` holds the five FMI 3 FMUs and, in fmpy at 1 ms, gives
    every output of ``suspension run est-bump --fmi 3`` bit for bit; so does the FMI 2 container of the same FMUs
    (``--fmi 2 --embed-fmi 3``); fmpy validates both."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    from orchestrator.cosim.scenarios import load_scenario, run_scenario

    fmu, outside = container3 / "fmi3" / "est-bump.fmu", container3 / "fmi2-outside" / "est-bump.fmu"
    for path in (fmu, outside):
        assert set(_embedded_versions(path).values()) == {"3"} and len(_embedded_versions(path)) == 5
        assert validate_fmu(str(path)) == []
    assert set(_embedded_versions(container3 / "fmi2-inside" / "est-bump.fmu").values()) == {"2"}
    assert _md(outside).get("fmiVersion") == "2.0" and _md(fmu).get("fmiVersion") == "3.0"
    old = os.environ.get("SUSPENSION_FMI")
    os.environ["SUSPENSION_FMI"] = "3"
    try:
        sc = load_scenario("est-bump")
        assert all(Path(i.fmu).parent.name == "fmi3" for i in sc.system.instances.values())
        ours = run_scenario(sc).data
    finally:
        os.environ.pop("SUSPENSION_FMI") if old is None else os.environ.__setitem__("SUSPENSION_FMI", old)
    columns = [c for c in ours.columns if c != "time"]
    assert len(columns) == 41
    for path in (fmu, outside):
        result = simulate_fmu(str(path), stop_time=3.0, output_interval=1e-3, output=columns)
        assert len(result) == len(ours) == 3001
        for c in columns:
            np.testing.assert_array_equal(result[c], ours[c].to_numpy(), err_msg=f"{path.parent.name}: {c}")


def test_a_container_of_fmi3_fmus_that_would_set_an_array_is_refused_before_anything_is_written(tmp_path):
    pytest.importorskip("fmu_manipulation_toolbox")
    proc = _cli("export", "ideal-bump", "--format", "fmu", "--fmi", "3", "--set", "controller.gain_set=custom",
                "--set", "controller.k_lqr_1=-9000", "--out", str(tmp_path / "c"), cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "controller.k_lqr_1: sets the FMI 3 array k_lqr of AdaptiveSuspensionController.fmu" in proc.stderr
    assert "--embed-fmi 2" in proc.stderr and not (tmp_path / "c").exists()
