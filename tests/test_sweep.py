"""Sweeps on Dask (``suspension sweep``): rows equal single runs, killed workers, resume, bad specs, failed points."""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from helpers import hold_env, sigint_as_at_a_terminal, wait_for, wait_for_hold

from orchestrator.analysis.kpis import KPI_NAMES
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

distributed = pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[1]


def _write(path: Path, spec: dict) -> Path:
    path.write_text(json.dumps(spec), encoding="utf-8")
    return path


def _cli(argv: list[str], command: str = "sweep") -> int:
    from orchestrator.cli import sweep

    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    sweep.add_commands(sub)
    args = ap.parse_args([command, *argv])
    return args.func(args)


def _single_run(scenario: str, settings: dict, stop_time: float) -> dict[str, float]:
    """What ``suspension run SCENARIO --set ... --stop-time`` computes, in this process."""
    from orchestrator.analysis.kpis import result_kpis
    from orchestrator.cli.cosim import settings_of
    from orchestrator.cosim.scenarios import load_scenario, run_scenario

    sc = load_scenario(scenario, stop_time, settings_of([f"{k}={v}" for k, v in settings.items()]))
    return result_kpis(run_scenario(sc).data, sc.system.step)


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of two worker processes for the tests that do not kill workers."""
    from orchestrator.sweep.runner import dask_client

    with dask_client(2) as c:
        yield c


def test_grid_of_2x2_gives_4_rows_equal_to_single_runs(tmp_path):
    spec = _write(tmp_path / "grid.json", {
        "scenario": "ideal-bump", "stop_time": 1.5,
        "grid": {"controller.law": ["passive", "skyhook"], "road.scale": [1.0, 1.25]}})
    out = tmp_path / "out"
    assert _cli([str(spec), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    rows = pd.read_parquet(out / "results.parquet")
    assert len(rows) == 4 and rows["point_id"].is_unique and rows["error"].isna().all()
    assert {"controller.law", "road.scale", *KPI_NAMES, "within_F_dyn_rms", "within_all", "wall_time_s", "worker",
            "error", "point_id"} <= set(rows.columns)
    assert sorted(zip(rows["controller.law"], rows["road.scale"])) == [
        ("passive", 1.0), ("passive", 1.25), ("skyhook", 1.0), ("skyhook", 1.25)]
    for d in rows.to_dict("records"):
        single = _single_run("ideal-bump", {"controller.law": d["controller.law"], "road.scale": d["road.scale"]},
                             1.5)
        for k in KPI_NAMES:
            assert math.isclose(d[k], single[k], rel_tol=1e-9, abs_tol=1e-12), (k, d[k], single[k])
    side = json.loads((out / "sweep.json").read_text())
    assert side["counts"] == {"points": 4, "done": 4, "ok": 4, "failed": 0, "left": 0,
                              "rows_of_other_specs_in_parts": 0}
    assert side["spec"]["grid"]["road.scale"] == [1.0, 1.25] and "distributed" in side["versions"]
    # the same command again runs nothing and keeps the rows
    assert _cli([str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    again = pd.read_parquet(out / "results.parquet")
    pd.testing.assert_frame_equal(again[["point_id", *KPI_NAMES]], rows[["point_id", *KPI_NAMES]])


def test_reference_engine_equals_the_cosimulation(tmp_path, client):
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    grid = {"scenario": "ideal-bump", "stop_time": 2.0,
            "set": {"road.profile": "iso8608", "road.road_class": "C", "road.speed_kmh": 80.0, "road.duration": 2.0},
            "grid": {"controller.law": ["sa-adaptive", "adaptive-lqr"], "plant.m_c": [94.38, 120]},
            "seeds": [3]}
    rows = {}
    for engine in ("cosim", "reference"):
        spec = spec_from_dict({**grid, "engine": engine}, f"<{engine}>")
        rows[engine] = run_sweep(spec, tmp_path / engine, client=client, progress=False).results
    a, b = rows["cosim"], rows["reference"]
    assert len(a) == len(b) == 4 and a["error"].isna().all() and b["error"].isna().all()
    for k in (*KPI_NAMES, "x_cw_mean", "q_fdyn_mean", "q_susp_mean"):
        for x, y in zip(a[k], b[k]):
            assert math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12), (k, x, y)


def test_a_failing_point_is_a_row_with_its_error(tmp_path, client):
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    # a tire of 1e9 N/m makes the 1 ms step too coarse for the wheel mode: the plant refuses its first step
    spec = spec_from_dict({"scenario": "ideal-bump", "stop_time": 1.0, "set": {"controller.law": "passive"},
                           "grid": {"plant.c_w": [152186.0, 1e9]}}, "<failing>")
    res = run_sweep(spec, tmp_path / "out", client=client, progress=False).results
    assert len(res) == 2
    ok, bad = res.iloc[0], res.iloc[1]
    assert pd.isna(ok["error"]) and ok["xdd_c_comf_rms"] > 0
    assert "too coarse" in bad["error"] and "CoSimulationError" in bad["error"]
    # the reference engine: a road that cannot be built is that point's error
    spec = spec_from_dict({"scenario": "ideal-bump", "engine": "reference", "stop_time": 1.0,
                           "set": {"road.profile": "iso8608"}, "grid": {"road.waviness": [2.0, 7.5]}}, "<failing-ref>")
    res = run_sweep(spec, tmp_path / "ref", client=client, progress=False).results
    assert pd.isna(res["error"].iloc[0]) and "waviness" in res["error"].iloc[1]


def test_a_sweep_with_a_failed_point_exits_1_and_keeps_the_other_rows(tmp_path, capsys):
    # waviness 7.5 is outside the ISO 8608 range: that point's road cannot be built, the other runs
    spec = _write(tmp_path / "one-fails.json", {"scenario": "ideal-bump", "engine": "reference", "stop_time": 1.0,
                                                "set": {"road.profile": "iso8608"},
                                                "grid": {"road.waviness": [2.0, 7.5, 2.5]}})
    out = tmp_path / "out"
    assert _cli([str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    rows = pd.read_parquet(out / "results.parquet")
    assert list(rows["road.waviness"]) == [2.0, 7.5, 2.5]
    assert rows["error"].isna().tolist() == [True, False, True] and (rows["xdd_c_comf_rms"].iloc[[0, 2]] > 0).all()
    err = capsys.readouterr().err
    assert f"1 of 3 point(s) failed; every error is in the 'error' column of {out / 'results.parquet'}" in err
    assert "waviness" in err and "--retry-failed" in err
    side = json.loads((out / "sweep.json").read_text())
    assert side["counts"]["failed"] == 1 and side["counts"]["ok"] == 2
    # all points done and one still failed: running again runs nothing (no cluster) and still exits 1;
    # a sweep whose points all ran exits 0 (test_study_2_runs_its_three_sweeps_from_one_command)
    assert _cli([str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 1


def test_a_study_with_a_failed_point_reports_the_rest_and_exits_1(tmp_path, monkeypatch, capsys):
    from orchestrator import studies

    specs = tmp_path / "specs"
    specs.mkdir()
    # a negative chassis mass cannot be simulated: those points fail, the nominal ones run
    _write(specs / "operating_map.json", {
        "study": "operating-map", "scenario": "ideal-bump", "engine": "reference", "stop_time": 2.0,
        "set": {"road.profile": "iso8608", "road.duration": 2.0},
        "grid": {"road.road_class": ["A"], "road.speed_kmh": [50.0], "plant.m_c": [94.38, -5.0]},
        "cases": {"controller": {"passive": {"controller.law": "passive"},
                                 "adaptive/paper": {"controller.law": "adaptive-lqr",
                                                    "controller.gain_set": "paper"}}}})
    monkeypatch.setattr(studies, "SPEC_DIR", specs)
    out = tmp_path / "study1"
    assert _cli(["operating-map", "--out", str(out), "--workers", "1", "--quiet"], command="study") == 1
    report = (out / "operating-map" / "operating_map.md").read_text()
    assert "## 2 point(s) failed and are left out" in report
    assert "## Failed points" in (out / "README.md").read_text()
    err = capsys.readouterr().err
    assert "2 of 4 point(s) failed" in err and str(out / "operating-map" / "results.parquet") in err


def test_stopped_sweep_resumes_without_duplicates(tmp_path, client):
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    spec = spec_from_dict({"scenario": "ideal-bump", "engine": "reference", "stop_time": 1.0,
                           "grid": {"controller.law": ["passive", "skyhook", "sa-skyhook"], "plant.m_c": [90, 110]}},
                          "<resume>")
    first = run_sweep(spec, tmp_path / "out", client=client, progress=False, stop_after=2, flush_every=1)
    assert first.stopped and 2 <= len(first.results) < 6
    kept = first.results.set_index("point_id")["xdd_c_comf_rms"]
    second = run_sweep(spec, tmp_path / "out", client=client, progress=False)
    assert second.done_before == len(first.results) and second.ran == 6 - len(first.results)
    rows = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(rows) == 6 and rows["point_id"].is_unique and list(rows["index"]) == list(range(6))
    assert set(rows["point_id"]) == {p.point_id for p in spec.points()}
    assert (rows.set_index("point_id").loc[kept.index, "xdd_c_comf_rms"] == kept).all()
    fresh = run_sweep(spec, tmp_path / "fresh", client=client, progress=False).results
    pd.testing.assert_series_equal(rows["xdd_c_comf_rms"], fresh["xdd_c_comf_rms"])


def test_upload_sends_the_fmus_to_the_workers(tmp_path, client):
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    spec = spec_from_dict({"scenario": "passive-bump", "stop_time": 1.0, "grid": {"plant.m_c": [90.0, 100.0]}},
                          "<upload>")
    shared = run_sweep(spec, tmp_path / "shared", client=client, progress=False).results
    during: dict = {}

    def look(_row) -> None:  # while the sweep runs: every worker reads the uploaded copy
        if not during:
            during.update(client.run(lambda: (os.environ.get("SUSPENSION_FMU_DIR"),
                                              (Path(os.environ.get("SUSPENSION_FMU_DIR", "")) /
                                               "QuarterCarPlant.fmu").is_file())))

    before = client.run(lambda: os.environ.get("SUSPENSION_FMU_DIR"))
    up = run_sweep(spec, tmp_path / "up", client=client, progress=False, upload=True, on_row=look).results
    assert during and all(d and Path(d).name.startswith("suspension-sweep-") and has for d, has in during.values())
    pd.testing.assert_frame_equal(shared[list(KPI_NAMES)], up[list(KPI_NAMES)])
    # when the sweep ends, the upload folders are gone and the workers read what they read before
    assert not any(Path(d).exists() for d, _ in during.values())
    assert client.run(lambda: os.environ.get("SUSPENSION_FMU_DIR")) == before


def test_upload_folders_of_killed_workers_are_removed(tmp_path, monkeypatch):
    import socket
    import tempfile

    from orchestrator.sweep.upload import UPLOAD_OWNER, UPLOAD_PREFIX, UPLOADS, FMUUpload

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.delenv("SUSPENSION_FMU_DIR", raising=False)
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = int(gone.stdout)  # a process that has exited: like a SIGKILLed worker

    def folder(name: str, pid: int, created: float) -> Path:
        f = tmp_path / f"{UPLOAD_PREFIX}{name}"
        f.mkdir()
        (f / UPLOAD_OWNER).write_text(json.dumps({"host": socket.gethostname(), "pid": pid, "created": created}))
        (f / "QuarterCarPlant.fmu").write_bytes(b"x" * 1000)
        return f

    start = time.time()
    old_dead = folder("old-dead", dead, start - 3600)  # killed in an earlier sweep
    new_dead = folder("new-dead", dead, start + 1)  # killed during this sweep
    alive = folder("alive", os.getpid(), start - 3600)  # another sweep's worker, still running
    other = tmp_path / f"{UPLOAD_PREFIX}no-owner"
    other.mkdir()  # not written by a worker of ours: never touched
    plugin = FMUUpload({"scenario.json": b"{}"}, started=start)
    plugin.setup()
    mine = UPLOADS[plugin.digest]
    assert not old_dead.exists() and new_dead.exists() and alive.exists() and other.exists()
    assert os.environ["SUSPENSION_FMU_DIR"] == str(mine) and (mine / "scenario.json").is_file()
    plugin.teardown()  # the end of the sweep: its own folder and those its killed workers left
    assert not mine.exists() and not new_dead.exists() and alive.exists() and other.exists()
    assert "SUSPENSION_FMU_DIR" not in os.environ


def _bad(tmp_path: Path, name: str, spec) -> str:
    from orchestrator.sweep.spec import load_spec

    path = tmp_path / name
    path.write_text(spec if isinstance(spec, str) else json.dumps(spec), encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_spec(path)
    return str(err.value)


def test_malformed_specs_give_one_error_naming_file_and_field(tmp_path):
    msg = _bad(tmp_path, "many.json", {
        "scenario": "ideal-bump", "colour": "red",
        "grid": {"plant.nope": [1, 2], "controller.law": [], "plant.m_c": [94.38, 120, "heavy"], "plant.m_w": [23.92]},
        "zip": [["plant.m_c", "plant.m_w"]], "stop_time": -1})
    lines = msg.splitlines()
    assert all(str(tmp_path / "many.json") in line for line in lines)
    for needle in ("unknown field(s) ['colour']", "'grid.plant.nope'", "no variable 'nope'", "'grid.controller.law'",
                   "empty list", "'grid.plant.m_c[2]'", "needs a number", "'zip[0]'", "unequal length",
                   "'stop_time'"):
        assert needle in msg, needle
    assert "field 'grid': empty" in _bad(tmp_path, "empty.json", {"scenario": "ideal-bump", "grid": {}})
    assert "missing field 'scenario'" in _bad(tmp_path, "noscenario.json", {"grid": {"plant.m_c": [90]}})
    assert "field 'scenario'" in _bad(tmp_path, "unknown.json", {"scenario": "no-such", "grid": {"plant.m_c": [90]}})
    assert "is an output, not a parameter" in _bad(tmp_path, "output.json",
                                                  {"scenario": "ideal-bump", "grid": {"plant.F_dyn": [1.0]}})
    assert "not instance.parameter" in _bad(tmp_path, "ref.json", {"scenario": "ideal-bump", "grid": {"m_c": [1.0]}})
    assert "not valid JSON" in _bad(tmp_path, "syntax.json", "{\"scenario\": ")
    msg = _bad(tmp_path, "ref-engine.json", {"scenario": "est-bump", "engine": "reference",
                                             "grid": {"plant.sigma_x_cw": [1e-5]}})
    assert "field 'engine'" in msg and "estimator" in msg and "plant.sigma_x_cw" in msg
    assert "field 'seeds'" in _bad(tmp_path, "seeds.json", {"scenario": "ideal-bump", "grid": {"plant.m_c": [90]},
                                                             "seeds": [1]})
    # the command says the same, as one error (the suspension wrapper prints it and exits 2)
    with pytest.raises(InputError, match="unknown field"):
        _cli([str(tmp_path / "many.json"), "--out", str(tmp_path / "o")])


@pytest.mark.slow
def test_a_killed_worker_s_points_are_retried(tmp_path, monkeypatch):
    """A worker is killed (SIGKILL) in the middle of a run: the run held at tick 1000 (so it is
    surely running when the signal comes), the points it held run again on a live worker, and
    what the killed one left (its extraction folder) is removed at the end."""
    import tempfile
    import threading

    from orchestrator.sweep.runner import dask_client, run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    hold, tmp = tmp_path / "hold", tmp_path / "tmp"
    tmp.mkdir()
    for key, value in hold_env(hold, 1000, TMPDIR=str(tmp)).items():
        monkeypatch.setenv(key, value)  # the workers start with it
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    spec = spec_from_dict({"scenario": "ideal-bump", "stop_time": 5.0, "set": {"road.end": "hold"},
                           "grid": {"controller.law": ["passive", "skyhook", "sa-skyhook", "lqr", "adaptive-lqr",
                                                       "sa-adaptive"]}}, "<kill>")
    killed: list[str] = []
    lost: set[str] = set()  # point ids the killed worker held
    failed: list[BaseException] = []

    with dask_client(2) as c:
        pids = c.run(os.getpid)  # worker address → its process (a child of a nanny of this cluster)

        def kill_the_held_one() -> None:
            try:
                pid, _ = wait_for_hold(hold)
                address = next(a for a, p in pids.items() if p == pid)
                lost.update(str(k).rsplit("-", 1)[-1] for k in c.processing()[address])
                killed.append(address)
                os.kill(pid, signal.SIGKILL)
            except BaseException as exc:  # noqa: BLE001 - failed in the test's thread below
                failed.append(exc)

        killer = threading.Thread(target=kill_the_held_one, daemon=True)
        killer.start()
        res = run_sweep(spec, tmp_path / "out", client=c, progress=False, flush_every=1)
        killer.join()
    assert not failed, failed
    rows = res.results
    assert len(rows) == 6 and rows["error"].isna().all() and rows["point_id"].is_unique
    assert lost and lost <= set(rows["point_id"])
    again = rows[rows["point_id"].isin(lost)]
    assert (again["worker"] != killed[0]).all()  # rescheduled on a live worker, run to the end
    assert list(tmp.glob("suspension-cosim-*")) == []


def test_a_signal_as_a_part_is_written_keeps_its_rows_once(tmp_path, client, monkeypatch):
    """Ctrl-C the moment a part is in place (as a test that waits for the first part sends it): the
    part's rows are not written a second time when the sweep ends."""
    from orchestrator.sweep import store
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    spec = spec_from_dict({"scenario": "passive-bump", "stop_time": 0.2,
                           "grid": {"plant.m_c": [90.0, 100.0, 110.0]}}, "<signal>")
    write = store.write_part

    def signalled(out, rows):
        path = write(out, rows)
        if rows:
            os.kill(os.getpid(), signal.SIGINT)  # the part renamed into place, its rows still in the buffer
        return path

    monkeypatch.setattr(store, "write_part", signalled)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(spec, tmp_path / "out", client=client, progress=False, flush_every=1)
    finally:
        signal.signal(signal.SIGINT, previous)
    parts = store.read_parts(tmp_path / "out")
    assert len(parts) == 1 and parts["point_id"].is_unique
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["interrupted"] is True


