"""Tune the estimator's noise covariances against simulated truth (``suspension tune-estimator``).

Training road: ISO 8608 class C at 60 km/h, 20 s, seed 11, with the adaptive controller fed
by the true states, sensor noise on (SPEC's σ, seed 5). Validation roads: P1 (50 km/h),
ISO class D at 30 km/h (seed 12) and the bump. The chassis filter minimises the NRMSE of
x_cw + ẋ_c, the wheel filter that of x_w - x_g + ẋ_w + F_dyn, the single-filter baseline
all five; scipy's differential evolution searches log10 of the eight variances of each,
penalising an estimation-error mode slower than 0.5 s.
The result is written to ``controller_fmu/data/estimator_tuning.json``, the FMU's defaults.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

from controller_fmu import estimator as est
from orchestrator.analysis.estimation import damper_slopes, evaluate, make_data, observer_time_constant, tune
from orchestrator.results import write_text
from plant_fmu.parameters import QuarterCarParameters
from plant_fmu.roads import bump_road, iso8608_road, load_road

TUNING_FILE = Path(__file__).resolve().parents[2] / "controller_fmu" / "data" / "estimator_tuning.json"


def training_data():
    return [make_data(iso8608_road(road_class="C", speed_kmh=60, duration=20, seed=11, name="ISO-C 60 km/h"),
                      seed=5)]


def validation_data():
    return [make_data(load_road("P1"), seed=6),
            make_data(iso8608_road(road_class="D", speed_kmh=30, duration=30, seed=12, name="ISO-D 30 km/h"),
                      seed=7),
            make_data(bump_road(), seed=8)]


def main(maxiter: int = 60, popsize: int = 15, path: Path = TUNING_FILE) -> dict:
    t0 = time.perf_counter()
    train = training_data()
    result = {"_about": __doc__.strip().splitlines()[0], "training": train[0].name}
    for role in ("chassis", "wheel", "single"):
        tuning, cost = tune(role, train, maxiter=maxiter, popsize=popsize)
        f = est.design_filter(QuarterCarParameters(), tuning, train[0].h, damper_input=role != "single")
        result[role] = {"road_velocity": tuning.road_velocity, "states": list(tuning.states),
                        "measurements": list(tuning.measurements), "training_cost": cost,
                        "slowest_error_mode_s": observer_time_constant(f, train[0].h,
                                                                       damper_slopes(QuarterCarParameters()))}
        print(f"{role}: cost {cost:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)
    params = est.EstimatorParameters(**{r: est.KalmanTuning(result[r]["road_velocity"], tuple(result[r]["states"]),
                                                            tuple(result[r]["measurements"]))
                                        for r in ("chassis", "wheel", "single")})
    result["validation"] = {}
    for d in validation_data():
        result["validation"][d.name] = {
            "two-filter": evaluate(params, d),
            "single": evaluate(replace(params, kind="single"), d),
        }
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(result, indent=2) + "\n")
    print(f"wrote {path} ({time.perf_counter() - t0:.0f} s)")
    return result


if __name__ == "__main__":
    main()
