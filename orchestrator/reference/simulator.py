"""Monolithic reference simulator: road + plant + actuator + controller at 1 kHz.

Time is an integer tick count ``n`` with ``t_n = n h``; ``h`` is the road's sample time
(1 ms, the rig's real-time board, unless a road is made at another rate). One tick:

1. **Sample** at ``t_n``: the recorded signals are computed from the state ``x(t_n)``
   and the inputs in force just before ``t_n`` (the inputs of step n-1; at n = 0 those
   before the start: the road at rest, velocity 0, and the actuator force of the initial
   state). This is what an FMU shows after its ``doStep`` to ``t_n`` (at t = 0: after its
   initialisation, in whatever order a host initialises them).
2. **Control**: the controller sees that sample and returns a force demand ``F_des``;
   it is saturated at ±force_limit and turned into ``u_v = F_des / 317.815 N/V``.
3. **Hold and integrate** over ``[t_n, t_{n+1})``: road velocity ``ẋ_g[n]`` and ``u_v``
   are held; RK4 with ``n_sub`` sub-steps. With ``coupling="continuous"`` the plant feels
   the actuator's own force at every sub-step (monolithic); with ``coupling="held"`` it
   feels the actuator force sampled at ``t_n``, held over the step, as a co-simulation
   master does when the force crosses a communication point; the actuator then advances
   by its exact discretisation, as its FMU does.

Controllers are either built in and compiled (:class:`StateFeedback`, :class:`Passive`;
batchable over thousands of gain sets) or any Python callable ``controller(t, sample)``
called once per tick (slower, see docs/speed.md).

Over 400 lines because the compiled kernel, the callback and batch paths and their shared
set-up must hold one sampling and hold semantics; splitting them would spread it.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.analysis.kpis import KPI_SIGNALS, KpiValues, compute_kpis, lift_off_share
from orchestrator.reference import _jit
from plant_fmu import model
from plant_fmu.errors import InputError
from plant_fmu.linear import actuator_zoh
from plant_fmu.parameters import N_ACTUATOR_PARAMS, N_PLANT_PARAMS, ActuatorParameters, QuarterCarParameters
from plant_fmu.roads import RoadSignal

#: Communication step of the rig (the real-time board's 1 kHz).
STEP = 1e-3

#: RK4 sub-steps per 1 ms step, chosen by the convergence study (docs/model.md, ``suspension
#: convergence``): the smallest count that keeps every KPI of the studied runs (bump and
#: P1; passive, k_comf, k_safe) within 1e-5 relative of solve_ivp, a tenth of the
#: accepted 1e-4. The damper table's kinks limit the order, so more sub-steps gain slowly.
DEFAULT_SUBSTEPS = 3

#: Recorded signals, in this order, for every tick.
SIGNALS = (
    "x_g", "xd_g",  # road position at t_n, road velocity held over step n (m, m/s)
    "x_cw", "xd_c", "x_wg", "xd_w",  # plant states (1): m, m/s, m, m/s
    "x_lm1", "x_lm2",  # actuator states (10)
    "xdd_c", "xdd_w",  # measured accelerations (m/s²)
    "i_act", "F",  # actuator current (A) and force (N)
    "F_dyn", "v_d", "F_d", "v_act",  # wheel load (N), damper velocity and force, v_act
    "x_c", "x_w",  # absolute positions (m)
    "F_des", "u_v",  # force demand held over step n (N), control voltage (V)
)
SIGNAL_UNITS = {
    "x_g": "m", "xd_g": "m/s", "x_cw": "m", "xd_c": "m/s", "x_wg": "m", "xd_w": "m/s",
    "x_lm1": "-", "x_lm2": "-", "xdd_c": "m/s2", "xdd_w": "m/s2", "i_act": "A", "F": "N",
    "F_dyn": "N", "v_d": "m/s", "F_d": "N", "v_act": "m/s", "x_c": "m", "x_w": "m",
    "F_des": "N", "u_v": "V",
}
_IDX = {name: i for i, name in enumerate(SIGNALS)}
_N_SIG = len(SIGNALS)
_COUPLING = {"continuous": model.COUPLED, "held": model.PLANT_ONLY}

# Compiled clones of the model functions (the same code the FMUs run).
_M = _jit.compiled(model)
_plant_outputs = _M.plant_outputs
_actuator_force = _M.actuator_force
_actuator_current = _M.actuator_current
_demand_to_voltage = _M.demand_to_voltage
_rig_step = _M.rig_step
_actuator_step = _M.actuator_step
_COUPLED = model.COUPLED


@_jit.njit(inline="always", cache=True)
def _sample(y, x, x_g, xd_g_next, xd_g_in, f_in, p, a, v_tab, f_tab):
    """Fill ``y`` (layout SIGNALS) at a tick; ``xd_g_in``/``f_in`` are the inputs in force."""
    out = _plant_outputs(x[0], x[1], x[2], x[3], x_g, xd_g_in, f_in, p, v_tab, f_tab)
    y[0] = x_g
    y[1] = xd_g_next
    for i in range(6):
        y[2 + i] = x[i]
    y[8] = out[0]
    y[9] = out[1]
    y[10] = _actuator_current(x[4], x[5], a)
    y[11] = _actuator_force(x[4], x[5], a)
    y[12] = out[3]
    y[13] = out[4]
    y[14] = out[5]
    y[15] = out[6]
    y[16] = out[7]
    y[17] = out[8]


@_jit.njit(inline="always", cache=True)
def _advance(x, xd_g, u_v, mode, p, a, phi, v_tab, f_tab, h, n_sub):
    """Integrate one step in place; returns the force felt by the plant at its end.

    ``continuous``: RK4 over all six states. ``held``: the plant by RK4 with the actuator
    force of ``t_n`` held, the actuator by its exact discretisation ``phi`` (the FMUs' split).
    """
    f_start = _actuator_force(x[4], x[5], a)
    s = _rig_step((x[0], x[1], x[2], x[3], x[4], x[5]), xd_g, u_v, f_start, mode,
                  p, a, v_tab, f_tab, h, n_sub)
    for i in range(4):
        x[i] = s[i]
    if mode == _COUPLED:
        x[4] = s[4]
        x[5] = s[5]
        return _actuator_force(x[4], x[5], a)
    z = _actuator_step(x[4], x[5], u_v, phi)
    x[4] = z[0]
    x[5] = z[1]
    return f_start


@_jit.njit(parallel=True, cache=True)
def _kernel(x0, xg, xdg, scale, P, A, phi, v_tab, f_tab, K, rec_idx, h, n_sub, mode, out):
    """Simulate every batch member with state feedback ``F_des = -K[b] · x[:4]``."""
    n_batch = P.shape[0]
    n_ticks = xg.shape[0]
    for b in _jit.prange(n_batch):
        p = P[b]
        a = A[b]
        x = x0[b].copy()
        y = np.zeros(20)
        f_in = _actuator_force(x[4], x[5], a)
        xdg_in = 0.0  # before the start the road is at rest
        for n in range(n_ticks):
            x_g = scale[b] * xg[n]
            xdg_n = scale[b] * xdg[n]
            _sample(y, x, x_g, xdg_n, xdg_in, f_in, p, a, v_tab, f_tab)
            f_des = -(K[b, 0] * x[0] + K[b, 1] * x[1] + K[b, 2] * x[2] + K[b, 3] * x[3])
            u_v = _demand_to_voltage(f_des, a)
            y[18] = f_des
            y[19] = u_v
            for j in range(rec_idx.shape[0]):
                out[b, n, j] = y[rec_idx[j]]
            if n + 1 < n_ticks:
                f_in = _advance(x, xdg_n, u_v, mode, p, a, phi, v_tab, f_tab, h, n_sub)
                xdg_in = xdg_n


class Sample:
    """Read-only view of the signals at the current tick, handed to a controller callback.

    ``sample["x_cw"]``, ``sample.states`` (the four plant states (1)), ``sample.tick``.
    """

    __slots__ = ("_y", "tick")

    def __init__(self, y: np.ndarray):
        self._y = y
        self.tick = 0

    def __getitem__(self, name: str) -> float:
        try:
            return float(self._y[_IDX[name]])
        except KeyError:
            raise KeyError(f"unknown signal {name!r}; available: {', '.join(SIGNALS[:18])}") from None

    @property
    def states(self) -> np.ndarray:
        return self._y[2:6].copy()


@dataclass(frozen=True)
class StateFeedback:
    """Compiled state feedback on the true states: ``F_des = -kᵀ x`` (16), sign of (16).

    ``gains`` is a length-4 vector, or an (n, 4) array for a batch of gain sets.
    """

    gains: Any

    def matrix(self) -> np.ndarray:
        k = np.array(self.gains, dtype=float)
        if k.ndim == 1:
            k = k[None, :]
        if k.ndim != 2 or k.shape[1] != 4:
            raise InputError("StateFeedback.gains: need 4 gains per set (x_cw, ẋ_c, x_w - x_g, ẋ_w), "
                             f"got shape {k.shape}")
        if not np.all(np.isfinite(k)):
            raise InputError("StateFeedback.gains: contains a value that is not finite")
        return k


def Passive() -> StateFeedback:
    """The passive rig: F_des = 0 (actuator voltage 0)."""
    return StateFeedback(np.zeros(4))


Controller = StateFeedback | Callable[[float, Sample], float]


@dataclass(repr=False)
class SimulationResult:
    """Recorded signals of one run: ``data`` has ``time`` and one column per signal (their units:
    :attr:`units`, also ``data.attrs["units"]``)."""

    data: pd.DataFrame
    road: RoadSignal
    plant: QuarterCarParameters
    wall_time: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.data.attrs.setdefault("units", self.units)

    @property
    def units(self) -> dict[str, str]:
        """Column → unit (``time`` in s, then :data:`SIGNAL_UNITS`)."""
        return {"time": "s", **{c: SIGNAL_UNITS[c] for c in self.data.columns if c in SIGNAL_UNITS}}

    def kpis(self):
        """Every KPI of SPEC with its unit (:class:`~orchestrator.analysis.kpis.KpiValues`, a dict
        of floats; see :func:`orchestrator.analysis.kpis.compute_kpis`). Computed once."""
        cached = self.__dict__.get("_kpis")
        if cached is None:
            sig = {name: self.data[name].to_numpy() for name in KPI_SIGNALS}
            cached = self.__dict__["_kpis"] = KpiValues(compute_kpis(sig, self.road.dt))
        return KpiValues(cached, cached.units)

    def __repr__(self) -> str:
        return "\n".join(self._lines())

    def _lines(self) -> list[str]:
        n, signals = len(self.data), len([c for c in self.data.columns if c != "time"])
        road = getattr(self.road, "name", None) or "a road"
        extra = ", ".join(f"{k} {v}" for k, v in self.meta.items())
        return [f"SimulationResult: {road}, {n} ticks x {signals} signals at {self.road.dt * 1e3:g} ms "
                f"({(n - 1) * self.road.dt:g} s), m_c {self.plant.m_c:g} kg" + (f", {extra}" if extra else ""),
                f"  KPIs: {self.kpis().text()}"]

    def _repr_html_(self) -> str:
        from orchestrator.cosim.display import html_card

        head, _ = self._lines()
        title, _, summary = head.partition(": ")
        return html_card(f"{title} (reference simulator)", [("run", summary)], self.kpis())

    @property
    def realtime_factor(self) -> float:
        return self.road.duration / self.wall_time if self.wall_time > 0 else math.inf


def _check_setup(road: RoadSignal, n_sub: int, coupling: str) -> int:
    if not isinstance(road, RoadSignal):
        raise InputError(f"road: expected a RoadSignal, got {type(road).__name__}")
    if not (isinstance(n_sub, (int, np.integer)) and n_sub >= 1):
        raise InputError(f"n_sub: must be an integer >= 1, got {n_sub!r}")
    if coupling not in _COUPLING:
        raise InputError(f"coupling: {coupling!r} is not one of {', '.join(_COUPLING)}")
    return _COUPLING[coupling]


def _initial_state(x0, n: int) -> np.ndarray:
    x = np.zeros((n, 6)) if x0 is None else np.array(np.broadcast_to(np.asarray(x0, dtype=float), (n, 6)))
    if not np.all(np.isfinite(x)):
        raise InputError("x0: initial state contains a value that is not finite")
    return x


def simulate(
    road: RoadSignal,
    controller: Controller | None = None,
    plant: QuarterCarParameters | None = None,
    actuator: ActuatorParameters | None = None,
    *,
    n_sub: int = DEFAULT_SUBSTEPS,
    coupling: str = "continuous",
    x0: Sequence[float] | None = None,
    integrator: str = "rk4",
    rtol: float = 1e-9,
) -> SimulationResult:
    """Simulate one run and record every signal of :data:`SIGNALS` at every tick.

    Parameters
    ----------
    road : RoadSignal
        Road displacement sampled at 1 kHz (see :mod:`plant_fmu.roads`).
    controller : StateFeedback, callable or None
        ``None`` is the passive rig. A callable is called as ``controller(t, sample)`` at
        every tick and returns the force demand in N.
    plant, actuator : parameter objects, defaults of SPEC when omitted.
    n_sub : int
        RK4 sub-steps per 1 ms step.
    coupling : {"continuous", "held"}
        How the plant feels the actuator force within a step (module docstring).
    x0 : six initial states (12), default: rest in static equilibrium.
    integrator : {"rk4", "solve_ivp"}
        ``"solve_ivp"`` integrates every step with scipy's DOP853 at ``rtol`` instead of
        RK4 (same sampling and hold; a slow reference for the convergence study).
    """
    plant = plant or QuarterCarParameters()
    actuator = actuator or ActuatorParameters()
    mode = _check_setup(road, n_sub, coupling)
    controller = controller if controller is not None else Passive()
    if not (isinstance(controller, StateFeedback) or callable(controller)):
        raise InputError(f"controller: expected a StateFeedback, a callable or None, got {type(controller).__name__}")
    if integrator not in ("rk4", "solve_ivp"):
        raise InputError(f"integrator: {integrator!r} is not one of rk4, solve_ivp")
    t0 = _time.perf_counter()
    if integrator == "solve_ivp":
        if isinstance(controller, StateFeedback):
            k = controller.matrix()[0]
            controller = _FeedbackCallback(k)
        rec = _run_callback(road, controller, plant, actuator, n_sub, mode, x0, _ivp_advance(rtol))
    elif isinstance(controller, StateFeedback):
        K = controller.matrix()
        if K.shape[0] != 1:
            raise InputError("simulate: one gain set expected; use simulate_batch for several")
        rec = _run_batch(road, K, [plant], actuator, np.ones(1), n_sub, mode, x0,
                         np.arange(_N_SIG))[0]
    else:
        rec = _run_callback(road, controller, plant, actuator, n_sub, mode, x0, _advance)
    wall = _time.perf_counter() - t0
    data = pd.DataFrame(rec.T, columns=SIGNALS)
    data.insert(0, "time", np.arange(rec.shape[1]) * road.dt)
    meta = {"n_sub": n_sub, "coupling": coupling, "integrator": integrator}
    if integrator == "solve_ivp":
        meta["rtol"] = rtol
    return SimulationResult(data, road, plant, wall, meta)


@dataclass(frozen=True)
class _FeedbackCallback:
    k: np.ndarray

    def __call__(self, t: float, sample: Sample) -> float:
        return -float(self.k @ sample.states)


def _ivp_advance(rtol: float):
    """A drop-in for :func:`_advance` that integrates the step with solve_ivp (DOP853)."""
    from scipy.integrate import solve_ivp

    rhs = _M.rig_derivatives
    atol = 1e-12 * np.ones(6)

    def advance(x, xd_g, u_v, mode, p, a, phi, v_tab, f_tab, h, n_sub):
        f_start = float(_actuator_force(x[4], x[5], a))

        def f(_t, s):
            return rhs((s[0], s[1], s[2], s[3], s[4], s[5]), xd_g, u_v, f_start, mode, p, a, v_tab, f_tab)

        sol = solve_ivp(f, (0.0, h), x, method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        x[:] = sol.y[:, -1]
        if mode == _COUPLED:
            return float(_actuator_force(x[4], x[5], a))
        x[4], x[5] = _actuator_step(x[4], x[5], u_v, phi)  # linear: exact
        return f_start

    return advance


def _run_callback(road, controller, plant, actuator, n_sub, mode, x0, advance) -> np.ndarray:
    _jit.announce_compile(_sample, *([advance] if advance is _advance else []))
    p, a = np.asarray(plant.to_vector()), np.asarray(actuator.to_vector())
    phi = np.array(actuator_zoh(actuator, road.dt))
    v_tab, f_tab = np.asarray(plant.damper.velocity), np.asarray(plant.damper.force)
    xg, xdg, h = np.asarray(road.x_g), np.asarray(road.xd_g), road.dt
    n_ticks = xg.size
    rec = np.empty((_N_SIG, n_ticks))
    x = _initial_state(x0, 1)[0]
    y = np.zeros(_N_SIG)
    sample = Sample(y)
    if hasattr(controller, "reset"):
        controller.reset()
    f_in = float(_actuator_force(x[4], x[5], a))
    xdg_in = 0.0  # before the start the road is at rest
    for n in range(n_ticks):
        _sample(y, x, xg[n], xdg[n], xdg_in, f_in, p, a, v_tab, f_tab)
        sample.tick = n
        f_des = controller(n * h, sample)
        try:
            f_des = float(f_des)
        except (TypeError, ValueError):
            raise InputError(f"controller returned {f_des!r} at t = {n * h:.3f} s: expected a force in N") from None
        if not math.isfinite(f_des):
            raise InputError(f"controller returned {f_des!r} at t = {n * h:.3f} s: the force demand must be finite")
        u_v = _demand_to_voltage(f_des, a)
        y[18], y[19] = f_des, u_v
        rec[:, n] = y
        if n + 1 < n_ticks:
            f_in = advance(x, xdg[n], u_v, mode, p, a, phi, v_tab, f_tab, h, n_sub)
            xdg_in = xdg[n]
    return rec


def _run_batch(road, K, plants, actuator, scale, n_sub, mode, x0, rec_idx) -> np.ndarray:
    tables = {(p.damper.velocity, p.damper.force) for p in plants}
    if len(tables) != 1:
        raise InputError("simulate_batch: all plant parameter sets must share one damper table")
    n = K.shape[0]
    P = np.ascontiguousarray([p.to_vector() for p in plants] if len(plants) == n
                             else np.broadcast_to(plants[0].to_vector(), (n, N_PLANT_PARAMS)))
    A = np.ascontiguousarray(np.broadcast_to(actuator.to_vector(), (n, N_ACTUATOR_PARAMS)))
    out = np.empty((n, len(road.x_g), len(rec_idx)))
    # Members run on the cores; numba's parallel build also runs a single member about
    # twice as fast as its serial build (measured: 0.08 s against 0.15 s for 60 s of P1).
    phi = np.array(actuator_zoh(actuator, road.dt))
    v_tab, f_tab = np.asarray(plants[0].damper.velocity), np.asarray(plants[0].damper.force)
    _jit.announce_compile(_kernel)
    _kernel(_initial_state(x0, n), np.asarray(road.x_g), np.asarray(road.xd_g),
            np.ascontiguousarray(scale, dtype=float),
            P, A, phi, v_tab, f_tab, np.ascontiguousarray(K), np.asarray(rec_idx, dtype=np.int64),
            road.dt, int(n_sub), mode, out)
    return out.transpose(0, 2, 1)


def simulate_batch(
    road: RoadSignal,
    gains: np.ndarray | None = None,
    plants: Sequence[QuarterCarParameters] | QuarterCarParameters | None = None,
    actuator: ActuatorParameters | None = None,
    *,
    road_scale: Sequence[float] | float = 1.0,
    n_sub: int = DEFAULT_SUBSTEPS,
    coupling: str = "continuous",
    chunk: int = 32,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Simulate many gain and/or parameter sets on one road, vectorised and compiled.

    The batch size is the common length of ``gains`` (n, 4), ``plants`` (n parameter
    objects) and ``road_scale`` (n); a single value of any of them is shared. Members
    run in parallel on the cores, ``chunk`` at a time so that memory stays bounded
    (about 2.4 MB per member per minute simulated). Returns one row of KPIs per member
    (columns of :data:`orchestrator.analysis.kpis.KPIS`), identical to running
    :func:`simulate` member by member, and its ``lift_off_share`` (samples with F_dyn = −F_stat).
    """
    actuator = actuator or ActuatorParameters()
    mode = _check_setup(road, n_sub, coupling)
    K = StateFeedback(np.zeros(4) if gains is None else gains).matrix()
    if plants is None:
        plants = [QuarterCarParameters()]
    elif isinstance(plants, QuarterCarParameters):
        plants = [plants]
    plants = list(plants)
    scale = np.atleast_1d(np.asarray(road_scale, dtype=float))
    if not np.all(np.isfinite(scale)):
        raise InputError("road_scale: contains a value that is not finite")
    sizes = {len(K), len(plants), len(scale)} - {1}
    if len(sizes) > 1:
        raise InputError(f"simulate_batch: gains ({len(K)}), plants ({len(plants)}) and road_scale "
                         f"({len(scale)}) must have equal lengths or length 1")
    n = sizes.pop() if sizes else 1
    K = np.broadcast_to(K, (n, 4))
    scale = np.broadcast_to(scale, (n,))
    rec_idx = np.array([_IDX[s] for s in KPI_SIGNALS])
    rows = []
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        members = plants[start:stop] if len(plants) == n else plants
        out = _run_batch(road, K[start:stop], members, actuator, scale[start:stop], n_sub, mode,
                         None, rec_idx)
        kp = compute_kpis({s: out[:, j, :] for j, s in enumerate(KPI_SIGNALS)}, road.dt)
        f_stat = np.array([p.F_stat for p in members] if len(members) == stop - start else [members[0].F_stat])
        kp["lift_off_share"] = lift_off_share(out[:, KPI_SIGNALS.index("F_dyn"), :], f_stat)
        rows.append(pd.DataFrame(kp))
        if progress is not None:
            progress(stop, n)
    return pd.concat(rows, ignore_index=True)
