"""State-feedback gain sets k (sign convention of (16): u = -kᵀ x̂), units N/m, N s/m, N/m, N s/m.

State order (1): ``[x_c - x_w, ẋ_c, x_w - x_g, ẋ_w]``.
"""

from __future__ import annotations

import numpy as np

#: Gains (36)–(38) of the paper, tuned on the real rig.
PAPER_GAINS: dict[str, np.ndarray] = {
    "k_comf": np.array([-7605.45, 21.25, 789.35, 364.00]),
    "k_safe": np.array([-7626.72, 42.00, -20578.39, -503.75]),
    "k_susp": np.array([-7245.52, 132.82, -20923.90, -500.93]),
}
for _k in PAPER_GAINS.values():
    _k.setflags(write=False)
