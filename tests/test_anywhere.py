"""The FMUs where nothing was prepared: hosts started with an empty environment, FMUs that hold no
path of the machine that built them, and self-contained FMUs (FMI 2 and FMI 3) on a machine whose every
Python is hidden (docs/hosts.md, "Which runtime").

The committed FMUs run as they are: no record rewritten, no variable set. The C hosts are this
suite's own (tests/foreign/host.c), the FMI Compliance Checker and the Reference-FMUs' fmusim
(``../shared/tools``).
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import foreign_build

from orchestrator.fmubuild.build import ROOT, SLAVES
from orchestrator.fmubuild.runtime import RECORD, REQUIRES

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="linux64 runtime")]

FMUS = ROOT / "fmus"
FMUS3 = FMUS / "fmi3"
MODELS = [s.model for s in SLAVES]
BARE = {"PATH": "/usr/bin:/bin"}
CHECKER = ROOT.parent / "shared" / "tools" / "fmuchk" / "fmuCheck.linux64"
FMUSIM = ROOT.parent / "shared" / "tools" / "fmusim" / "fmusim"
#: The constant inputs the C host sets (tests/test_runtime.py has the same).
INPUTS = {
    "QuarterCarPlant": {"F": 500.0, "x_g": 0.01, "xd_g": 0.0},
    "LinearMotorActuator": {"u_v": 2.0},
    "RoadProfile": {},
    "SuspensionEstimator": {"xdd_c_meas": 0.3, "xdd_w_meas": -1.0, "x_cw_meas": 0.01, "i_act_meas": 0.5},
    "AdaptiveSuspensionController": {"x_cw_hat": 0.01, "xd_c_hat": 0.0, "x_wg_hat": 0.0, "xd_w_hat": 0.0,
                                     "F_dyn_hat": 200.0, "v_d_hat": 0.0, "x_cw_meas": 0.01},
}


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    build = foreign_build()
    return build, build.compile_host(tmp_path_factory.mktemp("host"))


def _extract(fmu: Path, folder: Path):
    from fmpy import extract, read_model_description

    return Path(extract(str(fmu), str(folder))), read_model_description(str(fmu))


def _outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def _csv(text: str) -> np.ndarray:
    return np.loadtxt(text.splitlines()[1:], delimiter=",", ndmin=2)


def _fmpy_rows(folder: Path, md, stop: float, inputs: dict) -> np.ndarray:
    """fmpy's FMU2Slave making the C host's calls: rows of time and every Real output, each step."""
    from fmpy.fmi2 import FMU2Slave

    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs, ins = [vr[n] for n in _outputs(md)], [vr[n] for n in inputs]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setupExperiment(startTime=0.0, stopTime=stop)
    if ins:
        s.setReal(ins, list(inputs.values()))
    s.enterInitializationMode()
    s.exitInitializationMode()
    n_steps = round(stop / 1e-3)
    rows = np.empty((n_steps + 1, len(outs) + 1))
    for n in range(n_steps + 1):
        rows[n, 0], rows[n, 1:] = n * 1e-3, s.getReal(outs)
        if n == n_steps:
            break
        if ins:
            s.setReal(ins, list(inputs.values()))
        s.doStep(n * 1e-3, 1e-3)
    s.terminate()
    s.freeInstance()
    return rows


def _quote(path: Path) -> str:
    """A path as a file URI path: every byte but unreserved ones percent-escaped (the space, 'Ä')."""
    keep = b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-._~/"
    return "".join(chr(b) if b in keep else f"%{b:02X}" for b in str(path).encode())


# --- the committed FMUs where nothing is set up -------------------------------------------------

def test_the_committed_fmus_need_no_execution_tool_and_say_what_they_require():
    """FMI 2 and FMI 3 alike: no tool runs beside the FMU (FMI 3.0 2.5.4: needsExecutionTool for an FMU
    that depends on services of an external tool); the FMI 3 FMU documents the CPython it loads, an
    external resource (2.5.1), in documentation/externalDependencies.txt."""
    from orchestrator.fmubuild.documentation import EXTERNAL_DEPENDENCIES, external_dependencies

    for model in MODELS:
        for fmu in (FMUS / f"{model}.fmu", FMUS3 / f"{model}.fmu"):
            with zipfile.ZipFile(fmu) as z:
                assert 'needsExecutionTool="false"' in z.read("modelDescription.xml").decode(), fmu
                record = z.read(f"resources/{RECORD}").decode().splitlines()
                assert [line.split("=")[0] for line in record] == ["guid", "python"], record  # no path
                assert z.read(f"resources/{REQUIRES}") == b"", fmu  # the FMU side: the standard library only
        with zipfile.ZipFile(FMUS3 / f"{model}.fmu") as z:
            assert z.read(EXTERNAL_DEPENDENCIES) == external_dependencies(False)
            assert b"CPython 3.10 or later" in z.read(EXTERNAL_DEPENDENCIES)


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_a_bare_c_host_runs_each_fmu_from_every_uri_form_and_returns_from_main(foreign, model, tmp_path):
    """``env -i PATH=/usr/bin:/bin``, the FMU in a folder whose path has a space and a non-ASCII
    letter, its resources given as file:///p, file:/p and file://localhost/p, percent-escaped:
    each run exits 0 from main with the same numbers, those of fmpy making the same calls."""
    build, host = foreign
    folder, md = _extract(FMUS / f"{model}.fmu", tmp_path / "an FMU folder, Äußeres" / model)
    res = _quote(folder / "resources")
    runs = []
    for uri in (f"file://{res}", f"file:{res}", f"file://localhost{res}"):
        cmd = build.host_command(host, folder, md, 1.0, 1e-3, outputs=_outputs(md), inputs=INPUTS[model],
                                 resources=uri)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=BARE, timeout=600)
        assert proc.returncode == 0, (uri, proc.stderr[-2000:])
        assert "[fmi2Error]" not in proc.stderr and "[fmi2Warning]" not in proc.stderr, proc.stderr[-2000:]
        runs.append(proc.stdout)
    assert runs[0] == runs[1] == runs[2]
    np.testing.assert_array_equal(_csv(runs[0]), _fmpy_rows(folder, md, 1.0, INPUTS[model]))


def _tool(path: Path) -> Path:
    if not os.access(path, os.X_OK):
        pytest.skip(f"{path} is not there")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_the_fmi_compliance_checker_and_fmusim_simulate_each_committed_fmu_without_an_error(model, tmp_path):
    checker, fmusim = _tool(CHECKER), _tool(FMUSIM)
    fmu = FMUS / f"{model}.fmu"
    proc = subprocess.run([str(checker), "-h", "1e-3", "-s", "1", "-o", str(tmp_path / "chk.csv"), str(fmu)],
                          capture_output=True, text=True, env=BARE, timeout=600, cwd=tmp_path)
    said = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "Simulation finished successfully at time 1" in said, said[-3000:]
    assert "\t0 Error(s)" in said and "\t0 warning(s) and error(s)" in said, said[-3000:]  # FMU reported none
    proc = subprocess.run([str(fmusim), "--interface-type", "cs", "--stop-time", "1", "--output-interval", "1e-3",
                           "--output-file", str(tmp_path / "sim.csv"), str(fmu)], capture_output=True, text=True,
                          env=BARE, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0 and "error" not in (proc.stdout + proc.stderr).lower(), proc.stderr[-3000:]
    assert len((tmp_path / "sim.csv").read_text().splitlines()) == 1002  # header and t = 0 ... 1 s


# --- no path of the build machine -----------------------------------------------------------------

def _build_paths() -> list[bytes]:
    """The folders of this machine that name its build: home, venv, checkout, the interpreter's
    installation and pyenv's root."""
    from orchestrator.fmubuild.selfcontained import build_paths

    return [p.encode() for p in build_paths()]


