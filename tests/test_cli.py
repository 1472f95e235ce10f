"""The command line: the main job's output files, and clear errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest

from orchestrator.cli import main


def test_compare_on_the_bump_writes_table_and_plots(tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "‖ẍ_c,comf‖_rms" in printed and "k_comf" in printed
    table = pd.read_csv(tmp_path / "comparison.csv")
    assert set(table["run"]) == {"passive", "skyhook", "sa-skyhook", "sa-adaptive", "k_comf", "k_safe", "k_susp",
                                 "adaptive-lqr"}
    comfort = table[(table.kpi == "xdd_c_comf_rms")].set_index("run")
    assert comfort.loc["passive", "gain"] == 0.0
    # k_comf is the comfort controller: it beats the passive rig on the bump
    assert comfort.loc["k_comf", "gain"] > 0.3
    for png in ("bump_timeseries.png", "bump_gains.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_writes_csv_and_sidecar(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["simulate", "--controller", "k_safe", "--param", "m_c=100", "--out", str(out)]) == 0
    data = pd.read_csv(out)
    assert len(data) == 3001 and {"time", "x_cw", "F_dyn", "F"} <= set(data.columns)
    meta = json.loads(out.with_name("run.csv.json").read_text())
    assert meta["controller"] == "k_safe" and meta["parameter_overrides"] == ["m_c=100"]
    assert meta["kpis"]["F_dyn_rms"] == pytest.approx(
        (data["F_dyn"] ** 2).mean() ** 0.5, rel=1e-6)
    assert "numpy" in meta["versions"]


def test_simulate_a_csv_road(tmp_path):
    road = tmp_path / "my_road.csv"
    road.write_text("distance,elevation\n0,0\n5,0.01\n10,0\n20,0\n")
    assert main(["simulate", "--csv", str(road), "--speed", "36", "--out", str(tmp_path / "r.csv")]) == 0
    assert len(pd.read_csv(tmp_path / "r.csv")) == 2001


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "--param", "m_c=-1"], "QuarterCarParameters.m_c: -1.0 kg: must be > 0"),
        (["simulate", "--param", "c_c=nan"], "QuarterCarParameters.c_c: nan is not finite"),
        (["simulate", "--param", "mass=1"], "unknown parameter 'mass'"),
        (["simulate", "--road", "P9"], "road 'P9' is not defined"),
        (["simulate", "--gains", "1,2,3"], "--gains: need 4 finite gains"),
        (["compare", "--controllers", "k_best"], "unknown controller 'k_best'"),
        (["simulate", "--csv", "/nonexistent.csv", "--speed", "30"], "/nonexistent.csv: no such file"),
    ],
)
def test_bad_input_gives_a_one_line_error(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err
    assert "Traceback" not in err


def test_bad_csv_from_the_shell_has_no_traceback(tmp_path):
    road = tmp_path / "road.csv"
    road.write_text("distance,elevation\n0,0\n3,0\n2,0\n")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "simulate", "--csv", str(road), "--speed", "20",
                           "--out", str(tmp_path / "x.csv")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert "line 4: distance 2.0 is not greater than the previous 3.0" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "x.csv").exists()


def test_roads_lists_the_named_roads(capsys):
    assert main(["roads"]) == 0
    out = capsys.readouterr().out
    for name in ("bump", "P1", "P2", "P1+25%"):
        assert name in out


def test_every_package_and_data_file_is_installed():
    """A non-editable install must carry the slaves subpackages and the data the code reads."""
    tomllib = pytest.importorskip("tomllib")
    from pathlib import Path

    from setuptools import find_packages

    root = Path(__file__).resolve().parent.parent
    cfg = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    found = set(find_packages(where=str(root), include=cfg["packages"]["find"]["include"]))
    want = {".".join(p.relative_to(root).parts[:-1]) for top in ("plant_fmu", "controller_fmu", "orchestrator")
            for p in (root / top).rglob("__init__.py")}
    assert want <= found
    data = {(pkg, f) for pkg, pats in cfg["package-data"].items() for pat in pats for f in
            (p.relative_to(root / pkg).as_posix() for p in (root / pkg).glob(pat))}
    needed = {("orchestrator", "data/redesign.json"), ("plant_fmu", "data/roads.json"),
              ("controller_fmu", "data/redesigned_gains.json"), ("controller_fmu", "data/estimator_tuning.json"),
              ("orchestrator", "data/scenarios/est-bump.json"),
              ("orchestrator", "data/systems/controlled_rig_estimated.json")}
    assert needed <= data


def test_version_names_the_package_and_where_the_fmus_are(capsys):
    from importlib import metadata

    from orchestrator.fmubuild.inventory import bundled_fmus

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"adaptive-suspension {metadata.version('adaptive-suspension')} (")
    entries = bundled_fmus()
    folder = entries[0].path.parent
    assert lines[1] == f"FMUs {entries[0].version} (5 of 5) in {folder} ({entries[0].origin})"


def test_the_kpis_are_printed_with_their_units(tmp_path, capsys):
    assert main(["simulate", "--controller", "k_safe", "--out", str(tmp_path / "r.csv")]) == 0
    lines = {line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines() if line[:1].isalpha()
             and not line.startswith("wrote")}
    assert lines["xdd_c_comf_rms"][1] == "m/s²" and lines["F_dyn_rms"][1] == "N" and lines["x_cw_std"][1] == "m"
    assert lines["P_plus_rms"][1] == "W"


def test_an_example_is_copied_out_and_never_over_a_file(tmp_path, capsys):
    dest = tmp_path / "mine"
    assert main(["example", "own-controller", str(dest)]) == 0
    from orchestrator.cli.example import example_files

    folder, files = example_files("own-controller")
    assert sorted(p.relative_to(dest) for p in dest.rglob("*") if p.is_file()) == files
    assert (dest / "guarded_skyhook_slave.py").read_bytes() == (folder / "guarded_skyhook_slave.py").read_bytes()
    (dest / "skyhook.c").write_text("mine")
    capsys.readouterr()
    assert main(["example", "own-controller", str(dest)]) == 2
    assert "already holds" in capsys.readouterr().err and (dest / "skyhook.c").read_text() == "mine"


def test_a_sigterm_while_the_finished_command_exits_ends_it_as_the_signal_does_without_a_traceback():
    """The signal comes inside the exit's own check of the mapped libraries (where a late ``kill`` lands
    after a short run): the process ends by SIGTERM's default action, its results whole, no traceback."""
    import signal
    import textwrap

    code = textwrap.dedent("""
        import os, signal
        import orchestrator.cli as cli
        import orchestrator.cosim.workarounds as w

        def main(argv=None):
            w.terminate_as_interrupt()  # as the command installs it
            return 0

        cli.main = main
        w.pythonfmu_binaries_loaded = lambda: (os.kill(os.getpid(), signal.SIGTERM), False)[1]
        cli.console()
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGTERM, proc.stderr
    assert "Traceback" not in proc.stderr
