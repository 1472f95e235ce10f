# Static types for compiling fft.py with Cython (pure-Python mode); see plant_fmu/model.pxd. The signals stay
# Python lists (read and written item by item); every value and index the arithmetic touches is a C double or
# Py_ssize_t.
import cython
from libc cimport math  # math.cos and math.sin as C calls (the C library's, as Python's math)

@cython.locals(flip=bint, neg_c=bint, u=Py_ssize_t, a=double, c=double, s=double)
cpdef (double, double) unit(Py_ssize_t t, Py_ssize_t n) except *

@cython.locals(m=Py_ssize_t, p=Py_ssize_t, q=Py_ssize_t, at=Py_ssize_t, a0r=double, a0i=double, a1r=double,
               a1i=double, br=double, bi=double, w1r=double, w1i=double)
cdef int _pass2(list xr, list xi, list yr, list yi, Py_ssize_t n, Py_ssize_t s, Py_ssize_t sign) except -1

@cython.locals(m=Py_ssize_t, p=Py_ssize_t, q=Py_ssize_t, at=Py_ssize_t, a0r=double, a0i=double, a1r=double,
               a1i=double, a2r=double, a2i=double, a3r=double, a3i=double, er=double, ei=double, fr=double,
               fi=double, gr=double, gi=double, dr=double, di=double, b1r=double, b1i=double, b2r=double,
               b2i=double, b3r=double, b3i=double, w1r=double, w1i=double, w2r=double, w2i=double, w3r=double,
               w3i=double)
cdef int _pass4(list xr, list xi, list yr, list yi, Py_ssize_t n, Py_ssize_t s, Py_ssize_t sign) except -1

@cython.locals(m=Py_ssize_t, p=Py_ssize_t, q=Py_ssize_t, at=Py_ssize_t, h=double, a0r=double, a0i=double,
               a1r=double, a1i=double, a2r=double, a2i=double, tr=double, ti=double, ur=double, ui=double,
               cr=double, ci=double, b1r=double, b1i=double, b2r=double, b2i=double, w1r=double, w1i=double,
               w2r=double, w2i=double)
cdef int _pass3(list xr, list xi, list yr, list yi, Py_ssize_t n, Py_ssize_t s, Py_ssize_t sign) except -1

@cython.locals(m=Py_ssize_t, p=Py_ssize_t, q=Py_ssize_t, at=Py_ssize_t, c1=double, s1=double, c2=double,
               s2=double, a0r=double, a0i=double, a1r=double, a1i=double, a2r=double, a2i=double, a3r=double,
               a3i=double, a4r=double, a4i=double, t1r=double, t1i=double, t2r=double, t2i=double, u1r=double,
               u1i=double, u2r=double, u2i=double, pr=double, pi=double, vr=double, vi=double, gr=double,
               gi=double, zr=double, zi=double, b1r=double, b1i=double, b2r=double, b2i=double, b3r=double,
               b3i=double, b4r=double, b4i=double, w1r=double, w1i=double, w2r=double, w2i=double, w3r=double,
               w3i=double, w4r=double, w4i=double)
cdef int _pass5(list xr, list xi, list yr, list yi, Py_ssize_t n, Py_ssize_t s, Py_ssize_t sign) except -1

@cython.locals(m=Py_ssize_t, p=Py_ssize_t, q=Py_ssize_t, j=Py_ssize_t, k=Py_ssize_t, at=Py_ssize_t, t=Py_ssize_t,
               sr=double, si=double, vr=double, vi=double, cr=double, ci=double, c=double, d=double)
cdef int _pass(list xr, list xi, list yr, list yi, Py_ssize_t n, Py_ssize_t s, Py_ssize_t r, Py_ssize_t sign,
               list wr, list wi, list ar, list ai, list tr, list ti) except -1

@cython.locals(n=Py_ssize_t, s=Py_ssize_t, r=Py_ssize_t, t=Py_ssize_t, c=double, d=double, yr=list, yi=list,
               wr=list, wi=list)
cpdef tuple _stockham(xr, xi, Py_ssize_t sign)

@cython.locals(n=Py_ssize_t, size=Py_ssize_t, j=Py_ssize_t, k=Py_ssize_t, c=double, d=double, pr=double, pi=double,
               inv=double, vr=double, vi=double, cr=list, ci=list, ar=list, ai=list, br=list, bi=list, outr=list,
               outi=list)
cpdef tuple dft(xr, xi, Py_ssize_t sign)

@cython.locals(n=Py_ssize_t, k=Py_ssize_t, a=double, ph=double, re=list, im=list)
cpdef tuple polar(amp, phase, double scale)

@cython.locals(m=Py_ssize_t, k=Py_ssize_t, j=Py_ssize_t, scale=double, ar=double, ai=double, br=double, bi=double,
               sr=double, si=double, dr=double, di=double, c=double, s=double, x=list, zr=list, zi=list, yr=list,
               yi=list)
cpdef list irfft(re, im, Py_ssize_t n)
