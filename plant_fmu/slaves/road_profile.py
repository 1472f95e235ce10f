"""RoadProfile FMU: a road source (bump, ISO 8608 surrogate, CSV profile), a thin adapter.

The road is built once at the end of initialisation by :mod:`plant_fmu.roads` and
played back tick by tick at its sample time ``dt`` (the model step): at a communication
point ``t_n`` the outputs are ``x_g[n]`` and the velocity held over the next tick,
``(x_g[n+1] - x_g[n]) / dt``; a communication step of ``k dt`` moves ``k`` ticks on. Past
the road's end it does what ``end`` says (:meth:`plant_fmu.roads.RoadSignal.window`):
``error`` refuses the step, ``hold`` stays at the last height, ``repeat`` loops.
"""

from __future__ import annotations

import functools

from fmu_glue.declarations import MODEL_STEP, PLAUSIBLE_PSD, Var
from fmu_glue.port import Samples
from fmu_glue.slave import RigSlave
from plant_fmu import roads
from plant_fmu.errors import InputError

_PARAMS = (
    Var("profile", "parameter", "named road (bump, P1, P2, P1+25%), 'iso8608' or 'csv'", "", roads.DEFAULT_PROFILE,
        "string"),
    Var("scale", "parameter", "amplitude factor", "", 1.0),
    MODEL_STEP,  # the road's sample time
    Var("gd_n0", "parameter", "iso8608: G_d(n0) in m^3 (0: use road_class)", "m3", 0.0, min=0.0,
        plausible=PLAUSIBLE_PSD),
    Var("road_class", "parameter", "iso8608: ISO class A-H when gd_n0 is 0", "", "B", "string"),
    Var("waviness", "parameter", "iso8608: waviness w", "", 2.0, min=0.0, max=10.0),
    Var("speed_kmh", "parameter", "iso8608 and csv distance profiles: speed (csv: 0 for a time,x_g file)", "km/h",
        50.0, min=0.0, max=500.0),
    Var("duration", "parameter", "iso8608: duration of the road", "s", 60.0, min=0.0, min_exclusive=True, max=3600.0),
    Var("seed", "parameter", "iso8608: seed of the random phases", "", 1, "integer", min=0),
    Var("fade_in", "parameter", "iso8608: raised-cosine fade-in", "s", 0.5, min=0.0, max=3600.0),
    Var("csv_path", "parameter", "csv: path of the profile (distance,elevation or time,x_g)", "", "", "string"),
    Var("end", "parameter", "past the road's end: error (the step is refused), hold (last height, velocity 0) or "
        "repeat (the road loops, continuous in position)", "", roads.ROAD_ENDS[0], "string"),
)
_OUTPUTS = (
    Var("x_g", "output", "road displacement at the communication point", "m", 0.0),
    Var("xd_g", "output", "road velocity held over the next step", "m/s", 0.0),
)


def _window(road: roads.RoadSignal, end: str, tick: int) -> tuple[int, list, list]:
    """The samples of one record's length of ``road`` from ``tick`` on (past the end: ``end``'s)."""
    x, v = road.window(tick, max(road.n_steps, 1), end)
    return tick, x, v


class RoadProfile(RigSlave):
    """Road displacement and velocity, sampled at the communication points."""

    description = "Road excitation of the quarter-car rig: bump (5), ISO 8608 roads, measured CSV profiles"
    variables = _PARAMS + _OUTPUTS
    _state_names = ("_n",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._n = 0
        self._samples = None
        self._road = self._end = None

    def initialize(self):
        end = str(self.end)
        if end not in roads.ROAD_ENDS:
            self.invalid(f"invalid parameter: end = {end!r}: one of {', '.join(roads.ROAD_ENDS)}")
            return
        try:
            road = roads.road_from_parameters({v.name: getattr(self, v.name) for v in _PARAMS})
        except (InputError, OSError) as exc:
            self.invalid(f"invalid road: {exc}")
            return
        self._road, self._end = road, end
        x, v = road.window(0, road.n_steps if end == "repeat" else road.n_steps + 1, end)
        # the windows past the first come from the road alone (a function of the road, not a method of the
        # slave: the slave is freed by reference counting when its host frees it, see fmu_glue.slave)
        self._samples = Samples(x, v, self._n, functools.partial(_window, road, end))
        self._port.attach(self._samples.step, (), ("x_g", "xd_g"))
        self._port.publish(self._samples.current())

    def model_steps(self, k):
        if self._samples is not None:
            self._samples.stride = k  # the samples move k ticks in one call
        return 1

    def step(self, current_time, step_size):
        self._port.advance()
        return True

    def capture(self):
        if self._samples is not None:
            self._n = self._samples.n

    def restored(self):
        if self._samples is not None:
            self._samples.seek(self._n)