def _members(data: bytes, name: str):
    """Every file inside a zip (FMUs inside a wheel included), as (name, bytes)."""
    import io

    with zipfile.ZipFile(io.BytesIO(data)) as z:
        for info in z.infolist():
            content = z.read(info)
            yield f"{name}!{info.filename}", content
            if info.filename.endswith((".fmu", ".zip", ".whl")):
                yield from _members(content, f"{name}!{info.filename}")


def _named_paths(archive: Path) -> list[str]:
    paths = _build_paths()
    return [f"{member}: {p.decode()}" for member, content in _members(archive.read_bytes(), archive.name)
            for p in paths if p in content]


def test_no_committed_fmu_names_a_folder_of_the_build_machine():
    assert all(p != b"/" for p in _build_paths())
    for model in MODELS:
        assert _named_paths(FMUS / f"{model}.fmu") == [], model


@pytest.mark.slow
def test_neither_does_the_wheel(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--wheel", "--outdir", str(tmp_path),
                           str(ROOT)], capture_output=True, text=True, timeout=900, cwd=tmp_path)
    shutil.rmtree(ROOT / "build", ignore_errors=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = tmp_path.glob("*.whl")
    named = _named_paths(wheel)
    assert named == [], named
    with zipfile.ZipFile(wheel) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
    assert sorted(fmus) == sorted([f"orchestrator/fmus/{m}.fmu" for m in MODELS]
                                  + [f"orchestrator/fmus/fmi3/{m}.fmu" for m in MODELS])


def test_the_compiled_modules_have_no_run_path_and_keep_their_abi3_twin():
    from orchestrator.fmubuild import elf

    for model in MODELS:
        with zipfile.ZipFile(FMUS / f"{model}.fmu") as z:
            binaries = {n: z.read(n) for n in z.namelist() if "/_native/" in n and n.endswith(".so")}
        assert binaries and any(".abi3." in n for n in binaries), model
        for name, data in binaries.items():
            assert elf.run_path(data) == [], name


# --- self-contained FMUs ---------------------------------------------------------------------------

def _stdlib_only() -> bool:
    return all(not zipfile.ZipFile(FMUS / f"{m}.fmu").read(f"resources/{REQUIRES}").split() for m in MODELS)


def _hiding_env(tmp_path: Path) -> dict[str, str]:
    """The environment of ``HIDE_AND_RUN``: every Python installation of this machine, files and folders, to
    be covered by an empty file or folder in a mount namespace of its own (skipped without root and
    ``unshare --mount``)."""
    if os.geteuid() != 0 or shutil.which("unshare") is None or \
            subprocess.run(["unshare", "--mount", "true"], capture_output=True).returncode != 0:
        pytest.skip("needs root and unshare --mount (a mount namespace) to hide the machine's Pythons")
    files, folders = _pythons_of_this_machine()
    assert files and folders
    empty_file, empty_dir = tmp_path / "empty", tmp_path / "empty-dir"
    empty_file.write_bytes(b"")
    empty_dir.mkdir()
    return {**BARE, "HIDE_FILES": " ".join(files), "HIDE_DIRS": " ".join(folders), "EMPTY_FILE": str(empty_file),
            "EMPTY_DIR": str(empty_dir)}


def _copied_self_contained(tmp_path_factory, fmi: int) -> Path:
    """``suspension fmus [--fmi 3] --copy DIR --self-contained``: the five FMUs of that FMI version, each
    carrying this interpreter (skipped where this interpreter cannot be carried)."""
    from orchestrator.fmubuild.selfcontained import self_contained_problem

    problem = self_contained_problem()
    if problem:
        pytest.skip(problem)
    if not _stdlib_only():
        pytest.skip("the FMUs still import numpy: a self-contained FMU carries the standard library only")
    out = tmp_path_factory.mktemp(f"self-contained{fmi}")
    env = {k: v for k, v in os.environ.items() if k not in ("SUSPENSION_FMU_DIR", "SUSPENSION_FMI")}
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "fmus", "--fmi", str(fmi), "--copy", str(out),
                           "--self-contained"], capture_output=True, text=True, timeout=1800, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "copied 5 FMUs" in proc.stdout and "each carrying its Python" in proc.stdout
    assert ("/fmi3/" in proc.stdout) == (fmi == 3)  # the FMUs of that version were listed and copied
    return out


