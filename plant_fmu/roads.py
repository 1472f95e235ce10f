"""Road inputs: the bump (5), ISO 8608 random roads, users' CSV profiles, named roads.

A road is a :class:`RoadSignal`: the displacement ``x_g`` sampled at every tick
``t_n = n dt`` (n = 0 … N) and the road velocity ``ẋ_g[n] = (x_g[n+1] - x_g[n]) / dt``
held over step n. With that velocity held, the plant's integrated road position meets
``x_g`` exactly at every tick (no drift between the position and velocity inputs).
The named roads (bump, P1, P2, P1+25%) are data in ``plant_fmu/data/roads.json``;
P1 and P2 carry their calibrated G_d(n0) there (``suspension calibrate`` recomputes it).

Every road is finite: its last sample is tick N, at its length ``N dt``. What lies past it
is the road's *end behaviour* (:data:`ROAD_ENDS`, :meth:`RoadSignal.window`): ``error``
(nothing does; a run or step past the end is refused, naming the length), ``hold`` (the
last height, velocity 0) or ``repeat`` (the record again, shifted to go on from where it
ended: continuous in position, each lap with the same velocities).

Standard library only, as everything inside an FMU: a road's samples are ``array('d')``
(``numpy.asarray`` takes them without a copy), its random phases come from
:class:`fmu_glue.noise.Generator` (numpy's ``default_rng``, bit for bit) and its inverse FFT
from :mod:`plant_fmu.fft`.

Over 400 lines because it is every kind of road in one place (the RoadProfile FMU bundles it
whole): the signal and its end behaviour, the bump, ISO 8608, CSV profiles with their checks,
and the named roads' data.
"""

from __future__ import annotations

import bisect
import csv
import json
import math
import operator
import stat
from array import array
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from itertools import repeat
from pathlib import Path
from typing import Any

from fmu_glue.noise import Generator
from plant_fmu.data_files import data_path
from plant_fmu.errors import InputError
from plant_fmu.fft import irfft, polar

DT = 1e-3

#: What a finite road does past its last sample (the road FMU's parameter ``end``); the first is the default.
ROAD_ENDS = ("error", "hold", "repeat")
#: The road FMU's road when nothing else is set: the 60 s surrogate P1.
DEFAULT_PROFILE = "P1"
#: Plausibility bounds on a road (the plant's bounds on its inputs x_g and xd_g): anything beyond is a
#: wrong unit or a broken file, not a road.
MAX_ELEVATION = 100.0  # m
MAX_ROAD_VELOCITY = 1e3  # m/s

#: ISO 8608 class geometric means of G_d(n0) in m³ (SPEC: 1e-6 m³ × 16, 64, …).
ISO_CLASSES = {c: 16e-6 * 4 ** i for i, c in enumerate("ABCDEFGH")}
ISO_N0 = 0.1  # cycles/m
ISO_BAND = (0.011, 2.83)  # cycles/m


def _samples(values: Any, what: str) -> array:
    """``values`` (any one-dimensional sequence of numbers, a numpy array too) as ``array('d')``."""
    if getattr(values, "ndim", 1) != 1:
        raise InputError(f"{what} must be a 1-D array of at least 2 samples, got shape {values.shape}")
    try:
        return array("d", values)
    except TypeError:
        try:
            return array("d", [float(v) for v in values])
        except (TypeError, ValueError):
            raise InputError(f"{what} must be a 1-D sequence of numbers") from None


