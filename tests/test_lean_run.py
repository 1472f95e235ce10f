"""What keeps ``suspension run`` lean, each the same as what it replaced: the compiled CSV formatter (the
shortest text that reads back bit for bit, Arrow's bytes), the KPIs' compiled block sums (numpy's and
scipy's bits), the comfort filter designed without scipy (scipy's bits), a road's length without its
samples, a run that imports no scipy, pandas, pyarrow or numba, and recorders that work off the
stepping thread on blocks that are theirs to keep."""

from __future__ import annotations

import csv
import io
import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.analysis import kpis
from orchestrator.cosim import cblocks
from orchestrator.cosim.master import Execution, Recorder
from orchestrator.cosim.scenarios import load_scenario
from orchestrator.results import ResultWriter, read_result

compiled = pytest.mark.skipif(cblocks.library() is None, reason="the master's compiled extension is not built")


def _doubles(n: int, seed: int = 1) -> np.ndarray:
    """Every kind of double: random bit patterns (every exponent, subnormals, NaNs), signals' magnitudes,
    whole numbers, powers of two and ten, the edges of the plain and the exponent layouts."""
    rng = np.random.default_rng(seed)
    special = [0.0, -0.0, 1.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
               1.7976931348623157e308, np.inf, -np.inf, np.nan, 1e23, 9007199254740993.0, 0.1, 0.3, 1 / 3, 2 / 3,
               1e-6, 1e-7, 9.999999999999999e-7, 1e10, 9999999999.999998, 1e15, 1e16, 1e21, 1e22, 5e-5, 12345.0]
    return np.concatenate([rng.integers(0, 2**64, n, dtype=np.uint64).view(np.float64),
                           rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n),
                           rng.integers(-10**6, 10**6, n // 10).astype(float), special,
                           [2.0**k for k in range(-1074, 1024)], [10.0**k for k in range(-323, 309)]])


def _arrow_text(values: np.ndarray) -> list[str]:
    import pyarrow as pa
    import pyarrow.csv as pcsv

    sink = io.BytesIO()
    pcsv.write_csv(pa.table({"v": pa.array(values, type=pa.float64())}), sink,
                   pcsv.WriteOptions(include_header=False, quoting_style="none"))
    return sink.getvalue().decode().split("\n")[:-1]


@compiled
def test_the_compiled_formatter_writes_the_shortest_text_that_reads_back_bit_for_bit():
    values = _doubles(200_000)
    text = cblocks.format_values(values)
    assert len(text) == len(values)
    for v, t in zip(values.tolist(), text):
        if v != v:
            assert t == "nan"
            continue
        assert struct.pack("<d", float(t)) == struct.pack("<d", v), (v, t)  # -0.0 too
        # the digits of Python's repr, the shortest that round-trip (the closest of them)
        digits = t.lstrip("-").split("e")[0].replace(".", "").strip("0") or "0"
        assert digits == (repr(v).lstrip("-").split("e")[0].replace(".", "").strip("0") or "0"), (v, t)


@compiled
def test_the_compiled_formatter_lays_out_each_value_as_arrow_does():
    values = _doubles(50_000, seed=2)
    assert cblocks.format_values(values) == _arrow_text(values)


@compiled
@pytest.mark.fmu
def test_a_result_is_the_same_file_with_the_compiled_formatter_or_arrows(tmp_path, monkeypatch):
    """Byte for byte, with a subset of the signals and every third tick, blocks not a multiple of it."""
    sc = load_scenario("est-bump")
    fast = ResultWriter(tmp_path / "fast.csv", record="plant.*,controller.u_v", every=3)
    res = Execution(sc.system, block_ticks=500).run(1.5, [fast])
    fast.commit(res.meta)
    monkeypatch.setattr(cblocks, "csv_formatter", lambda: None)  # Arrow's formatter, as without the extension
    slow = ResultWriter(tmp_path / "slow.csv", record="plant.*,controller.u_v", every=3)
    res = Execution(sc.system, block_ticks=500).run(1.5, [slow])
    slow.commit(res.meta)
    assert slow._csv is None and fast._csv is not None
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "slow.csv").read_bytes()
    back = read_result(tmp_path / "fast.csv")
    assert len(back) == 501 and np.array_equal(back["time"].to_numpy(), np.arange(0, 1501, 3) * 1e-3)


