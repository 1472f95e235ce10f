"""Reference-simulator callbacks that step the controller FMU's own code: with true states
or through the estimator with the same sensor noise the plant and actuator FMUs draw.

A callback returns the force demand the simulator turns into the actuator voltage (demand /
the actuator's DC gain). Given the actuator's DC gain (``dc_gain``), it returns the controller's
own voltage times that gain instead, so that the simulated actuator gets the voltage the
controller FMU sends (which converts with its own static gain), whatever the actuator is set to.
"""

from __future__ import annotations

from controller_fmu.controller import ControllerOutput, ControllerParameters, SuspensionController
from controller_fmu.estimator import SuspensionEstimator
from fmu_glue.noise import NoiseStream


class IdealEstimatorController:
    """Reference-simulator callback: the controller fed from the plant's true states.

    ``simulate(road, IdealEstimatorController(params))`` records nothing extra; use
    ``history`` (list of :class:`ControllerOutput`) for the scheduling signals.
    """

    def __init__(self, params: ControllerParameters | None = None, h: float = 1e-3, keep_history: bool = False):
        self.controller = SuspensionController(params, h)
        self.history: list[ControllerOutput] | None = [] if keep_history else None

    def reset(self) -> None:
        self.controller.reset()
        if self.history is not None:
            self.history.clear()

    def __call__(self, t: float, sample) -> float:
        x = (sample["x_cw"], sample["xd_c"], sample["x_wg"], sample["xd_w"])
        out = self.controller.step(x, sample["F_dyn"], sample["v_d"], x[0])
        if self.history is not None:
            self.history.append(out)
        return out.F_des


class TrueStateController:
    """The controller FMU's code on the plant's true states, its voltage into an actuator of DC gain
    ``plant_dc_gain`` (N/V); keeps the scheduling parameters q_fdyn and q_susp of every tick."""

    def __init__(self, params: ControllerParameters | None, h: float, plant_dc_gain: float):
        self.controller = SuspensionController(params, h)
        self.dc = plant_dc_gain
        self.q_fdyn: list[float] = []
        self.q_susp: list[float] = []

    def reset(self) -> None:
        self.controller.reset()
        self.q_fdyn.clear()
        self.q_susp.clear()

    def __call__(self, t: float, sample) -> float:
        x = (sample["x_cw"], sample["xd_c"], sample["x_wg"], sample["xd_w"])
        out = self.controller.step(x, sample["F_dyn"], sample["v_d"], x[0])
        self.q_fdyn.append(out.q_fdyn)
        self.q_susp.append(out.q_susp)
        return out.u_v * self.dc


class SensorNoise:
    """White measurement noise as the plant and actuator FMUs draw it (same seeds, same order).

    Per sample: three normals (ẍ_c, ẍ_w, x_cw) of the stream seeded ``plant_seed`` and one
    (i_act) of the stream seeded ``actuator_seed``: the FMUs' own :class:`fmu_glue.noise.NoiseStream`
    (numpy's ``default_rng(seed).standard_normal``), so that a reference run sees the FMUs' noise.
    """

    def __init__(self, sigma=(0.02, 0.2, 5e-5, 0.01), plant_seed: int = 1, actuator_seed: int = 2):
        self.sigma, self.seeds = tuple(sigma), (plant_seed, actuator_seed)
        self.reset()

    def reset(self) -> None:
        self._plant, self._act = NoiseStream(self.seeds[0], 3), NoiseStream(self.seeds[1], 1)

    def measure(self, xdd_c: float, xdd_w: float, x_cw: float, i_act: float) -> tuple[float, float, float, float]:
        e = self._plant.next()
        return (xdd_c + self.sigma[0] * e[0], xdd_w + self.sigma[1] * e[1], x_cw + self.sigma[2] * e[2],
                i_act + self.sigma[3] * self._act.next()[0])


class EstimatedController:
    """Reference-simulator callback: measurements (optionally noisy) → estimator → controller."""

    def __init__(self, params: ControllerParameters | None = None, estimator=None, h: float = 1e-3,
                 noise: SensorNoise | None = None, keep_history: bool = False, dc_gain: float | None = None):
        self.controller = SuspensionController(params, h)
        self.dc = dc_gain
        self.estimator = SuspensionEstimator(estimator, h)
        self.noise = noise
        self.history: list | None = [] if keep_history else None

    def reset(self) -> None:
        self.controller.reset()
        self.estimator.reset()
        if self.noise is not None:
            self.noise.reset()
        if self.history is not None:
            self.history.clear()

    def __call__(self, t: float, sample) -> float:
        m = (sample["xdd_c"], sample["xdd_w"], sample["x_cw"], sample["i_act"])
        if self.noise is not None:
            m = self.noise.measure(*m)
        e = self.estimator.step(*m)
        out = self.controller.step(e.x, e.F_dyn, e.v_d, m[2])
        if self.history is not None:
            self.history.append((e, out))
        return out.F_des if self.dc is None else out.u_v * self.dc
