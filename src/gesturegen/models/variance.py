"""Global-variance compensation: the spread of a style's poses, restored after the model.

A model trained to predict the next frame regresses towards the mean: its poses spread less
than the poses it learned from (the shipped model's Speech style, on its own training speech,
has 0.50-0.77 of the person's standard deviation in its arm features, and a hand above the
head in at most 0.3 % of the frames where the person has one in 8.6 %). Statistical speech synthesis knows the
same over-smoothing and restores the global variance of each generated parameter (Toda &
Tokuda 2007; the variance-scaling form in Silén et al. 2012). Here the form is fixed per
style, so that a stream applies it frame by frame exactly as offline generation does:

    z' = target + gain * (z - centre)

on the model's normalised arm features, per feature, after the model and before decoding.
``centre`` is the mean of the model's own output and ``gain`` the person's standard deviation
over the model's, both measured on the style's training speech
(:func:`gesturegen.training.calibration.calibrate_variance`); the gain is bounded.
``target`` is where the centre goes: the model's output is not only narrower than the
person's poses but off their mean (on its training speech the shipped model's arm features
sat a median 0.4 of the person's standard deviation from the person's mean, up to 1.4), so
the calibration moves it to where the person's mean is in speech, matching the first two
moments; without a target (models of format 5) the centre stays where it is. The model's
chain is not changed: its history stays its own output; only what is decoded is scaled
(docs/design "Pose spread per style").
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
    target : np.ndarray [shape=(F,)], optional
        Normalised units; where the centre is moved to (default: the centre, no move).
    """

    centre: np.ndarray
    gain: np.ndarray
    target: np.ndarray | None = None

    def __post_init__(self):
        target = self.centre if self.target is None else self.target
        v = feature_vectors("variance", centre=self.centre, gain=self.gain, target=target)
        if not np.all(v["gain"] > 0):
            raise ConfigError("variance", "every gain must be a number > 0")
        for name in ("centre", "gain", "target"):
            object.__setattr__(self, name, v[name])

    @property
    def n_features(self) -> int:
        return int(self.centre.size)

    def apply(self, z: np.ndarray) -> np.ndarray:
        """``z`` [shape=(..., F)] scaled about the centre (a new array)."""
        z = np.asarray(z, dtype=np.float64)
        if z.shape[-1:] != self.centre.shape:
            raise ValueError(f"{z.shape[-1] if z.ndim else 0} features for a scaling of {self.n_features}")
        return self.target + self.gain * (z - self.centre)

    @property
    def shift(self) -> np.ndarray:
        """How far the centre moves, per feature (normalised units)."""
        return self.target - self.centre

    def to_dict(self) -> dict:
        return vectors_to_dict(centre=self.centre, gain=self.gain, target=self.target)

    @classmethod
    def from_dict(cls, d: Mapping) -> VarianceScaling:
        """From :meth:`to_dict` (or a format-5 model's, without ``target``); ConfigError when it
        is not one."""
        names = ("centre", "gain", "target") if isinstance(d, Mapping) and "target" in d else ("centre", "gain")
        return cls(**vectors_from_dict("variance", d, names))