@pytest.mark.parametrize("dt", [1e-3, 5e-4, 2e-3, 5e-3, 1e-4, 3.3e-3])
def test_the_comfort_filter_is_designed_as_scipy_designs_it_bit_for_bit(dt):
    from scipy import signal

    fs = 1.0 / dt
    w0 = 2 * np.pi * 6.0
    warped = w0 / (2.0 * np.tan(w0 / (2.0 * fs)))
    z, p, k = signal.bilinear_zpk(kpis.COMFORT_ZEROS, kpis.COMFORT_POLES, kpis.COMFORT_GAIN, warped)
    ours = kpis.comfort_filter_sos(dt)
    assert np.array_equal(ours.view(np.int64), signal.zpk2sos(z, p, k).view(np.int64))
    assert np.max(np.abs(ours - signal.zpk2sos(z, p, k))) <= 1e-15  # the brief's bound, trivially


def test_the_sections_of_other_real_filters_are_scipys_too():
    from scipy import signal

    rng = np.random.default_rng(5)
    for n_z, n_p in ((0, 1), (1, 2), (2, 2), (3, 5), (4, 4), (5, 7)):
        z = -rng.uniform(0.1, 500, n_z)
        p = -rng.uniform(0.1, 500, n_p)
        zd, pd_, kd = kpis.bilinear_zpk(z, p, 3.0, 1000.0)
        ref = signal.bilinear_zpk(z, p, 3.0, 1000.0)
        assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip((zd, pd_, kd), ref))
        assert np.array_equal(kpis.zpk2sos(zd, pd_, kd), signal.zpk2sos(*ref))


@pytest.mark.parametrize("shape", [(1,), (7,), (129,), (4096,), (60001,), (3, 1000), (2, 3, 517)])
def test_the_kpis_block_by_block_are_the_same_bits_compiled_or_with_numpy_and_scipy(shape):
    rng = np.random.default_rng(sum(shape))
    fast, plain = kpis.KpiStream(1e-3), kpis.KpiStream(1e-3)
    plain._lib = None  # numpy and scipy.signal.sosfilt
    for _ in range(3):
        block = {s: rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 3) for s in kpis.KPI_SIGNALS}
        fast.update(block)
        plain.update(block)
    a, b = fast.result(), plain.result()
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(np.asarray(a[k]).view(np.int64), np.asarray(b[k]).view(np.int64)), k
    if cblocks.library() is not None:
        assert fast._lib is not None


def test_a_blocks_columns_strided_as_the_recorder_hands_them_give_the_same_kpis():
    rows = np.random.default_rng(9).standard_normal((4096, 41))
    cols = dict(zip(kpis.KPI_SIGNALS, (3, 7, 9, 20, 11)))
    fast, plain = kpis.KpiStream(1e-3), kpis.KpiStream(1e-3)
    plain._lib = None
    for s in (fast, plain):
        s.update({name: rows[:, k] for name, k in cols.items()})
    assert all(np.array_equal(fast.result()[k], plain.result()[k]) for k in kpis.KPI_NAMES)
    whole = kpis.compute_kpis({name: np.ascontiguousarray(rows[:, k]) for name, k in cols.items()}, 1e-3)
    assert all(np.array_equal(fast.result()[k], whole[k]) for k in kpis.KPI_NAMES)  # one block: bit for bit


