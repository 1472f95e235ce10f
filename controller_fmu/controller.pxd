# Static types for compiling controller.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython
from cpython.pycapsule cimport PyCapsule_New
from libc cimport math  # math.isfinite as a C call

from controller_fmu.adaptation cimport branch3, branch_step  # C calls into the compiled modules
from plant_fmu.model cimport damper_force, demand_to_voltage, friction_forces

cdef Py_ssize_t A_FMAX  # a C constant where compiled (imported from plant_fmu.parameters)

ctypedef (double, double, double, double) vec4
ctypedef (double, double, double, double, double, double, double, double, double, double) out10

@cython.locals(a=double, b=double)
cpdef vec4 adaptive_gain(vec4 k_comf, vec4 k_safe, vec4 k_susp, double q_fdyn, double q_susp) except *


cdef class SuspensionController:
    cdef public object params
    cdef public branch3 _wl, _df  # the wheel-load and deflection branches' states (the state property)
    cdef public double h, _d_cp, _d_sky
    cdef public int _law
    cdef public bint _fc
    cdef public tuple _pv, _av, _vt, _ft, _dw, _dd
    cdef public vec4 _kc, _ks, _kd, _kl

    @cython.locals(f=double, f1=double, f2=double, f_max=double, f_sat=double, q_fdyn=double, q_susp=double,
                   e_s_f=double, e_s_d=double, x_hat=vec4, x_sum=double, wl=branch3, df=branch3)
    cpdef out10 step_values(self, double x_cw, double xd_c, double x_wg, double xd_w, double F_dyn_hat,
                            double v_d_hat, double x_cw_meas) except *

    @cython.locals(law=int, d_sky=double, v_rel=double, f_total=double, k=vec4)
    cpdef double _law_force(self, vec4 x, double v_d, double q_fdyn, double q_susp) except? -1.0


# The C entry of step_values for the FMU's port (fmu_glue/port.pxd, step_fn).
cdef inline int _controller_c_step(object ctrl, const double *u, double *out) except -1:
    cdef out10 y = (<SuspensionController>ctrl).step_values(u[0], u[1], u[2], u[3], u[4], u[5], u[6])
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9] = y
    return 0


cdef inline tuple _controller_entry():
    return (PyCapsule_New(<void *>_controller_c_step, b"suspension.step.v1", NULL), 7, 10)