@pytest.fixture(scope="module")
def self_contained(tmp_path_factory):
    """The five FMI 2 FMUs, each carrying this interpreter."""
    return _copied_self_contained(tmp_path_factory, 2)


def test_a_self_contained_fmu_carries_its_interpreter_and_nothing_of_the_build_machine(self_contained):
    from orchestrator.fmubuild import elf
    from orchestrator.fmubuild.selfcontained import GLIBC

    version = "{}.{}".format(*sys.version_info[:2])
    for model in MODELS:
        fmu = self_contained / f"{model}.fmu"
        assert fmu.stat().st_size <= 15 * 2**20, (model, fmu.stat().st_size)
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            assert 'needsExecutionTool="false"' in z.read("modelDescription.xml").decode()
            record = z.read(f"resources/{RECORD}").decode()
            assert f"carried=python/lib/libpython{version}.so.1.0" in record.splitlines()
            carried = {n: z.read(n) for n in names if n.startswith("resources/python/")}
        assert f"resources/python/lib/python{version.replace('.', '')}.zip" in carried
        assert any(n.endswith(f"/lib-dynload/math.cpython-{version.replace('.', '')}-x86_64-linux-gnu.so")
                   for n in carried), sorted(carried)
        elves = {n: d for n, d in carried.items() if d[:4] == b"\x7fELF"}
        shipped = {n.rpartition("/")[2] for n in elves}
        for name, data in elves.items():
            assert elf.run_path(data) == [] and set(elf.needed(data)) <= GLIBC | shipped, name
        assert _named_paths(fmu) == [], model


