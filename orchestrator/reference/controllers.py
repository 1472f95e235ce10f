"""Reference-simulator callbacks that step the controller FMU's own code: with true states
or through the estimator with the same sensor noise the plant and actuator FMUs draw."""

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
                 noise: SensorNoise | None = None, keep_history: bool = False):
        self.controller = SuspensionController(params, h)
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
        return out.F_des
