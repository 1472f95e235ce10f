"""The comfort filter G_f,comf (6) of Section II-C, discretised for a sample time.

It is designed here in plain numpy (:func:`comfort_filter_sos`: the bilinear transform and the
second-order sections as ``scipy.signal`` makes them, the same bits for every sample time) and run
by the master's compiled extension beside a run (:class:`orchestrator.analysis.kpis.KpiStream`), so
a run imports no scipy; without the extension ``scipy.signal.sosfilt`` runs it (:func:`sosfilt`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from plant_fmu.errors import InputError

# G_f,comf (6): 6.9e4 s² (s + 6.9) / ((s + 0.8)² (s + 12.6) (s + 94.3) (s + 628.3))
COMFORT_ZEROS = (0.0, 0.0, -6.9)
COMFORT_POLES = (-0.8, -0.8, -12.6, -94.3, -628.3)
COMFORT_GAIN = 6.9e4


#: Longest sample time the discretised comfort filter is valid for (Nyquist 100 Hz).
MAX_COMFORT_DT = 5e-3


def comfort_filter_sos(dt: float) -> np.ndarray:
    """G_f,comf discretised for sample time ``dt`` as second-order sections.

    Bilinear (Tustin) transform of the zero-pole-gain form, pre-warped at 6 Hz, the centre
    of the 4–8 Hz band it weights; the fifth-order filter is kept in sections because its
    poles span three decades. At 1 kHz the magnitude stays within 1 % of the continuous
    filter from 0.5 to 50 Hz (tested: within 5 %).
    """
    if not (np.isfinite(dt) and 0 < dt <= MAX_COMFORT_DT):
        raise InputError(f"sample time {dt!r} s: the comfort filter (6) weights 0.5-80 Hz and needs samples at least "
                         f"every {MAX_COMFORT_DT * 1e3:g} ms")
    key = float(dt)
    if key not in _SOS:
        fs = 1.0 / dt
        w0 = 2 * np.pi * 6.0
        fs_warped = w0 / (2.0 * np.tan(w0 / (2.0 * fs)))  # maps analog w0 exactly onto digital w0
        _SOS[key] = zpk2sos(*bilinear_zpk(COMFORT_ZEROS, COMFORT_POLES, COMFORT_GAIN, fs_warped))
    return _SOS[key].copy()


_SOS: dict[float, np.ndarray] = {}  # the comfort filter by sample time, designed once per process


def bilinear_zpk(z: Any, p: Any, k: float, fs: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles and gain of an analog filter mapped by the bilinear transform at sample rate ``fs``
    (Hz): ``scipy.signal.bilinear_zpk`` in numpy, the same operations (tested bit for bit against it)."""
    z, p = np.atleast_1d(np.asarray(z, dtype=float)), np.atleast_1d(np.asarray(p, dtype=float))
    degree = len(p) - len(z)
    if degree < 0:
        raise ValueError("improper transfer function: fewer poles than zeros")
    fs2 = 2.0 * fs
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    return z_z, (fs2 + p) / (fs2 - p), k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))


def _poly(roots: Any) -> np.ndarray:
    """The monic polynomial with these real roots, highest power first (scipy's ``poly``: convolutions)."""
    roots = np.asarray(roots, dtype=float)
    if len(roots) == 0:
        return np.ones(1)
    a = np.ones(1)
    for r in roots:
        a = np.convolve(a, np.stack((np.ones_like(roots[0]), -r)), mode="full")
    return a


def _section(z: Any, p: Any) -> np.ndarray:
    """One second-order section (b0, b1, b2, 1, a1, a2) from up to two zeros and poles."""
    sos = np.zeros(6)
    b, a = _poly(z), _poly(p)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def zpk2sos(z: Any, p: Any, k: float) -> np.ndarray:
    """Second-order sections of a digital filter with real zeros and poles: ``scipy.signal.zpk2sos`` (its
    pairing ``nearest``: the poles nearest the unit circle last, each paired with its nearest zeros) in numpy,
    the same operations (tested bit for bit against it). Complex zeros or poles are refused."""
    z, p = np.asarray(z), np.asarray(p)
    if np.iscomplexobj(z) or np.iscomplexobj(p):
        raise ValueError("zpk2sos here takes real zeros and poles only")
    z, p = z.astype(float), p.astype(float)
    if len(z) == len(p) == 0:
        return np.array([[k, 0., 0., 1., 0., 0.]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p, z = np.concatenate((p, [0.])), np.concatenate((z, [0.]))
    z, p = np.sort(z, kind="stable"), np.sort(p, kind="stable")

    def worst(v):  # the pole nearest the unit circle
        return np.argmin(np.abs(1 - np.abs(v)))

    def nearest(v, to):
        return np.argsort(np.abs(v - to))[0]

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):  # the worst last
        i = worst(p)
        p1, p = p[i], np.delete(p, i)
        if len(p) == 0:  # the last real pole, alone
            j = nearest(z, p1)
            z1, z = z[j], np.delete(z, j)
            sos[si] = _section([z1, 0], [p1, 0])
            continue
        i = worst(p)
        p2, p = p[i], np.delete(p, i)
        zeros = []
        for _ in range(2):
            if len(z):
                j = nearest(z, p1)
                zeros.append(z[j])
                z = np.delete(z, j)
        sos[si] = _section(zeros, [p1, p2])
    sos[0][:3] *= k
    return sos


def sosfilt(sos: np.ndarray, x: Any, zi: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """``scipy.signal.sosfilt`` along the last axis (with ``zi``: its state, (sections, ..., 2), as scipy's):
    (the filtered signal, the final state or None)."""
    from scipy import signal

    if zi is None:
        return signal.sosfilt(sos, x, axis=-1), None
    return signal.sosfilt(sos, x, axis=-1, zi=zi)


def comfort_filter(xdd_c: np.ndarray, dt: float) -> np.ndarray:
    """ẍ_c,comf: ẍ_c filtered by G_f,comf along the last axis, zero initial state."""
    return sosfilt(comfort_filter_sos(dt), xdd_c)[0]


def comfort_filter_valid(dt: float) -> bool:
    """True if the comfort filter (6) can be discretised for sample time ``dt`` (s)."""
    return bool(np.isfinite(dt) and 0 < dt <= MAX_COMFORT_DT)
