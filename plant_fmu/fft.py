"""The inverse real FFT of the ISO 8608 roads (:func:`irfft`), standard library only.

``irfft(re, im, n)`` is numpy's ``numpy.fft.irfft(re + 1j im, n)``: the real signal of length
``n`` whose one-sided spectrum is ``re + i im`` (``n // 2 + 1`` bins; the imaginary parts of
bin 0 and, for even ``n``, of bin ``n/2`` are ignored), scaled by ``1/n``. Not bit for bit
numpy's (pocketfft's order of operations differs): the same to rounding, about 1e-16 of the
signal's size.

How: for even ``n`` one complex DFT of half the length (the even and odd samples as real and
imaginary parts), for odd ``n`` one of the whole length over the Hermitian spectrum. The
complex DFT is a Stockham autosort FFT of any length: radix-4 and radix-2 passes, then a pass
per further prime factor (3, 5, 7, ... written as a small DFT), and for a length with a prime
factor above :data:`MAX_RADIX` Bluestein's chirp transform over a power-of-two FFT. Every twiddle
factor comes from :func:`unit`, whose angle is folded into the first octant first.

The module is compiled with Cython (pure-Python mode, ``fft.pxd``) where the build can; the
plain module does the same operations in the same order and gives the same bits (no fused
multiply-add in the build, ``-ffp-contract=off``).
"""

from __future__ import annotations

import math

#: Largest prime factor done as one pass of a small DFT (O(p) per sample); above it, Bluestein.
MAX_RADIX = 64


def unit(t, n):
    """``(cos, sin)`` of the angle ``2π t/n`` (integers, ``n > 0``), its argument folded into
    [0, π/4] by the symmetries of the circle so that the libm call sees a small angle."""
    t = t % n
    flip = False
    if 2 * t > n:  # the lower half: the conjugate of n - t
        t = n - t
        flip = True
    u = 2 * t  # angle = π u/n, u in [0, n]
    neg_c = False
    if 2 * u > n:  # (π/2, π]: π - π(n - u)/n
        u = n - u
        neg_c = True
    # angle = π u/n in [0, π/2]
    if 4 * u > n:  # (π/4, π/2]: π/2 - π(n - 2u)/(2n)
        a = math.pi * (n - 2 * u) / (2 * n)
        c = math.sin(a)
        s = math.cos(a)
    else:
        a = math.pi * u / n
        c = math.cos(a)
        s = math.sin(a)
    if neg_c:
        c = -c
    if flip:
        s = -s
    return (c, s)


def factors(n):
    """The passes of a length-``n`` FFT: 4s, a 2, then the odd primes ascending (``[]`` for 1)."""
    out = []
    while n % 4 == 0:
        out.append(4)
        n //= 4
    if n % 2 == 0:
        out.append(2)
        n //= 2
    p = 3
    while p * p <= n:
        while n % p == 0:
            out.append(p)
            n //= p
        p += 2
    if n > 1:
        out.append(n)
    return out


def _pass2(xr, xi, yr, yi, n, s, sign):
    """A radix-2 Stockham pass (see :func:`_pass`)."""
    m = n // (s * 2)
    for p in range(m):
        w1r, w1i = unit(p * s, n)
        w1i = sign * w1i
        for q in range(s):
            a0r = xr[q + s * p]
            a0i = xi[q + s * p]
            a1r = xr[q + s * (p + m)]
            a1i = xi[q + s * (p + m)]
            at = q + s * 2 * p
            yr[at] = a0r + a1r
            yi[at] = a0i + a1i
            br = a0r - a1r
            bi = a0i - a1i
            if p == 0:
                yr[at + s] = br
                yi[at + s] = bi
            else:
                yr[at + s] = br * w1r - bi * w1i
                yi[at + s] = br * w1i + bi * w1r