@dataclass(frozen=True)
class RoadSignal:
    """Road displacement sampled at 1 kHz, with the step-held velocity derived from it.

    Attributes
    ----------
    name : str
    x_g : (N+1,) array('d')
        Road displacement at the ticks, m (not to be changed).
    dt : float
        Tick length, s.
    meta : dict
        How the road was made (kind, parameters), for result sidecars.
    lap_head : array('d') or None
        The first samples of the record as the laps after the first play them with ``end =
        repeat``, where they differ from ``x_g``: an ISO 8608 road's samples without its fade-in,
        so that the road loops as the periodic sum of cosines it is (m). None: every lap is ``x_g``.
    """

    name: str
    x_g: array
    dt: float = DT
    meta: dict = field(default_factory=dict)
    lap_head: array | None = field(default=None, repr=False)
    xd_g: array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        x = _samples(self.x_g, f"road {self.name!r}: x_g")
        if len(x) < 2:
            raise InputError(f"road {self.name!r}: x_g must be a 1-D array of at least 2 samples, got {len(x)}")
        if not all(map(math.isfinite, x)):
            k = next(k for k, value in enumerate(x) if not math.isfinite(value))
            raise InputError(f"road {self.name!r}: x_g[{k}] = {x[k]!r} is not finite")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise InputError(f"road {self.name!r}: dt = {self.dt!r} must be > 0")
        if max(map(abs, x)) > MAX_ELEVATION:
            k = next(k for k, value in enumerate(x) if abs(value) > MAX_ELEVATION)
            raise InputError(f"road {self.name!r}: x_g = {x[k]!r} m at t = {k * self.dt:.6g} s is beyond the "
                             f"plausible |x_g| <= {MAX_ELEVATION:g} m")
        v = array("d", map(operator.truediv, map(operator.sub, x[1:], x), repeat(self.dt)))  # (x[k+1] - x[k]) / dt
        v.append(v[-1])
        if max(map(abs, v)) > MAX_ROAD_VELOCITY:
            k = next(k for k, value in enumerate(v) if abs(value) > MAX_ROAD_VELOCITY)
            raise InputError(f"road {self.name!r}: the road rises by {x[k + 1] - x[k]!r} m in one {self.dt:g} s "
                             f"step at t = {k * self.dt:.6g} s, a velocity beyond the plausible "
                             f"{MAX_ROAD_VELOCITY:g} m/s")
        object.__setattr__(self, "x_g", x)
        object.__setattr__(self, "xd_g", v)
        if self.lap_head is not None:
            head = _samples(self.lap_head, f"road {self.name!r}: lap_head")
            if not (0 < len(head) < len(x)) or not all(map(math.isfinite, head)):
                raise InputError(f"road {self.name!r}: lap_head must hold 1 to {len(x) - 1} finite samples")
            object.__setattr__(self, "lap_head", head)

    def copy(self) -> RoadSignal:
        """The same road with its own sample arrays (no checks: this road passed them)."""
        road = object.__new__(RoadSignal)
        for name, value in (("name", self.name), ("x_g", array("d", self.x_g)), ("dt", self.dt),
                            ("meta", dict(self.meta)), ("xd_g", array("d", self.xd_g)),
                            ("lap_head", None if self.lap_head is None else array("d", self.lap_head))):
            object.__setattr__(road, name, value)
        return road

    @property
    def n_steps(self) -> int:
        return len(self.x_g) - 1

    @property
    def duration(self) -> float:
        return self.n_steps * self.dt

    @property
    def time(self) -> array:
        """The ticks' times ``n dt`` (s)."""
        return array("d", [k * self.dt for k in range(len(self.x_g))])

    def scaled(self, factor: float, name: str | None = None) -> RoadSignal:
        """The same road with its amplitude multiplied by ``factor``."""
        if not math.isfinite(factor):
            raise InputError(f"road {self.name!r}: scale factor {factor!r} is not finite")
        peak = max(map(abs, self.x_g)) * abs(factor)
        steep = max(map(abs, self.xd_g)) * abs(factor)
        if not (peak <= MAX_ELEVATION and steep <= MAX_ROAD_VELOCITY):
            raise InputError(f"scale = {factor!r}: road {self.name!r} would reach |x_g| = {peak:.3g} m and "
                             f"|xd_g| = {steep:.3g} m/s, beyond the plausible {MAX_ELEVATION:g} m and "
                             f"{MAX_ROAD_VELOCITY:g} m/s")
        head = None if self.lap_head is None else array("d", [v * factor for v in self.lap_head])
        return RoadSignal(name or f"{self.name}*{factor:g}", array("d", [v * factor for v in self.x_g]), self.dt,
                          {**self.meta, "scale": self.meta.get("scale", 1.0) * factor}, head)

    def end_problem(self, t: float, parameter: str = "end") -> str:
        """The message refusing time ``t`` (s) past the end of this road with ``end = error``;
        ``parameter`` is the end behaviour's name where the user sets it."""
        return (f"road {self.name!r} ends at {self.duration:g} s (its length); t = {t:.6g} s lies past it: use "
                f"{parameter}=hold (last height, velocity 0) or {parameter}=repeat (the road loops), or stop at "
                f"{self.duration:g} s")

    def window(self, start: int, count: int, end: str = "error") -> tuple[list[float], list[float]]:
        """``x_g`` and the velocity held over each tick's step, for the ticks ``start`` …
        ``start + count - 1``, as two lists, with the end behaviour ``end`` (:data:`ROAD_ENDS`) from
        the last sample (tick N) on.

        ``error``: ticks past N raise :class:`InputError`; tick N has velocity 0. ``hold``: from
        tick N on, ``x_g[N]`` and velocity 0. ``repeat``: the laps after the first play the record
        as :attr:`lap_head` begins it (an ISO road without its fade-in: the lap joins without a
        step in height or velocity), shifted to go on from where the lap before ended; tick ``m =
        lap N + j`` gives ``x_lap[j] + (x_g[N] - x_lap[0]) + (lap - 1) (x_lap[N] - x_lap[0])`` and
        the velocity of ``x_lap`` at j (without a head: ``x_g[j] + lap (x_g[N] - x_g[0])`` and the
        velocity of tick j). Within the record every end behaviour gives the record itself.
        """
        if end not in ROAD_ENDS:
            raise InputError(f"end = {end!r}: the end behaviour is one of {', '.join(ROAD_ENDS)}")
        n_last = self.n_steps
        x_g, xd_g = self.x_g, self.xd_g
        stop = start + count
        if end == "repeat":
            head = self.lap_head or array("d")
            k = len(head)
            x0 = head[0] if k else x_g[0]  # x_lap[0]: where the laps after the first begin
            join, rise = x_g[n_last] - x0, x_g[n_last] - x0  # x_lap[N] = x_g[N]: the head is shorter than a lap
            head_v = [(b - a) / self.dt for a, b in zip(head, [*head[1:], x_g[k]])] if k else []
            xs, vs = [], []
            m = start
            while m < stop:  # lap by lap: the record's slice, shifted to go on from the lap before
                lap, j = divmod(m, n_last)
                upto = min(n_last, j + stop - m)
                if lap == 0:
                    xs.extend(x_g[j:upto].tolist())
                    vs.extend(xd_g[j:upto].tolist())
                else:
                    shift = join + (lap - 1) * rise
                    cut = min(max(j, k), upto)  # ticks j .. cut-1 from the head, the rest from the record
                    xs.extend([v + shift for v in head[j:cut]])
                    vs.extend(head_v[j:cut])
                    xs.extend([v + shift for v in x_g[cut:upto]])
                    vs.extend(xd_g[cut:upto].tolist())
                m += upto - j
            return xs, vs
        if end == "error" and count and stop - 1 > n_last:
            raise InputError(self.end_problem(max(start, n_last + 1) * self.dt))
        inside = max(0, min(stop, n_last) - start)  # ticks before N: the record's samples and velocities
        xs = x_g[start:start + inside].tolist()
        vs = xd_g[start:start + inside].tolist()
        past = count - inside  # tick N and on: the last height, velocity 0
        xs.extend([x_g[n_last]] * past)
        vs.extend([0.0] * past)
        return xs, vs

    def played(self, n_steps: int, end: str = "error") -> RoadSignal:
        """The road over ticks 0 … ``n_steps`` with the end behaviour ``end``: shorter, or longer
        than the record (see :meth:`window`)."""
        x, v = self.window(0, n_steps + 1, end)
        road = RoadSignal(self.name, x, self.dt, {**self.meta, "end": end, "length_s": self.duration})
        object.__setattr__(road, "xd_g", array("d", v))  # the window's velocities, not differences of the laps
        return road


