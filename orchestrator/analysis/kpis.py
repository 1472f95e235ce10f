"""Performance measures of Section II-C (SPEC "Performance measures").

Every KPI is computed by :func:`compute_kpis` from sampled signals, vectorised over any
leading axes (a batch), so single runs, batches and co-simulation results are judged by
the same code. :func:`kpi_table` adds the gain (41) against a passive run and the bound
checks, as a tidy pandas table. A co-simulation's KPIs: :func:`result_kpis` of its result
table, or :class:`KpiRecorder` beside a streamed run (its blocks summed in a thread of its own, in C
where the master's compiled extension is built: :func:`orchestrator.cosim.cblocks.kpi_block`).

The comfort filter (6) is designed in plain numpy by :mod:`orchestrator.analysis.comfort` and run by
the compiled extension, so a run imports no scipy.

:func:`result_kpis` and :class:`KpiRecorder` give a :class:`KpiValues`, a dict of floats that knows
its units (``kpis["F_dyn_rms"]`` in N, ``kpis.units["F_dyn_rms"] == "N"``, ``kpis.table()``), as
``run_scenario(...).kpis`` and the reference simulator's ``kpis()`` do.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from orchestrator.analysis.comfort import (  # noqa: F401 - the comfort filter is named from here too
    COMFORT_GAIN,
    COMFORT_POLES,
    COMFORT_ZEROS,
    MAX_COMFORT_DT,
    bilinear_zpk,
    comfort_filter,
    comfort_filter_sos,
    comfort_filter_valid,
    sosfilt,
    zpk2sos,
)

if TYPE_CHECKING:  # the tables of KPIs only: a run's KPIs need no pandas
    import pandas as pd

#: Signals the KPIs need (names of the recorded signals).
KPI_SIGNALS = ("xdd_c", "F_dyn", "x_cw", "F", "v_act")

#: Static wheel load of the default rig, (m_c + m_w) g in N; a run's own value can be given.
F_STAT_DEFAULT = (94.38 + 23.92) * 9.81


@dataclass(frozen=True)
class KPI:
    name: str
    symbol: str
    unit: str
    description: str


KPIS = (
    KPI("xdd_c_comf_rms", "‖ẍ_c,comf‖_rms", "m/s2", "comfort-weighted chassis acceleration, rms (6)"),
    KPI("xdd_c_max_abs", "max|ẍ_c|", "m/s2", "peak chassis acceleration"),
    KPI("F_dyn_rms", "‖F_dyn‖_rms", "N", "dynamic wheel load, rms (7)"),
    KPI("F_dyn_min", "min F_dyn", "N", "lowest dynamic wheel load"),
    KPI("x_cw_std", "‖x_cw‖_std", "m", "suspension deflection, standard deviation"),
    KPI("x_cw_min", "min x_cw", "m", "largest compression"),
    KPI("x_cw_max_abs", "max|x_cw|", "m", "peak suspension deflection"),
    KPI("F_rms", "‖F‖_rms", "N", "actuator force, rms"),
    KPI("F_max_abs", "max|F|", "N", "peak actuator force"),
    KPI("P_plus_rms", "‖P⁺‖_rms", "W", "positive actuator power F·v_act, rms (8)"),
)
KPI_NAMES = tuple(k.name for k in KPIS)


#: Deflection limit x̄_cw of requirement 3, m.
X_CW_LIMIT = 0.05
#: ‖x_cw‖_std ≤ x̄_cw/3 (requirement 3 by the 3σ rule, as the deflection scheduling and Fig. 11 use it), m.
X_CW_STD_LIMIT = X_CW_LIMIT / 3.0
#: Slack of "no more lift-off than passive" (shares of samples; float noise only).
LIFT_OFF_TOLERANCE = 1e-12


def bounds(F_stat: float = F_STAT_DEFAULT) -> dict[str, tuple[str, float]]:
    """The bounds of requirements 2–4: KPI name → (relation, limit).

    Every check of a bound (KPI tables, sweep rows, studies, the marks in every figure) goes
    through :func:`kept_bounds`, which reads these.
    """
    return {
        "F_dyn_rms": ("<=", F_stat / 3.0),
        "F_dyn_min": (">", -F_stat),
        "x_cw_std": ("<=", X_CW_STD_LIMIT),
        "x_cw_max_abs": ("<=", X_CW_LIMIT),
        "F_rms": ("<=", 800.0),
        "F_max_abs": ("<=", 4000.0),
    }


def bound_labels(F_stat: float = F_STAT_DEFAULT, lift_off: bool = False) -> dict[str, str]:
    """Each bound of :func:`bounds` in words with its number, for legends and messages.

    With ``lift_off`` (a Gaussian surrogate road), min F_dyn > −F_stat reads "no more
    lift-off than passive" (SPEC, "Road inputs")."""
    return {
        "F_dyn_rms": f"‖F_dyn‖_rms ≤ F_stat/3 = {F_stat / 3.0:.1f} N",
        "F_dyn_min": "no more lift-off than passive" if lift_off else f"min F_dyn > −F_stat = −{F_stat:.1f} N",
        "x_cw_std": f"‖x_cw‖_std ≤ x̄_cw/3 = {100 * X_CW_STD_LIMIT:.2f} cm",
        "x_cw_max_abs": f"max|x_cw| ≤ {100 * X_CW_LIMIT:g} cm",
        "F_rms": "‖F‖_rms ≤ 800 N",
        "F_max_abs": "max|F| ≤ 4 kN",
    }


