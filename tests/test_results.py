"""Result files of a streamed run: CSV and Parquet read back bit for bit, blocks as the run goes,
KPIs accumulated block by block equal to those of the whole signals, partial results."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from orchestrator.analysis.kpis import KPI_NAMES, KpiRecorder, KpiStream, compute_kpis, result_kpis
from orchestrator.cosim.master import CoSimulationError, Execution, Recorder
from orchestrator.cosim.scenarios import load_scenario
from orchestrator.results import PARQUET_META_KEY, ResultWriter, iter_result_blocks, read_result, read_result_meta

pytestmark = pytest.mark.fmu


def _bits(a) -> np.ndarray:
    """The doubles as their 64-bit patterns: equal only if bit for bit (-0.0, NaN payloads included)."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.int64)


class _Sizes(Recorder):
    """Records the first tick and length of every block handed over."""

    def __init__(self):
        self.blocks: list[tuple[int, int]] = []

    def open(self, columns, step):
        self.columns = list(columns)

    def block(self, first, rows):
        self.blocks.append((first, len(rows)))


@pytest.fixture(scope="module")
def whole():
    """est-bump for 3 s held in memory: what every streamed form must reproduce."""
    sc = load_scenario("est-bump")
    return Execution(sc.system).run(3.0).data


def test_csv_and_parquet_read_back_bit_for_bit_in_blocks_and_row_groups(tmp_path, whole):
    sc = load_scenario("est-bump")
    csv, parquet, sizes, kpis = (ResultWriter(tmp_path / "r.csv"), ResultWriter(tmp_path / "r.parquet"), _Sizes(),
                                 KpiRecorder())
    res = Execution(sc.system, block_ticks=700).run(3.0, [csv, parquet, sizes, kpis])
    assert res.data is None and res.meta["recording"] == {"streamed": True, "block_ticks": 700}
    # 3001 ticks in blocks of 700, handed over in order as the run went: memory of one block
    assert sizes.blocks == [(0, 700), (700, 700), (1400, 700), (2100, 700), (2800, 201)]
    for w in (csv, parquet):
        w.commit(res.meta)
    for name in ("r.csv", "r.parquet"):
        back = read_result(tmp_path / name)
        assert list(back.columns) == list(whole.columns)
        assert np.array_equal(_bits(back.to_numpy()), _bits(whole.to_numpy())), name
    f = pq.ParquetFile(tmp_path / "r.parquet")
    assert [f.metadata.row_group(i).num_rows for i in range(f.metadata.num_row_groups)] == [700, 700, 700, 700, 201]
    inside = json.loads(f.metadata.metadata[PARQUET_META_KEY.encode()])  # the file's key-value metadata
    beside = json.loads((tmp_path / "r.parquet.json").read_text())
    assert inside == beside and inside["ticks"] == 3001 and inside["format"] == "parquet"
    assert read_result_meta(tmp_path / "r.parquet") == beside
    # only the needed columns, block by block, from either file
    for name in ("r.csv", "r.parquet"):
        parts = list(iter_result_blocks(tmp_path / name, ["time", "plant.F_dyn"], block_ticks=1000))
        assert [len(p) for p in parts] == [1000, 1000, 1000, 1]
        assert np.array_equal(_bits(pd.concat(parts)["plant.F_dyn"]), _bits(whole["plant.F_dyn"]))
    # the KPIs of the blocks equal those of the whole signals to rounding
    want = result_kpis(whole, 1e-3)
    assert set(kpis.kpis) == set(KPI_NAMES)
    for k in KPI_NAMES:
        assert kpis.kpis[k] == pytest.approx(want[k], rel=1e-12, abs=1e-300), k
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))


def test_the_command_writes_the_runs_data_at_full_precision(tmp_path, whole):
    from orchestrator.cli import main

    for fmt in ("csv", "parquet"):
        assert main(["run", "est-bump", "--stop-time", "3", "--format", fmt, "--out", str(tmp_path)]) == 0
        back = read_result(tmp_path / f"est-bump.{fmt}")
        assert np.array_equal(_bits(back.to_numpy()), _bits(whole.to_numpy())), fmt
        side = json.loads((tmp_path / f"est-bump.{fmt}.json").read_text())
        assert side["format"] == fmt and side["ticks"] == len(whole)
        assert side["kpis"]["F_dyn_rms"] == pytest.approx(result_kpis(whole, 1e-3)["F_dyn_rms"], rel=1e-12)


