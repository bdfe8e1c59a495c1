"""Several training runs from different seeds; keep the one whose motion is most human on
its own training speech (``gesturegen train --restarts N``).

With little data (ZEGGS: 27 s of gestures) the training seed moves the results as much as
any setting: one run freezes into a nearly still pose, another jitters. Such runs show on
the model's own training speech (:func:`gesturegen.evaluation.quality.training_check`), so
no held-out data is needed to tell them apart. This is model selection, a floor above both
training and measuring: it trains with :func:`gesturegen.models.train` and scores with the
evaluation's check. What it was measured to gain, and where it did not help:
``docs/model-selection.md`` ("Restarts").
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from ..defaults import GIBBS_STEPS
from ..errors import ConfigError
from ..evaluation.quality import training_check, training_reference
from ..models.config import TrainConfig
from ..models.model import GestureModel
from ..models.train import train

# Generation seeds the check averages over: a model's training-speech distance can depend on
# the chain's random numbers as much as on the training seed (docs/model-selection.md).
CHECK_SEEDS = 3
CHECK_SEED_STRIDE = 1000      # check j generates training segment k with seed 1000 j + k


def train_restarts(corpus, config: TrainConfig | None = None, *, seeds: Sequence[int], progress: bool = True,
                   gibbs_steps: int = GIBBS_STEPS, check_seeds: int = CHECK_SEEDS) -> GestureModel:
    """Train once per seed and return the model with the smallest training-speech Hellinger distance.

    The distance of a run is the mean of :func:`training_check` over ``check_seeds``
    generation seeds (0, 1000, 2000, ...; segment k of the check uses seed + k).
    The returned model's ``training`` records every run's check (``restarts``: seed,
    ``speed_std_ratio`` and ``hellinger_speed``, the means, with ``..._per_check_seed``, and
    seconds) and ``selected_seed``. Ties keep the earlier seed.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ConfigError("restarts", "needs at least one seed")
    if int(check_seeds) != check_seeds or check_seeds < 1:
        raise ConfigError("check_seeds", f"must be a whole number >= 1, got {check_seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError("restarts", f"seeds repeat: {seeds}")
    reference = training_reference(corpus)       # the same for every run
    best, runs = None, []
    for i, seed in enumerate(seeds):
        model = train(corpus, config, seed=seed, progress=progress)
        checks = [training_check(corpus, model, seed=CHECK_SEED_STRIDE * j, gibbs_steps=gibbs_steps,
                                 reference=reference) for j in range(int(check_seeds))]
        check = {"speed_std_ratio": float(np.mean([c["speed_std_ratio"] for c in checks])),
                 "hellinger_speed": float(np.mean([c["hellinger_speed"] for c in checks])),
                 "speed_std_ratio_per_check_seed": [c["speed_std_ratio"] for c in checks],
                 "hellinger_speed_per_check_seed": [c["hellinger_speed"] for c in checks],
                 "frames": checks[0]["frames"]}
        runs.append({"seed": seed, "seconds": model.training["seconds"], **check})
        if progress:
            print(f"run {i + 1}/{len(seeds)}, seed {seed}: on the training speech wrist-speed std "
                  f"{100 * check['speed_std_ratio']:.0f} % of the real motion's, Hellinger "
                  f"{check['hellinger_speed']:.3f}", file=sys.stderr)
        if best is None or check["hellinger_speed"] < best[1]:
            best = (model, check["hellinger_speed"])
    model = best[0]
    model.training["restarts"] = runs
    model.training["selected_seed"] = model.training["seed"]
    return model