def gaussian_road(name: str | None) -> bool:
    """Whether the named road is a Gaussian (ISO 8608) road, such as the P1/P2 surrogates and P1+25 %.

    Their peaks lift the tire even on the passive rig, so min F_dyn > −F_stat is read there
    as "no more lift-off than passive" (SPEC, "Road inputs"); on the bump and on measured
    profiles the strict bound applies. An unknown name is not Gaussian.
    """
    from plant_fmu.roads import road_names, road_spec

    seen = set()
    while name in road_names() and name not in seen:
        seen.add(name)
        spec = road_spec(name)
        if spec.get("kind") == "iso8608":
            return True
        name = spec.get("base") if spec.get("kind") == "scaled" else None
    return False


def lift_off_share(F_dyn: np.ndarray, F_stat: Any = F_STAT_DEFAULT) -> np.ndarray:
    """Share of the samples (along the last axis) with the tire lifted off, F_dyn = −F_stat.

    ``F_stat`` is one value or one per run (the leading axes of ``F_dyn``), N."""
    f_stat = np.asarray(F_stat, dtype=float)[..., None]
    return np.mean(np.asarray(F_dyn, dtype=float) <= -f_stat * (1 - 1e-9), axis=-1)


def lift_off_kept(share: Any, passive_share: Any) -> Any:
    """Whether a lift-off share is no more than passive's on the same road (within
    :data:`LIFT_OFF_TOLERANCE`): the reading of min F_dyn > −F_stat on the Gaussian roads."""
    return np.asarray(share) <= np.asarray(passive_share) + LIFT_OFF_TOLERANCE


def kept_bounds(values: Mapping[str, Any], F_stat: Any = F_STAT_DEFAULT,
                passive_lift_off: Any = None) -> dict[str, Any]:
    """Whether each bound of :func:`bounds` that ``values`` has a KPI for is kept.

    Parameters
    ----------
    values : mapping
        KPI name → value (floats, or arrays/Series of runs: the answer is then elementwise);
        ``lift_off_share`` beside them for the lift-off reading.
    F_stat : float or array
        Static wheel load of the run(s), N.
    passive_lift_off : float or array, optional
        The passive rig's lift-off share on the same road. Give it on the Gaussian surrogate
        roads (SPEC, "Road inputs"): min F_dyn > −F_stat is read there as "no more lift-off
        than passive", ``lift_off_share <= passive_lift_off``; else the strict bound.

    Returns
    -------
    dict
        Bound name (the KPI's) → kept (bool, or bool array). A value that is NaN breaks its bound.
    """
    out: dict[str, Any] = {}
    for name, (rel, limit) in bounds(F_stat).items():
        if name == "F_dyn_min" and passive_lift_off is not None and "lift_off_share" in values:
            out[name] = lift_off_kept(values["lift_off_share"], passive_lift_off)
        elif name in values:
            v = np.asarray(values[name], dtype=float)
            out[name] = v <= limit if rel == "<=" else v > limit
        else:
            continue
        if np.ndim(out[name]) == 0:
            out[name] = bool(out[name])
    return out


