"""Where the shipped default model lives, and the generation defaults every entry point shares.

The default model is trained by ``scripts/train_default_model.py`` from six takes of one
ZEGGS speaker (two with speech, their last 20 s held out; the README's model card lists them)
and stored inside the package, so ``gesturegen generate speech.wav`` works with no training data. It
inherits the data's licence: CC BY-NC-ND 4.0, non-commercial use only (``LICENSE-MODEL``).

Where the data lives (the ZEGGS and BEAT2 takes the tests, scripts and benchmarks read) is
one setting, :func:`data_dir`: the environment variable ``GESTUREGEN_DATA``.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ModelError

# The environment variable naming the data folder (see data_dir).
DATA_ENV = "GESTUREGEN_DATA"

DEFAULT_MODEL_DIR = Path(__file__).resolve().parent / "assets" / "default_model"

# Top-layer Gibbs steps per generated frame (docs/design "Generation", docs/model-selection
# "Gibbs steps per frame"): on the validation folds 3, 5 and 10 steps (and earlier 5 to 30)
# gave the same synchrony and speed distribution within the spread of training and
# generation seeds, and the steps are most of the loop's cost.
GIBBS_STEPS = 5

# What the emphasis calibration matches each style's stroke strength to on its training speech
# (gesturegen.training.calibration): the wrist-speed histogram, the diversity between 2 s
# windows, or those windows' kinetic Fréchet distance. The default is chosen on validation
# folds over two training seeds (docs/model-selection.md, "Stroke strength matched to the
# person's diversity"): only the diversity target brought the Speech style's diversity to the
# person's elsewhere (3 of 4 folds in each seed) while its kinetic distance stayed below
# segment selection's; the speed-histogram and FID_k targets left it at 0-2 of 4.
EMPHASIS_TARGETS = ("speed", "diversity", "fid_k")
EMPHASIS_TARGET = "diversity"


def default_model_path() -> Path:
    """The folder of the shipped default model (ModelError when the package lacks it)."""
    if not (DEFAULT_MODEL_DIR / "model.json").is_file():
        raise ModelError(DEFAULT_MODEL_DIR, "the default model is not installed with this package; "
                                            "pass --model MODEL_DIR or run scripts/train_default_model.py")
    return DEFAULT_MODEL_DIR


def data_dir() -> Path:
    """The folder that holds the data: ``$GESTUREGEN_DATA``, else ``shared/data`` beside the checkout.

    The data (the ZEGGS takes in ``zeggs/``, ``zeggs-more/`` and ``zeggs-motion/``, the BEAT2
    clip in ``beat2/``, the test BVH in ``fixtures/``) is not in the repository: its licence
    does not allow redistribution. Set the environment variable ``GESTUREGEN_DATA`` to the
    folder that holds it (``~`` is expanded; a relative path is relative to the working
    folder). Unset or empty, the folder is ``shared/data`` in the folder that holds the
    source checkout, which is where the project's own machines keep it; an installed
    (non-editable) package has no checkout, so set the variable there.

    This is the one place that reads the setting: the tests (``tests/conftest.py``, which
    skip what needs the data when it is absent), ``scripts/`` and ``benchmarks/`` call it.
    The folder may not exist; callers check what they need.
    """
    value = os.environ.get(DATA_ENV, "")
    if value:
        return Path(value).expanduser()
    checkout = Path(__file__).resolve().parents[2]  # src/gesturegen/defaults.py -> the checkout
    return checkout.parent / "shared" / "data"
