"""Equations of the rig: nonlinear quarter car, linear motor, and their integration.

Every equation of the plant and the actuator is written here once. The functions are plain
scalar Python over floats, tuples and flat parameter vectors (layouts ``P_*`` and ``A_*``
in :mod:`plant_fmu.parameters`), with no import beyond :mod:`math`, so that

* the FMU slaves call them as they are (run-time imports: the standard library and this package only), and
* the reference simulator compiles the very same functions with numba
  (:mod:`orchestrator.reference._jit`), vectorised over batches.

State (12): ``x = [x_c - x_w, ẋ_c, x_w - x_g, ẋ_w, x_lm1, x_lm2]``. Conventions (SPEC):
damper velocity ``v_d = ẋ_w - ẋ_c`` (compression positive); the damper pushes the
chassis with ``+F_d(v_d)`` and the wheel with ``-F_d``; the actuator force ``F`` pushes the
chassis with ``+F`` and the wheel with ``-F``;
``F_dyn = c_w (x_g - x_w) + d_w (ẋ_g - ẋ_w)``, limited below by ``-F_stat`` when tire
lift-off is on.

Inputs over a communication step are held (zero-order hold): the road velocity ``ẋ_g``,
the control voltage ``u_v`` and, when the actuator is a separate model, the force ``F``.
"""

from __future__ import annotations

import math

# Keep the layout constants local (plain ints) so compiled clones see constants.
P_M_C, P_M_W, P_C_C, P_C_W, P_D_W, P_FF1, P_KF1, P_FF2, P_KF2, P_G, P_LIFT_OFF = range(11)
A_A11, A_A12, A_A21, A_A22, A_B1, A_B2, A_C1, A_C2, A_KF, A_FMAX, A_DCGAIN = range(11)

#: Number of plant outputs returned by :func:`plant_outputs`.
N_PLANT_OUTPUTS = 10


def _probe():
    pass


#: Whether this is the compiled module (Cython's functions are not Python functions): its step objects
#: then hand the FMU's port a C entry of their step (``c_entry``, typed in ``model.pxd``).
_COMPILED = type(_probe).__name__ != "function"


def damper_force(v_d, v_tab, f_tab):
    """F_d(v_d) in N by linear interpolation in the table, extrapolated linearly.

    ``v_tab`` (strictly increasing, m/s) and ``f_tab`` (N) are equal-length sequences.
    """
    lo = 0
    hi = len(v_tab) - 2
    while lo < hi:  # largest i <= n-2 with v_tab[i] <= v_d (0 if none)
        mid = (lo + hi + 1) // 2
        v_mid = v_tab[mid]
        if v_mid <= v_d:
            lo = mid
        else:
            hi = mid - 1
    v0 = v_tab[lo]
    v1 = v_tab[lo + 1]
    f0 = f_tab[lo]
    f1 = f_tab[lo + 1]
    return f0 + (f1 - f0) * (v_d - v0) / (v1 - v0)


def saturating_tanh(z):
    """tanh(z), returning ±1 without the call where tanh(z) rounds to ±1 anyway (|z| > 20)."""
    if z > 20.0:
        return 1.0
    if z < -20.0:
        return -1.0
    return math.tanh(z)


def tire_force(x_wg, xd_w, xd_g, p):
    """Tire force = dynamic wheel load F_dyn in N; ``x_wg = x_w - x_g``.

    ``c_w (x_g - x_w) + d_w (ẋ_g - ẋ_w)``, not below ``-F_stat`` with lift-off on.
    """
    c_w = p[P_C_W]
    d_w = p[P_D_W]
    lift_off = p[P_LIFT_OFF]
    f = -c_w * x_wg + d_w * (xd_g - xd_w)
    if lift_off != 0.0:
        m_c = p[P_M_C]
        m_w = p[P_M_W]
        g = p[P_G]
        f_min = -(m_c + m_w) * g
        if f < f_min:
            f = f_min
    return f


