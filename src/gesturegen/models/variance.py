"""Global-variance compensation: the spread of a style's poses, restored after the model.

A model trained to predict the next frame regresses towards the mean: its poses spread less
than the poses it learned from (the shipped model's Speech style, on its own training speech,
has 0.5-0.8 of the person's standard deviation in most arm features, and no hand above the
head where the person has one in 8.6 % of the frames). Statistical speech synthesis knows the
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
        c = np.asarray(self.centre, dtype=np.float64)
        g = np.asarray(self.gain, dtype=np.float64)
        if c.ndim != 1 or g.shape != c.shape or c.size == 0:
            raise ConfigError("variance", f"centre and gain must be two equal, non-empty vectors, got shapes "
                                          f"{c.shape} and {g.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(g)) and np.all(g > 0)):
            raise ConfigError("variance", "centre must be finite and every gain a finite number > 0")
        c.flags.writeable = g.flags.writeable = False
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "gain", g)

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
        return {"centre": [float(v) for v in self.centre], "gain": [float(v) for v in self.gain]}

    @classmethod
    def from_dict(cls, d: Mapping) -> VarianceScaling:
        """From :meth:`to_dict`; ConfigError when it is not one."""
        if not isinstance(d, Mapping) or set(d) != {"centre", "gain"}:
            raise ConfigError("variance", "expected an object with exactly the keys centre and gain")
        try:
            centre = np.array(d["centre"], dtype=np.float64)
            gain = np.array(d["gain"], dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError("variance", "centre and gain must be lists of numbers") from None
        return cls(centre, gain)
