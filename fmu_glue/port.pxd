# Static types for compiling port.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython
from cpython.pycapsule cimport PyCapsule_GetPointer, PyCapsule_IsValid, PyCapsule_New

# A step function's C entry (``c_entry(name)`` of its model object, capsule "suspension.step.v1"): the
# inputs in, the outputs out, 0 or -1 with a Python exception set.
ctypedef int (*step_fn)(object, const double *, double *) except -1

cdef enum:
    MAX_IN = 32  # inputs of the step function, and other Real inputs, kept in C
    MAX_OUT = 64  # outputs of the step function kept in C
    MAX_VRS = 512  # value references the port maps to them
    IN_R = 1024  # set_at/get_at: IN_R + k is cr[k], OUT + k is cy[k], 0 <= k < MAX_IN is cu[k]
    OUT = 2048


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
    # the values kept in C (see port.py, "the values in C")
    cdef public bint c_ok, valid, dirty
    cdef bint dirty_out, has_c_fn
    cdef Py_ssize_t n_fn_in, n_rest, n_fn_out, n_vr
    cdef double cu[MAX_IN]
    cdef double su[MAX_IN]
    cdef char du[MAX_IN]
    cdef double cr[MAX_IN]
    cdef double sr[MAX_IN]
    cdef char dr[MAX_IN]
    cdef double cy[MAX_OUT]
    cdef double sy[MAX_OUT]
    cdef double ct[MAX_OUT]
    cdef int set_at[MAX_VRS]
    cdef int get_at[MAX_VRS]
    cdef step_fn c_fn
    cdef object c_owner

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

    @cython.locals(n_in=Py_ssize_t, n_rest=Py_ssize_t, n_out=Py_ssize_t, n_vr=Py_ssize_t, k=Py_ssize_t,
                   vr=Py_ssize_t, at=Py_ssize_t, where=dict)
    cdef _c_layout(self)

    @cython.locals(d=dict, k=Py_ssize_t)
    cdef bint _c_load(self) except -1

    @cython.locals(d=dict, k=Py_ssize_t)
    cdef int _sync(self) except -1

    @cython.locals(h=double, acc=double, value=double, scale=double, k=Py_ssize_t, _i=Py_ssize_t, names=tuple,
                   scales=tuple, d=dict, targs=tuple, fn=object)
    cdef int _c_step(self, double current_time, double step_size) except -1


# the C entry points handed out by Port.c_api
@cython.locals(names=list, d=dict, m=size_t, k=size_t, i=size_t, j=int)
cdef int _c_set_real(Port port, const unsigned int* vr, size_t n, const double* value) except -1

@cython.locals(names=list, d=dict, m=size_t, k=size_t, i=size_t, j=int, out=list)
cdef int _c_get_real(Port port, const unsigned int* vr, size_t n, double* value) except -1

@cython.locals(done=int)
cdef int _c_do_step(Port port, double current_time, double step_size) except -1

cdef int _c_sync(Port port) except -1


cdef inline tuple _capsules():
    # the names the FMI runtime asks for (PORT_CAPSULES in fmu_glue/fmi2_runtime.c)
    return (PyCapsule_New(<void *>_c_set_real, b"suspension.Port.set_real.v2", NULL),
            PyCapsule_New(<void *>_c_get_real, b"suspension.Port.get_real.v2", NULL),
            PyCapsule_New(<void *>_c_do_step, b"suspension.Port.do_step.v2", NULL),
            PyCapsule_New(<void *>_c_sync, b"suspension.Port.sync.v2", NULL))


cdef inline int _c_entry_of(Port port, object fn) except -1:
    # the C entry of the step function fn where its model object hands out one of the right size
    owner = getattr(fn, "__self__", None)
    entry = getattr(owner, "c_entry", None)
    found = entry(getattr(fn, "__name__", None)) if callable(entry) else None
    if (isinstance(found, tuple) and len(found) == 3 and found[1] == port.n_fn_in and found[2] == port.n_fn_out
            and PyCapsule_IsValid(found[0], b"suspension.step.v1")):
        port.c_fn = <step_fn>PyCapsule_GetPointer(found[0], b"suspension.step.v1")
        port.c_owner = owner
        port.has_c_fn = True
    return 0


cdef class Samples:
    cdef public list x, v
    cdef public Py_ssize_t n, base, stride
    cdef public object more

    @cython.locals(k=Py_ssize_t, x=double, v=double)
    cpdef (double, double) current(self) except *
    cpdef seek(self, Py_ssize_t n)
    cpdef (double, double) step(self) except *


cdef inline int _samples_c_step(object samples, const double *u, double *y) except -1:
    cdef (double, double) r = (<Samples>samples).step()
    y[0] = r[0]
    y[1] = r[1]
    return 0


cdef inline tuple _samples_entry():
    return (PyCapsule_New(<void *>_samples_c_step, b"suspension.step.v1", NULL), 0, 2)
