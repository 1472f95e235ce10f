"""The FMU state of a slave as a versioned blob (fmi2GetFMUstate, fmi2SerializeFMUstate and back).

:class:`~fmu_glue.slave.RigSlave` saves every variable, its lifecycle and its internal state
(``_state_names``) into a dict of plain values (:func:`plain`: tuples and arrays tagged, so that
:func:`restore` gives them back), serialises it as JSON (:func:`to_bytes`, :func:`from_bytes`) and,
before it restores one, checks it (:func:`problem`: the model, the version, the fields, every value
finite, the step against the model step): a state of another FMU, another version or a damaged blob
is refused by name, never half-applied.
"""

from __future__ import annotations

import json
import math
from typing import Any

#: Version of the FMU state blob; a blob of another version is refused.
STATE_VERSION = 4
#: Largest serialised state accepted (bytes).
MAX_STATE_BYTES = 64 * 2**20


def problem(slave: Any, state: Any) -> str | None:
    """Why ``state`` cannot be restored into ``slave`` (None: it can)."""
    if not isinstance(state, dict):
        return f"not a state of this FMU (a {type(state).__name__})"
    if "__invalid__" in state:
        return str(state["__invalid__"])
    if state.get("__model__") != type(slave).__name__:
        return f"a state of {state.get('__model__')!r}, not of {type(slave).__name__}"
    if state.get("__version__") != STATE_VERSION:
        return f"state version {state.get('__version__')!r}, this FMU reads version {STATE_VERSION}"
    expected = {"__model__", "__version__", "_step_size", "_problem", "_phase", "_rng_state", "_t_next",
                *slave._state_names, *(v.name for v in slave.variables)}
    if set(state) != expected:
        missing, extra = sorted(expected - set(state)), sorted(set(state) - expected)
        return f"fields differ (missing {missing}, unknown {extra})"
    for v in slave.variables:
        value = state[v.name]
        ok = {"real": lambda x: isinstance(x, (int, float)) and not isinstance(x, bool),
              "integer": lambda x: isinstance(x, int) and not isinstance(x, bool),
              "boolean": lambda x: isinstance(x, (bool, int)), "string": lambda x: isinstance(x, str)}[v.kind]
        if not ok(value):
            return f"{v.name} = {value!r} is not a {v.kind}"
        if v.kind == "real" and not math.isfinite(value):
            return f"{v.name} = {value!r} is not finite"
    for name in slave._state_names:
        if not all_finite(state[name]):
            return f"internal state {name} holds values that are not finite"
    if state["_phase"] not in ("instantiated", "initialization", "stepping", "terminated"):
        return f"phase {state['_phase']!r} unknown"
    t_next = state["_t_next"]
    if t_next is not None and not (isinstance(t_next, (int, float)) and not isinstance(t_next, bool)
                                   and math.isfinite(t_next)):
        return f"time {t_next!r} is not a finite number"
    h = state["_step_size"]
    if h is not None and not (isinstance(h, (int, float)) and not isinstance(h, bool) and math.isfinite(h)
                              and h > 0 and float(state["dt"]) > 0 and round(h / float(state["dt"])) >= 1):
        return f"communication step {h!r} does not fit the model step dt = {state['dt']!r}"
    noise = getattr(slave, "_noise", None)
    if noise is not None and state["_rng_state"] is not None:
        return noise.state_problem(restore(state["_rng_state"]))
    return None


def to_bytes(state: dict[str, Any]) -> bytes:
    """The state as UTF-8 JSON (a state that cannot be written: a blob that says why, refused on restore)."""
    try:
        return json.dumps(state, allow_nan=False).encode("utf-8")
    except (TypeError, ValueError) as exc:
        return json.dumps({"__invalid__": f"fmi2SerializeFMUstate failed: {exc}"}).encode("utf-8")


def from_bytes(data: bytes) -> dict[str, Any]:
    """The state a serialised blob holds, or one marked ``__invalid__`` with why it is none."""
    try:
        if len(data) > MAX_STATE_BYTES:
            return {"__invalid__": f"serialised state of {len(data)} bytes exceeds {MAX_STATE_BYTES}"}
        state = json.loads(bytes(data).decode("utf-8"))
        return state if isinstance(state, dict) else {"__invalid__": "serialised state is not an object"}
    except BaseException as exc:  # noqa: BLE001 - a bad blob is refused, whatever it raised
        text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        return {"__invalid__": f"fmi2DeSerializeFMUstate: not a serialised state ({text})"}


def all_finite(value: Any) -> bool:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return True
    if isinstance(value, (int, float)):
        return math.isfinite(value)
    if isinstance(value, dict):
        if "__array__" in value:
            return all_finite(value["__array__"])
        if "__tuple__" in value:
            return all_finite(value["__tuple__"])
        return all(all_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(all_finite(v) for v in value)
    return True


def plain(value: Any) -> Any:
    """JSON-safe copy of state values (tuples as lists, tagged; anything with ``tolist``, an array, as its list)."""
    if isinstance(value, tuple):
        return {"__tuple__": [plain(v) for v in value]}
    if hasattr(value, "tolist"):
        return {"__array__": value.tolist()}
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def restore(value: Any) -> Any:
    if isinstance(value, dict):
        if "__tuple__" in value:
            return tuple(restore(v) for v in value["__tuple__"])
        if "__array__" in value:  # an array's values (a list), as states of earlier builds held them
            return restore(value["__array__"])
        return {k: restore(v) for k, v in value.items()}
    if isinstance(value, list):
        return [restore(v) for v in value]
    return value
