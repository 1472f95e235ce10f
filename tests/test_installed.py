"""A newcomer's install: the sdist and wheel of ``python -m build`` and a plain ``pip install .``,
each into a fresh venv, then the README's commands from an empty folder, far from the checkout.

Offline and quick: the package goes in with ``--no-index --no-deps``; its dependencies come
from this interpreter's site-packages through a ``.pth`` line (a folder on ``sys.path``, not a
site directory: the editable install of the checkout there stays inactive, and the fresh venv's
own site-packages, with the package just installed, comes first).
"""

from __future__ import annotations

import json
import os
import re
import site
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.fmubuild.build import ROOT, SLAVES

pytestmark = [pytest.mark.slow, pytest.mark.fmu]
TIMEOUT = 900


def _run(cmd, cwd, env, check=True):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT)
    if check:
        assert proc.returncode == 0, f"{' '.join(map(str, cmd))} (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n" \
                                     f"{proc.stderr[-3000:]}"
    return proc


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("SUSPENSION_FMU_DIR", "PYTHONPATH", "VIRTUAL_ENV")}
    env["PIP_NO_INPUT"] = "1"
    return env


def _venv(path: Path, env) -> tuple[Path, Path]:
    """A fresh venv at ``path`` that sees this interpreter's packages after its own; (bin, site-packages)."""
    _run([sys.executable, "-m", "venv", "--without-pip", path], path.parent, env)
    python = path / "bin" / "python"
    own = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], path.parent,
                    env).stdout.strip())
    (own / "_dependencies.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    return path / "bin", own


def _pip(bin_dir: Path, *args, cwd, env):
    """This interpreter's pip, installing into the venv of ``bin_dir`` (offline, nothing but the package)."""
    return _run([bin_dir / "python", "-m", "pip", "install", "-q", "--no-index", "--no-deps", *args], cwd, env)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel of ``python -m build`` (built from its sdist) in a fresh venv: (bin, site-packages, env)."""
    tmp = tmp_path_factory.mktemp("installed")
    env = _clean_env()
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", tmp / "dist", ROOT], tmp, env)
    wheels = sorted((tmp / "dist").glob("*.whl"))
    assert len(wheels) == 1 and sorted((tmp / "dist").glob("*.tar.gz"))
    bin_dir, own = _venv(tmp / "venv", env)
    _pip(bin_dir, wheels[0], cwd=tmp, env=env)
    return bin_dir, own, env


@pytest.fixture()
def empty(tmp_path):
    folder = tmp_path / "somewhere else"
    folder.mkdir()
    return folder


def test_the_wheel_carries_the_five_fmus_and_suspension_fmus_finds_them_there(installed, empty):
    bin_dir, own, env = installed
    for slave in SLAVES:
        packaged = own / "orchestrator" / "fmus" / f"{slave.model}.fmu"
        assert packaged.read_bytes() == (ROOT / "fmus" / f"{slave.model}.fmu").read_bytes()
    out = _run([bin_dir / "suspension", "fmus"], empty, env).stdout
    rows = out.splitlines()[1:]
    assert len(rows) == 5
    for slave in SLAVES:
        row = next(r for r in rows if r.startswith(slave.model + " "))
        assert str(own / "orchestrator" / "fmus" / f"{slave.model}.fmu") in row and "(installed package)" in row
    assert str(ROOT) not in out


def test_a_newcomer_runs_exports_and_checks_from_an_empty_folder(installed, empty):
    bin_dir, own, env = installed
    suspension = bin_dir / "suspension"
    _run([suspension, "run", "est-bump"], empty, env)
    meta = json.loads((empty / "results" / "est-bump.csv.json").read_text())
    assert set(meta["fmus"]) == {"road", "plant", "actuator", "estimator", "controller"}
    for rec in meta["fmus"].values():
        assert Path(rec["file"]).parent == own / "orchestrator" / "fmus" and rec["found_in"] == "installed package"
    assert meta["kpis"]["x_cw_max_abs"] < 0.05

    _run([suspension, "export", "passive-bump", "--format", "ssp", "--out", "ssp"], empty, env)
    assert (empty / "ssp" / "passive-bump.ssp").stat().st_size > 1e6

    _run([suspension, "export", "est-bump", "--format", "fmu", "--out", "fmu"], empty, env)
    script = ("import fmpy, numpy as np\n"
              "r = fmpy.simulate_fmu('fmu/est-bump.fmu', stop_time=1.0, output_interval=1e-3, "
              "output=['plant.x_cw'])\n"
              "print(len(r), repr(float(np.max(np.abs(r['plant.x_cw'])))))\n"
              "import os; os._exit(0)\n")  # past pythonfmu's teardown
    rows, peak = _run([bin_dir / "python", "-c", script], empty, env).stdout.split()[-2:]
    assert rows == "1001" and 0.01 < float(peak) < 0.05  # the bump deflects the suspension by centimetres

    (empty / "checks").mkdir()
    (empty / "checks" / "bump.scenario.json").write_text(json.dumps(
        {"system": "controlled_rig_estimated.json", "road": "bump",
         "expect": {"x_cw_max_abs": {"max": 0.05}, "F_dyn_rms": {"max": 386.8}}}))
    (empty / "checks" / "test_mine.py").write_text(
        "def test_heavier_car(cosim):\n"
        "    res = cosim.run('passive-bump', set={'plant.m_c': 120}, stop_time=1.5)\n"
        "    assert res.meta['fmus']['plant']['found_in'] == 'installed package'\n"
        "    assert 0.01 < res.kpis['x_cw_max_abs'] < 0.05\n")
    proc = _run([bin_dir / "python", "-m", "pytest", "-q", "-p", "no:cacheprovider", "checks"], empty, env)
    assert re.search(r"\b3 passed\b", proc.stdout), proc.stdout


def test_the_readmes_first_command_pip_install_dot_then_report(tmp_path):
    """The README's first command, with pip kept offline: ``pip install .`` (not editable), then the report."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    first = re.search(r"```bash\n(.*?)\n```", readme, re.S).group(1).strip()
    assert first == "python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/suspension report"
    env = _clean_env()
    folder = tmp_path / "newcomer"
    folder.mkdir()
    bin_dir, own, env = (*_venv(folder / ".venv", env), env)
    _pip(bin_dir, "--no-build-isolation", ROOT, cwd=folder, env=env)
    assert (own / "orchestrator" / "fmus" / "QuarterCarPlant.fmu").is_file()
    _run([bin_dir / "suspension", "report"], folder, env)
    report = (folder / "results" / "report" / "report.md").read_text(encoding="utf-8")
    assert "bump" in report and (folder / "results" / "report" / "kpis.csv").is_file()


def test_a_pip_user_builds_the_documented_controller_and_runs_it_without_a_warning(installed, empty):
    """docs/own-controller.md from an installed wheel: the example copied out of the package, its pythonfmu
    controller built with the chapter's command, run with its map (which states the units): no warning;
    then three signals every 10 ms into Parquet, plotted; ``--version`` names the installed FMUs."""
    bin_dir, own, env = installed
    env = {**env, "PATH": os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env.get("PATH", "")])}
    suspension = bin_dir / "suspension"
    assert (own / "orchestrator" / "examples" / "own-controller" / "guarded_skyhook_slave.py").is_file()
    chapter = (ROOT / "docs" / "own-controller.md").read_text(encoding="utf-8")
    build = next(line.split("#")[0].strip() for line in chapter.splitlines() if line.startswith("pythonfmu build"))
    assert build == "pythonfmu build -f guarded_skyhook_slave.py -d build"
    _run([suspension, "example", "own-controller", "my-controller"], empty, env)
    work = empty / "my-controller"
    _run(["bash", "-c", build], work, env)
    proc = _run([suspension, "run", "est-bump", "--controller", "build/GuardedSkyhook.fmu", "--map",
                 "guarded_skyhook.map.json"], work, env)
    assert proc.stderr.strip() == ""  # no warning: the map states the units pythonfmu cannot declare
    meta = json.loads((work / "results" / "est-bump+GuardedSkyhook.csv.json").read_text())
    assert meta["warnings"] == [] and meta["controller"]["map"]["units"]["F_act"] == "N"
    assert "m/s²" in proc.stdout and meta["kpis"]["F_rms"] > 10  # KPIs with units; the controller acts

    _run([suspension, "run", "est-bump", "--controller", "build/GuardedSkyhook.fmu", "--map",
          "guarded_skyhook.map.json", "--format", "parquet", "--record", "plant.F_dyn,plant.x_cw,controller.*",
          "--every", "10", "--out", "rec"], work, env)
    script = ("import pandas as pd; d = pd.read_parquet('rec/est-bump+GuardedSkyhook.parquet'); "
              "print(list(d.columns), len(d))")
    assert _run([bin_dir / "python", "-c", script], work, env).stdout.strip() == \
        "['time', 'plant.x_cw', 'plant.F_dyn', 'controller.F_act'] 301"
    _run([suspension, "plot", "rec/est-bump+GuardedSkyhook.parquet"], work, env)
    assert (work / "rec" / "est-bump+GuardedSkyhook.png").read_bytes()[:4] == b"\x89PNG"

    version = _run([suspension, "--version"], empty, env).stdout
    assert version.startswith("adaptive-suspension ") and str(own / "orchestrator" / "fmus") in version
