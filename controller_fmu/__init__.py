"""Controllers of the rig: the paper's gain sets (adaptive controller and estimator follow)."""

from .gains import PAPER_GAINS

__all__ = ["PAPER_GAINS"]
