# Static types for compiling noise.py with Cython (pure-Python mode); see plant_fmu/model.pxd. Every integer of
# the generator is a C unsigned long long here (large constants too: a literal would be a Python int): the masks
# in noise.py make its Python ints wrap as these do.
import cython
from libc cimport math  # math.log1p and math.exp as C calls (the C library's, as numpy's and Python's)

ctypedef unsigned long long u64

cdef u64 MASK32, MASK52, MASK64, MULT_HI, MULT_LO, MULT_LO_0, MULT_LO_1
cdef double TWO_M53, ZIGGURAT_NOR_R, ZIGGURAT_NOR_INV_R
cdef Py_ssize_t NOISE_ROWS
cdef u64 _KI[256]
cdef double _WI[256]
cdef double _FI[256]


@cython.final
cdef class Generator:
    cdef public u64 s_hi, s_lo, i_hi, i_lo

    @cython.locals(hi=u64, lo=u64, a0=u64, a1=u64, p00=u64, p01=u64, p10=u64, p11=u64, mid=u64, prod_lo=u64,
                   prod_hi=u64, carry=u64, x=u64, rot=u64)
    cpdef u64 next_uint64(self) noexcept

    cpdef double next_double(self) noexcept
    cpdef double uniform(self, double low, double high) noexcept

    @cython.locals(r=u64, idx=Py_ssize_t, sign=u64, rabs=u64, x=double, xx=double, yy=double)
    cpdef double normal(self) noexcept

    @cython.locals(k=Py_ssize_t, out=list)
    cpdef list normals(self, Py_ssize_t n)

    @cython.locals(k=Py_ssize_t, out=list, span=double)
    cpdef list uniforms(self, double low, double high, Py_ssize_t n)


@cython.final
cdef class NoiseStream:
    cdef public Generator _gen
    cdef public object _start
    cdef public list _block
    cdef public Py_ssize_t _width, _i

    @cython.locals(w=Py_ssize_t, flat=list)
    cpdef _fill(self)
    cpdef list next(self)