def friction_forces(xd_c, xd_w, p):
    """Friction forces (N): ``F̂_f1 tanh(k_f1 ẋ_c)`` on the chassis velocity and
    ``F̂_f2 tanh(k_f2 (ẋ_c - ẋ_w))`` on the relative velocity; both oppose the motion."""
    ff1 = p[P_FF1]
    kf1 = p[P_KF1]
    ff2 = p[P_FF2]
    kf2 = p[P_KF2]
    return ff1 * saturating_tanh(kf1 * xd_c), ff2 * saturating_tanh(kf2 * (xd_c - xd_w))


def plant_accelerations(x_cw, xd_c, x_wg, xd_w, xd_g, F, p, v_tab, f_tab):
    """Chassis and wheel accelerations (ẍ_c, ẍ_w) in m/s² of the quarter car.

    ``m_c ẍ_c = -c_c x_cw + F_d(v_d) + F - F̂_f1 tanh(k_f1 ẋ_c) - F̂_f2 tanh(k_f2 (ẋ_c - ẋ_w))``
    ``m_w ẍ_w = +c_c x_cw - F_d(v_d) - F + F̂_f2 tanh(k_f2 (ẋ_c - ẋ_w)) + F_tire``
    """
    c_c = p[P_C_C]
    m_c = p[P_M_C]
    m_w = p[P_M_W]
    f_d = damper_force(xd_w - xd_c, v_tab, f_tab)
    f_f1, f_f2 = friction_forces(xd_c, xd_w, p)
    f_susp = -c_c * x_cw + f_d + F - f_f2  # internal force on the chassis
    xdd_c = (f_susp - f_f1) / m_c
    xdd_w = (-f_susp + tire_force(x_wg, xd_w, xd_g, p)) / m_w
    return xdd_c, xdd_w


def actuator_force(x_lm1, x_lm2, a):
    """Actuator force F = k_F · c_lmᵀ x_lm in N."""
    k_f = a[A_KF]
    c1 = a[A_C1]
    c2 = a[A_C2]
    return k_f * (c1 * x_lm1 + c2 * x_lm2)


def actuator_current(x_lm1, x_lm2, a):
    """Actuator current i_act = c_lmᵀ x_lm in A (11)."""
    c1 = a[A_C1]
    c2 = a[A_C2]
    return c1 * x_lm1 + c2 * x_lm2


def demand_to_voltage(f_des, a):
    """Control voltage u_v (V) for a force demand (N), saturated at ±force_limit.

    ``u_v = sat(F_des) / dc_gain`` with the actuator's static gain (317.815 N/V).
    """
    f_max = a[A_FMAX]
    dc_gain = a[A_DCGAIN]
    if f_des > f_max:
        f_des = f_max
    elif f_des < -f_max:
        f_des = -f_max
    return f_des / dc_gain


#: Integration modes of :func:`rig_step`.
COUPLED = 0  # plant and actuator together: the plant feels the actuator's own force
PLANT_ONLY = 1  # the four plant states with the held force f_held; actuator states kept
# the same two, C ints where compiled (COUPLED and PLANT_ONLY stay Python names for callers)
_MODE_COUPLED = COUPLED
_MODE_PLANT_ONLY = PLANT_ONLY


def rig_derivatives(x, xd_g, u_v, f_held, mode, p, a, v_tab, f_tab):
    """Time derivative of the six states (12) in integration ``mode``.

    ``COUPLED`` is the monolithic model. In ``PLANT_ONLY`` the force crosses a
    communication point: the plant feels the held force ``f_held`` and the actuator, a
    model of its own, is advanced by :func:`actuator_step`.
    """
    x_cw, xd_c, x_wg, xd_w, z1, z2 = x[0], x[1], x[2], x[3], x[4], x[5]
    if mode == _MODE_COUPLED:
        a11 = a[A_A11]
        a12 = a[A_A12]
        a21 = a[A_A21]
        a22 = a[A_A22]
        b1 = a[A_B1]
        b2 = a[A_B2]
        f = actuator_force(z1, z2, a)
        d4 = a11 * z1 + a12 * z2 + b1 * u_v
        d5 = a21 * z1 + a22 * z2 + b2 * u_v
    else:
        f = f_held
        d4 = d5 = 0.0
    xdd_c, xdd_w = plant_accelerations(x_cw, xd_c, x_wg, xd_w, xd_g, f, p, v_tab, f_tab)
    return (xd_c - xd_w, xdd_c, xd_w - xd_g, xdd_w, d4, d5)


