"""The co-simulation benchmark runs (a short stop time): it proves the script works; no timing is asserted."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from orchestrator.fmubuild.build import ROOT

pytestmark = pytest.mark.slow


def test_bench_cosim_prints_every_measurement(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_cosim.py"), "--stop-time", "0.5", "--rounds",
                           "1"], capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    for pattern in (r"floor, 5 trivial pythonfmu FMUs through raw ctypes: ([0-9.]+) us per macro step",
                    r"est-P1, 5 FMUs, suspension run \(every output recorded, compiled loop\): ([0-9.]+) us per step",
                    r"passive-P1, 3 FMUs, suspension run \(every output recorded, compiled loop\): ([0-9.]+) us per",
                    r"through the master's compiled loop: ([0-9.]+) us",
                    r"the same with the master's Python loop \(SUSPENSION_PYTHON_LOOP=1\): ([0-9.]+) us per step",
                    r"five FMUs: instantiate, initialise, one step, free: ([0-9.]+) s"):
        m = re.search(pattern, out)
        assert m, f"{pattern!r} not in:\n{out}"
        assert float(m.group(1)) > 0
    m = re.search(r"master's own work \(compiled loop.*: ([0-9.]+) us per step", out)
    assert m and float(m.group(1)) >= 0, out
    for name in ("road", "plant", "actuator", "estimator", "controller"):
        assert re.search(rf"\b{name} [0-9.]+", out), name
    assert "libcosim, same system from SSP" in out
    for kind in ("native", "pythonfmu"):  # the two runtimes of the same FMUs
        m = re.search(rf"{kind}: an empty fmi2GetReal \(the runtime's own cost per call\) ([0-9.]+) us", out)
        assert m and float(m.group(1)) > 0, out
        m = re.search(rf"{kind}: five-FMU step called from C ([0-9.]+) us .*?([0-9.]+) us with the five in turn", out)
        assert m and float(m.group(1)) > 0 and float(m.group(2)) > 0, out
    m = re.search(r"est-P1 through suspension run: native ([0-9.]+) us per step .* pythonfmu's binary ([0-9.]+)", out)
    assert m and float(m.group(1)) > 0 and float(m.group(2)) > 0, out
