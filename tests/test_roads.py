"""Road inputs: bump (5), ISO 8608 synthesis, CSV profiles, named roads."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from plant_fmu.errors import InputError
from plant_fmu.roads import (
    ISO_CLASSES,
    RoadSignal,
    bump_profile,
    bump_road,
    csv_road,
    iso8608_psd,
    iso8608_road,
    load_road,
    road_names,
)


def test_bump_peak_and_length():
    t_peak = 0.5 + 0.5 * 0.5 / (8 / 3.6)
    assert bump_profile(np.array([t_peak]))[0] == pytest.approx(0.045, rel=1e-15)
    assert bump_profile(t_peak) == bump_profile([t_peak])[0]
    road = bump_road()
    x_g = np.asarray(road.x_g)
    assert x_g.max() == pytest.approx(0.045, rel=1e-4)  # nearest tick to the crest
    on = np.flatnonzero(x_g > 0)
    assert (on[-1] - on[0] + 2) * road.dt == pytest.approx(0.225, abs=road.dt)
    assert road.duration == 3.0 and road.n_steps == 3000
    assert x_g[: on[0]].max() == 0.0 and on[0] * road.dt == pytest.approx(0.5, abs=1.5 * road.dt)


def test_step_velocity_carries_position_from_tick_to_tick():
    road = load_road("P1")
    np.testing.assert_allclose(road.x_g[0] + np.cumsum(road.xd_g[:-1]) * road.dt, road.x_g[1:], atol=1e-15)


def _octaves(lo: float, hi: float) -> list[tuple[float, float]]:
    edges = lo * 2.0 ** np.arange(20)
    return [(a, 2 * a) for a in edges if 2 * a <= hi * 1.0001]


def test_iso_road_psd_matches_gd_per_octave_band():
    gd, w, v = ISO_CLASSES["C"], 2.0, 50 / 3.6
    road = iso8608_road(road_class="C", waviness=w, speed_kmh=50, duration=120, seed=7, fade_in=0.0)
    x = np.asarray(road.x_g)[:-1]
    fs_spatial = 1.0 / (v * road.dt)  # samples per metre
    n_p, psd_p = signal.periodogram(x, fs=fs_spatial, window="boxcar", detrend=False)
    n_w, psd_w = signal.welch(x, fs=fs_spatial, nperseg=x.size // 8, detrend=False)
    for lo, hi in _octaves(0.011, 2.83):
        expect = np.mean(iso8608_psd(np.linspace(lo, hi, 2001), gd, w))
        sel = (n_p >= lo) & (n_p < hi)
        got = np.mean(psd_p[sel])
        assert got == pytest.approx(expect, rel=0.15), f"periodogram, octave {lo:.3f}-{hi:.3f}"
        sel = (n_w >= lo) & (n_w < hi)
        if lo >= 8 * n_w[1]:  # Welch resolves the band with >= 8 bins
            assert np.mean(psd_w[sel]) == pytest.approx(expect, rel=0.15), f"Welch, octave {lo:.3f}-{hi:.3f}"


def test_iso_road_total_power_matches_integral_of_gd():
    gd = 1e-4
    road = iso8608_road(gd_n0=gd, waviness=2.0, speed_kmh=50, duration=60, seed=1, fade_in=0.0)
    n1, n2 = 0.011, 2.83
    var = gd * 0.1**2 * (1 / n1 - 1 / n2)  # ∫ G_d(n0) (n/n0)^-2 dn
    assert np.var(road.x_g[:-1]) == pytest.approx(var, rel=0.05)


def test_same_seed_same_road_other_seed_other_road():
    a = iso8608_road(road_class="B", speed_kmh=30, duration=10, seed=3)
    b = iso8608_road(road_class="B", speed_kmh=30, duration=10, seed=3)
    c = iso8608_road(road_class="B", speed_kmh=30, duration=10, seed=4)
    assert np.array_equal(a.x_g, b.x_g)
    assert not np.allclose(a.x_g, c.x_g)


def test_fade_in_starts_the_road_flat():
    r = iso8608_road(road_class="B", duration=10, seed=1, fade_in=0.5)
    assert r.x_g[0] == 0.0 and abs(r.xd_g[0]) < 1e-4 < np.std(r.xd_g)


def test_scaling_multiplies_amplitude():
    r = load_road("P1")
    np.testing.assert_allclose(load_road("P1+25%").x_g, 1.25 * np.asarray(r.x_g), rtol=1e-15)
    np.testing.assert_allclose(r.scaled(2.0).xd_g, 2.0 * np.asarray(r.xd_g), rtol=1e-12)


def test_named_roads_are_listed():
    assert road_names() == ["bump", "P1", "P2", "P1+25%"]
    with pytest.raises(InputError, match="known roads: bump, P1, P2, P1\\+25%"):
        load_road("P3")


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"road_class": "Z"}, "road_class 'Z'"),
        ({"gd_n0": -1.0}, "gd_n0"),
        ({}, "exactly one of gd_n0 or road_class"),
        ({"road_class": "A", "waviness": float("nan")}, "waviness"),
        ({"road_class": "A", "duration": 0.0005, "fade_in": 0.0}, "whole number"),
        ({"road_class": "A", "duration": 1.0, "speed_kmh": 0.01, "fade_in": 0.0}, "no frequency"),
    ],
)
def test_bad_iso_parameters_are_named(kwargs, words):
    with pytest.raises(InputError, match=words):
        iso8608_road(**kwargs)


def test_csv_distance_profile_at_speed(tmp_path):
    f = tmp_path / "road.csv"
    s = np.linspace(10.0, 30.0, 401)  # starts at 10 m: the road starts at its first row
    f.write_text("# measured\ndistance,elevation\n" + "\n".join(f"{a},{0.01 * np.sin(a)}" for a in s))
    road = csv_road(f, speed_kmh=36.0)  # 10 m/s -> 2 s
    assert road.duration == pytest.approx(2.0)
    assert road.x_g[1000] == pytest.approx(0.01 * np.sin(20.0), abs=2e-6)  # t = 1 s -> s = 20 m


def test_csv_time_profile(tmp_path):
    f = tmp_path / "road.csv"
    f.write_text("time,x_g\n0,0\n0.5,0.01\n1.0,0.0\n")
    road = csv_road(f)
    assert road.n_steps == 1000 and road.x_g[250] == pytest.approx(0.005)


@pytest.mark.parametrize(
    ("text", "speed", "words"),
    [
        ("dist,height\n0,0\n1,0\n", 10.0, "lack 'distance,elevation'"),
        ("distance,elevation\n0,0\n2,0\n1,0\n", 10.0, "line 4: distance 1.0 is not greater than the previous 2.0"),
        ("distance,elevation\n0,0\n1,abc\n", 10.0, "line 3: column 'elevation' has 'abc'"),
        ("distance,elevation\n0,0\n1\n", 10.0, "line 3: no value in column 'elevation'"),
        ("distance,elevation\n0,0\n1,nan\n", 10.0, "not finite"),
        ("distance,elevation\n0,0\n1,0\n", None, "needs a speed"),
        ("time,x_g\n0,0\n1,0\n", 10.0, "takes no speed"),
        ("", None, "empty"),
    ],
)
def test_bad_csv_is_refused_naming_file_line_and_column(tmp_path, text, speed, words):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=words) as info:
        csv_road(f, speed_kmh=speed)
    assert "bad.csv" in str(info.value)


def test_missing_csv_file():
    with pytest.raises(InputError, match="no such file"):
        csv_road("/nonexistent/road.csv", speed_kmh=10)


def test_road_signal_refuses_non_finite_samples():
    with pytest.raises(InputError, match=r"x_g\[2\]"):
        RoadSignal("r", np.array([0.0, 0.0, np.inf, 0.0]))