def actuator_step(z1, z2, u_v, phi):
    """Exact step of the linear actuator (10) with the voltage held: ``z⁺ = Φ z + Γ u_v``.

    ``phi = (Φ11, Φ12, Φ21, Φ22, Γ1, Γ2)`` from :func:`plant_fmu.linear.actuator_zoh`.
    """
    p11 = phi[0]
    p12 = phi[1]
    p21 = phi[2]
    p22 = phi[3]
    g1 = phi[4]
    g2 = phi[5]
    return (p11 * z1 + p12 * z2 + g1 * u_v, p21 * z1 + p22 * z2 + g2 * u_v)


def rig_step(x, xd_g, u_v, f_held, mode, p, a, v_tab, f_tab, h, n_sub):
    """Advance the six states over one communication step ``h`` with held inputs.

    Classical fourth-order Runge-Kutta with ``n_sub`` equal sub-steps (the count is chosen
    by the convergence study in docs/model.md). Returns the new state tuple.
    ``mode`` is ``COUPLED`` or ``PLANT_ONLY``.
    """
    dt = h / n_sub
    s0, s1, s2, s3, s4, s5 = x[0], x[1], x[2], x[3], x[4], x[5]
    for _ in range(n_sub):
        k1 = rig_derivatives((s0, s1, s2, s3, s4, s5), xd_g, u_v, f_held, mode, p, a, v_tab, f_tab)
        hd = 0.5 * dt
        k2 = rig_derivatives((s0 + hd * k1[0], s1 + hd * k1[1], s2 + hd * k1[2],
                              s3 + hd * k1[3], s4 + hd * k1[4], s5 + hd * k1[5]),
                             xd_g, u_v, f_held, mode, p, a, v_tab, f_tab)
        k3 = rig_derivatives((s0 + hd * k2[0], s1 + hd * k2[1], s2 + hd * k2[2],
                              s3 + hd * k2[3], s4 + hd * k2[4], s5 + hd * k2[5]),
                             xd_g, u_v, f_held, mode, p, a, v_tab, f_tab)
        k4 = rig_derivatives((s0 + dt * k3[0], s1 + dt * k3[1], s2 + dt * k3[2],
                              s3 + dt * k3[3], s4 + dt * k3[4], s5 + dt * k3[5]),
                             xd_g, u_v, f_held, mode, p, a, v_tab, f_tab)
        w = dt / 6.0
        s0 += w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        s1 += w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        s2 += w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        s3 += w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        s4 += w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        s5 += w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    return (s0, s1, s2, s3, s4, s5)


def plant_outputs(x_cw, xd_c, x_wg, xd_w, x_g, xd_g, F, p, v_tab, f_tab):
    """Plant outputs at a communication point, from the state and the inputs in force.

    Returns ``(ẍ_c, ẍ_w, x_cw, F_dyn, v_d, F_d, v_act, x_c, x_w, x_g)``: the measured
    signals (ẍ_c, ẍ_w, x_cw; m/s², m), the dynamic wheel load F_dyn (N), damper velocity
    and force (m/s, N), actuator velocity ``v_act = ẋ_c - ẋ_w`` (m/s) and the absolute
    positions (m) from static equilibrium.
    """
    xdd_c, xdd_w = plant_accelerations(x_cw, xd_c, x_wg, xd_w, xd_g, F, p, v_tab, f_tab)
    v_d = xd_w - xd_c
    x_w = x_wg + x_g
    return (xdd_c, xdd_w, x_cw, tire_force(x_wg, xd_w, xd_g, p), v_d,
            damper_force(v_d, v_tab, f_tab), -v_d, x_cw + x_w, x_w, x_g)


def mechanical_energy(x_cw, xd_c, x_wg, xd_w, p):
    """Kinetic plus elastic energy (J) of the quarter car about static equilibrium."""
    m_c = p[P_M_C]
    m_w = p[P_M_W]
    c_c = p[P_C_C]
    c_w = p[P_C_W]
    return 0.5 * (m_c * xd_c * xd_c + m_w * xd_w * xd_w + c_c * x_cw * x_cw + c_w * x_wg * x_wg)


