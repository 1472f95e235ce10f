# Static types for compiling estimator.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython

ctypedef (double, double, double, double) vec4
ctypedef (double, double, double) vec3
ctypedef (double, double, double, double, double, double, double, double, double, double, double, double) mat12
ctypedef (double, double, double, double, double, double, double, double, double, double, double, double,
          double, double, double, double) mat16

@cython.locals(f_f1=double, f_f2=double)
cpdef (double, double) known_forces(vec4 x, double f_meas, bint use_model, tuple p, tuple v_tab, tuple f_tab) except *

@cython.locals(ua=double, ub=double, x0=double, x1=double, x2=double, x3=double, e0=double, e1=double, e2=double)
cpdef tuple filter_step(vec4 x, (double, double) u_prev, double y0, double y1, double y2, double f_meas, mat16 phi,
                        vec4 gam, vec4 gamc, mat12 C, vec3 D, vec3 Dc, mat12 K, bint use_model, tuple p,
                        tuple v_tab, tuple f_tab)


cdef class SuspensionEstimator:
    cdef public object params, state
    cdef public tuple _pv, _vt, _ft, _filters, _x0
    cdef public bint _two, _model0, _model1
    cdef public mat16 _phi0, _phi1
    cdef public vec4 _gam0, _gamc0, _gam1, _gamc1
    cdef public mat12 _C0, _K0, _C1, _K1
    cdef public vec3 _D0, _Dc0, _D1, _Dc1
    cdef public double _force_per_current