def _pythons_of_this_machine() -> tuple[list[str], list[str]]:
    """Every Python installation here, as files (interpreters, libpython) and folders (standard
    libraries, pyenv, this venv) to hide."""
    files: set[str] = set()
    for pattern in ("/usr/bin/python3*", "/usr/local/bin/python*", "/usr/lib/x86_64-linux-gnu/libpython*",
                    "/opt/*/bin/python*", "/opt/*/*/bin/python*"):
        files.update(os.path.realpath(p) for p in glob.glob(pattern) if os.path.isfile(os.path.realpath(p)))
    folders: set[str] = set(glob.glob("/usr/lib/python3*") + glob.glob("/usr/local/lib/python3*"))
    import pwd

    home = pwd.getpwuid(os.getuid()).pw_dir
    pyenv = os.environ.get("PYENV_ROOT") or os.path.join(home, ".pyenv")
    folders.update(p for p in (pyenv, os.path.join(home, ".local/share/uv"), sys.prefix, sys.base_prefix)
                   if os.path.isdir(p) and p != "/usr" and p != "/usr/local")
    folders = {os.path.realpath(f) for f in folders if os.path.isdir(f)}
    top = [f for f in folders if not any(f.startswith(g + "/") for g in folders)]  # one mount over pyenv is enough
    return sorted(f for f in files if not any(f.startswith(g + "/") for g in top)), sorted(top)


