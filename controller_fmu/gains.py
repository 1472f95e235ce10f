"""State-feedback gain sets k (sign convention of (16): u = -kᵀ x̂), units N/m, N s/m, N/m, N s/m.

State order (1): ``[x_c - x_w, ẋ_c, x_w - x_g, ẋ_w]``.

Two sets ship, selectable by name (:func:`gain_set`, the controller FMU's ``gain_set``
parameter, a scenario's ``controller.gain_set``):

* ``paper``: the gains (36)–(38), tuned on the real rig;
* ``redesigned``: the paper's procedure re-run on this model (``suspension design``:
  NSGA-II front on P1, CQLF, k_susp by raising q_xcw), stored in
  ``data/redesigned_gains.json`` with its front, weights and Lyapunov matrix.

Each set also names its classical LQR ``k_lqr`` (Section V-A: ‖F_dyn‖_rms midway between
passive and k_comf on P1). The paper gives no numbers for its classical LQR, so both sets
use the one chosen on this model's front.

A gain vector is a tuple of four floats (``numpy.asarray`` takes it).
"""

from __future__ import annotations

import json
from pathlib import Path

from plant_fmu.data_files import data_path
from plant_fmu.errors import InputError

#: Gains (36)–(38) of the paper, tuned on the real rig.
PAPER_GAINS: dict[str, tuple[float, ...]] = {
    "k_comf": (-7605.45, 21.25, 789.35, 364.00),
    "k_safe": (-7626.72, 42.00, -20578.39, -503.75),
    "k_susp": (-7245.52, 132.82, -20923.90, -500.93),
}

GAIN_NAMES = ("k_comf", "k_safe", "k_susp", "k_lqr")
GAIN_SET_NAMES = ("paper", "redesigned")
REDESIGN_FILE = data_path(__package__, "redesigned_gains.json")


def _read_redesign(path: str) -> dict:
    p = Path(path)
    if not p.exists():
        raise InputError(f"gain set 'redesigned': {p} is missing; 'suspension design --write' creates it")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        return {n: tuple(float(v) for v in data["gains"][n]["k"]) for n in GAIN_NAMES}
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"gain set 'redesigned': {p}: not a design result ({exc})") from None


_REDESIGN_CACHE: dict[str, dict | InputError] = {}


def _redesign(path: str) -> dict:
    if path not in _REDESIGN_CACHE:
        try:
            _REDESIGN_CACHE[path] = _read_redesign(path)
        except InputError as exc:
            _REDESIGN_CACHE[path] = exc
    got = _REDESIGN_CACHE[path]
    if isinstance(got, InputError):
        raise got
    return got


# Read once, at import: inside an FMU the module may outlive the folder it was loaded from
# (hosts delete an FMU's extraction folder when its last instance is freed).
_redesign(str(REDESIGN_FILE))


def gain_set(name: str = "paper") -> dict[str, tuple[float, ...]]:
    """The gains ``k_comf, k_safe, k_susp, k_lqr`` of a shipped set (a new dict of tuples)."""
    if name not in GAIN_SET_NAMES:
        raise InputError(f"gain set {name!r}: unknown; known: {', '.join(GAIN_SET_NAMES)}")
    redesigned = _redesign(str(REDESIGN_FILE))
    if name == "redesigned":
        return dict(redesigned)
    return {**PAPER_GAINS, "k_lqr": redesigned["k_lqr"]}
