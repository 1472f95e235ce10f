# Static types for compiling model.py with Cython (pure-Python mode): the .py stays plain and is
# what runs wherever the compiled module is absent. Built by ``suspension build-fmus``.
import cython
from cpython.pycapsule cimport PyCapsule_New
from libc cimport math  # math.tanh and friends as C calls (the same libm functions Python calls)

ctypedef (double, double, double, double, double, double) state6
# the outputs of plant_outputs, PlantStep and ActuatorStep: tuples to Python, C structs between C functions
ctypedef (double, double, double, double, double, double, double, double, double, double) out10
ctypedef (double, double, double, double, double, double, double, double, double, double, double, double, double,
          double, double) out15
ctypedef (double, double, double, double, double) out5

cdef Py_ssize_t P_M_C, P_M_W, P_C_C, P_C_W, P_D_W, P_FF1, P_KF1, P_FF2, P_KF2, P_G, P_LIFT_OFF
cdef int _MODE_COUPLED, _MODE_PLANT_ONLY
cdef Py_ssize_t A_A11, A_A12, A_A21, A_A22, A_B1, A_B2, A_C1, A_C2, A_KF, A_FMAX, A_DCGAIN

@cython.locals(lo=Py_ssize_t, hi=Py_ssize_t, mid=Py_ssize_t, v_mid=double, v0=double, v1=double, f0=double,
               f1=double)
cpdef double damper_force(double v_d, tuple v_tab, tuple f_tab) except? -1.0

cpdef double saturating_tanh(double z) noexcept

@cython.locals(c_w=double, d_w=double, lift_off=double, f=double, m_c=double, m_w=double, g=double, f_min=double)
cpdef double tire_force(double x_wg, double xd_w, double xd_g, tuple p) except? -1.0

@cython.locals(ff1=double, kf1=double, ff2=double, kf2=double)
cpdef (double, double) friction_forces(double xd_c, double xd_w, tuple p) except *

@cython.locals(c_c=double, m_c=double, m_w=double, f_d=double, f_f1=double, f_f2=double, f_susp=double,
               xdd_c=double, xdd_w=double)
cpdef (double, double) plant_accelerations(double x_cw, double xd_c, double x_wg, double xd_w, double xd_g,
                                           double F, tuple p, tuple v_tab, tuple f_tab) except *

@cython.locals(k_f=double, c1=double, c2=double)
cpdef double actuator_force(double x_lm1, double x_lm2, tuple a) except? -1.0

@cython.locals(c1=double, c2=double)
cpdef double actuator_current(double x_lm1, double x_lm2, tuple a) except? -1.0

@cython.locals(f_max=double, dc_gain=double)
cpdef double demand_to_voltage(double f_des, tuple a) except? -1.0

@cython.locals(x_cw=double, xd_c=double, x_wg=double, xd_w=double, z1=double, z2=double, f=double, d4=double,
               d5=double, xdd_c=double, xdd_w=double, a11=double, a12=double, a21=double, a22=double, b1=double,
               b2=double)
cpdef state6 rig_derivatives(state6 x, double xd_g, double u_v, double f_held, int mode, tuple p, tuple a,
                             tuple v_tab, tuple f_tab) except *

@cython.locals(p11=double, p12=double, p21=double, p22=double, g1=double, g2=double)
cpdef (double, double) actuator_step(double z1, double z2, double u_v, tuple phi) except *

@cython.locals(dt=double, hd=double, w=double, s0=double, s1=double, s2=double, s3=double, s4=double, s5=double,
               k1=state6, k2=state6, k3=state6, k4=state6)
cpdef state6 rig_step(state6 x, double xd_g, double u_v, double f_held, int mode, tuple p, tuple a, tuple v_tab,
                      tuple f_tab, double h, int n_sub) except *

@cython.locals(xdd_c=double, xdd_w=double, v_d=double, x_w=double)
cpdef out10 plant_outputs(double x_cw, double xd_c, double x_wg, double xd_w, double x_g, double xd_g, double F,
                          tuple p, tuple v_tab, tuple f_tab) except *

@cython.locals(m_c=double, m_w=double, c_c=double, c_w=double)
cpdef double mechanical_energy(double x_cw, double xd_c, double x_wg, double xd_w, tuple p) except? -1.0


cdef class PlantStep:
    cdef public state6 x
    cdef public tuple p, a, v_tab, f_tab
    cdef public int n_sub
    cdef public double h, s0, s1, s2
    cdef public object noise

    @cython.locals(xdd_c=double, xdd_w=double, x_cw=double, f_dyn=double, v_d=double, f_d=double, v_act=double,
                   x_c=double, x_w=double, m0=double, m1=double, m2=double, e=list, e0=double, e1=double,
                   e2=double, x=state6)
    cpdef out15 outputs(self, double x_g, double xd_g, double F) except *
    cpdef out15 step(self, double x_g, double xd_g, double F) except *


cdef class ActuatorStep:
    cdef public double z1, z2, sigma
    cdef public tuple a, phi
    cdef public object noise

    @cython.locals(z1=double, z2=double, i_act=double, i_meas=double, e0=double)
    cpdef out5 outputs(self) except *
    cpdef out5 step(self, double u_v) except *


# The C entries of the steps for the FMU's port (fmu_glue/port.pxd, step_fn): typed calls of the
# methods above, their outputs written to out.
cdef inline int _plant_c_step(object stepper, const double *u, double *out) except -1:
    cdef out15 y = (<PlantStep>stepper).step(u[0], u[1], u[2])
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]
    out[8], out[9], out[10], out[11], out[12], out[13], out[14] = y[8], y[9], y[10], y[11], y[12], y[13], y[14]
    return 0


cdef inline tuple _plant_entry():
    return (PyCapsule_New(<void *>_plant_c_step, b"suspension.step.v1", NULL), 3, 15)


cdef inline int _actuator_c_step(object stepper, const double *u, double *out) except -1:
    cdef out5 y = (<ActuatorStep>stepper).step(u[0])
    out[0], out[1], out[2], out[3], out[4] = y[0], y[1], y[2], y[3], y[4]
    return 0


cdef inline tuple _actuator_entry():
    return (PyCapsule_New(<void *>_actuator_c_step, b"suspension.step.v1", NULL), 1, 5)
