"""Performance measures: comfort filter, KPIs on signals with closed-form values, gain (41)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from orchestrator.analysis.kpis import (
    COMFORT_GAIN,
    COMFORT_POLES,
    COMFORT_ZEROS,
    F_STAT_DEFAULT,
    KPI_NAMES,
    comfort_filter,
    comfort_filter_sos,
    compute_kpis,
    kpi_table,
    performance_gain,
    violations,
)

DT = 1e-3


def test_discrete_comfort_filter_matches_continuous_within_5_percent():
    f = np.geomspace(0.5, 50.0, 400)
    _, h_c = signal.freqs_zpk(COMFORT_ZEROS, COMFORT_POLES, COMFORT_GAIN, 2 * np.pi * f)
    _, h_d = signal.sosfreqz(comfort_filter_sos(DT), worN=f, fs=1 / DT)
    rel = np.abs(np.abs(h_d) / np.abs(h_c) - 1)
    assert rel.max() < 0.05
    assert rel.max() < 0.01  # what the pre-warped bilinear transform achieves


def test_comfort_filter_has_unit_gain_in_the_comfort_band():
    # |G_f,comf| ≈ 1 at 4–8 Hz (SPEC): a 6 Hz sine passes with its amplitude
    t = np.arange(20000) * DT
    y = comfort_filter(np.sin(2 * np.pi * 6 * t), DT)
    assert np.max(np.abs(y[10000:])) == pytest.approx(1.04, abs=0.01)


def _sine(amp, f, n=10000, phase=0.0):
    t = np.arange(n) * DT
    return amp * np.sin(2 * np.pi * f * t + phase)


def test_kpis_of_signals_with_closed_form_values():
    n = 10000  # 10 s, whole periods of 1 Hz
    sig = {
        "xdd_c": np.zeros(n),
        "F_dyn": _sine(300.0, 1.0, n) - 50.0,
        "x_cw": 0.002 + _sine(0.01, 1.0, n),
        "F": _sine(400.0, 1.0, n),
        "v_act": _sine(0.5, 1.0, n),  # in phase with F: P = 200 sin², positive everywhere
    }
    k = compute_kpis(sig, DT)
    assert set(k) == set(KPI_NAMES)
    assert k["F_dyn_rms"] == pytest.approx(np.sqrt(300**2 / 2 + 50**2), rel=1e-9)
    assert k["F_dyn_min"] == pytest.approx(-350.0, rel=1e-6)
    assert k["x_cw_std"] == pytest.approx(0.01 / np.sqrt(2), rel=1e-9)
    assert k["x_cw_min"] == pytest.approx(-0.008, rel=1e-5)
    assert k["x_cw_max_abs"] == pytest.approx(0.012, rel=1e-5)
    assert k["F_rms"] == pytest.approx(400 / np.sqrt(2), rel=1e-9)
    assert k["F_max_abs"] == pytest.approx(400.0, rel=1e-6)
    # rms of 200 sin² = 200 √(3/8)
    assert k["P_plus_rms"] == pytest.approx(200 * np.sqrt(3 / 8), rel=1e-9)
    assert k["xdd_c_comf_rms"] == 0.0


def test_positive_power_counts_only_the_positive_half():
    n = 10000
    sig = {"xdd_c": np.zeros(n), "F_dyn": np.zeros(n), "x_cw": np.zeros(n),
           "F": _sine(400.0, 1.0, n), "v_act": -_sine(0.5, 1.0, n)}  # always absorbing
    assert compute_kpis(sig, DT)["P_plus_rms"] == 0.0


def test_kpis_vectorise_over_a_batch():
    rng = np.random.default_rng(1)
    batch = {s: rng.normal(size=(3, 5000)) for s in ("xdd_c", "F_dyn", "x_cw", "F", "v_act")}
    k = compute_kpis(batch, DT)
    for i in range(3):
        one = compute_kpis({s: v[i] for s, v in batch.items()}, DT)
        for name in KPI_NAMES:
            assert k[name][i] == pytest.approx(one[name], rel=1e-12)


def test_gain_41():
    assert performance_gain(0.65, 1.0) == pytest.approx(0.35)
    assert performance_gain(-600.0, -800.0) == pytest.approx(0.25)  # less negative minimum
    assert np.isnan(performance_gain(5.0, 0.0))


def test_kpi_table_marks_bound_violations():
    base = {**{k: 1.0 for k in KPI_NAMES}, "x_cw_max_abs": 0.03, "x_cw_std": 0.01}
    runs = {"passive": {**base, "F_dyn_rms": 300.0, "F_dyn_min": -900.0},
            "bad": {**base, "F_dyn_rms": 400.0, "F_dyn_min": -1200.0, "x_cw_max_abs": 0.06}}
    t = kpi_table(runs)
    assert len(t) == 2 * len(KPI_NAMES)
    v = violations(t)
    assert set(v["run"]) == {"bad"}
    assert set(v["kpi"]) == {"F_dyn_rms", "F_dyn_min", "x_cw_max_abs"}
    row = t[(t.run == "bad") & (t.kpi == "F_dyn_rms")].iloc[0]
    assert row["gain"] == pytest.approx(1 - 400 / 300)
    assert row["bound"] == pytest.approx(1160.5 / 3, abs=0.02)


def test_bounds_include_the_deflection_std_of_requirement_3():
    from orchestrator.analysis.kpis import X_CW_STD_LIMIT, bounds, broken_bounds

    assert bounds()["x_cw_std"] == ("<=", pytest.approx(0.05 / 3))  # x̄_cw/3 by the 3σ rule
    ok = {"F_dyn_rms": 386.0, "F_dyn_min": -1000.0, "x_cw_std": X_CW_STD_LIMIT, "x_cw_max_abs": 0.05,
          "F_rms": 800.0, "F_max_abs": 4000.0}
    assert broken_bounds(ok) == []  # every limit itself is kept (≤), min F_dyn strictly above -F_stat
    bad = {**ok, "x_cw_std": 0.017, "F_dyn_rms": 386.9, "F_dyn_min": -1161.0}
    assert broken_bounds(bad) == ["F_dyn_rms", "F_dyn_min", "x_cw_std"]


def test_lift_off_reading_on_gaussian_roads_compares_with_passive():
    from orchestrator.analysis.kpis import kept_bounds, lift_off_share

    f_stat = 1160.5
    f_dyn = np.array([[-f_stat, 0.0, 10.0, -f_stat], [-f_stat, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(lift_off_share(f_dyn, f_stat), [0.5, 0.25])
    run = {"F_dyn_min": -f_stat, "lift_off_share": 0.25}
    assert kept_bounds(run, f_stat)["F_dyn_min"] is False  # strict: lifted once is a break
    assert kept_bounds(run, f_stat, passive_lift_off=0.25)["F_dyn_min"] is True  # no more than passive
    assert kept_bounds({**run, "lift_off_share": 0.26}, f_stat, passive_lift_off=0.25)["F_dyn_min"] is False
    # whole sweeps at once: arrays in, arrays out
    arr = kept_bounds({"F_dyn_rms": np.array([300.0, 400.0])}, np.array([1160.5, 1500.0]))
    np.testing.assert_array_equal(arr["F_dyn_rms"], [True, True])  # 400 N is within 1500/3


def test_kpi_table_reads_min_F_dyn_as_lift_off_on_gaussian_roads():
    base = {k: 1.0 for k in KPI_NAMES} | {"x_cw_std": 0.01, "x_cw_max_abs": 0.03, "F_dyn_min": -F_STAT_DEFAULT}
    runs = {"passive": {**base, "lift_off_share": 0.02}, "less": {**base, "lift_off_share": 0.01},
            "more": {**base, "lift_off_share": 0.03}}
    strict = violations(kpi_table(runs))
    assert set(strict.loc[strict.kpi == "F_dyn_min", "run"]) == {"passive", "less", "more"}
    read = violations(kpi_table(runs, lift_off=True))
    assert set(read.loc[read.kpi == "F_dyn_min", "run"]) == {"more"}


def test_the_lift_off_row_judges_its_own_share_against_its_own_bound():
    base = {k: 1.0 for k in KPI_NAMES} | {"x_cw_std": 0.01, "x_cw_max_abs": 0.03, "F_dyn_min": -F_STAT_DEFAULT}
    runs = {"passive": {**base, "lift_off_share": 0.02}, "more": {**base, "lift_off_share": 0.03}}
    rows = kpi_table(runs, lift_off=True).set_index(["run", "kpi"])
    assert rows.loc[("more", "lift_off_share"), "bound"] == 0.02
    assert rows.loc[("more", "lift_off_share"), "within"] is False
    assert rows.loc[("passive", "lift_off_share"), "within"] is True
    strict = kpi_table(runs).set_index(["run", "kpi"])  # not a Gaussian road: no bound, no verdict of its own
    assert strict.loc[("more", "F_dyn_min"), "within"] is False
    assert strict.loc[("more", "lift_off_share"), "within"] is pd.NA