class PlantStep:
    """The plant FMU's communication step over these equations: the state ``x`` (the first
    four of the rig state; the actuator's two stay 0), ``n_sub`` RK4 sub-steps of
    :func:`rig_step` (mode ``PLANT_ONLY``) with the inputs held, then the outputs at the new
    communication point. The measured signals get ``sigma[k]`` times the ``noise`` draws
    (``noise.next()``, three per point) when there is a noise stream.

    Outputs, in this order: the measured ẍ_c, ẍ_w, x_cw, the state x_cw, ẋ_c, x_w - x_g, ẋ_w,
    the true ẍ_c, ẍ_w, F_dyn, v_d, F_d, v_act, x_c, x_w (:func:`plant_outputs`).
    """

    def __init__(self, x, p, v_tab, f_tab, n_sub, noise, sigma):
        self.x = tuple(x)
        self.p = p
        self.a = (0.0,) * (A_DCGAIN + 1)  # the actuator is a model of its own: PLANT_ONLY never reads this
        self.v_tab = v_tab
        self.f_tab = f_tab
        self.n_sub = n_sub
        self.h = 0.0  # the communication step, known at the first step
        self.noise = noise
        self.s0 = sigma[0]
        self.s1 = sigma[1]
        self.s2 = sigma[2]

    def outputs(self, x_g, xd_g, F):
        x = self.x
        xdd_c, xdd_w, x_cw, f_dyn, v_d, f_d, v_act, x_c, x_w, _ = plant_outputs(x[0], x[1], x[2], x[3], x_g, xd_g,
                                                                                F, self.p, self.v_tab, self.f_tab)
        m0 = xdd_c
        m1 = xdd_w
        m2 = x_cw
        if self.noise is not None:
            e = self.noise.next()
            e0 = e[0]  # C doubles where compiled: the sums below in C, not on Python floats
            e1 = e[1]
            e2 = e[2]
            m0 += self.s0 * e0
            m1 += self.s1 * e1
            m2 += self.s2 * e2
        return (m0, m1, m2, x_cw, x[1], x[2], x[3], xdd_c, xdd_w, f_dyn, v_d, f_d, v_act, x_c, x_w)

    def step(self, x_g, xd_g, F):
        self.x = rig_step(self.x, xd_g, 0.0, F, _MODE_PLANT_ONLY, self.p, self.a, self.v_tab, self.f_tab, self.h,
                          self.n_sub)
        return self.outputs(x_g, xd_g, F)

    def c_entry(self, name):
        """:meth:`step` as a C entry for the FMU's port, ``(capsule, 3 inputs, 15 outputs)``
        (``fmu_glue.port``), or None (the plain module)."""
        return _plant_entry() if _COMPILED and name == "step" else None  # noqa: F821 - in model.pxd


class ActuatorStep:
    """The actuator FMU's communication step: the exact step :func:`actuator_step` of the
    motor states ``z`` over the held voltage (``phi``, known at the first step), then
    (F, i_act, measured i_act, x_lm1, x_lm2); the measured current gets ``sigma`` times one
    ``noise`` draw when there is a noise stream."""

    def __init__(self, z, a, noise, sigma):
        self.z1 = z[0]
        self.z2 = z[1]
        self.a = a
        self.phi = None
        self.noise = noise
        self.sigma = sigma

    def outputs(self):
        z1 = self.z1
        z2 = self.z2
        i_act = actuator_current(z1, z2, self.a)
        i_meas = i_act
        if self.noise is not None:
            e0 = self.noise.next()[0]  # a C double where compiled
            i_meas += self.sigma * e0
        return (actuator_force(z1, z2, self.a), i_act, i_meas, z1, z2)

    def step(self, u_v):
        self.z1, self.z2 = actuator_step(self.z1, self.z2, u_v, self.phi)
        return self.outputs()

    def c_entry(self, name):
        """:meth:`step` as a C entry for the FMU's port, ``(capsule, 1 input, 5 outputs)``, or None."""
        return _actuator_entry() if _COMPILED and name == "step" else None  # noqa: F821 - in model.pxd