def _ticks(duration: float, dt: float, what: str) -> int:
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"{what}: duration {duration!r} s must be > 0")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{what}: sample time dt = {dt!r} s must be > 0")
    ratio = duration / dt  # infinite for a dt of 1e-320: refused as too many samples, before it is rounded
    if not ratio <= MAX_ROAD_SAMPLES + 0.5:
        raise InputError(f"{what}: {duration!r} s at dt = {dt!r} s is {ratio:.10g} samples; a run takes at most "
                         f"{MAX_ROAD_SAMPLES} ({MAX_ROAD_SAMPLES * 1e-3:g} s at 1 ms)")
    n = round(ratio)
    if n < 1:
        raise InputError(f"{what}: duration {duration!r} s is shorter than one {dt:g} s step (a road lasts a "
                         "whole number of steps)")
    if abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise InputError(f"{what}: duration {duration!r} s is not a whole number of {dt} s steps")
    return n


def bump_profile(t, height: float = 0.045, length: float = 0.5,
                 speed_kmh: float = 8.0, t_start: float = 0.5):
    """Bump (5): ``x_g = h (1 - cos(2π v_b (t - t_start) / L))`` on the bump, else 0.

    ``height`` is the peak ĥ = 2h (m), ``length`` L (m), ``speed_kmh`` v_b; ``t`` in s, a number
    (gives a float) or a sequence (gives a list).
    """
    if isinstance(t, Iterable):
        return [bump_profile(float(tk), height, length, speed_kmh, t_start) for tk in t]
    v = speed_kmh / 3.6
    tau = float(t) - t_start
    if tau >= 0.0 and tau <= length / v:
        return 0.5 * height * (1.0 - math.cos(2.0 * math.pi * v * tau / length))
    return 0.0


