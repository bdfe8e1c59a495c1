"""Several training runs from different seeds; keep the one whose motion is most human on the
training speech.

On ZEGGS-sized data (27 s of gestures) the training seed moves the held-out results as much
as any setting does: one run freezes into a nearly static pose on every speech, another
jitters. Such runs are visible without held-out data, on the model's own training speech
(:func:`gesturegen.evaluation.quality.training_check`). Measured on four validation folds
inside the ZEGGS training part, four seeds each (``scripts/cross_validate.py``'s folds;
closing note of the session that added this): the seed with the smallest training-speech
Hellinger distance had validation Hellinger 0.25, wrist-speed std 75 % of the original's and
r 0.26, against 0.33, 63 % and 0.20 for a seed drawn at random; with
``fcrbm.learning_rate_ar=1e-4``, whose runs are all about as lively, it did not help (r 0.17
against 0.28 at random, Hellinger 0.32 against 0.33). On the whole ZEGGS training
part, four runs, the kept one was livelier on the unseen 20 s than the shipped single run
(std 60–67 % against 41–58 %, Hellinger 0.22 against 0.25–0.30) but followed the speech
less (r 0.23 / −0.10 / 0.42 against 0.60 / 0.10 / 0.42): the check sees liveliness, not
synchrony (the training-speech synchrony did not predict the validation one, 2 folds of 4).
With the self-fed top layer (``fcrbm.rollout_depth=16``, the default since) the kept run had
validation r 0.42, std 77 %, Hellinger 0.23 against 0.37, 77 %, 0.24 for any seed, and the
shipped model is the kept run of four.
"""

from __future__ import annotations

import sys
from typing import Sequence

import numpy as np

from ..errors import ConfigError
from .config import TrainConfig
from .model import GestureModel
from .train import train

# Generation seeds the check averages over. One seed was enough for the fold models, whose
# motion hardly depends on the chain's random numbers; the model trained on the whole ZEGGS
# training part does depend on them: its training-speech Hellinger read 0.229 / 0.284 / 0.161
# for generation seeds 0 / 100 / 200 (fifth session), a spread larger than the differences
# between the four training runs the one-seed check had compared (0.229-0.310).
CHECK_SEEDS = 3
CHECK_SEED_STRIDE = 1000      # check j generates training segment k with seed 1000 j + k


def train_restarts(corpus, config: TrainConfig | None = None, *, seeds: Sequence[int], progress: bool = True,
                   gibbs_steps: int = 30, check_seeds: int = CHECK_SEEDS) -> GestureModel:
    """Train once per seed and return the model with the smallest training-speech Hellinger distance.

    The distance of a run is the mean of :func:`training_check` over ``check_seeds``
    generation seeds (0, 1000, 2000, ...; segment k of the check uses seed + k).
    The returned model's ``training`` records every run's check (``restarts``: seed,
    ``speed_std_ratio`` and ``hellinger_speed``, the means, with ``..._per_check_seed``, and
    seconds) and ``selected_seed``. Ties keep the earlier seed.
    """
    from ..evaluation.quality import training_check, training_reference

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