def broken_bounds(values: Mapping[str, Any], F_stat: float = F_STAT_DEFAULT,
                  passive_lift_off: float | None = None) -> list[str]:
    """Names of the bounds one run breaks (:func:`kept_bounds`, same arguments), in the order of :func:`bounds`."""
    return [name for name, ok in kept_bounds(values, F_stat, passive_lift_off).items() if not ok]


class KpiStream:
    """Every KPI of SPEC, accumulated block by block over time (the last axis).

    :meth:`update` takes consecutive blocks of :data:`KPI_SIGNALS` (any leading axes, the same
    in every block); :meth:`result` gives what :func:`compute_kpis` gives for the whole signals:
    the comfort filter (6) runs on with its state carried from block to block (the same
    recursion, so the same values), sums and extremes combine, and the standard deviation
    combines the blocks' means and squared deviations (Chan et al.), so a long run is judged
    without holding its signals; the values equal the whole-signal ones to rounding (one
    block: bit for bit).

    A block's sums and extremes are computed in C where the master's compiled extension is built
    (:func:`orchestrator.cosim.cblocks.kpi_block`, with the GIL released), else with numpy and
    ``scipy.signal.sosfilt``: the same operations in the same order, so the same bits either way.

    ``comfort=False`` leaves ‖ẍ_c,comf‖_rms out (a sample time the filter cannot represent).
    """

    def __init__(self, dt: float, comfort: bool = True):
        self.dt = dt
        self.comfort = comfort
        self._sos = comfort_filter_sos(dt) if comfort else None
        self._zi = None
        self.n = 0
        self._sum_sq: dict[str, np.ndarray] = {}
        self._ext: dict[str, np.ndarray] = {}
        self._mean = self._m2 = None
        self._lib: Any = False  # the compiled extension (None: numpy), chosen at the first block

    def _add(self, key: str, value: np.ndarray, how) -> None:
        self._sum_sq[key] = value if key not in self._sum_sq else how(self._sum_sq[key], value)

    def _extreme(self, key: str, value: np.ndarray, how) -> None:
        self._ext[key] = value if key not in self._ext else how(self._ext[key], value)

    def update(self, signals: Mapping[str, np.ndarray]) -> None:
        """One block of samples of every signal of :data:`KPI_SIGNALS` (time along the last axis)."""
        missing = [s for s in KPI_SIGNALS if s not in signals]
        if missing:
            raise KeyError(f"compute_kpis: missing signals {missing}")
        xdd_c = np.asarray(signals["xdd_c"], dtype=float)
        m = xdd_c.shape[-1]
        if m == 0:
            return
        arrays = [xdd_c, *(np.asarray(signals[s], dtype=float) for s in KPI_SIGNALS[1:])]
        if self._lib is False:
            from orchestrator.cosim import cblocks

            self._lib = cblocks.library()
        block = self._compiled(arrays, m) if self._lib is not None else self._numpy(arrays)
        add = np.add
        if self.comfort:
            self._add("xdd_c_comf_rms", block[0], add)
        self._add("F_dyn_rms", block[1], add)
        self._add("F_rms", block[2], add)
        self._add("P_plus_rms", block[3], add)
        self._extreme("xdd_c_max_abs", block[4], np.maximum)
        self._extreme("F_dyn_min", block[5], np.minimum)
        self._extreme("x_cw_min", block[6], np.minimum)
        self._extreme("x_cw_max_abs", block[7], np.maximum)
        self._extreme("F_max_abs", block[8], np.maximum)
        mean, m2 = block[9], block[10]
        if self._mean is None:
            self._mean, self._m2 = mean, m2
        else:  # Chan, Golub and LeVeque: the two partial means and squared deviations combined
            n = self.n
            delta = mean - self._mean
            self._mean = self._mean + delta * (m / (n + m))
            self._m2 = self._m2 + m2 + delta * delta * (n * m / (n + m))
        self.n += m

    def _numpy(self, arrays: list[np.ndarray]) -> list[Any]:
        """A block's sums of squares (comfort, F_dyn, F, P⁺), extremes, mean and squared deviations of x_cw."""
        xdd_c, f_dyn, x_cw, force, v_act = arrays
        power = np.maximum(force * v_act, 0.0)
        comf = None
        if self.comfort:
            if self._zi is None:
                self._zi = np.zeros((self._sos.shape[0], *xdd_c.shape[:-1], 2))
            comf, self._zi = sosfilt(self._sos, xdd_c, zi=self._zi)
        mean = np.mean(x_cw, axis=-1)
        return [None if comf is None else np.sum(np.square(comf), axis=-1), np.sum(np.square(f_dyn), axis=-1),
                np.sum(np.square(force), axis=-1), np.sum(np.square(power), axis=-1),
                np.max(np.abs(xdd_c), axis=-1), np.min(f_dyn, axis=-1), np.min(x_cw, axis=-1),
                np.max(np.abs(x_cw), axis=-1), np.max(np.abs(force), axis=-1), mean,
                np.sum(np.square(np.abs(x_cw - mean[..., None])), axis=-1)]

    def _compiled(self, arrays: list[np.ndarray], m: int) -> list[Any]:
        """:meth:`_numpy`'s values from the compiled extension (the same bits)."""
        from orchestrator.cosim import cblocks

        arrays = np.broadcast_arrays(*arrays)
        lead = arrays[0].shape[:-1]
        flat = [a.reshape(-1, m) for a in arrays]
        if not cblocks.usable(flat):
            flat = [np.ascontiguousarray(a) for a in flat]
        n = flat[0].shape[0]
        if self.comfort and self._zi is None:
            self._zi = np.zeros((n, self._sos.shape[0], 2))
        work = np.empty(2 * m)
        out = cblocks.kpi_block(self._lib, flat, self.comfort, self._sos, self._zi, work)
        return [out[:, k].reshape(lead) if lead else out[0, k] for k in range(cblocks.KPI_OUT)]

    def result(self) -> dict[str, np.ndarray]:
        """KPI name → value, as :func:`compute_kpis` (NaN before any sample)."""
        if self.n == 0:
            return {k: np.float64(np.nan) for k in KPI_NAMES if self.comfort or k != "xdd_c_comf_rms"}
        rms = {k: np.sqrt(v / self.n) for k, v in self._sum_sq.items()}
        out = {
            "xdd_c_comf_rms": rms.get("xdd_c_comf_rms"),
            "xdd_c_max_abs": self._ext["xdd_c_max_abs"],
            "F_dyn_rms": rms["F_dyn_rms"],
            "F_dyn_min": self._ext["F_dyn_min"],
            "x_cw_std": np.sqrt(self._m2 / self.n),
            "x_cw_min": self._ext["x_cw_min"],
            "x_cw_max_abs": self._ext["x_cw_max_abs"],
            "F_rms": rms["F_rms"],
            "F_max_abs": self._ext["F_max_abs"],
            "P_plus_rms": rms["P_plus_rms"],
        }
        if not self.comfort:
            del out["xdd_c_comf_rms"]
        return out


