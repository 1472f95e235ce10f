"""The Python API as a notebook user meets it: a run's KPIs with their units on its result, the same
numbers as ``suspension run``'s sidecar; the units of its columns; short displays of scenarios and
results (text and HTML); ``progress``; the plot helpers on co-simulation results; the one line before
the reference simulator compiles."""

from __future__ import annotations

import json
import math
import pickle
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

import orchestrator
from orchestrator import (
    KpiRecorder,
    KpiValues,
    ResultWriter,
    load_scenario,
    result_kpis,
    run_scenario,
)
from orchestrator.analysis.kpis import KPI_COLUMNS, KPIS
from orchestrator.cli import main
from orchestrator.cosim.fmu_lookup import bundled_fmu_dir
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu

#: 5 s at 1 ms: two whole blocks of a streamed run (4096 ticks) and a part, so the KPIs are combined.
STOP = 5.0
#: A path in a display: a folder name after a slash, at the start or after a space or a quote.
ABSOLUTE_PATH = re.compile(r"(^|[\s'\"(=])/[\w.-]+/")


@pytest.fixture(scope="module")
def est_p1():
    """est-P1 for STOP s with m_c = 120 kg, held in memory."""
    sc = load_scenario("est-P1", stop_time=STOP)
    sc.set("plant.m_c", 120)
    return sc, run_scenario(sc)


def test_the_kpis_on_the_result_are_the_sidecars_of_suspension_run_bit_for_bit(est_p1, tmp_path, capsys):
    sc, res = est_p1
    assert main(["run", "est-P1", "--stop-time", str(STOP), "--set", "plant.m_c=120", "--out", str(tmp_path)]) == 0
    side = json.loads((tmp_path / "est-P1.csv.json").read_text())
    assert isinstance(res.kpis, KpiValues) and dict(res.kpis) == side["kpis"]  # ==: bit for bit
    assert res.meta["kpis"] == side["kpis"]
    # streamed to a file from Python: the same numbers
    writer = ResultWriter(tmp_path / "api.csv")
    with writer:
        streamed = run_scenario(load_scenario("est-P1", stop_time=STOP, settings={"plant.m_c": 120}),
                                recorders=[writer])
        writer.commit(streamed.meta)
    assert streamed.data is None and dict(streamed.kpis) == side["kpis"]
    # a KpiRecorder of the user's own is the one the run uses
    mine = KpiRecorder()
    again = run_scenario(load_scenario("est-P1", stop_time=STOP, settings={"plant.m_c": 120}), recorders=[mine])
    assert again.kpis == mine.kpis == side["kpis"]
    # the whole-signal computation agrees to rounding (it sums in another order)
    whole = result_kpis(res.data, 1e-3)
    for k, v in side["kpis"].items():
        assert whole[k] == pytest.approx(v, rel=1e-12, abs=1e-12), k


def test_the_kpis_are_plain_floats_with_their_units(est_p1):
    _, res = est_p1
    kpis = res.kpis
    assert list(kpis) == [k.name for k in KPIS]
    assert all(type(v) is float for v in kpis.values())
    assert kpis.units == {k.name: k.unit for k in KPIS}
    assert kpis.units["F_dyn_rms"] == "N" and kpis.units["xdd_c_comf_rms"] == "m/s2"
    assert kpis["F_dyn_rms"] == pytest.approx(np.sqrt(np.mean(res.data["plant.F_dyn"] ** 2)), rel=1e-12)
    assert json.loads(json.dumps(kpis)) == dict(kpis)
    back = pickle.loads(pickle.dumps(kpis))
    assert back == kpis and back.units == kpis.units
    table = kpis.table()
    assert list(table.columns) == ["value", "unit", "symbol", "description"]
    assert table.loc["x_cw_std", "unit"] == "m" and table.loc["x_cw_std", "value"] == kpis["x_cw_std"]
    assert result_kpis(res.data, 1e-3).units == kpis.units


def test_the_columns_carry_the_units_of_the_model_descriptions(est_p1):
    from orchestrator.checks.golden import signal_units

    _, res = est_p1
    assert res.units == res.data.attrs["units"] == res.meta["units"]
    assert list(res.units) == list(res.data.columns)
    assert res.units["time"] == "s"
    assert {res.units[c] for c in ("plant.x_cw", "actuator.F", "plant.xdd_c", "controller.u_v")} == {"m", "N", "m/s2",
                                                                                                     "V"}
    declared = signal_units(res.meta["fmus"], [c for c in res.data.columns if c != "time"])  # read on its own
    assert {c: u for c, u in res.units.items() if u and c != "time"} == declared


