"""Shared test fixtures: where the real data lives (tests that need it skip without it).

The data folder is :func:`gesturegen.defaults.data_dir` (the environment variable
``GESTUREGEN_DATA``, with its documented fallback).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesturegen.defaults import DATA_ENV, data_dir

REPO = Path(__file__).resolve().parents[1]
DATA_DIR = data_dir()
ZEGGS_BVH = DATA_DIR / "zeggs" / "067_Speech_2_x_1_0.bvh"
ZEGGS_WAV = DATA_DIR / "zeggs" / "067_Speech_2_x_1_0.wav"
ZEGGS_POSE_BVH = DATA_DIR / "zeggs" / "zeggs_skeleton_pose.bvh"
FIXTURE_BVH = DATA_DIR / "fixtures" / "mocapbank_19joints.bvh"
BEAT2_WAV = DATA_DIR / "beat2" / "2_scott_0_1_1.wav"
BEAT2_NPZ = DATA_DIR / "beat2" / "2_scott_0_1_1.npz"


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"real data not available: {path} (set {DATA_ENV} to the data folder)")
    return path


def _need_all(*paths: Path) -> None:
    """Skip the test unless every one of these data files or folders exists."""
    for path in paths:
        _need(path)


@pytest.fixture
def zeggs_bvh() -> Path:
    return _need(ZEGGS_BVH)


@pytest.fixture
def zeggs_wav() -> Path:
    return _need(ZEGGS_WAV)


@pytest.fixture
def zeggs_pose_bvh() -> Path:
    return _need(ZEGGS_POSE_BVH)


@pytest.fixture
def fixture_bvh() -> Path:
    return _need(FIXTURE_BVH)


@pytest.fixture
def beat2_wav() -> Path:
    return _need(BEAT2_WAV)


@pytest.fixture
def beat2_npz() -> Path:
    return _need(BEAT2_NPZ)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def shipped_model():
    """The package's default model (skipped when an installation has none)."""
    from gesturegen.defaults import default_model_path
    from gesturegen.errors import ModelError
    from gesturegen.models import GestureModel

    try:
        return GestureModel.load(default_model_path())
    except ModelError:
        pytest.skip("the package has no default model")


@pytest.fixture(scope="session")
def two_styles(tmp_path_factory):
    """Two synthetic takes of two styles (``_synthetic_pairs.two_style_pairs``), their corpus
    (2 s held out per take) and a tiny model trained on it: ``(root, corpus, model)``, shared by
    the tests of the stages after the model (read only)."""
    from _models_synthetic import tiny_config
    from _synthetic_pairs import quiet_build, two_style_pairs

    from gesturegen.models import train

    root = two_style_pairs(tmp_path_factory.mktemp("two_styles"))
    corpus = quiet_build([root / "speech", root / "neutral"], holdout_s=2.0)
    return root, corpus, train(corpus, tiny_config(crbm__epochs=20, fcrbm__epochs=20), seed=0, progress=False)


@pytest.fixture(scope="session")
def styles_corpus(two_styles):
    """The corpus of ``two_styles`` (Speech and Neutral, 2 s held out per take)."""
    return two_styles[1]


@pytest.fixture(scope="session")
def styles_model(two_styles):
    """The tiny model ``two_styles`` trained on its corpus."""
    return two_styles[2]


@pytest.fixture(scope="session")
def speech_wav(two_styles):
    """The speech of the Speech take of ``two_styles``."""
    from _synthetic_pairs import SPEECH_TAKE

    return two_styles[0] / "speech" / f"{SPEECH_TAKE}.wav"