def test_a_refused_step_keeps_the_streamed_ticks_as_the_partial_result(tmp_path):
    sc = load_scenario("passive-bump")
    sc.system.inputs[("actuator", "u_v")] = 1e4  # the rig diverges after a while: the plant refuses a step
    writer = ResultWriter(tmp_path / "p.parquet")
    with pytest.raises(CoSimulationError) as info:
        Execution(sc.system, block_ticks=128).run(2.0, [writer])
    exc = info.value
    assert exc.result is None and 1 < exc.ticks == round(exc.time / 1e-3) + 1
    part, side = writer.keep_partial({"error": str(exc), "failed_at_s": exc.time})
    assert part.name == "p.partial.parquet" and side.name == "p.partial.parquet.json"
    sc.system.inputs[("actuator", "u_v")] = 1e4
    with pytest.raises(CoSimulationError) as held:  # the same run held in memory: the same ticks
        Execution(sc.system).run(2.0)
    assert np.array_equal(_bits(read_result(part).to_numpy()), _bits(held.value.result.to_numpy()))
    assert json.loads(side.read_text())["partial"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.partial.parquet", "p.partial.parquet.json"]


def test_kpis_in_uneven_blocks_equal_the_whole_signals_over_a_batch():
    rng = np.random.default_rng(7)
    n = 20001
    sig = {"xdd_c": rng.standard_normal((3, n)) * 2.0, "F_dyn": rng.standard_normal((3, n)) * 300.0,
           "x_cw": 0.004 + 0.01 * rng.standard_normal((3, n)), "F": 100.0 * rng.standard_normal((3, n)),
           "v_act": 0.1 * rng.standard_normal((3, n))}
    whole = compute_kpis(sig, 1e-3)
    stream = KpiStream(1e-3)
    cuts = [0, 1, 7, 4096, 9000, 15000, n]
    for a, b in zip(cuts[:-1], cuts[1:]):
        stream.update({k: v[:, a:b] for k, v in sig.items()})
    got = stream.result()
    for k in KPI_NAMES:
        np.testing.assert_allclose(got[k], whole[k], rtol=1e-12, err_msg=k)
    np.testing.assert_array_equal(got["xdd_c_max_abs"], np.max(np.abs(sig["xdd_c"]), axis=-1))  # exact
    # ||x||_std of a sine sampled over whole periods: amplitude / sqrt(2), in blocks
    t = np.arange(100000) * 1e-3
    x = 0.003 + 0.02 * np.sin(2 * np.pi * 2.0 * t)
    stream = KpiStream(1e-3)
    for a in range(0, len(t), 3333):
        zeros = np.zeros(len(t[a:a + 3333]))
        stream.update({"xdd_c": zeros, "F_dyn": zeros, "x_cw": x[a:a + 3333], "F": zeros, "v_act": zeros})
    assert float(stream.result()["x_cw_std"]) == pytest.approx(0.02 / np.sqrt(2), rel=1e-9)


def test_full_precision_csv_of_a_frame_reads_back_exactly(tmp_path):
    from orchestrator.results import write_result

    values = np.array([0.1, 1 / 3, -0.0, 5e-324, 1e300, -1e-7, 2.0**53 + 2, np.pi * 1e-12, 123456.789e10])
    frame = pd.DataFrame({"time": np.arange(len(values)) * 1e-3, "x": values})
    path, side = write_result(frame, tmp_path / "f.csv", {"note": "t"})
    back = pd.read_csv(path)
    assert np.array_equal(_bits(back.to_numpy()), _bits(frame.to_numpy()))
    assert json.loads(side.read_text())["note"] == "t"


@pytest.mark.parametrize("thread", ["C", "Python"])
def test_a_write_that_fails_in_the_writers_thread_stops_the_run_and_publishes_nothing(tmp_path, monkeypatch, thread):
    """The blocks are written by the writer's own thread (in C where it runs, else in Python): a failure
    there is raised in the run's thread, and no result or sidecar appears. The write fails as a full
    disk would, in the middle of the run: at the third block the file's descriptor becomes /dev/full's
    (every write answers ENOSPC)."""
    import os

    from orchestrator.cosim import cblocks

    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    if thread == "Python":
        monkeypatch.setattr(cblocks, "csv_writer_thread", lambda *a, **k: None)
    elif cblocks.csv_writer_thread(1, np.zeros(1, dtype=np.int64), 1, 1.0, False) is None:
        pytest.skip("no C writer thread here (Windows, or the extension is not built)")
    writer = ResultWriter(tmp_path / "r.csv")

    class FillsTheDisk:  # a recorder before the writer: its third block makes the disk full
        seen = 0

        def open(self, columns, step):
            pass

        def block(self, first, rows):
            FillsTheDisk.seen += 1
            if FillsTheDisk.seen == 3:
                full = os.open("/dev/full", os.O_WRONLY)
                os.dup2(full, writer._file.fileno())
                os.close(full)

    sc = load_scenario("passive-bump")
    with pytest.raises(OSError, match=r"r\.csv: writing the result failed: .*No space left on device"):
        with writer:
            res = Execution(sc.system, block_ticks=100).run(1.0, [FillsTheDisk(), writer])
            writer.commit(res.meta)
    assert FillsTheDisk.seen >= 3
    assert list(tmp_path.iterdir()) == []  # neither the result, nor its sidecar, nor the temporary file


def test_the_c_writer_thread_writes_the_python_threads_bytes_and_never_takes_the_gil(tmp_path, monkeypatch):
    """The C thread's file is the Python thread's byte for byte. And it needs no GIL: here the run's thread
    waits for it while holding the GIL (``suspension_writer_done`` called through ``ctypes.PyDLL``), which
    a thread that takes the GIL could never satisfy (in a child process, with a deadline)."""
    import subprocess
    import sys

    from orchestrator.cosim import cblocks

    if cblocks.csv_writer_thread(1, np.zeros(1, dtype=np.int64), 1, 1.0, False) is None:
        pytest.skip("no C writer thread here (Windows, or the extension is not built)")
    sc = load_scenario("est-bump")
    files = {}
    for name in ("C", "Python"):
        if name == "Python":
            monkeypatch.setattr(cblocks, "csv_writer_thread", lambda *a, **k: None)
        with ResultWriter(tmp_path / f"{name}.csv", every=3) as writer:
            res = Execution(sc.system, block_ticks=250).run(2.0, [writer])
            writer.commit(res.meta, say=False)
        files[name] = (tmp_path / f"{name}.csv").read_bytes()
    assert files["C"] == files["Python"] and files["C"].count(b"\n") == 1 + len(range(0, 2001, 3))
    code = ("import ctypes, os, sys, numpy as np\n"
            "from orchestrator.cosim import cblocks\n"
            "fd = os.open(sys.argv[1], os.O_WRONLY | os.O_CREAT, 0o644)\n"
            "w = cblocks.csv_writer_thread(fd, np.arange(3, dtype=np.int64), 1, 1e-3, True)\n"
            "rows = np.arange(3000.0).reshape(1000, 3)\n"
            "w.put(0, rows)\n"
            "held = ctypes.PyDLL(w._lib._name).suspension_writer_done\n"
            "held.restype, held.argtypes = ctypes.c_longlong, [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]\n"
            "print('DONE', held(w._handle, 1, w._state.ctypes.data))\n"
            "w.drain()\n")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "held.csv")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "DONE 1" in proc.stdout, proc.stderr
    lines = (tmp_path / "held.csv").read_text().splitlines()
    assert len(lines) == 1000 and lines[1] == "0.001,3,4,5"


