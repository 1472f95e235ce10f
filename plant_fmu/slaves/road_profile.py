"""RoadProfile FMU: a road source (bump, ISO 8608 surrogate, CSV profile), a thin adapter.

The road is built once at the end of initialisation by :mod:`orchestrator.roads` and
played back tick by tick: at a communication point ``t_n`` the outputs are ``x_g[n]`` and
the velocity held over the next step, ``(x_g[n+1] - x_g[n]) / dt``. Past the end of the
road it stays flat at its last height.
"""

from __future__ import annotations

from plant_fmu import roads
from plant_fmu.errors import InputError
from plant_fmu.slaves._glue import STEP_RTOL, RigSlave, Samples, Var

_PARAMS = (
    Var("profile", "parameter", "named road (bump, P1, P2, P1+25%), 'iso8608' or 'csv'", "", "bump", "string"),
    Var("scale", "parameter", "amplitude factor", "", 1.0),
    Var("dt", "parameter", "sample time of the road; the communication step must equal it", "s", 1e-3, min=0.0,
        min_exclusive=True),
    Var("gd_n0", "parameter", "iso8608: G_d(n0) in m^3 (0: use road_class)", "m3", 0.0, min=0.0),
    Var("road_class", "parameter", "iso8608: ISO class A-H when gd_n0 is 0", "", "B", "string"),
    Var("waviness", "parameter", "iso8608: waviness w", "", 2.0, min=0.0, max=10.0),
    Var("speed_kmh", "parameter", "iso8608 and csv distance profiles: speed (csv: 0 for a time,x_g file)", "km/h",
        50.0, min=0.0, max=500.0),
    Var("duration", "parameter", "iso8608: duration of the road", "s", 60.0, min=0.0, min_exclusive=True, max=3600.0),
    Var("seed", "parameter", "iso8608: seed of the random phases", "", 1, "integer", min=0),
    Var("fade_in", "parameter", "iso8608: raised-cosine fade-in", "s", 0.5, min=0.0),
    Var("csv_path", "parameter", "csv: path of the profile (distance,elevation or time,x_g)", "", "", "string"),
)
_OUTPUTS = (
    Var("x_g", "output", "road displacement at the communication point", "m", 0.0),
    Var("xd_g", "output", "road velocity held over the next step", "m/s", 0.0),
)


class RoadProfile(RigSlave):
    """Road displacement and velocity, sampled at the communication points."""

    description = "Road excitation of the quarter-car rig: bump (5), ISO 8608 roads, measured CSV profiles"
    variables = _PARAMS + _OUTPUTS
    _state_names = ("_n",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._n = 0
        self._samples = None

    def initialize(self):
        try:
            road = self._build()
        except (InputError, OSError) as exc:
            self.invalid(f"invalid road: {exc}")
            return
        x, v = road.x_g.tolist(), road.xd_g.tolist()
        v[-1] = 0.0  # flat after the end
        self._samples = Samples(x, v, self._n)
        self._port.attach(self._samples.step, (), ("x_g", "xd_g"))
        self._port.publish(self._samples.current())

    def _build(self) -> roads.RoadSignal:
        profile, dt = str(self.profile), float(self.dt)
        if profile == "iso8608":
            gd = float(self.gd_n0)
            road = roads.iso8608_road(gd_n0=gd if gd > 0 else None, road_class=None if gd > 0 else self.road_class,
                                      waviness=float(self.waviness), speed_kmh=float(self.speed_kmh),
                                      duration=float(self.duration), seed=int(self.seed),
                                      fade_in=float(self.fade_in), dt=dt)
        elif profile == "csv":
            speed = float(self.speed_kmh)
            road = roads.csv_road(str(self.csv_path), speed_kmh=speed if speed > 0 else None, dt=dt)
        else:
            road = roads.load_road(profile, dt)
        return road.scaled(float(self.scale)) if float(self.scale) != 1.0 else road

    def step(self, current_time, step_size):
        if not abs(step_size - float(self.dt)) <= STEP_RTOL * float(self.dt):
            return self.refuse(f"communication step {step_size} s differs from the road's dt = {self.dt} s")
        self._port.advance()
        return True

    def capture(self):
        if self._samples is not None:
            self._n = self._samples.n

    def restored(self):
        if self._samples is not None:
            self._samples.n = self._n
