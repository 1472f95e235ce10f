"""Where systems find the bundle's FMUs (``fmu_dirs``), what ``suspension fmus`` lists and copies,
and what the sidecar records about the file that ran."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from orchestrator.cosim.master import bundled_fmu_dir, fmu_dirs
from orchestrator.cosim.scenarios import load_scenario, run_scenario
from orchestrator.fmubuild.build import ROOT, SLAVES, plan
from plant_fmu import __version__

pytestmark = pytest.mark.fmu
FMUS = ROOT / "fmus"


def _suspension(*args, cwd=ROOT, env=None):
    env = {k: v for k, v in {**os.environ, **(env or {})}.items() if v is not None}
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env)


def _rows(stdout: str) -> dict[str, list[str]]:
    return {line.split()[0]: line.split() for line in stdout.splitlines()[1:]}


def test_the_checkout_finds_its_own_fmus_after_the_users():
    assert bundled_fmu_dir() == FMUS  # no orchestrator/fmus/ in a checkout: the folder beside the packages
    env = os.environ.pop("SUSPENSION_FMU_DIR", None)
    try:
        assert fmu_dirs()[-2:] == [Path.cwd() / "fmus", FMUS]
    finally:
        if env is not None:
            os.environ["SUSPENSION_FMU_DIR"] = env


def test_suspension_fmus_lists_version_guid_and_sources_digest_of_each():
    proc = _suspension("fmus", env={"SUSPENSION_FMU_DIR": None})
    assert proc.returncode == 0, proc.stderr
    rows = _rows(proc.stdout)
    assert set(rows) == {s.model for s in SLAVES}
    for slave in SLAVES:
        fmu = FMUS / f"{slave.model}.fmu"
        md = read_model_description(str(fmu))
        model, version, guid, sources, path, origin = rows[slave.model]
        assert (version, guid, path, origin) == (__version__, md.guid, str(fmu), "(checkout)")
        assert sources == plan(slave).private.rpartition("_")[2]  # the digest of the bundled sources


def test_suspension_fmu_dir_and_a_users_fmus_folder_come_first(tmp_path):
    mine, env_dir = tmp_path / "work", tmp_path / "env"
    (mine / "fmus").mkdir(parents=True)
    env_dir.mkdir()
    shutil.copy(FMUS / "RoadProfile.fmu", mine / "fmus")
    shutil.copy(FMUS / "RoadProfile.fmu", env_dir)
    shutil.copy(FMUS / "QuarterCarPlant.fmu", mine / "fmus")
    rows = _rows(_suspension("fmus", cwd=mine, env={"SUSPENSION_FMU_DIR": str(env_dir)}).stdout)
    assert rows["RoadProfile"][-2:] == [str(env_dir / "RoadProfile.fmu"), "(SUSPENSION_FMU_DIR)"]
    assert rows["QuarterCarPlant"][-2:] == [str(mine / "fmus" / "QuarterCarPlant.fmu"), "(./fmus)"]
    assert rows["LinearMotorActuator"][-2:] == [str(FMUS / "LinearMotorActuator.fmu"), "(checkout)"]


def test_suspension_fmus_copy_writes_the_five_files_and_refuses_a_copy_onto_themselves(tmp_path):
    proc = _suspension("fmus", "--copy", str(tmp_path / "out"), env={"SUSPENSION_FMU_DIR": None})
    assert proc.returncode == 0, proc.stderr
    assert f"copied 5 FMUs to {tmp_path / 'out'}" in proc.stdout
    for slave in SLAVES:
        assert (tmp_path / "out" / f"{slave.model}.fmu").read_bytes() == (FMUS / f"{slave.model}.fmu").read_bytes()
    proc = _suspension("fmus", "--copy", str(FMUS), env={"SUSPENSION_FMU_DIR": None})
    assert proc.returncode == 2 and "is already there" in proc.stderr and "Traceback" not in proc.stderr


def test_the_sidecar_records_which_file_ran_where_it_was_found_and_its_guid(tmp_path, monkeypatch):
    shutil.copy(FMUS / "RoadProfile.fmu", tmp_path)
    monkeypatch.setenv("SUSPENSION_FMU_DIR", str(tmp_path))
    sc = load_scenario("passive-bump")
    sc.stop_time = 0.01
    fmus = run_scenario(sc).meta["fmus"]
    assert fmus["road"]["file"] == str(tmp_path / "RoadProfile.fmu")
    assert fmus["road"]["found_in"] == "SUSPENSION_FMU_DIR"
    assert fmus["plant"]["file"] == str(FMUS / "QuarterCarPlant.fmu")
    assert fmus["plant"]["found_in"] == "checkout"
    for rec in fmus.values():
        assert rec["guid"] == read_model_description(rec["file"]).guid
        with open(rec["file"], "rb") as f:
            assert rec["sha256"] == hashlib.sha256(f.read()).hexdigest()