def bump_road(height: float = 0.045, length: float = 0.5, speed_kmh: float = 8.0,
              t_start: float = 0.5, duration: float = 3.0, dt: float = DT,
              name: str = "bump") -> RoadSignal:
    """The singular event of the paper: 0.5 s flat, the bump (4.5 cm, 0.225 s), flat to 3 s."""
    for fname, val in (("height", height), ("length", length), ("speed_kmh", speed_kmh)):
        if not (math.isfinite(val) and val > 0):
            raise InputError(f"bump road: {fname} = {val!r} must be > 0")
    if not (math.isfinite(t_start) and t_start >= 0):
        raise InputError(f"bump road: t_start = {t_start!r} must be >= 0")
    n = _ticks(duration, dt, "bump road")
    t = [k * dt for k in range(n + 1)]
    meta = {"kind": "bump", "height": height, "length": length, "speed_kmh": speed_kmh,
            "t_start": t_start, "duration": duration}
    return RoadSignal(name, bump_profile(t, height, length, speed_kmh, t_start), dt, meta)


def iso8608_psd(n, gd_n0: float, waviness: float = 2.0, n0: float = ISO_N0):
    """Displacement PSD ``G_d(n) = G_d(n0) (n / n0)^-w`` in m³ (one-sided, n in cycles/m): a float
    for a number, a list for a sequence."""
    if isinstance(n, Iterable):
        return [iso8608_psd(float(x), gd_n0, waviness, n0) for x in n]
    return gd_n0 * (float(n) / n0) ** (-waviness)


