# Static types for compiling controller.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython


cdef class SuspensionController:
    cdef public object params, state
    cdef public double h, _d_cp, _d_sky
    cdef public int _law
    cdef public bint _fc
    cdef public tuple _kc, _ks, _kd, _kl, _pv, _av, _vt, _ft, _dw, _dd

    @cython.locals(f=double, f1=double, f2=double, f_max=double, f_sat=double, q_fdyn=double, q_susp=double,
                   e_s_f=double, e_s_d=double)
    cpdef tuple step_values(self, double x_cw, double xd_c, double x_wg, double xd_w, double F_dyn_hat,
                            double v_d_hat, double x_cw_meas)

    @cython.locals(law=int, d_sky=double, v_rel=double, f_total=double, k=tuple)
    cpdef double _law_force(self, tuple x, double v_d, double q_fdyn, double q_susp) except? -1.0