def _pass4(xr, xi, yr, yi, n, s, sign):
    """A radix-4 Stockham pass (see :func:`_pass`); ω_4 = sign·i."""
    m = n // (s * 4)
    for p in range(m):
        w1r, w1i = unit(p * s, n)
        w2r, w2i = unit(2 * p * s, n)
        w3r, w3i = unit(3 * p * s, n)
        w1i = sign * w1i
        w2i = sign * w2i
        w3i = sign * w3i
        for q in range(s):
            a0r = xr[q + s * p]
            a0i = xi[q + s * p]
            a1r = xr[q + s * (p + m)]
            a1i = xi[q + s * (p + m)]
            a2r = xr[q + s * (p + 2 * m)]
            a2i = xi[q + s * (p + 2 * m)]
            a3r = xr[q + s * (p + 3 * m)]
            a3i = xi[q + s * (p + 3 * m)]
            er = a0r + a2r
            ei = a0i + a2i
            fr = a1r + a3r
            fi = a1i + a3i
            gr = a0r - a2r
            gi = a0i - a2i
            dr = a1r - a3r
            di = a1i - a3i
            # y0 = e + f, y1 = g + ω d, y2 = e - f, y3 = g - ω d, with ω d = sign (-di + i dr)
            at = q + s * 4 * p
            yr[at] = er + fr
            yi[at] = ei + fi
            b1r = gr - sign * di
            b1i = gi + sign * dr
            b2r = er - fr
            b2i = ei - fi
            b3r = gr + sign * di
            b3i = gi - sign * dr
            if p == 0:
                yr[at + s] = b1r
                yi[at + s] = b1i
                yr[at + 2 * s] = b2r
                yi[at + 2 * s] = b2i
                yr[at + 3 * s] = b3r
                yi[at + 3 * s] = b3i
            else:
                yr[at + s] = b1r * w1r - b1i * w1i
                yi[at + s] = b1r * w1i + b1i * w1r
                yr[at + 2 * s] = b2r * w2r - b2i * w2i
                yi[at + 2 * s] = b2r * w2i + b2i * w2r
                yr[at + 3 * s] = b3r * w3r - b3i * w3i
                yi[at + 3 * s] = b3r * w3i + b3i * w3r


def _pass3(xr, xi, yr, yi, n, s, sign):
    """A radix-3 Stockham pass (see :func:`_pass`); ω_3 = -1/2 + sign·i·√3/2."""
    m = n // (s * 3)
    h = sign * unit(1, 3)[1]  # sign √3/2
    for p in range(m):
        w1r, w1i = unit(p * s, n)
        w2r, w2i = unit(2 * p * s, n)
        w1i = sign * w1i
        w2i = sign * w2i
        for q in range(s):
            a0r = xr[q + s * p]
            a0i = xi[q + s * p]
            a1r = xr[q + s * (p + m)]
            a1i = xi[q + s * (p + m)]
            a2r = xr[q + s * (p + 2 * m)]
            a2i = xi[q + s * (p + 2 * m)]
            tr = a1r + a2r
            ti = a1i + a2i
            ur = a1r - a2r
            ui = a1i - a2i
            cr = a0r - 0.5 * tr
            ci = a0i - 0.5 * ti
            at = q + s * 3 * p
            yr[at] = a0r + tr
            yi[at] = a0i + ti
            b1r = cr - h * ui
            b1i = ci + h * ur
            b2r = cr + h * ui
            b2i = ci - h * ur
            if p == 0:
                yr[at + s] = b1r
                yi[at + s] = b1i
                yr[at + 2 * s] = b2r
                yi[at + 2 * s] = b2i
            else:
                yr[at + s] = b1r * w1r - b1i * w1i
                yi[at + s] = b1r * w1i + b1i * w1r
                yr[at + 2 * s] = b2r * w2r - b2i * w2i
                yi[at + 2 * s] = b2r * w2i + b2i * w2r


