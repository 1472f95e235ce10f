"""Seeded fuzzing of FMU calls and of the command line (tests/fuzz_driver.py), in a process
of its own so that a crash or a hang fails this test with the case that caused it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.fmu, pytest.mark.slow]
DRIVER = Path(__file__).with_name("fuzz_driver.py")


@pytest.mark.parametrize(("seed", "n_fmu", "n_cli", "n_more"), [(20261213, 400, 150, 100)])
def test_fuzz_never_crashes_hangs_prints_a_traceback_or_loses_a_file(tmp_path, seed, n_fmu, n_cli, n_more):
    try:
        proc = subprocess.run([sys.executable, str(DRIVER), str(seed), str(n_fmu), str(n_cli), str(tmp_path),
                               str(n_more)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    except subprocess.TimeoutExpired as exc:
        last = (exc.stderr or b"").decode(errors="replace").strip().splitlines()[-2:]
        pytest.fail(f"the fuzz driver hung; last case: {last}")
    last = proc.stderr.strip().splitlines()[-2:]
    assert proc.returncode == 0, f"the fuzz driver died (exit {proc.returncode}) at {last}: {proc.stderr[-2000:]}"
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["bad"] == [], "\n".join(summary["bad"])
    counts = summary["counts"]
    assert sum(counts["fmu"].values()) == n_fmu and sum(counts["cli"].values()) == n_cli
    assert sum(counts["more"].values()) == n_more
    assert set(counts["fmu"]) <= {"ok", "refused"} and set(counts["cli"]) <= {"ok", "refused"}
    assert set(counts["more"]) <= {"ok", "refused"}
    # every class of the orchestrator's inputs is reached, and each class that is an error is refused somewhere
    from fuzz_driver import MORE_CLASSES

    assert set(summary["classes"]) == set(MORE_CLASSES)
    refusing = {k for k, c in summary["classes"].items() if c.get("refused")}
    assert refusing >= set(MORE_CLASSES) - {"step", "parts"}, summary["classes"]
    # both outcomes occur: the fuzzer reaches results as well as refusals
    assert min(counts["fmu"].get("ok", 0), counts["fmu"].get("refused", 0)) > n_fmu // 10
    assert min(counts["cli"].get("ok", 0), counts["cli"].get("refused", 0)) > n_cli // 20
