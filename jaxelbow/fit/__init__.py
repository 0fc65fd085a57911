"""Inverse fitting of a model's parameters to test data (generic over :mod:`jaxelbow.model`).

structure (which quantities are fitted, and how they become per-condition parameters) → the
scoring references (:mod:`jaxelbow.reference`) → optimize (multi-start optax on the CORA
surrogate, winner by exact CORA) → analysis (sensitivity, identifiability) → uncertainty (MAP,
Laplace intervals, profile likelihoods and a subject bootstrap on a stated likelihood of the raw
samples).
"""

from .optimize import FitResult, fit, score_exact
from ..structure import Quantity, Structure, free_structure, make_structure
from .transforms import to_bounded, to_unconstrained
from .uncertainty import Uncertainty, laplace, samples_from_responses

__all__ = ["FitResult", "fit", "score_exact", "Quantity", "Structure", "free_structure", "make_structure",
           "to_bounded", "to_unconstrained", "Uncertainty", "laplace", "samples_from_responses"]