def _pass5(xr, xi, yr, yi, n, s, sign):
    """A radix-5 Stockham pass (see :func:`_pass`), with c_k = cos(2πk/5) and s_k = sign sin(2πk/5)."""
    m = n // (s * 5)
    c1, s1 = unit(1, 5)
    c2, s2 = unit(2, 5)
    s1 = sign * s1
    s2 = sign * s2
    for p in range(m):
        w1r, w1i = unit(p * s, n)
        w2r, w2i = unit(2 * p * s, n)
        w3r, w3i = unit(3 * p * s, n)
        w4r, w4i = unit(4 * p * s, n)
        w1i = sign * w1i
        w2i = sign * w2i
        w3i = sign * w3i
        w4i = sign * w4i
        for q in range(s):
            a0r = xr[q + s * p]
            a0i = xi[q + s * p]
            a1r = xr[q + s * (p + m)]
            a1i = xi[q + s * (p + m)]
            a2r = xr[q + s * (p + 2 * m)]
            a2i = xi[q + s * (p + 2 * m)]
            a3r = xr[q + s * (p + 3 * m)]
            a3i = xi[q + s * (p + 3 * m)]
            a4r = xr[q + s * (p + 4 * m)]
            a4i = xi[q + s * (p + 4 * m)]
            t1r = a1r + a4r
            t1i = a1i + a4i
            t2r = a2r + a3r
            t2i = a2i + a3i
            u1r = a1r - a4r
            u1i = a1i - a4i
            u2r = a2r - a3r
            u2i = a2i - a3i
            # y1, y4 = a0 + c1 t1 + c2 t2 ± i (s1 u1 + s2 u2); y2, y3 = a0 + c2 t1 + c1 t2 ± i (s2 u1 - s1 u2)
            pr = a0r + c1 * t1r + c2 * t2r
            pi = a0i + c1 * t1i + c2 * t2i
            vr = s1 * u1r + s2 * u2r
            vi = s1 * u1i + s2 * u2i
            gr = a0r + c2 * t1r + c1 * t2r
            gi = a0i + c2 * t1i + c1 * t2i
            zr = s2 * u1r - s1 * u2r
            zi = s2 * u1i - s1 * u2i
            at = q + s * 5 * p
            yr[at] = a0r + t1r + t2r
            yi[at] = a0i + t1i + t2i
            b1r = pr - vi
            b1i = pi + vr
            b4r = pr + vi
            b4i = pi - vr
            b2r = gr - zi
            b2i = gi + zr
            b3r = gr + zi
            b3i = gi - zr
            if p == 0:
                yr[at + s] = b1r
                yi[at + s] = b1i
                yr[at + 2 * s] = b2r
                yi[at + 2 * s] = b2i
                yr[at + 3 * s] = b3r
                yi[at + 3 * s] = b3i
                yr[at + 4 * s] = b4r
                yi[at + 4 * s] = b4i
            else:
                yr[at + s] = b1r * w1r - b1i * w1i
                yi[at + s] = b1r * w1i + b1i * w1r
                yr[at + 2 * s] = b2r * w2r - b2i * w2i
                yi[at + 2 * s] = b2r * w2i + b2i * w2r
                yr[at + 3 * s] = b3r * w3r - b3i * w3i
                yi[at + 3 * s] = b3r * w3i + b3i * w3r
                yr[at + 4 * s] = b4r * w4r - b4i * w4i
                yi[at + 4 * s] = b4r * w4i + b4i * w4r


def _pass(xr, xi, yr, yi, n, s, r, sign, wr, wi, ar, ai, tr, ti):
    """One Stockham pass of radix ``r`` over ``x`` into ``y``: stride ``s``, sub-length ``n/s``.

    ``y[q + s(r p + k)] = (Σ_j x[q + s(p + j m)] ω_r^{jk}) ω^{pk}`` with ``m = n/(s r)``, ``ω = e^{sign
    2πi s/n}``; ``wr``/``wi`` hold ω_r^t (t < r), ``ar``/``ai`` and ``tr``/``ti`` room for r values (the
    inputs of one small DFT, the twiddles of one p)."""
    m = n // (s * r)
    for p in range(m):
        for k in range(r):
            c, d = unit(p * k * s, n)
            tr[k] = c
            ti[k] = sign * d
        for q in range(s):
            for j in range(r):
                at = q + s * (p + j * m)
                ar[j] = xr[at]
                ai[j] = xi[at]
            for k in range(r):
                sr = ar[0]
                si = ai[0]
                for j in range(1, r):
                    t = (j * k) % r
                    vr = ar[j]
                    vi = ai[j]
                    cr = wr[t]
                    ci = wi[t]
                    sr += vr * cr - vi * ci
                    si += vr * ci + vi * cr
                at = q + s * (r * p + k)
                if k == 0 or p == 0:
                    yr[at] = sr
                    yi[at] = si
                else:
                    cr = tr[k]
                    ci = ti[k]
                    yr[at] = sr * cr - si * ci
                    yi[at] = sr * ci + si * cr


def _stockham(xr, xi, sign):
    """The DFT ``X_k = Σ_j x_j e^{sign 2πi jk/n}`` of lists whose length has only factors up to
    :data:`MAX_RADIX`; returns new lists."""
    n = len(xr)
    xr = list(xr)
    xi = list(xi)
    yr = [0.0] * n
    yi = [0.0] * n
    s = 1
    for r in factors(n):
        if r == 4:
            _pass4(xr, xi, yr, yi, n, s, sign)
        elif r == 2:
            _pass2(xr, xi, yr, yi, n, s, sign)
        elif r == 3:
            _pass3(xr, xi, yr, yi, n, s, sign)
        elif r == 5:
            _pass5(xr, xi, yr, yi, n, s, sign)
        else:
            wr = [0.0] * r
            wi = [0.0] * r
            for t in range(r):
                c, d = unit(t, r)
                wr[t] = c
                wi[t] = sign * d
            _pass(xr, xi, yr, yi, n, s, r, sign, wr, wi, [0.0] * r, [0.0] * r, [0.0] * r, [0.0] * r)
        xr, yr = yr, xr
        xi, yi = yi, xi
        s *= r
    return xr, xi


