"""Global-variance compensation: the spread of a style's poses, restored after the model.

A model trained to predict the next frame regresses towards the mean: its poses spread less
than the poses it learned from (the shipped model's Speech style, on its own training speech,
has 0.50-0.77 of the person's standard deviation in its arm features, and a hand above the
head in at most 0.3 % of the frames where the person has one in 8.6 %). Statistical speech synthesis knows the
same over-smoothing and restores the global variance of each generated parameter (Toda &
Tokuda 2007; the variance-scaling form in Silén et al. 2012). Here the form is fixed per
style, so that a stream applies it frame by frame exactly as offline generation does:

    z' = centre + gain * (z - centre)

on the model's normalised arm features, per feature, after the model and before decoding.
``centre`` is the mean of the model's own output and ``gain`` the person's standard deviation
over the model's, both measured on the style's training speech
(:func:`gesturegen.evaluation.calibration.calibrate_variance`); the gain is bounded. The
model's chain is not changed: its history stays its own output; only what is decoded is
scaled (docs/design "Pose spread per style").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .vectors import feature_vectors, vectors_from_dict, vectors_to_dict

__all__ = ["VarianceScaling"]


@dataclass(frozen=True, eq=False)
class VarianceScaling:
    """One style's scaling of the normalised arm features about a centre.

    Parameters
    ----------
    centre : np.ndarray [shape=(F,)]
        Normalised units.
    gain : np.ndarray [shape=(F,)], > 0
    """

    centre: np.ndarray
    gain: np.ndarray

    def __post_init__(self):
        v = feature_vectors("variance", centre=self.centre, gain=self.gain)
        if not np.all(v["gain"] > 0):
            raise ConfigError("variance", "every gain must be a number > 0")
        object.__setattr__(self, "centre", v["centre"])
        object.__setattr__(self, "gain", v["gain"])

    @property
    def n_features(self) -> int:
        return int(self.centre.size)

    def apply(self, z: np.ndarray) -> np.ndarray:
        """``z`` [shape=(..., F)] scaled about the centre (a new array)."""
        z = np.asarray(z, dtype=np.float64)
        if z.shape[-1:] != self.centre.shape:
            raise ValueError(f"{z.shape[-1] if z.ndim else 0} features for a scaling of {self.n_features}")
        return self.centre + self.gain * (z - self.centre)

    def to_dict(self) -> dict:
        return vectors_to_dict(centre=self.centre, gain=self.gain)

    @classmethod
    def from_dict(cls, d: Mapping) -> VarianceScaling:
        """From :meth:`to_dict`; ConfigError when it is not one."""
        return cls(**vectors_from_dict("variance", d, ("centre", "gain")))
