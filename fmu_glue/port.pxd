# Static types for compiling port.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython
from cpython.pycapsule cimport PyCapsule_New


cdef class Port:
    cdef public object slave
    cdef public dict d
    cdef public list set_names, get_names
    cdef public tuple in_names, in_scale, out_names, out_scale, fn_in, fn_out
    cdef public tuple fn_in_scale, fn_out_scale, rest_in, rest_in_scale, rest_out, rest_out_scale
    cdef public double rtol, h, t_next
    cdef public Py_ssize_t k
    cdef public bint fast, settable
    cdef public object fn

    @cython.locals(args=tuple, fn=object, out=object, _i=Py_ssize_t)
    cpdef advance(self)
    cpdef publish(self, values)

    @cython.locals(n=Py_ssize_t, vr=Py_ssize_t, done=bint)
    cpdef set_real(self, vrs, values)

    @cython.locals(n=Py_ssize_t, vr=Py_ssize_t, out=list)
    cpdef get_real(self, vrs)

    @cython.locals(h=double, acc=double, value=double, scale=double, k=Py_ssize_t, args=list, d=dict, fn_in=tuple, scale_in=tuple,
                   names=tuple, scales=tuple, fn_out=tuple, targs=tuple, fn=object, _i=Py_ssize_t)
    cpdef do_step(self, double current_time, double step_size)


# the C entry points handed out by Port.c_api
@cython.locals(names=list, d=dict, m=size_t, k=size_t, i=size_t)
cdef int _c_set_real(Port port, const unsigned int* vr, size_t n, const double* value) except -1

@cython.locals(names=list, d=dict, m=size_t, k=size_t, i=size_t, out=list)
cdef int _c_get_real(Port port, const unsigned int* vr, size_t n, double* value) except -1

cdef int _c_do_step(Port port, double current_time, double step_size) except -1


cdef inline tuple _capsules():
    # the names the FMI runtime asks for (PORT_CAPSULES in fmu_glue/fmi2_runtime.c)
    return (PyCapsule_New(<void *>_c_set_real, b"suspension.Port.set_real.v1", NULL),
            PyCapsule_New(<void *>_c_get_real, b"suspension.Port.get_real.v1", NULL),
            PyCapsule_New(<void *>_c_do_step, b"suspension.Port.do_step.v1", NULL))


cdef class NoiseStream:
    cdef public object _rng, _start
    cdef public list _block
    cdef public Py_ssize_t _width, _i

    cpdef _fill(self)
    cpdef list next(self)


cdef class Samples:
    cdef public list x, v
    cdef public Py_ssize_t n, base, stride
    cdef public object more

    @cython.locals(k=Py_ssize_t)
    cpdef tuple current(self)
    cpdef seek(self, Py_ssize_t n)
    cpdef tuple step(self)