HIDE_AND_RUN = r"""
set -e
for f in $HIDE_FILES; do mount --bind "$EMPTY_FILE" "$f"; done
for d in $HIDE_DIRS; do mount --bind "$EMPTY_DIR" "$d"; done
set +e
ran=0
for exe in python3 python3.11 python3.12 python3.13 python3.10 $HIDE_FILES; do
    case "$exe" in *libpython*) continue;; esac
    if env -i PATH=/usr/bin:/bin:/usr/local/bin "$exe" -c 'print(12345)' 2>/dev/null | grep -q 12345; then
        echo "a Python ran: $exe"; ran=1
    fi
done
echo "pythons that ran: $ran"
exec "$@"
"""


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_with_every_python_hidden_each_self_contained_fmu_runs_60_s_in_three_c_hosts(foreign, self_contained, model,
                                                                                   tmp_path):
    """In a mount namespace where an empty file or folder lies over every Python installation of the
    machine (and a check shows that no python3 runs there), the C host, the FMI Compliance Checker
    and fmusim run the self-contained FMU for 60 s; its numbers are those of the ordinary FMU in
    fmpy (the C host's bit for bit, the other two's to their 16 printed digits)."""
    checker, fmusim = _tool(CHECKER), _tool(FMUSIM)
    build, host = foreign
    env = _hiding_env(tmp_path)
    fmu = self_contained / f"{model}.fmu"
    folder, md = _extract(fmu, tmp_path / "sc")
    ordinary, _ = _extract(FMUS / f"{model}.fmu", tmp_path / "ordinary")

    def hidden(*cmd: str) -> subprocess.CompletedProcess:
        proc = subprocess.run(["unshare", "--mount", "sh", "-c", HIDE_AND_RUN, "hide", *cmd], capture_output=True,
                              text=True, env=env, timeout=1200, cwd=tmp_path)
        assert "pythons that ran: 0" in proc.stdout, proc.stdout[:2000]
        proc.stdout = proc.stdout[proc.stdout.index("pythons that ran: 0") + len("pythons that ran: 0\n"):]
        return proc

    cmd = build.host_command(host, folder, md, 60.0, 1e-3, outputs=_outputs(md), inputs=INPUTS[model], log=True)
    proc = hidden(*cmd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "from the FMU's own (resources/python/lib/libpython" in proc.stderr
    np.testing.assert_array_equal(_csv(proc.stdout), _fmpy_rows(ordinary, md, 60.0, INPUTS[model]))

    free = _fmpy_rows(ordinary, md, 60.0, {})  # the checker and fmusim set no input
    names = _outputs(md)
    # the checker adds up its time and steps while it is below the stop time: after 60 000 steps of
    # 1 ms the sum is 59.99999999995 s, so "-s 60" would take a step from 60 s, past the 60 s road P1
    # (which the road refuses); 59.9995 s makes it the 60 000 steps of 60 s
    proc = hidden(str(checker), "-h", "1e-3", "-s", "59.9995", "-o", str(tmp_path / "chk.csv"), str(fmu))
    said = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "Simulation finished successfully at time 60" in said, said[-3000:]
    assert "\t0 Error(s)" in said and "\t0 warning(s) and error(s)" in said, said[-3000:]
    proc = hidden(str(fmusim), "--interface-type", "cs", "--stop-time", "60", "--output-interval", "1e-3",
                  "--output-file", str(tmp_path / "sim.csv"), str(fmu))
    assert proc.returncode == 0 and "error" not in (proc.stdout + proc.stderr).lower(), proc.stderr[-3000:]
    for table in ("chk.csv", "sim.csv"):
        lines = (tmp_path / table).read_text().splitlines()
        header = [h.strip('"') for h in lines[0].split(",")]
        got = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
        steps = np.rint(got[:, 0] / 1e-3).astype(int)
        assert steps[-1] == 60000 and len(got) > 400, table
        for j, name in enumerate(names, start=1):
            np.testing.assert_allclose(got[:, header.index(name)], free[steps, j], rtol=1e-15, atol=1e-300,
                                       err_msg=f"{table}: {name}")


def test_an_fmu_that_needs_more_than_the_standard_library_is_not_made_self_contained(tmp_path):
    """Its requires.txt names numpy: the copy is refused in one line (exit 2 from the command)."""
    from orchestrator.fmubuild.selfcontained import SelfContainedError, make_self_contained, self_contained_problem

    if self_contained_problem():
        pytest.skip(self_contained_problem())
    src, edited = FMUS / "RoadProfile.fmu", tmp_path / "RoadProfile.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(edited, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info, b"numpy\n" if info.filename == f"resources/{REQUIRES}" else zin.read(info))
    with pytest.raises(SelfContainedError, match=r"RoadProfile.fmu imports numpy beyond the standard library"):
        make_self_contained(edited, tmp_path / "out.fmu")
    assert not (tmp_path / "out.fmu").exists() and not list(tmp_path.glob("*.partial"))


IN_FMPY = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier="QuarterCarPlant", instanceName="p")
s.instantiate(loggingOn=True)
s.setupExperiment(startTime=0.0)
s.setReal([vr["F"]], [500.0])
s.enterInitializationMode()
s.exitInitializationMode()
for n in range(1000):
    s.doStep(n * 1e-3, 1e-3)