@pytest.mark.parametrize("dt", [1e-3, 5e-4, 2e-3, 3e-3])
def test_a_named_roads_length_from_its_data_is_the_length_of_its_samples(dt):
    from orchestrator.cosim.prepare import named_road_length
    from plant_fmu.roads import load_road, road_names

    known = 0
    for name in road_names():
        road = load_road(name, dt)  # the bundle's roads pass the checks of their samples
        length = named_road_length(name, dt)
        if length is not None:
            known += 1
            assert length == road.duration and road.name == name
    assert known >= 3  # bump, P1, P2 (a scaled road is made to be checked)
    assert named_road_length("no such road", dt) is None


def _heavy_imports_of_a_run(out: Path, *args: str) -> str:
    """``suspension run est-P1 --stop-time 0.5 --out OUT ARGS`` in a process of its own: the heavy
    modules it imported, comma-separated and sorted."""
    code = ("import sys\nfrom orchestrator.cli import main\n"
            "code = main(['run', 'est-P1', '--stop-time', '0.5', '--out', *sys.argv[1:]])\n"
            "heavy = sorted(m for m in ('scipy', 'pandas', 'pyarrow', 'numba', 'matplotlib', 'orchestrator.studies',"
            " 'orchestrator.reference') if m in sys.modules)\n"
            "print('HEAVY', ','.join(heavy)); sys.exit(code)")
    proc = subprocess.run([sys.executable, "-c", code, str(out), *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return next(x for x in proc.stdout.splitlines() if x.startswith("HEAVY")).split(" ", 1)[1]


@pytest.mark.fmu
def test_a_csv_run_imports_no_scipy_pandas_pyarrow_or_numba(tmp_path):
    heavy = _heavy_imports_of_a_run(tmp_path / "out")
    expected = "" if cblocks.library() is not None else "pyarrow,scipy"  # Arrow formats, scipy filters
    assert heavy == expected
    side = json.loads((tmp_path / "out" / "est-P1.csv.json").read_text())
    back = pd.read_csv(tmp_path / "out" / "est-P1.csv")
    assert len(back) == side["ticks"] == 501 and set(side["kpis"]) == set(kpis.KPI_NAMES)


@pytest.mark.fmu
def test_a_parquet_run_imports_pyarrow_but_no_pandas_scipy_or_numba(tmp_path):
    """Arrow's arrays are made from the blocks' bytes (``pa.array`` would import pandas, 0.3 s, inside
    the run: the first block would hold the steps up); the file holds the CSV's doubles."""
    heavy = _heavy_imports_of_a_run(tmp_path / "out", "--format", "parquet")
    assert heavy == ("pyarrow" if cblocks.library() is not None else "pyarrow,scipy")
    _heavy_imports_of_a_run(tmp_path / "csv")
    back = pd.read_parquet(tmp_path / "out" / "est-P1.parquet")
    with open(tmp_path / "csv" / "est-P1.csv", newline="") as f:  # Python's float(): the text's own doubles
        header, *lines = list(csv.reader(f))
    assert list(back.columns) == header
    values = np.array([[float(v) for v in line] for line in lines])
    assert np.array_equal(back.to_numpy(np.float64), values)  # the same doubles


class _Keeper(Recorder):
    """Keeps every block it is handed, as a recorder with a thread of its own would."""

    def __init__(self):
        self.blocks = []

    def open(self, columns, step):
        pass

    def block(self, first, rows):
        self.blocks.append((first, rows))


@pytest.mark.fmu
def test_the_blocks_handed_over_are_the_recorders_to_keep():
    """Each block is a copy, the same one for every recorder, and not written to: kept blocks are
    the run's ticks after the run."""
    sc = load_scenario("passive-bump")
    whole = Execution(sc.system).run(1.0).data
    a, b = _Keeper(), _Keeper()
    Execution(sc.system, block_ticks=300).run(1.0, [a, b])
    assert [f for f, _ in a.blocks] == [0, 300, 600, 900]
    assert all(x is y and not x.flags.writeable for (_, x), (_, y) in zip(a.blocks, b.blocks))
    kept = np.concatenate([rows for _, rows in a.blocks])
    assert np.array_equal(kept, whole.drop(columns="time").to_numpy())