@pytest.mark.slow
@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_interrupted_sweep_in_a_process_resumes(tmp_path, signame):
    """One point held at tick 1000 and another finished: the signal comes while the sweep surely
    runs. Exit 128 + the signal's number, the finished points kept, the held one's extraction
    folder removed; the same command again runs the rest, nothing twice."""
    spec = _write(tmp_path / "slow.json", {"scenario": "ideal-bump", "stop_time": 3.0,
                                           "grid": {"controller.law": ["passive", "skyhook", "sa-skyhook", "lqr"],
                                                    "road.scale": [0.8, 1.0, 1.2]}})
    out, hold, tmp = tmp_path / "out", tmp_path / "hold", tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", "2", "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=hold_env(hold, 1000, TMPDIR=str(tmp)), preexec_fn=sigint_as_at_a_terminal)
    try:
        wait_for_hold(hold, proc)
        wait_for("a finished point in parts/", lambda: list((out / "parts").glob("part-*.parquet")), proc)
        proc.send_signal(getattr(signal, signame))
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + getattr(signal, signame), err
    assert "resume" in err and "Traceback" not in err
    assert json.loads((out / "sweep.json").read_text())["interrupted"] is True
    assert list(tmp.glob("suspension-cosim-*")) == []
    before = pd.read_parquet(out / "results.parquet")
    assert 1 <= len(before) < 12
    hold.unlink()
    assert _cli([str(spec), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    rows = pd.read_parquet(out / "results.parquet")
    assert len(rows) == 12 and rows["point_id"].is_unique and rows["error"].isna().all()
    parts = pd.concat([pd.read_parquet(p) for p in (out / "parts").glob("part-*.parquet")])
    assert parts["point_id"].is_unique  # nothing ran twice
    merged = before.merge(rows, on="point_id", suffixes=("_a", "_b"))
    assert (merged["xdd_c_comf_rms_a"] == merged["xdd_c_comf_rms_b"]).all()


def test_front_engine_gives_the_gaps_of_a_variant(tmp_path, client):
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    spec = spec_from_dict({
        "scenario": "passive-P1", "engine": "front", "stop_time": 10.0,
        "set": {"road.profile": "iso8608", "road.gd_n0": 0.0001115371, "road.duration": 10.0, "front.stride": 150},
        "cases": {"variant": {"default": {}, "no lift-off": {"plant.tire_lift_off": False},
                              "unfiltered": {"front.comfort": "unfiltered"}}}}, "<front>")
    rows = run_sweep(spec, tmp_path / "front", client=client, progress=False).results
    assert len(rows) == 3 and rows["error"].isna().all()
    assert (abs(rows["passive_F_dyn_rms"] - 320.0) < 1e-3).all()  # the road recalibrated per variant
    assert rows["n_gains"].iloc[0] == 12 and rows["gap"].notna().all()
    assert rows["passive_comfort"].iloc[2] > rows["passive_comfort"].iloc[0]  # ‖ẍ_c‖_rms weighs every frequency


@pytest.mark.slow
def test_ordering_engine_checks_the_paper_findings_per_variant(tmp_path, client):
    """The combination search: each variant's roads recalibrated, the seven controllers run, the paper's
    findings on P1, P2 and P1+25 % counted; the ranked report written."""
    from orchestrator.analysis.kpis import compute_kpis
    from orchestrator.cosim.scenarios import load_scenario
    from orchestrator.reference.setup import reference_setup
    from orchestrator.reference.simulator import Passive, simulate
    from orchestrator.studies import write_study_report
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    base = {"road.profile": "iso8608", "road.gd_n0": 0.0001115371, "road.waviness": 2.0, "road.speed_kmh": 50.0,
            "road.duration": 60.0, "road.seed": 1}
    spec = spec_from_dict({
        "study": "ordering", "scenario": "ideal-P1", "engine": "ordering", "stop_time": 4.0, "set": base,
        "cases": {"variant": {"default": {}, "Table I, compensated": {
            "plant.friction_chassis_force": 20.0, "plant.friction_relative_force": 115.0,
            "ordering.friction_compensation": True}}}}, "<ordering>")
    res = run_sweep(spec, tmp_path / "ord", client=client, progress=False)
    rows = res.results
    assert len(rows) == 2 and rows["error"].isna().all(), rows["error"].tolist()
    for _, row in rows.iterrows():
        total = 0
        for road in ("P1", "P2", "P1+25%"):
            assert 0 <= row[f"agree_{road}"] <= row[f"checked_{road}"] and row[f"checked_{road}"] >= 1
            total += row[f"checked_{road}"]
        assert row["checked"] == total
        # every finding missed is listed once per miss
        missed = [m for m in str(row["differs"]).split(" | ") if m]
        assert len(missed) == row["checked"] - row["agree"]
    # P1 recalibrated per variant: the passive rig of the variant gives 320 N on the scaled road
    sc = load_scenario("ideal-P1", settings={**base, "plant.friction_chassis_force": 20.0,
                                             "plant.friction_relative_force": 115.0})
    road, _, plant, actuator, _ = reference_setup(sc.system, 4.0)
    scale = float(rows.loc[rows["variant"] == "Table I, compensated", "p1_scale"].iloc[0])
    d = simulate(road.scaled(scale), Passive(), plant, actuator, coupling="held").data
    kp = compute_kpis({"xdd_c": d["xdd_c"].to_numpy(), "F_dyn": d["F_dyn"].to_numpy(), "x_cw": d["x_cw"].to_numpy(),
                       "F": d["F"].to_numpy(), "v_act": d["v_act"].to_numpy()}, road.dt)
    assert float(kp["F_dyn_rms"]) == pytest.approx(320.0, rel=1e-4)
    assert rows["p1_scale"].nunique() == 2  # the friction moves the calibration
    files = write_study_report(spec, rows, tmp_path / "ord")
    text = files["report"].read_text()
    assert "which rig variant reproduces the Section V ordering" in text and "2 variants" in text
    assert files["chart"].stat().st_size > 5_000


def test_study_report_of_a_small_operating_map(tmp_path, client):
    from orchestrator.studies import write_study_report
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import spec_from_dict

    spec = spec_from_dict({
        "study": "operating-map", "scenario": "ideal-bump", "engine": "reference", "stop_time": 3.0,
        "set": {"road.profile": "iso8608", "road.duration": 3.0},
        "grid": {"road.road_class": ["A", "D"], "road.speed_kmh": [50.0], "plant.m_c": [94.38]},
        "cases": {"controller": {"passive": {"controller.law": "passive"},
                                 "sa-skyhook": {"controller.law": "sa-skyhook"},
                                 "adaptive/paper": {"controller.law": "adaptive-lqr", "controller.gain_set": "paper"},
                                 "adaptive/redesigned": {"controller.law": "adaptive-lqr",
                                                         "controller.gain_set": "redesigned"}}},
        "seeds": [1, 2]}, "<map>")
    res = run_sweep(spec, tmp_path / "map", client=client, progress=False)
    files = write_study_report(spec, res.results, tmp_path / "map")
    text = files["report"].read_text()
    assert "(a) Adaptive against the best fixed controller" in text and "16 runs" in text
    assert files["gain_map"].stat().st_size > 10_000 and files["keeps_map"].stat().st_size > 10_000
    gains = pd.read_csv(files["gains"])
    assert len(gains) == 4 and set(gains["adaptive"]) == {"adaptive/paper", "adaptive/redesigned"}
    # a failed point is named in the report and left out; with every point failed there is no report, but an error
    broken = res.results.copy()
    broken.loc[0, "error"] = "InputError: plant.m_c = -5.0 kg: must be > 0"
    text = write_study_report(spec, broken, tmp_path / "map-broken")["report"].read_text()
    assert "## 1 point(s) failed and are left out" in text and "must be > 0" in text
    with pytest.raises(InputError, match="none of the 16 points ran without error"):
        write_study_report(spec, res.results.assign(error="boom"), tmp_path / "map-dead")


@pytest.mark.slow
def test_a_sweep_on_a_running_scheduler_uploads_the_fmus(tmp_path):
    """The cluster recipe of docs/sweeps.md on this machine: ``dask scheduler`` and ``dask worker`` processes."""
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.exists():
        pytest.skip("the dask command is not installed beside this Python")
    env = {**os.environ, "SUSPENSION_FMU_DIR": str(tmp_path / "no-fmus-here")}  # the workers must get them uploaded
    where = tmp_path / "scheduler.json"  # the scheduler writes its address here once it listens (a free port)
    procs = [subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--scheduler-file", str(where), "--dashboard-address", ":0"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        address = wait_for("the scheduler's address", lambda: where.is_file() and _address(where), procs[0])
        procs.append(subprocess.Popen([str(dask_cli), "worker", "--scheduler-file", str(where), "--nworkers", "1",
                                       "--nthreads", "1", "--dashboard-address", ":0"], cwd=tmp_path, env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        spec = _write(tmp_path / "remote.json", {"scenario": "passive-bump", "stop_time": 1.0,
                                                 "grid": {"plant.m_c": [90.0, 110.0]}})
        assert _cli([str(spec), "--out", str(tmp_path / "out"), "--scheduler", address, "--quiet"]) == 0
        rows = pd.read_parquet(tmp_path / "out" / "results.parquet")
        assert len(rows) == 2 and rows["error"].isna().all()
        side = json.loads((tmp_path / "out" / "sweep.json").read_text())
        assert side["upload"] is True and side["scheduler"] == address
        single = _single_run("passive-bump", {"plant.m_c": 110.0}, 1.0)
        assert math.isclose(rows["xdd_c_comf_rms"].iloc[1], single["xdd_c_comf_rms"], rel_tol=1e-9)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _address(scheduler_file: Path) -> str | None:
    """The address a dask scheduler wrote into its ``--scheduler-file``, once the file is whole."""
    try:
        return json.loads(scheduler_file.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.mark.slow
def test_study_2_runs_its_three_sweeps_from_one_command(tmp_path, monkeypatch):
    """``suspension study passive-front``: the front table, the sag and the ordering search, each with its
    report, and an index linking them (small specs of the same names stand in for the shipped ones)."""
    from orchestrator import studies

    base = {"road.profile": "iso8608", "road.gd_n0": 0.0001115371, "road.duration": 60.0}
    specs = tmp_path / "specs"
    specs.mkdir()
    _write(specs / "passive_front.json", {
        "study": "passive-front", "scenario": "passive-P1", "engine": "front", "stop_time": 3.0,
        "set": {**base, "front.stride": 400}, "cases": {"variant": {"default": {}}}})
    _write(specs / "sag.json", {
        "study": "sag", "scenario": "ideal-P1", "engine": "reference", "stop_time": 3.0,
        "grid": {"road.scale": [1.0]},
        "cases": {"damper": {"asymmetric (SPEC)": {}},
                  "controller": {"passive": {"controller.law": "passive"}, "lqr": {"controller.law": "lqr"}}}})
    _write(specs / "ordering.json", {
        "study": "ordering", "scenario": "ideal-P1", "engine": "ordering", "stop_time": 3.0, "set": base,
        "cases": {"variant": {"default": {}}}})
    monkeypatch.setattr(studies, "SPEC_DIR", specs)
    out = tmp_path / "study2"
    assert _cli(["passive-front", "--out", str(out), "--workers", "2", "--quiet"], command="study") == 0
    index = (out / "README.md").read_text()
    for folder, report in (("passive-front", "passive_front.md"), ("sag", "sag.md"), ("ordering", "ordering.md")):
        assert (out / folder / report).is_file() and f"]({folder}/{report})" in index
        assert (out / folder / "results.parquet").is_file()
    assert "](ordering/figures/ordering.png)" in index and "](passive-front/figures/tornado.png)" in index
