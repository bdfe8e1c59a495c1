"""Shared test fixtures: where the real data lives (tests that need it skip without it), the
shipped model, the synthetic two-style corpus and its tiny model, and damaged copies of saved
model and corpus folders.

The data folder is :func:`gesturegen.defaults.data_dir` (the environment variable
``GESTUREGEN_DATA``, with its documented fallback).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gesturegen.defaults import DATA_ENV, data_dir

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


# Damaged copies of a saved folder, for the tests that every reader of one refuses them with
# the file named (tests/test_bad_input.py through the CLI, tests/test_hfcrbm.py through
# GestureModel.load).
def _damaged_folder(good: Path, folder: Path, stem: str) -> tuple[dict, object, dict]:
    """The damage every saved folder (``stem.npz`` + ``stem.json``) is refused for: its npz
    missing, garbage or cut in half, and no folder at all. Returns those cases (name ->
    (folder, file the error must name)), a function that copies ``good`` under a name, and
    the good folder's arrays (for the cases each kind adds)."""
    folder.mkdir(parents=True, exist_ok=True)
    npz = f"{stem}.npz"

    def copy(name):
        d = folder / name
        shutil.copytree(good, d)
        return d

    out = {}
    d = copy("no_npz"); (d / npz).unlink(); out["missing_npz"] = (d, d / npz)                   # noqa: E702
    d = copy("garbage_npz"); (d / npz).write_bytes(b"\x00garbage" * 50)                           # noqa: E702
    out["garbage_npz"] = (d, d / npz)
    d = copy("truncated_npz")
    data = (d / npz).read_bytes()
    (d / npz).write_bytes(data[: len(data) // 2])
    out["truncated_npz"] = (d, d / npz)
    out["does_not_exist"] = (folder / "nowhere", folder / "nowhere")
    with np.load(good / npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return out, copy, arrays


def bad_model_dirs(good: Path, folder: Path) -> dict[str, tuple[Path, Path]]:
    """Damaged copies of a model folder; name -> (model folder, file the error must name)."""
    out, copy, arrays = _damaged_folder(good, folder, "model")
    d = copy("no_json"); (d / "model.json").unlink(); out["missing_json"] = (d, d / "model.json")  # noqa: E702
    d = copy("pickle_npz")
    np.savez(d / "model.npz", **{**arrays, "crbm_W": np.array([{"evil": 1}, None], dtype=object)})
    out["pickle_npz"] = (d, d / "model.npz")
    d = copy("missing_array")
    np.savez(d / "model.npz", **{k: v for k, v in arrays.items() if k != "fcrbm_Wv"})
    out["missing_array"] = (d, d / "model.npz")
    d = copy("nan_array")
    bad = dict(arrays)
    bad["crbm_W"] = bad["crbm_W"].copy()
    bad["crbm_W"].flat[0] = np.nan
    np.savez(d / "model.npz", **bad)
    out["nan_array"] = (d, d / "model.npz")
    d = copy("nan_mean")                                    # the normaliser, not a weight
    np.savez(d / "model.npz", **{**arrays, "mean": np.full_like(arrays["mean"], np.nan)})
    out["nan_mean"] = (d, d / "model.npz")
    d = copy("wrong_shape")
    bad = dict(arrays)
    bad["fcrbm_Wv"] = bad["fcrbm_Wv"][:-1]
    np.savez(d / "model.npz", **bad)
    out["wrong_shape"] = (d, d / "model.npz")
    d = copy("bad_json"); (d / "model.json").write_bytes(b"{not json \xff")                         # noqa: E702
    out["bad_json"] = (d, d / "model.json")
    d = copy("json_list"); (d / "model.json").write_text("[1, 2, 3]")                              # noqa: E702
    out["json_not_a_model"] = (d, d / "model.json")
    d = copy("json_missing_key")
    meta = json.loads((good / "model.json").read_text())
    del meta["arm_space"]["skeleton"]
    (d / "model.json").write_text(json.dumps(meta))
    out["json_missing_key"] = (d, d)
    f = folder / "a_file"
    f.write_text("not a folder")
    out["is_a_file"] = (f, f)
    return out


def bad_corpus_dirs(good: Path, folder: Path) -> dict[str, tuple[Path, Path]]:
    """Damaged copies of a corpus folder; name -> (corpus folder, file the error must name)."""
    out, copy, arrays = _damaged_folder(good, folder, "corpus")
    d = copy("pickle_npz")
    np.savez(d / "corpus.npz", **{**arrays, "mean": np.array([object()], dtype=object)})
    out["pickle_npz"] = (d, d / "corpus.npz")
    d = copy("bad_json"); (d / "corpus.json").write_text("{")                                    # noqa: E702
    out["bad_json"] = (d, d / "corpus.json")
    return out
