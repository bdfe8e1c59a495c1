"""Per-feature vectors a model keeps beside its weights (the pose spread's centre and gains,
the training range's low and high): checked, read-only, and written to ``model.json`` as lists."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import ConfigError

__all__ = ["feature_vectors", "vectors_from_dict", "vectors_to_dict"]


def feature_vectors(option: str, **vectors) -> dict[str, np.ndarray]:
    """The named vectors as read-only float arrays; ConfigError naming ``option`` unless they
    are equally long, non-empty, one-dimensional and finite."""
    out = {name: np.array(v, dtype=np.float64) for name, v in vectors.items()}
    shapes = {a.shape for a in out.values()}
    names = " and ".join(out)
    if len(shapes) != 1 or len(next(iter(shapes))) != 1 or next(iter(shapes))[0] == 0:
        raise ConfigError(option, f"{names} must be equal, non-empty vectors, got shapes "
                                  f"{', '.join(str(a.shape) for a in out.values())}")
    if not all(np.all(np.isfinite(a)) for a in out.values()):
        raise ConfigError(option, f"{names} must be finite")
    for a in out.values():
        a.flags.writeable = False
    return out


def vectors_from_dict(option: str, d, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """``model.json``'s object of exactly ``names``, each a list of numbers, as arrays
    (:func:`feature_vectors` checks them); ConfigError when it is not one."""
    if not isinstance(d, Mapping) or set(d) != set(names):
        raise ConfigError(option, f"expected an object with exactly the keys {' and '.join(names)}")
    try:
        arrays = {name: np.array(d[name], dtype=np.float64) for name in names}
    except (TypeError, ValueError):
        raise ConfigError(option, f"{' and '.join(names)} must be lists of numbers") from None
    return feature_vectors(option, **arrays)


def vectors_to_dict(**vectors) -> dict[str, list[float]]:
    return {name: [float(x) for x in v] for name, v in vectors.items()}