def test_the_run_ends_when_its_file_is_written_whole(tmp_path):
    """The run's wall time holds the last block's write (the recorders' flush), and the file has
    every tick in order when the run returns, before the commit."""
    sc = load_scenario("passive-bump")
    writer = ResultWriter(tmp_path / "r.csv")
    res = Execution(sc.system, block_ticks=64).run(1.0, [writer])
    assert not writer._worker.running  # flushed inside the run
    got = pd.read_csv(writer.tmp)
    assert len(got) == 1001 and np.array_equal(got["time"].to_numpy(), np.arange(1001) * 1e-3)
    writer.commit(res.meta)
    assert read_result_meta(tmp_path / "r.csv")["ticks"] == 1001


def test_a_forked_child_leaves_its_parents_c_writer_thread_alone(tmp_path):
    """A process forked while a run writes (a worker pool started from a notebook) holds a copy of the
    writer without its thread: dropping it there returns at once instead of waiting for that thread."""
    import os
    import time

    from orchestrator.cosim import cblocks

    fd = os.open(tmp_path / "f.csv", os.O_WRONLY | os.O_CREAT, 0o644)
    w = cblocks.csv_writer_thread(fd, np.arange(2, dtype=np.int64), 1, 1e-3, True)
    if w is None or not hasattr(os, "fork"):
        os.close(fd)
        pytest.skip("no C writer thread or no fork here")
    w.put(0, np.zeros((10, 2)))
    pid = os.fork()
    if pid == 0:  # the child: the parent's thread is not here
        w.drain()
        os._exit(0 if not w.running else 1)
    deadline = time.monotonic() + 120
    while (done := os.waitpid(pid, os.WNOHANG))[0] == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    if done[0] == 0:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
    assert done[0] == pid and os.waitstatus_to_exitcode(done[1]) == 0
    w.drain()
    os.close(fd)
    assert (tmp_path / "f.csv").read_text().count("\n") == 10