def iso8608_road(
    *,
    gd_n0: float | None = None,
    road_class: str | None = None,
    waviness: float = 2.0,
    speed_kmh: float = 50.0,
    duration: float = 60.0,
    seed: int = 1,
    band: tuple[float, float] = ISO_BAND,
    fade_in: float = 0.5,
    dt: float = DT,
    name: str | None = None,
) -> RoadSignal:
    """ISO 8608 random road as a sum of cosines with seeded random phases.

    The cosines sit on the frequencies ``k / duration`` that fall in ``band`` (cycles/m
    times the speed), each with amplitude ``√(2 G_d(n_k) Δn)``, ``Δn = 1/(v T)``, and a
    phase drawn from numpy's ``default_rng(seed)`` (:class:`fmu_glue.noise.Generator`, the same
    draws); they are summed by an inverse FFT (:func:`plant_fmu.fft.irfft`). Give either
    ``gd_n0`` (m³) or ``road_class`` ("A" … "H"). A raised-cosine ``fade_in`` (s) lets the rig
    start at rest on a flat road.
    """
    what = f"ISO 8608 road {name or ''}".rstrip()
    if (gd_n0 is None) == (road_class is None):
        raise InputError(f"{what}: give exactly one of gd_n0 or road_class")
    if road_class is not None:
        if str(road_class).upper() not in ISO_CLASSES:
            raise InputError(f"{what}: road_class {road_class!r} is not one of {', '.join(ISO_CLASSES)}")
        gd_n0 = ISO_CLASSES[str(road_class).upper()]
    for fname, val in (("gd_n0", gd_n0), ("speed_kmh", speed_kmh)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise InputError(f"{what}: {fname} = {val!r} must be a number > 0")
    if not (math.isfinite(waviness) and 0 <= waviness <= 5):
        raise InputError(f"{what}: waviness = {waviness!r} must lie in [0, 5]")
    if not (0 < band[0] < band[1]):
        raise InputError(f"{what}: band {band!r} must satisfy 0 < n_min < n_max (cycles/m)")
    n_steps = _ticks(duration, dt, what)
    if not (math.isfinite(fade_in) and 0 <= fade_in < duration):
        raise InputError(f"{what}: fade_in = {fade_in!r} s must lie in [0, duration = {duration!r} s)")
    try:
        seed = operator.index(seed)  # an int, or an integer type of numpy's
    except TypeError:
        raise InputError(f"{what}: seed = {seed!r} must be a non-negative integer") from None
    if seed < 0:
        raise InputError(f"{what}: seed = {seed!r} must be a non-negative integer")
    v = speed_kmh / 3.6
    n_bins = n_steps // 2 + 1
    dn = 1.0 / (n_steps * dt * v)
    amp = [0.0] * n_bins
    for k in range(n_bins):
        n_spatial = k / (n_steps * dt * v)  # cycles/m of FFT bin k
        if band[0] <= n_spatial <= band[1] and k > 0 and 2 * k < n_steps:
            amp[k] = math.sqrt(2.0 * iso8608_psd(n_spatial, gd_n0, waviness) * dn)
    if not any(amp):
        raise InputError(f"{what}: no frequency of a {duration} s record at {speed_kmh} km/h falls in the band {band}")
    phase = Generator(seed).uniforms(0.0, 2.0 * math.pi, n_bins)
    re, im = polar(amp, phase, 0.5 * n_steps)
    x = irfft(re, im, n_steps)
    x.append(x[0])  # the sum of cosines has period T: x(T) = x(0)
    head = None  # the faded ticks as the sum of cosines has them: where the laps after the first begin
    if fade_in > 0:
        faded = 0
        while faded * dt < fade_in:  # fade_in < duration: within the record
            faded += 1
        head = x[:faded]
        for k in range(faded):
            x[k] *= 0.5 * (1.0 - math.cos(math.pi * (k * dt) / fade_in))
    meta = {"kind": "iso8608", "gd_n0": float(gd_n0), "waviness": waviness, "speed_kmh": speed_kmh,
            "duration": duration, "seed": int(seed), "band": list(band), "fade_in": fade_in}
    if road_class is not None:
        meta["road_class"] = str(road_class).upper()
    return RoadSignal(name or f"ISO-{meta.get('road_class', 'custom')}", x, dt, meta, head)


#: Limits of a user's road: the file, and the samples it becomes (1 h at 1 kHz; the road FMU
#: holds it in memory as Python floats, about 50 bytes a sample).
MAX_CSV_BYTES = 512 * 2**20
MAX_ROAD_SAMPLES = 3_600_000


def csv_road(path: str | Path, speed_kmh: float | None = None, dt: float = DT,
             name: str | None = None) -> RoadSignal:
    """A user's measured profile from CSV, resampled linearly to the ticks.

    Two layouts are accepted (header row required, ``#`` comment lines skipped):

    * ``distance,elevation`` in m, driven at ``speed_kmh``;
    * ``time,x_g`` in s and m (``speed_kmh`` must then be omitted).

    The first column must be strictly increasing; the road starts at its first row.
    """
    path = Path(path)
    where = str(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except OSError as exc:
        raise InputError(f"{where}: cannot read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(mode):
        what = ("a folder" if stat.S_ISDIR(mode) else "a character device" if stat.S_ISCHR(mode) else
                "a block device" if stat.S_ISBLK(mode) else "a pipe" if stat.S_ISFIFO(mode) else
                "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise InputError(f"{where}: is {what}, not a CSV file of a road profile")
    if path.stat().st_size > MAX_CSV_BYTES:
        size, limit = path.stat().st_size / 2**20, MAX_CSV_BYTES / 2**20
        raise InputError(f"{where}: {size:.0f} MiB is larger than the {limit:.0f} MiB a road profile may have; "
                         "split it or thin it out")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot read ({exc})") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{where}: the file is empty")
    header_line, header = lines[0]
    cols = [c.strip().lower() for c in next(csv.reader([header]))]
    layouts = {("distance", "elevation"): "distance", ("time", "x_g"): "time"}
    layout = next((kind for need, kind in layouts.items() if all(c in cols for c in need)), None)
    if layout is None:
        raise InputError(
            f"{where} line {header_line}: columns {cols} lack 'distance,elevation' (m, m) "
            f"or 'time,x_g' (s, m)")
    xcol, ycol = (("distance", "elevation") if layout == "distance" else ("time", "x_g"))
    ix, iy = cols.index(xcol), cols.index(ycol)
    xs, ys = [], []
    for lineno, ln in lines[1:]:
        fields_ = next(csv.reader([ln]))
        vals = []
        for col, i in ((xcol, ix), (ycol, iy)):
            try:
                val = float(fields_[i])
            except IndexError:
                raise InputError(f"{where} line {lineno}: no value in column '{col}'") from None
            except ValueError:
                raise InputError(f"{where} line {lineno}: column '{col}' has {fields_[i]!r}, not a number") from None
            if not math.isfinite(val):
                raise InputError(f"{where} line {lineno}: column '{col}' is {fields_[i]!r} (not finite)")
            if col in ("elevation", "x_g") and not abs(val) <= MAX_ELEVATION:
                raise InputError(f"{where} line {lineno}: column '{col}' is {fields_[i]!r} m, beyond the plausible "
                                 f"|{col}| <= {MAX_ELEVATION:g} m (the file's unit must be m)")
            vals.append(val)
        if xs and vals[0] <= xs[-1]:
            raise InputError(f"{where} line {lineno}: {xcol} {vals[0]!r} is not greater than the previous {xs[-1]!r}"
                             f" ({xcol} must be strictly increasing)")
        xs.append(vals[0])
        ys.append(vals[1])
    if len(xs) < 2:
        raise InputError(f"{where}: needs at least two data rows, found {len(xs)}")
    if layout == "distance":
        if speed_kmh is None:
            raise InputError(f"{where}: a distance,elevation profile needs a speed (speed_kmh / --speed)")
        if not (math.isfinite(speed_kmh) and speed_kmh > 0):
            raise InputError(f"{where}: speed_kmh = {speed_kmh!r} must be > 0")
        speed = speed_kmh / 3.6
        t = [(x - xs[0]) / speed for x in xs]
    else:
        if speed_kmh is not None:
            raise InputError(f"{where}: a time,x_g profile takes no speed (got speed_kmh = {speed_kmh!r})")
        t = [x - xs[0] for x in xs]
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{where}: sample time dt = {dt!r} s must be > 0")
    ratio = t[-1] / dt + 1e-9
    if not ratio < MAX_ROAD_SAMPLES + 1:
        raise InputError(f"{where}: the profile lasts {t[-1]:.6g} s, {ratio:.6g} samples at {dt:g} s; a run takes at "
                         f"most {MAX_ROAD_SAMPLES} ({MAX_ROAD_SAMPLES * dt:g} s): split the road")
    n = int(math.floor(ratio))
    if n < 1:
        raise InputError(f"{where}: the profile lasts {t[-1]:.6g} s, shorter than one {dt} s step")
    x = interpolate([k * dt for k in range(n + 1)], t, ys)
    meta = {"kind": "csv", "path": where, "layout": f"{xcol},{ycol}", "speed_kmh": speed_kmh, "rows": len(xs)}
    return RoadSignal(name or path.stem, x, dt, meta)


def interpolate(x: list[float], xp: list[float], fp: list[float]) -> list[float]:
    """numpy's ``interp(x, xp, fp)``: linear between the breakpoints ``xp`` (strictly increasing,
    finite), ``fp[0]`` and ``fp[-1]`` beyond them, with numpy's operations (the slope of the
    segment times the distance from its left end, plus its left value; a breakpoint's own value
    at a breakpoint)."""
    n = len(xp)
    out = []
    for v in x:
        if v < xp[0]:
            out.append(fp[0])
        elif v >= xp[n - 1]:
            out.append(fp[n - 1])
        else:
            j = bisect.bisect_right(xp, v) - 1  # xp[j] <= v < xp[j + 1]
            if xp[j] == v:
                out.append(fp[j])
            else:
                out.append((fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (v - xp[j]) + fp[j])
    return out


# --- Named roads (scenario data) -------------------------------------------------------

ROAD_FILE = data_path(__package__, "roads.json")
_ROAD_DATA: dict[str, Any] = {}


#: Named roads made in this process, by (name, dt): a random road takes a while to make in plain Python.
_MADE: dict[tuple[str, float], RoadSignal] = {}
_MAX_MADE = 8


def reload_road_data() -> None:
    """Read ``data/roads.json`` again (after ``suspension calibrate --write``)."""
    _MADE.clear()
    _ROAD_DATA.clear()
    _ROAD_DATA.update(json.loads(ROAD_FILE.read_text(encoding="utf-8")))


#: Inside an FMU this module lives in the FMU's private package, in a folder the host made and deletes:
#: messages then name the data file, not that folder.
_IN_FMU = __name__.split(".")[0] != "plant_fmu"


def _road_data() -> tuple[dict[str, Any], str]:
    return _ROAD_DATA, "the named roads of this FMU (roads.json)" if _IN_FMU else str(ROAD_FILE)


# Read once, at import: inside an FMU the module may outlive the folder it was loaded from
# (hosts delete an FMU's extraction folder when its last instance is freed).
reload_road_data()


def road_names() -> list[str]:
    data, _ = _road_data()
    return [k for k in data if not k.startswith("_")]


def road_spec(name: str) -> dict[str, Any]:
    data, where = _road_data()
    if name not in data or name.startswith("_"):
        raise InputError(f"road {name!r} is not defined in {where}; known roads: {', '.join(road_names())}, "
                         "or the profiles iso8608 and csv")
    return data[name]


def road_from_spec(name: str, spec: dict[str, Any], where: str = "road data", dt: float = DT) -> RoadSignal:
    """Build a road from a data entry, sampled at ``dt``; errors name the file, road and field."""
    spec = dict(spec)
    spec.pop("description", None)
    spec.pop("calibration", None)
    kind = spec.pop("kind", None)
    scale = spec.pop("scale", 1.0)
    try:
        if kind == "bump":
            road = bump_road(name=name, dt=dt, **spec)
        elif kind == "iso8608":
            if "band" in spec:
                spec["band"] = tuple(spec["band"])
            road = iso8608_road(name=name, dt=dt, **spec)
        elif kind == "scaled":
            base = spec.pop("base")
            if spec:
                raise TypeError(f"unexpected field(s) {sorted(spec)}")
            road = load_road(base, dt)
            road = RoadSignal(name, road.x_g, road.dt, {**road.meta, "base": base}, road.lap_head)
        else:
            raise InputError(f"{where}: road {name!r}: field 'kind' is {kind!r}; expected bump, iso8608 or scaled")
    except TypeError as exc:
        raise InputError(f"{where}: road {name!r}: {exc}") from None
    except InputError as exc:
        raise InputError(f"{where}: road {name!r}: {exc}") from None
    return road.scaled(float(scale), name=name) if scale != 1.0 else road


def load_road(name: str, dt: float = DT) -> RoadSignal:
    """A named road of ``plant_fmu/data/roads.json`` (bump, P1, P2, P1+25%), sampled at ``dt``."""
    _, where = _road_data()
    key = (name, float(dt))
    if key not in _MADE:
        road = road_from_spec(name, road_spec(name), where, dt)
        if len(_MADE) >= _MAX_MADE:
            _MADE.pop(next(iter(_MADE)))
        _MADE[key] = road
    return _MADE[key].copy()


def road_from_parameters(params: Mapping[str, Any]) -> RoadSignal:
    """The road the road FMU plays for its parameters (``profile``, ``scale``, ``dt`` and the
    profile's own: ``gd_n0``, ``road_class``, ``waviness``, ``speed_kmh``, ``duration``,
    ``seed``, ``fade_in`` for ``iso8608``; ``csv_path``, ``speed_kmh`` for ``csv``; a named
    road otherwise). Errors name the parameter or the file."""
    profile, dt = str(params["profile"]), float(params["dt"])
    if profile == "iso8608":
        gd = float(params["gd_n0"])
        road = iso8608_road(gd_n0=gd if gd > 0 else None, road_class=None if gd > 0 else params["road_class"],
                            waviness=float(params["waviness"]), speed_kmh=float(params["speed_kmh"]),
                            duration=float(params["duration"]), seed=int(params["seed"]),
                            fade_in=float(params["fade_in"]), dt=dt)
    elif profile == "csv":
        speed = float(params["speed_kmh"])
        road = csv_road(str(params["csv_path"]), speed_kmh=speed if speed > 0 else None, dt=dt)
    else:
        road = load_road(profile, dt)
    scale = float(params["scale"])
    return road.scaled(scale) if scale != 1.0 else road