def test_a_scenario_shows_in_a_few_lines_without_paths(est_p1):
    sc, _ = est_p1
    text = repr(sc)
    assert len(text) < 600  # was 3,180 characters with five absolute FMU paths
    assert not ABSOLUTE_PATH.search(text) and str(bundled_fmu_dir()) not in text
    assert text.startswith("Scenario 'est-P1': road P1, stop time 5 s, law adaptive-lqr, gauss-seidel at 1 ms")
    for name in ("RoadProfile (road)", "QuarterCarPlant (plant)", "AdaptiveSuspensionController (controller)"):
        assert name in text
    assert "settings: plant.m_c=120" in text
    page = ET.fromstring(sc._repr_html_())  # well-formed
    assert "est-P1" in "".join(page.itertext()) and not ABSOLUTE_PATH.search(sc._repr_html_())
    # the road a setting makes is the road shown
    other = load_scenario("est-P1", stop_time=1, settings={"road.profile": "P2"})
    assert repr(other).startswith("Scenario 'est-P1': road P2, stop time 1 s")


def test_a_result_shows_its_run_and_its_kpis_with_units(est_p1):
    _, res = est_p1
    text = repr(res)
    assert len(text) < 1200  # was 5,184 characters
    assert not ABSOLUTE_PATH.search(text)
    assert "5001 ticks x 41 signals at 1 ms" in text and "law adaptive-lqr" in text
    for k in KPIS:
        unit = "" if k.unit in ("", "-") else f" {k.unit}"
        assert f"{k.name} {res.kpis[k.name]:.4g}{unit}" in text
    html = res._repr_html_()
    cells = ["".join(td.itertext()) for td in ET.fromstring(html).iter("td")]
    for k in KPIS:
        i = cells.index(k.name)
        assert float(cells[i + 1]) == pytest.approx(res.kpis[k.name], rel=1e-5) and cells[i + 2] == k.unit
    assert not ABSOLUTE_PATH.search(html)


def test_the_reference_simulators_result_shows_likewise():
    from orchestrator import load_road, simulate

    run = simulate(load_road("bump"))
    text = repr(run)
    assert len(text) < 800 and text.startswith("SimulationResult: bump, 3001 ticks x 20 signals at 1 ms (3 s)")
    kpis = run.kpis()
    assert isinstance(kpis, KpiValues) and f"F_dyn_rms {kpis['F_dyn_rms']:.4g} N" in text
    cells = ["".join(td.itertext()) for td in ET.fromstring(run._repr_html_()).iter("td")]
    assert "x_cw_std" in cells and "m/s2" in cells
    assert run.units["x_cw"] == "m" and run.data.attrs["units"]["F"] == "N" and run.units["time"] == "s"


def test_progress_true_draws_a_bar_or_a_line(monkeypatch, capsys):
    sc = load_scenario("ideal-bump", stop_time=0.5)
    calls = []
    run_scenario(sc, progress=lambda t, stop: calls.append((t, stop)))
    assert len(calls) == 100 and calls[-1] == pytest.approx((0.5, 0.5))
    assert all(b[0] > a[0] for a, b in zip(calls, calls[1:]))
    capsys.readouterr()
    run_scenario(load_scenario("ideal-bump", stop_time=0.5), progress=True)
    err = capsys.readouterr().err
    assert "ideal-bump: 100%" in err and "0.50/0.5 s" in err  # tqdm's bar
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # as without tqdm
    run_scenario(load_scenario("ideal-bump", stop_time=0.5), progress=True)
    err = capsys.readouterr().err
    assert "\r  ideal-bump:    0.50 / 0.5 s simulated" in err and err.endswith("\n")
    with pytest.raises(InputError, match="progress 'yes'"):
        run_scenario(load_scenario("ideal-bump", stop_time=0.5), progress="yes")


