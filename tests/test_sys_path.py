"""A Python host that instantiates our FMUs many times keeps its ``sys.path``: the runtime puts an FMU's
resources folder there for the import of its slave module only (fmu_glue/fmi2_runtime.c, the helper's
``find_class``; the FMI 3 runtime shares it), and under pythonfmu's own binary the slave takes out what
that binary put there (fmu_glue/slave.py). Each process here is a fresh interpreter, as a notebook is."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNS = 50

pytestmark = pytest.mark.fmu

MANY_RUNS = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import fmpy

    folder, runs = Path(sys.argv[1]), int(sys.argv[2])
    fmus = sorted(folder.glob("*.fmu"))
    before = list(sys.path)
    for fmu in fmus:  # once each: what the first instantiation imports stays imported
        fmpy.simulate_fmu(str(fmu), stop_time=0.002, step_size=0.001)
    warm = len(sys.modules)
    paths = []
    for fmu in fmus:
        for _ in range(runs):
            fmpy.simulate_fmu(str(fmu), stop_time=0.002, step_size=0.001)
            paths.append(len(sys.path))
    print(json.dumps({"fmus": [f.name for f in fmus], "before": before, "after": sys.path, "most": max(paths),
                      "modules_warm": warm, "modules_after": len(sys.modules)}))
""")


@pytest.mark.slow
@pytest.mark.parametrize("fmi", ["2", "3"])
def test_sys_path_is_unchanged_after_50_fmpy_runs_of_each_fmu(fmi, tmp_path):
    folder = ROOT / "fmus" / ("fmi3" if fmi == "3" else "")
    if not any(folder.glob("*.fmu")):
        pytest.skip(f"no FMI {fmi} FMUs built")
    script = tmp_path / "many.py"
    script.write_text(MANY_RUNS)
    out = subprocess.run([sys.executable, str(script), str(folder), str(RUNS)], capture_output=True, text=True,
                         cwd=tmp_path, timeout=1200)
    assert out.returncode == 0, out.stderr[-3000:]
    found = json.loads(out.stdout.splitlines()[-1])
    assert len(found["fmus"]) == 5
    assert found["after"] == found["before"]  # was one more entry per instantiation: 5 -> 14 after 9 runs
    assert found["most"] == len(found["before"])  # not even between two runs
    assert found["modules_after"] == found["modules_warm"]  # sys.modules does not grow run by run


PYTHONFMU_HOST = textwrap.dedent("""
    import importlib, json, sys
    from pathlib import Path
    import fmpy

    res = Path(fmpy.extract(sys.argv[1], unzipdir=sys.argv[2])) / "resources"
    module = (res / "slavemodule.txt").read_text().strip()
    before = list(sys.path)
    sys.path.insert(0, str(res))  # what pythonfmu's binary does before it imports the slave module
    mod = importlib.import_module(module)
    from pythonfmu import Fmi2Slave
    cls = max((c for c in vars(mod).values() if isinstance(c, type) and issubclass(c, Fmi2Slave)
               and c.__module__ == mod.__name__), key=lambda c: len(c.__mro__))
    slave = cls(instance_name="plant", resources=str(res), visible=False)  # pythonfmu's arguments
    after_slave = list(sys.path)
    # pythonfmu's builder: its script folder (no slavemodule.txt) stays for the builder to take out itself
    sys.path.insert(0, sys.argv[2])
    cls(instance_name="dummyInstance", resources=sys.argv[2])
    print(json.dumps({"before": before, "after": after_slave, "builder_kept": sys.path[0] == sys.argv[2]}))
""")


def test_under_pythonfmus_binary_the_slave_takes_out_the_folder_it_was_imported_from(tmp_path):
    script = tmp_path / "host.py"
    script.write_text(PYTHONFMU_HOST)
    out = subprocess.run([sys.executable, str(script), str(ROOT / "fmus" / "QuarterCarPlant.fmu"),
                          str(tmp_path / "unzipped")], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    found = json.loads(out.stdout.splitlines()[-1])
    assert found["after"] == found["before"] and found["builder_kept"]