def compute_kpis(signals: Mapping[str, np.ndarray], dt: float) -> dict[str, np.ndarray]:
    """Every KPI of SPEC from sampled signals (time along the last axis).

    ``signals`` holds :data:`KPI_SIGNALS`: ẍ_c (m/s²), F_dyn (N), x_cw (m), F (N) and
    v_act (m/s). Returns KPI name → value (array over the leading axes). rms and std are
    taken over all samples; ‖P⁺‖_rms uses P⁺ = max(F·v_act, 0) (8). The signals in blocks:
    :class:`KpiStream`.
    """
    stream = KpiStream(dt)
    stream.update(signals)
    return stream.result()


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=-1))


def bound_kpis(signals: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The KPIs that have a bound (:func:`bounds`) from F_dyn (N), x_cw (m) and F (N), time along the last axis.

    They need neither the sample time nor ẍ_c, so a figure can judge its own signals with them.
    """
    f_dyn = np.asarray(signals["F_dyn"], dtype=float)
    x_cw = np.asarray(signals["x_cw"], dtype=float)
    force = np.asarray(signals["F"], dtype=float)
    return {"F_dyn_rms": _rms(f_dyn), "F_dyn_min": np.min(f_dyn, axis=-1), "x_cw_std": np.std(x_cw, axis=-1),
            "x_cw_max_abs": np.max(np.abs(x_cw), axis=-1), "F_rms": _rms(force),
            "F_max_abs": np.max(np.abs(force), axis=-1)}


def performance_gain(controlled: float, passive: float) -> float:
    """P_g = 1 - |obj_cont| / |obj_pass| (41); NaN where the passive value is 0.

    Magnitudes are compared, so for min F_dyn and min x_cw a positive gain means a less
    negative minimum.
    """
    if passive == 0 or not np.isfinite(passive):
        return float("nan")
    return 1.0 - abs(controlled) / abs(passive)


def kpi_table(runs: Mapping[str, Mapping[str, float]], passive: str | None = "passive",
              F_stat: float = F_STAT_DEFAULT, lift_off: bool = False) -> pd.DataFrame:
    """Tidy table of KPIs: one row per (run, KPI).

    Columns: ``run, kpi, symbol, unit, value, gain`` (41, against the run named
    ``passive``; NaN without one), ``bound`` (the limit, NaN if none) and ``within``
    (True/False, NA if no bound; :func:`kept_bounds`). A run that carries ``lift_off_share``
    gets a row of it too. With ``lift_off`` (a Gaussian surrogate road), min F_dyn is judged
    as "no more lift-off than passive" (:func:`lift_off_kept`); the lift-off row then has passive's
    share as its ``bound`` and its own verdict against it.
    """
    import pandas as pd

    if passive is not None and passive not in runs:
        raise KeyError(f"kpi_table: no run named {passive!r} to compute the gain against")
    lim = bounds(F_stat)
    ref_lift = (runs[passive].get("lift_off_share") if lift_off and passive is not None else None)
    rows = []
    for run, values in runs.items():
        kept = kept_bounds(values, F_stat, ref_lift)
        for k in KPIS:
            v = float(values[k.name])
            ref = float(runs[passive][k.name]) if passive is not None else np.nan
            rows.append({
                "run": run, "kpi": k.name, "symbol": k.symbol, "unit": k.unit, "value": v,
                "gain": performance_gain(v, ref) if passive is not None else np.nan,
                "bound": lim.get(k.name, (None, np.nan))[1], "within": kept.get(k.name, pd.NA),
            })
        if "lift_off_share" in values:  # reported beside the KPIs: the reading of min F_dyn on Gaussian roads
            rows.append({"run": run, "kpi": "lift_off_share", "symbol": "lift-off share", "unit": "-",
                         "value": float(values["lift_off_share"]), "gain": np.nan,
                         "bound": float(ref_lift) if ref_lift is not None else np.nan,
                         "within": (bool(lift_off_kept(values["lift_off_share"], ref_lift)) if ref_lift is not None
                                    else pd.NA)})
    return pd.DataFrame(rows)


def comparison_frame(table: pd.DataFrame) -> pd.DataFrame:
    """Wide view of a tidy KPI table for printing: one row per KPI, value and gain per run."""
    import pandas as pd

    order = list(dict.fromkeys(table["run"]))
    val = table.pivot(index="kpi", columns="run", values="value")[order]
    gain = table.pivot(index="kpi", columns="run", values="gain")[order]
    wide = pd.concat({"value": val, "gain": gain}, axis=1).reindex(KPI_NAMES)
    return wide


def violations(table: pd.DataFrame) -> pd.DataFrame:
    """Rows of a tidy KPI table whose bound is violated."""
    return table[table["within"].eq(False)]


#: Where the KPI signals live in a co-simulation result (instance.variable columns).
KPI_COLUMNS = {"xdd_c": "plant.xdd_c", "F_dyn": "plant.F_dyn", "x_cw": "plant.x_cw", "F": "actuator.F",
               "v_act": "plant.v_act"}


def result_kpis(data: pd.DataFrame, h: float) -> dict[str, float] | None:
    """Every KPI of a co-simulation result table (step ``h`` in s), or None if it lacks the
    plant/actuator columns of :data:`KPI_COLUMNS`; a dict of floats with their ``units``
    (:class:`KpiValues`)."""
    if not set(KPI_COLUMNS.values()) <= set(data.columns):
        return None
    return KpiValues(compute_kpis({s: data[c] for s, c in KPI_COLUMNS.items()}, h))


class KpiRecorder:
    """A recorder (:class:`~orchestrator.cosim.recording.Recorder`) that computes the KPIs of a
    streamed run as its blocks go by (:class:`KpiStream`), in a thread of its own
    (:class:`~orchestrator.cosim.recording.BlockThread`: the stepping thread only hands blocks over):
    :attr:`kpis` after the run, None if the run lacks the plant/actuator signals. ``comfort=False``
    leaves the comfort KPI out (a step the comfort filter cannot represent)."""

    def __init__(self, comfort: bool = True):
        from orchestrator.cosim.recording import BlockThread

        self.comfort = comfort
        self._stream: KpiStream | None = None
        self._index: list[int] = []
        self._worker = BlockThread(self._update, "kpis")

    def open(self, columns, step: float) -> None:
        if set(KPI_COLUMNS.values()) <= set(columns):
            self._index = [list(columns).index(c) for c in KPI_COLUMNS.values()]
            self._stream = KpiStream(step, comfort=self.comfort)

    def block(self, first: int, rows) -> None:
        if self._stream is not None:
            self._worker.put(first, rows)

    def _update(self, first: int, rows) -> None:
        self._stream.update({s: rows[:, k] for s, k in zip(KPI_COLUMNS, self._index)})

    def flush(self) -> None:
        """Return when every block handed over is in the KPIs."""
        self._worker.drain()
        self._worker.raise_failed()

    @property
    def kpis(self) -> dict[str, float] | None:
        """KPI name → value with their ``units`` (:class:`KpiValues`)."""
        if self._stream is None:
            return None
        self.flush()
        return KpiValues(self._stream.result())


# --- the KPIs of one run as a user holds them ---------------------------------------------------

#: The unit of the share of samples with the tire lifted off (a fraction, 0 to 1).
SHARE_UNIT = "1"


def kpi_units() -> dict[str, str]:
    """KPI name → unit (SPEC "Performance measures"; the FMUs' unit names, ``m/s2`` for m/s²)."""
    return {**{k.name: k.unit for k in KPIS}, "lift_off_share": SHARE_UNIT}


def _described() -> dict[str, tuple[str, str]]:
    return {**{k.name: (k.symbol, k.description) for k in KPIS},
            "lift_off_share": ("lift-off share", "share of the samples with the tire lifted off")}


def format_value(value: float, unit: str) -> str:
    """``value`` with 4 significant digits and its unit (none for a unit of ``"1"`` or ``"-"``)."""
    return f"{value:.4g}" + ("" if unit in ("", "1", "-") else f" {unit}")


class KpiValues(dict):
    """KPI name → value (float), with :attr:`units` (KPI name → unit) beside them.

    Plain float access works as on any dict (``kpis["x_cw_std"]``, ``dict(kpis)``, ``json.dumps``);
    the units come from SPEC's table of KPIs (:data:`KPIS`) unless
    ``units`` gives them."""

    def __init__(self, values: Mapping[str, Any] | Iterable[tuple[str, Any]] = (),
                 units: Mapping[str, str] | None = None):
        super().__init__((str(k), float(v)) for k, v in dict(values).items())
        known = {**kpi_units(), **(units or {})}
        #: KPI name → unit of every value held (``""`` where none is known)
        self.units: dict[str, str] = {k: known.get(k, "") for k in self}

    def __setitem__(self, key: str, value: Any) -> None:
        super().__setitem__(key, float(value))
        self.units.setdefault(key, kpi_units().get(key, ""))

    def __reduce__(self):
        return type(self), (dict(self), dict(self.units))

    def table(self) -> pd.DataFrame:
        """One row per KPI (the index): ``value``, ``unit``, ``symbol`` and ``description``."""
        import pandas as pd

        desc = _described()
        rows = [{"kpi": k, "value": v, "unit": self.units.get(k, ""), "symbol": desc.get(k, ("", ""))[0],
                 "description": desc.get(k, ("", ""))[1]} for k, v in self.items()]
        return pd.DataFrame(rows, columns=["kpi", "value", "unit", "symbol", "description"]).set_index("kpi")

    def text(self, sep: str = ", ") -> str:
        """``name value unit`` of each KPI, joined by ``sep`` (4 significant digits)."""
        return sep.join(f"{k} {format_value(v, self.units.get(k, ''))}" for k, v in self.items())

    def __repr__(self) -> str:
        return f"KpiValues({self.text()})"

    def _repr_html_(self) -> str:
        return html_table(self)


def html_table(kpis: KpiValues) -> str:
    """The KPIs as a small, well-formed HTML table: KPI, value, unit."""
    desc = _described()
    rows = "".join(f"<tr><td title=\"{html.escape(desc.get(k, ('', ''))[1])}\">{html.escape(k)}</td>"
                   f"<td style=\"text-align:right\">{v:.6g}</td><td>{html.escape(kpis.units.get(k, ''))}</td></tr>"
                   for k, v in kpis.items())
    return f"<table><tr><th>KPI</th><th>value</th><th>unit</th></tr>{rows}</table>"
