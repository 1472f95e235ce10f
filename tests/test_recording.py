"""What a result file records: a subset of the signals (``--record``), every N-th tick (``--every``),
in CSV and Parquet, said in the sidecar; ``plot`` reads both formats and only the columns it draws."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from orchestrator.cli import main
from orchestrator.results import ResultWriter, read_result, read_result_meta, select_columns

COLUMNS = ["plant.x_cw", "plant.F_dyn", "actuator.F", "controller.u_v"]
STEP = 1e-3


def _stream(path, fmt, record, every, n_ticks=23, block=4):
    """Ticks 0 .. n_ticks-1 of four columns, value 10*tick + column, handed over in blocks of ``block``."""
    rows = np.arange(n_ticks)[:, None] * 10.0 + np.arange(len(COLUMNS))[None, :]
    with ResultWriter(path, fmt, record=record, every=every) as w:
        w.open(COLUMNS, STEP)
        for first in range(0, n_ticks, block):
            w.block(first, rows[first:first + block].copy())
        return w.commit({"scenario": "synthetic"})


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_a_subset_every_third_tick_across_uneven_blocks(tmp_path, fmt):
    path, side = _stream(tmp_path / f"r.{fmt}", fmt, "plant.*,controller.u_v", 3)
    data = read_result(path)
    assert list(data.columns) == ["time", "plant.x_cw", "plant.F_dyn", "controller.u_v"]
    ticks = np.arange(0, 23, 3)  # 0, 3, ..., 21: from tick 0, across blocks of 4
    assert data["time"].to_numpy().tolist() == (ticks * STEP).tolist()  # tick * step, not a sum of steps
    assert data["plant.x_cw"].tolist() == (ticks * 10.0).tolist()
    assert data["plant.F_dyn"].tolist() == (ticks * 10.0 + 1).tolist()
    assert data["controller.u_v"].tolist() == (ticks * 10.0 + 3).tolist()
    for meta in (json.loads(side.read_text()), read_result_meta(path)):
        assert meta["recorded"] == {"signals": ["plant.x_cw", "plant.F_dyn", "controller.u_v"],
                                    "patterns": ["plant.*", "controller.u_v"], "every": 3, "interval_s": 3 * STEP}
        assert meta["ticks"] == len(ticks)
    if fmt == "parquet":  # the sidecar inside the file says the same
        import pyarrow.parquet as pq

        inside = json.loads(pq.ParquetFile(path).metadata.metadata[b"suspension"])
        assert inside["recorded"]["every"] == 3


def test_patterns_select_in_the_columns_order_and_a_pattern_matching_nothing_is_refused():
    from plant_fmu.errors import InputError

    assert select_columns(COLUMNS, "controller.u_v,plant.x_*") == ["plant.x_cw", "controller.u_v"]
    assert select_columns(COLUMNS, ["*.F*"]) == ["plant.F_dyn", "actuator.F"]
    assert select_columns(COLUMNS, "time") == []  # time alone: it is always written
    assert select_columns(COLUMNS, None) == COLUMNS
    with pytest.raises(InputError, match=r"--record 'plant\.F_dny': matches no recorded signal; did you mean "
                                         r"plant\.F_dyn"):
        select_columns(COLUMNS, "plant.F_dny")


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_run_records_three_signals_every_10_ticks_and_the_kpis_of_every_tick(tmp_path, fmt):
    full_dir, part_dir = tmp_path / "full", tmp_path / "part"
    base = ["run", "est-bump", "--stop-time", "0.5", "--format", fmt]
    assert main([*base, "--out", str(full_dir)]) == 0
    assert main([*base, "--out", str(part_dir), "--record", "plant.F_dyn,plant.x_cw,controller.u_v",
                 "--every", "10"]) == 0
    full = read_result(full_dir / f"est-bump.{fmt}")
    part = read_result(part_dir / f"est-bump.{fmt}")
    assert list(part.columns) == ["time", "plant.x_cw", "plant.F_dyn", "controller.u_v"]
    assert len(full) == 501 and len(part) == 51
    # the recorded ticks are the full run's ticks 0, 10, ..., 500, bit for bit
    np.testing.assert_array_equal(part.to_numpy(), full.iloc[::10][list(part.columns)].to_numpy())
    meta_full = json.loads((full_dir / f"est-bump.{fmt}.json").read_text())
    meta_part = json.loads((part_dir / f"est-bump.{fmt}.json").read_text())
    assert meta_part["kpis"] == meta_full["kpis"]  # computed in the master from every tick
    assert meta_part["recorded"]["every"] == 10 and meta_part["recorded"]["interval_s"] == pytest.approx(0.01)
    assert meta_full["recorded"]["every"] == 1 and len(meta_full["recorded"]["signals"]) == len(full.columns) - 1


def test_run_refuses_a_pattern_matching_nothing_before_the_run(tmp_path, capsys):
    assert main(["run", "est-bump", "--stop-time", "0.1", "--out", str(tmp_path), "--record", "plant.nothing"]) == 2
    assert "--record 'plant.nothing': matches no recorded signal" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    assert main(["run", "est-bump", "--stop-time", "0.1", "--out", str(tmp_path), "--every", "0"]) == 2
    assert "--every 0: needs a whole number of ticks, at least 1" in capsys.readouterr().err


def test_simulate_records_a_subset_every_fifth_tick_as_parquet(tmp_path):
    out = tmp_path / "sim.parquet"
    assert main(["simulate", "--controller", "k_safe", "--record", "F_dyn,x_cw", "--every", "5",
                 "--out", str(out)]) == 0
    data = read_result(out)
    assert list(data.columns) == ["time", "x_cw", "F_dyn"] and len(data) == 601  # 3 s of the bump at 5 ms
    meta = read_result_meta(out)
    assert meta["recorded"]["every"] == 5 and meta["recorded"]["interval_s"] == pytest.approx(0.005)
    full = tmp_path / "full.csv"
    assert main(["simulate", "--controller", "k_safe", "--out", str(full)]) == 0
    assert meta["kpis"] == read_result_meta(full)["kpis"]  # from every tick


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_plot_reads_csv_and_parquet_and_only_the_columns_it_draws(tmp_path, monkeypatch, fmt):
    import orchestrator.results as results

    assert main(["run", "est-bump", "--stop-time", "0.3", "--format", fmt, "--out", str(tmp_path)]) == 0
    read = []
    real = results.read_result

    def spy(path, columns=None):
        read.append(columns)
        return real(path, columns)

    monkeypatch.setattr(results, "read_result", spy)
    path = tmp_path / f"est-bump.{fmt}"
    assert main(["plot", str(path), "--columns", "plant.F_dyn,controller.u_v"]) == 0
    assert read == [["time", "plant.F_dyn", "controller.u_v"]]
    png = path.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    png.unlink()
    read.clear()
    assert main(["plot", str(path)]) == 0  # the key signals, not all 41
    assert read[0][0] == "time" and 1 < len(read[0]) < 10
    assert all(c.split(".")[-1] in ("x_g", "xdd_c", "F_dyn", "x_cw", "F") for c in read[0][1:])


def test_plot_says_what_it_cannot_read(tmp_path, capsys):
    side = tmp_path / "r.json"
    side.write_text("{}")
    assert main(["plot", str(side)]) == 2
    err = capsys.readouterr().err
    assert "plot reads result files as CSV (.csv) or Parquet (.parquet)" in err and "r.json is neither" in err
    fake = tmp_path / "fake.parquet"
    fake.write_text("time,x\n0,1\n")
    assert main(["plot", str(fake)]) == 2
    assert "fake.parquet: not a Parquet result file" in capsys.readouterr().err
    table = tmp_path / "t.csv"
    pd.DataFrame({"time": [0.0, 0.001], "x": [1.0, 2.0]}).to_csv(table, index=False)
    assert main(["plot", str(table), "--columns", "y"]) == 2
    assert "--columns: no column(s) y; columns: x" in capsys.readouterr().err
