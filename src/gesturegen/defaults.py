"""Where the shipped default model lives, and the generation defaults every entry point shares.

The default model is trained by ``scripts/train_default_model.py`` from six takes of one
ZEGGS speaker (two with speech, their last 20 s held out; the README's model card lists them)
and stored inside the package, so ``gesturegen generate speech.wav`` works with no training data. It
inherits the data's licence: CC BY-NC-ND 4.0, non-commercial use only (``LICENSE-MODEL``).
"""

from __future__ import annotations

from pathlib import Path

from .errors import ModelError

DEFAULT_MODEL_DIR = Path(__file__).resolve().parent / "assets" / "default_model"

# Top-layer Gibbs steps per generated frame (docs/design "Generation", docs/model-selection
# "Gibbs steps per frame"): on the validation folds 3, 5 and 10 steps (and earlier 5 to 30)
# gave the same synchrony and speed distribution within the spread of training and
# generation seeds, and the steps are most of the loop's cost.
GIBBS_STEPS = 5


def default_model_path() -> Path:
    """The folder of the shipped default model (ModelError when the package lacks it)."""
    if not (DEFAULT_MODEL_DIR / "model.json").is_file():
        raise ModelError(DEFAULT_MODEL_DIR, "the default model is not installed with this package; "
                                            "pass --model MODEL_DIR or run scripts/train_default_model.py")
    return DEFAULT_MODEL_DIR