print("x_cw", repr(s.getReal([vr["x_cw"]])[0]))
s.terminate()
s.freeInstance()
"""


def test_in_a_python_host_a_self_contained_fmu_runs_on_the_hosts_interpreter(self_contained, tmp_path):
    runs = {}
    for kind, fmu in (("ordinary", FMUS / "QuarterCarPlant.fmu"), ("carried", self_contained / "QuarterCarPlant.fmu")):
        proc = subprocess.run([sys.executable, "-c", IN_FMPY, str(fmu)], capture_output=True, text=True, timeout=600,
                              cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert "from the running interpreter" in proc.stdout and "the FMU's own" not in proc.stdout, proc.stdout
        runs[kind] = [line for line in proc.stdout.splitlines() if line.startswith("x_cw ")]
    assert runs["ordinary"] == runs["carried"] and len(runs["carried"]) == 1


# --- self-contained FMI 3 FMUs ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def self_contained3(tmp_path_factory):
    """The five FMI 3 FMUs, each carrying this interpreter."""
    return _copied_self_contained(tmp_path_factory, 3)


def test_a_self_contained_fmi3_fmu_carries_its_interpreter_and_says_it_needs_only_the_c_library(self_contained3):
    """The FMI 3 twin of the FMI 2 check: its interpreter under resources/python/, nothing of the build
    machine, needsExecutionTool="false", its external dependencies the C library only, its model description
    and binary the ordinary FMI 3 FMU's; the freshness check finds it up to date."""
    from orchestrator.fmubuild import elf
    from orchestrator.fmubuild.documentation import EXTERNAL_DEPENDENCIES, external_dependencies
    from orchestrator.fmubuild.freshness import stale_files
    from orchestrator.fmubuild.selfcontained import GLIBC

    version = "{}.{}".format(*sys.version_info[:2])
    for model in MODELS:
        fmu = self_contained3 / f"{model}.fmu"
        assert fmu.stat().st_size <= 15 * 2**20, (model, fmu.stat().st_size)
        with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(FMUS3 / f"{model}.fmu") as ordinary:
            md = z.read("modelDescription.xml")
            assert md == ordinary.read("modelDescription.xml") and b'fmiVersion="3.0"' in md
            assert b'needsExecutionTool="false"' in md
            binary = f"binaries/x86_64-linux/{model}.so"
            assert z.read(binary) == ordinary.read(binary)
            assert z.read(EXTERNAL_DEPENDENCIES) == external_dependencies(True)
            assert f"carried=python/lib/libpython{version}.so.1.0" in z.read(f"resources/{RECORD}").decode()
            carried = {n: z.read(n) for n in z.namelist() if n.startswith("resources/python/")}
        assert f"resources/python/lib/python{version.replace('.', '')}.zip" in carried
        elves = {n: d for n, d in carried.items() if d[:4] == b"\x7fELF"}
        shipped = {n.rpartition("/")[2] for n in elves}
        for name, data in elves.items():
            assert elf.run_path(data) == [] and set(elf.needed(data)) <= GLIBC | shipped, name
        assert _named_paths(fmu) == [], model
        assert stale_files(fmu) == [], model