def dft(xr, xi, sign):
    """The DFT ``X_k = Σ_j x_j e^{sign 2πi jk/n}`` (``sign`` ±1, no scaling) of the complex
    sequence ``xr + i xi`` of any length ``n >= 1``, as two new lists."""
    n = len(xr)
    if max(factors(n), default=1) <= MAX_RADIX:
        return _stockham(xr, xi, sign)
    # Bluestein: jk = (j² + k² - (k - j)²)/2, a convolution with the chirp c_j = e^{sign πi j²/n}
    size = 1
    while size < 2 * n - 1:
        size *= 2
    cr = [0.0] * n
    ci = [0.0] * n
    for j in range(n):
        c, d = unit((j * j) % (2 * n), 2 * n)
        cr[j] = c
        ci[j] = sign * d
    ar = [0.0] * size
    ai = [0.0] * size
    br = [0.0] * size
    bi = [0.0] * size
    for j in range(n):
        ar[j] = xr[j] * cr[j] - xi[j] * ci[j]
        ai[j] = xr[j] * ci[j] + xi[j] * cr[j]
        br[j] = cr[j]  # conj(c_j)
        bi[j] = -ci[j]
        if j > 0:
            br[size - j] = cr[j]
            bi[size - j] = -ci[j]
    ar, ai = _stockham(ar, ai, 1)
    br, bi = _stockham(br, bi, 1)
    for k in range(size):
        pr = ar[k] * br[k] - ai[k] * bi[k]
        pi = ar[k] * bi[k] + ai[k] * br[k]
        ar[k] = pr
        ai[k] = pi
    ar, ai = _stockham(ar, ai, -1)
    inv = 1.0 / size
    outr = [0.0] * n
    outi = [0.0] * n
    for k in range(n):
        vr = ar[k] * inv
        vi = ai[k] * inv
        outr[k] = vr * cr[k] - vi * ci[k]
        outi[k] = vr * ci[k] + vi * cr[k]
    return outr, outi


def polar(amp, phase, scale):
    """The spectrum ``scale·amp_k e^{iφ_k}`` of amplitudes and phases, as its real and imaginary parts
    (two lists): ``(scale·amp_k)·cos φ_k`` and ``(scale·amp_k)·sin φ_k``."""
    n = len(amp)
    re = [0.0] * n
    im = [0.0] * n
    for k in range(n):
        a = scale * amp[k]
        ph = phase[k]
        re[k] = a * math.cos(ph)
        im[k] = a * math.sin(ph)
    return re, im


def irfft(re, im, n):
    """numpy's ``irfft(re + 1j im, n)``: the length-``n`` real signal of the one-sided spectrum
    ``re``, ``im`` (``n // 2 + 1`` bins each), ``1/n`` scaled; a list of floats."""
    if n < 1 or len(re) != n // 2 + 1 or len(im) != n // 2 + 1:
        raise ValueError(f"irfft: {len(re)} and {len(im)} bins do not make a signal of length {n}")
    scale = 1.0 / n
    x = [0.0] * n
    if n % 2 == 0:
        # z[j] = x[2j] + i x[2j+1] is the inverse DFT of length m = n/2 of
        # Z_k = (Y_k + conj Y_{m-k}) + i e^{2πik/n} (Y_k - conj Y_{m-k})
        m = n // 2
        zr = [0.0] * m
        zi = [0.0] * m
        for k in range(m):
            ar = re[k]
            ai = im[k] if k > 0 else 0.0
            br = re[m - k]
            bi = -im[m - k] if k > 0 else 0.0
            sr = ar + br
            si = ai + bi
            dr = ar - br
            di = ai - bi
            c, s = unit(k, n)
            zr[k] = sr - (c * di + s * dr)
            zi[k] = si + (c * dr - s * di)
        zr, zi = dft(zr, zi, 1)
        for j in range(m):
            x[2 * j] = zr[j] * scale
            x[2 * j + 1] = zi[j] * scale
        return x
    # odd n: the whole Hermitian spectrum
    yr = [0.0] * n
    yi = [0.0] * n
    yr[0] = re[0]
    for k in range(1, n // 2 + 1):
        yr[k] = re[k]
        yi[k] = im[k]
        yr[n - k] = re[k]
        yi[n - k] = -im[k]
    yr, yi = dft(yr, yi, 1)
    for j in range(n):
        x[j] = yr[j] * scale
    return x
