"""The icon of an FMU (``documentation/model.png``): a block with its name, its inputs left, its outputs right.

One drawing for the bundle's FMUs (:func:`orchestrator.fmubuild.documentation.plot_icon`) and the
closed loop's container (:func:`orchestrator.cosim.exchange.container_page.icon_png`).
"""

from __future__ import annotations

import io
from collections.abc import Sequence


def block_icon(lines: Sequence[str], n_in: int, n_out: int, fontsize: float, comment: str | None = None) -> bytes:
    """A 160 x 160 PNG: a block with ``lines`` of text in it, ``n_in`` inputs left and ``n_out`` outputs
    right; no software name in it, and ``comment`` as its ``Comment`` chunk where given (a digest that
    tells a stale picture), so the same drawing gives the same bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(1.6, 1.6), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.add_patch(plt.Rectangle((0.18, 0.12), 0.64, 0.76, fc="#e8eef7", ec="#2b4c7e", lw=2))
    for side, n in ((0.18, n_in), (0.82, n_out)):
        for k in range(n):
            y = 0.12 + 0.76 * (k + 1) / (n + 1)
            x0 = side - 0.14 if side < 0.5 else side
            ax.plot([x0, x0 + 0.14], [y, y], color="#2b4c7e", lw=1)
    ax.text(0.5, 0.5, "\n".join(lines), ha="center", va="center", fontsize=fontsize, color="#1a2f4f")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None, **({"Comment": comment} if comment else {})})
    plt.close(fig)
    return buf.getvalue()