def test_the_build_makes_an_fmi3_fmu_of_a_self_contained_fmi2_build_that_carries_the_same_interpreter(self_contained,
                                                                                                    tmp_path):
    """``build-fmus --self-contained`` makes each FMI 3 FMU of its self-contained FMI 2 twin
    (:func:`~orchestrator.fmubuild.fmi3.fmi3_from_fmi2`, as it does of an ordinary one): the carried
    interpreter and its record come along, the external dependencies say so."""
    from orchestrator.fmubuild.documentation import EXTERNAL_DEPENDENCIES, external_dependencies
    from orchestrator.fmubuild.fmi3 import fmi3_from_fmi2, runtime3_binary
    from orchestrator.fmubuild.freshness import stale_files

    slave = next(s for s in SLAVES if s.model == "RoadProfile")
    binary = runtime3_binary()
    if binary is None:
        pytest.skip("no C compiler for the FMI 3 runtime")
    fmu3 = fmi3_from_fmi2(self_contained / "RoadProfile.fmu", slave.script, slave.model, tmp_path, binary)
    with zipfile.ZipFile(fmu3) as z, zipfile.ZipFile(self_contained / "RoadProfile.fmu") as z2:
        carried = sorted(n for n in z.namelist() if n.startswith("resources/python/"))
        assert carried and carried == sorted(n for n in z2.namelist() if n.startswith("resources/python/"))
        assert z.read(f"resources/{RECORD}") == z2.read(f"resources/{RECORD}")
        assert z.read(EXTERNAL_DEPENDENCIES) == external_dependencies(True)
    assert stale_files(fmu3) == []


def _fmpy3_rows(fmu: Path, stop: float) -> tuple[list[str], np.ndarray]:
    """The ordinary FMI 3 FMU in fmpy (the host's interpreter), at 1 ms: its output names and rows (time first)."""
    from fmpy import simulate_fmu

    result = simulate_fmu(str(fmu), stop_time=stop, output_interval=1e-3)
    names = list(result.dtype.names)
    return names, np.column_stack([result[n] for n in names])


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_with_every_python_hidden_fmusim_runs_each_self_contained_fmi3_fmu_as_fmpy_runs_the_ordinary_one(
        self_contained3, model, tmp_path):
    """The namespace of the FMI 2 test, every Python of the machine hidden: fmusim (a C host, FMI 3) runs the
    self-contained FMI 3 FMU for 60 s at 1 ms; every output at every step is that of the ordinary FMI 3 FMU in
    fmpy, to the 16 digits fmusim prints."""
    fmusim = _tool(FMUSIM)
    env = _hiding_env(tmp_path)
    fmu = self_contained3 / f"{model}.fmu"
    proc = subprocess.run(["unshare", "--mount", "sh", "-c", HIDE_AND_RUN, "hide", str(fmusim), "--interface-type",
                           "cs", "--stop-time", "60", "--output-interval", "1e-3", "--output-file",
                           str(tmp_path / "sim.csv"), str(fmu)], capture_output=True, text=True, env=env,
                          timeout=1200, cwd=tmp_path)
    assert "pythons that ran: 0" in proc.stdout, proc.stdout[:2000]
    assert proc.returncode == 0 and "error" not in (proc.stdout + proc.stderr).lower(), proc.stderr[-3000:]
    lines = (tmp_path / "sim.csv").read_text().splitlines()
    header = [h.strip('"') for h in lines[0].split(",")]
    got = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    names, ref = _fmpy3_rows(FMUS3 / f"{model}.fmu", 60.0)
    assert got.shape == ref.shape == (60001, len(names)), (got.shape, ref.shape)
    assert header == names
    np.testing.assert_allclose(got, ref, rtol=1e-15, atol=1e-300)
