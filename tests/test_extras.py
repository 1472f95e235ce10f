"""A command whose extra is missing: checked first, named with its install command, nothing printed on
stdout or written, exit 2 (docs/bad-input.md). The extra is hidden from a fresh interpreter by a meta
path hook that refuses its imports."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Runs ``main(argv)`` with the top-level modules ``hidden`` refused, as if their extra were not installed.
DRIVER = textwrap.dedent("""
    import sys

    HIDDEN = set(sys.argv[1].split(","))

    class Refuse:
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in HIDDEN:
                raise ModuleNotFoundError(f"No module named {name!r} (hidden by the test)", name=name)
            return None

    sys.meta_path.insert(0, Refuse())
    from orchestrator.cli import main

    sys.exit(main(sys.argv[2:]))
""")


def _run(hidden: str, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", DRIVER, hidden, *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize(("hidden", "argv", "extra", "missing"), [
    ("dask,distributed", ["sweep", str(ROOT / "orchestrator/data/sweeps/operating_map.json"), "--out", "out"],
     "sweep", "dask, distributed"),
    ("dask,distributed", ["study", "operating-map", "--out", "out"], "sweep", "dask, distributed"),
    ("distributed", ["sweep", str(ROOT / "orchestrator/data/sweeps/operating_map.json"), "--out", "out"],
     "sweep", "distributed"),
    ("cvxpy,clarabel,pymoo", ["design", "--out", "out"], "design", "cvxpy, clarabel, pymoo"),
    ("cvxpy", ["stability", "--out", "out"], "design", "cvxpy"),
    ("fmu_manipulation_toolbox", ["export", "est-bump", "--format", "fmu", "--out", "out"], "container",
     "fmu_manipulation_toolbox"),
])
def test_a_missing_extra_is_named_first_and_nothing_is_written(tmp_path, hidden, argv, extra, missing):
    proc = _run(hidden, *argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    command = f"suspension {argv[0]}" + (" --format fmu" if argv[0] == "export" else "")
    assert proc.stderr == (f"suspension: error: {command} needs the extra [{extra}] ({missing} not installed): "
                           f"pip install 'adaptive-suspension[{extra}]'\n")
    assert proc.stdout == ""  # no header, no progress before it
    assert list(tmp_path.iterdir()) == []  # no folder, no lock, no file


def test_with_the_extra_installed_the_check_lets_the_command_run(tmp_path):
    # the same driver hiding something else: stability runs to its result (the check is not what fails)
    proc = _run("nothing_of_ours", "stability", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "CQLF (24)-(27)" in proc.stdout and (tmp_path / "out" / "circle_paper.png").is_file()
