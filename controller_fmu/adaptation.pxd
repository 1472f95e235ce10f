# Static types for compiling adaptation.py with Cython (pure-Python mode); see plant_fmu/model.pxd.
import cython
from libc cimport math  # math.sqrt and friends as C calls (the same libm functions Python calls)

ctypedef (double, double, double) branch3

@cython.locals(s=double, c=double)
cpdef double scaling(double r, double dead_zone) noexcept

@cython.locals(scale=double, gamma=double, a_f=double, a_s=double, hg=double, bound=double, r=double, q_f=double,
               sigma2=double, e_s=double, q_s=double, q=double)
cpdef (branch3, double, double) branch_step(branch3 state, double signal, tuple d) except *