def test_the_time_series_plot_takes_results_of_either_simulator(est_p1):
    from orchestrator import load_road, simulate, time_series_figure
    from orchestrator.report.figures import PLOT_COLUMNS, signal_frame

    _, res = est_p1
    assert PLOT_COLUMNS == {"x_g": "road.x_g", **{s: KPI_COLUMNS[s] for s in ("xdd_c", "F_dyn", "x_cw", "F")}}
    from plant_fmu.roads import RoadSignal

    p1 = load_road("P1")
    ref = simulate(RoadSignal("P1", p1.x_g[: len(res.data)], p1.dt))  # as long as the co-simulation
    fig = time_series_figure({"co-simulation": res, "reference": ref, "its table": res.data}, "P1")
    axes = fig.axes
    drawn = [line.get_ydata() for line in axes[3].get_lines() if len(line.get_ydata()) > 2]
    assert np.array_equal(drawn[0], res.data["plant.x_cw"].to_numpy() * 100)  # cm
    assert np.array_equal(drawn[1], ref.data["x_cw"].to_numpy() * 100)
    assert np.array_equal(axes[0].get_lines()[0].get_ydata(), res.data["road.x_g"].to_numpy() * 100)
    assert list(signal_frame(res).columns) == ["time", *PLOT_COLUMNS]
    with pytest.raises(InputError, match="no signal 'x_cw' \\(nor 'plant.x_cw'\\)"):
        signal_frame(res.data.drop(columns=["plant.x_cw"]))
    with pytest.raises(InputError, match="not list"):
        time_series_figure({"a": [1, 2]}, "P1")
    with pytest.raises(InputError, match="at least one run"):
        time_series_figure({}, "P1")


def test_the_entry_points_are_importable_from_the_top():
    for name in ("result_kpis", "KpiRecorder", "ResultWriter", "KpiValues", "run_scenario", "load_scenario",
                 "time_series_figure", "CoSimulationInterrupted", "RunResult", "Scenario"):
        assert name in orchestrator.__all__ and getattr(orchestrator, name) is not None
    assert orchestrator.ResultWriter.__module__ == "orchestrator.results"


ANNOUNCE = textwrap.dedent("""
    import numba
    from orchestrator.reference import _jit

    @numba.njit(cache=True)
    def twice(x):
        return 2 * x

    said = _jit.announce_compile(twice)
    assert twice(21) == 42
    again = _jit.announce_compile(twice)
    print(said, again, _jit.needs_compile(twice))
""")


def test_the_first_compile_is_said_in_one_line_before_it(tmp_path):
    script = tmp_path / "kernel.py"
    script.write_text(ANNOUNCE)
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("SUSPENSION_NO_JIT", None)
    first = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["True", "False", "False"]
    lines = [x for x in first.stderr.splitlines() if "compiling the reference simulator" in x]
    assert len(lines) == 1 and str(tmp_path / "cache") in lines[0]
    second = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert second.stdout.split() == ["False", "False", "False"]  # cached: nothing to say
    assert "compiling" not in second.stderr


def test_a_kpi_value_is_named_with_its_unit_where_it_has_one():
    kpis = KpiValues({"F_dyn_rms": 12.5, "lift_off_share": 0.25})
    assert kpis.units == {"F_dyn_rms": "N", "lift_off_share": "1"}
    assert repr(kpis) == "KpiValues(F_dyn_rms 12.5 N, lift_off_share 0.25)"
    kpis["x_cw_std"] = np.float64(0.01)
    assert type(kpis["x_cw_std"]) is float and kpis.units["x_cw_std"] == "m"
    assert math.isnan(KpiValues({"F_rms": float("nan")})["F_rms"])
    assert pd.DataFrame({"a": kpis}).loc["F_dyn_rms", "a"] == 12.5


def test_every_argument_of_run_scenario_is_honoured_or_refused():
    sc = load_scenario("ideal-bump", stop_time=0.1)
    res = run_scenario(sc, record=["plant.x_cw", "road.x_g"])
    assert list(res.data.columns) == ["time", "plant.x_cw", "road.x_g"] and res.kpis is None
    assert list(res.units) == ["time", "plant.x_cw", "road.x_g"]
    assert "KPIs: none (the run lacks the plant/actuator signals)" in repr(res)
    for record, message in ((["plant.x_cv"], "plant has no variable 'x_cv'; did you mean plant.x_c"),
                            (["nix.x"], "no instance 'nix'; the instances: road, plant, actuator, controller"),
                            (["x_cw"], "'x_cw' is not of the form instance.variable"),
                            ("plant.x_cw", "give a list of signal names")):
        with pytest.raises(InputError, match=re.escape(message)):
            run_scenario(sc, record=record)
    with pytest.raises(InputError, match="recorders: object is not a recorder"):
        run_scenario(sc, recorders=[object()])
