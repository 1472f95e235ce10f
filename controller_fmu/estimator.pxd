# Static types for compiling estimator.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython
from cpython.pycapsule cimport PyCapsule_New
from libc cimport math  # math.isfinite as a C call

from plant_fmu.model cimport damper_force, friction_forces  # C calls into the compiled model module

cdef Py_ssize_t P_C_W, P_D_W  # C constants where compiled (imported from plant_fmu.parameters)

ctypedef (double, double, double, double) vec4
ctypedef (double, double, double) vec3
ctypedef (double, double, double, double, double, double, double, double, double, double, double, double) mat12
ctypedef (double, double, double, double, double, double, double, double, double, double, double, double,
          double, double, double, double) mat16
ctypedef (double, double) vec2
ctypedef (double, double, double, double, double, double, double, double, double) out9

@cython.locals(f_f1=double, f_f2=double)
cpdef vec2 known_forces(vec4 x, double f_meas, bint use_model, tuple p, tuple v_tab, tuple f_tab) except *

@cython.locals(ua=double, ub=double, x0=double, x1=double, x2=double, x3=double, e0=double, e1=double, e2=double,
               xn=vec4)
cpdef (vec4, vec2, vec3) filter_step(vec4 x, vec2 u_prev, double y0, double y1, double y2, double f_meas, mat16 phi,
                                     vec4 gam, vec4 gamc, mat12 C, vec3 D, vec3 Dc, mat12 K, bint use_model, tuple p,
                                     tuple v_tab, tuple f_tab) except *


cdef class SuspensionEstimator:
    cdef public object params
    cdef public vec4 _xc, _xw  # the chassis and wheel filters' estimates (the state property)
    cdef public vec2 _uc, _uw  # and their previous known-force inputs
    cdef public tuple _pv, _vt, _ft, _filters, _x0
    cdef public bint _two, _model0, _model1
    cdef public mat16 _phi0, _phi1
    cdef public vec4 _gam0, _gamc0, _gam1, _gamc1
    cdef public mat12 _C0, _K0, _C1, _K1
    cdef public vec3 _D0, _Dc0, _D1, _Dc1
    cdef public double _force_per_current

    @cython.locals(f_meas=double, pv=tuple, vt=tuple, ft=tuple, xc=vec4, uc=vec2, ec=vec3, xw=vec4,
                   uw=vec2, ew=vec3, f_dyn=double, c_w=double, d_w=double)
    cpdef out9 step_values(self, double xdd_c, double xdd_w, double x_cw, double i_act) except *


# The C entry of step_values for the FMU's port (fmu_glue/port.pxd, step_fn).
cdef inline int _estimator_c_step(object est, const double *u, double *out) except -1:
    cdef out9 y = (<SuspensionEstimator>est).step_values(u[0], u[1], u[2], u[3])
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8] = y
    return 0


cdef inline tuple _estimator_entry():
    return (PyCapsule_New(<void *>_estimator_c_step, b"suspension.step.v1", NULL), 4, 9)
