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
