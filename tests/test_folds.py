"""Validation folds inside the training part (``gesturegen.data.folds``) on a synthetic
12 s pair at 60 fps: the pieces are exact slices of the source, the test hold-out is in no
fold, and ``prepare`` turns each fold into a corpus whose held-out part is the block."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import soundfile as sf
from _synthetic_pairs import SR, SRC_FPS, _write_pair

from gesturegen.audio.load import load_audio
from gesturegen.data.folds import write_folds
from gesturegen.data.prepare import build_corpus
from gesturegen.errors import ConfigError, CorpusError
from gesturegen.motion.bvh import read_bvh


@pytest.fixture()
def pair(tmp_path):
    _write_pair(tmp_path / "data", "take", seed=4)
    return tmp_path / "data"


def test_pieces_are_exact_slices_and_skip_the_test_holdout(pair, tmp_path):
    folds = write_folds(pair, tmp_path / "folds", n_folds=3, fold_s=3.0, holdout_s=3.0, min_piece_s=1.0)
    src = read_bvh(pair / "take.bvh")
    audio, _ = load_audio(pair / "take.wav")
    # training part 9 s; blocks start at 0, 3 and 6 s
    assert [f.blocks["take"] for f in folds] == [(0.0, 3.0), (3.0, 6.0), (6.0, 9.0)]
    expected = [{"val": (0, 3), "post": (3, 9)}, {"pre": (0, 3), "val": (3, 6), "post": (6, 9)},
                {"pre": (0, 6), "val": (6, 9)}]
    for fold, pieces in zip(folds, expected):
        assert fold.holdout_files == ("take__val",)
        # exactly these pieces, BVH and WAV, and nothing else (nothing of the test hold-out)
        assert sorted(p.name for p in fold.data_dir.iterdir()) == sorted(
            f"take__{k}{ext}" for k in pieces for ext in (".bvh", ".wav"))
        for piece, (a_s, b_s) in pieces.items():
            a, b = int(a_s * SRC_FPS), int(b_s * SRC_FPS)
            m = read_bvh(fold.data_dir / f"take__{piece}.bvh")
            np.testing.assert_array_equal(m.values, src.values[a:b])
            clip, sr = sf.read(fold.data_dir / f"take__{piece}.wav", dtype="float32")
            assert sr == SR
            np.testing.assert_allclose(clip, audio[a_s * SR: b_s * SR], atol=1e-4)   # 16-bit WAV


def test_a_fold_prepares_into_a_corpus_holding_out_its_block(pair, tmp_path):
    fold = write_folds(pair, tmp_path / "folds", n_folds=2, fold_s=3.0, holdout_s=3.0, min_piece_s=1.0)[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        corpus = build_corpus(fold.data_dir, holdout_files=fold.holdout_files, threshold_cm=0.0, progress=False)
    hold = corpus.holdout_segments()
    assert [(s.recording, s.n_frames) for s in hold] == [("take__val", 90)]       # 3 s at 30 fps
    assert {s.recording for s in corpus.train_segments()} == {"take__pre"}        # 0-6 s; no "post"


@pytest.mark.parametrize("kw, err, match", [
    ({"n_folds": 0}, ConfigError, "at least 1"),
    ({"fold_s": 0.0}, ConfigError, "fold_s"),
    ({"fold_s": 9.0, "holdout_s": 3.0}, CorpusError, "too short"),
])
def test_bad_settings(pair, tmp_path, kw, err, match):
    with pytest.raises(err, match=match):
        write_folds(pair, tmp_path / "folds", **kw)


def test_no_piece_reaches_the_holdout_prepare_makes(tmp_path):
    """Where audio and motion differ in length, the training part ends where prepare's
    --holdout-s split puts it: no fold piece has a frame at or after that time."""
    _write_pair(tmp_path / "data", "take", seed=2, audio_s=11.93)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = build_corpus(tmp_path / "data", holdout_s=3.0, threshold_cm=0.0, progress=False)
    hold_start_s = whole.holdout_segments()[0].start_frame / whole.fps
    folds = write_folds(tmp_path / "data", tmp_path / "folds", n_folds=3, fold_s=3.0, holdout_s=3.0, min_piece_s=1.0)
    src_fps = read_bvh(tmp_path / "data" / "take.bvh").fps
    for fold in folds:
        for bvh in fold.data_dir.glob("*.bvh"):
            piece = bvh.stem.split("__")[1]
            start_s = {"pre": 0.0, "val": fold.blocks["take"][0], "post": fold.blocks["take"][1]}[piece]
            last_s = start_s + (read_bvh(bvh).n_frames - 1) / src_fps
            assert last_s < hold_start_s - 0.5 / src_fps, (fold.index, piece, last_s, hold_start_s)
    assert folds[-1].blocks["take"][1] == pytest.approx(hold_start_s, abs=1e-9)


def test_a_mirror_is_cut_at_its_originals_times_and_motion_only_takes_go_whole(tmp_path):
    data = tmp_path / "data"
    _write_pair(data, "001_Neutral_0_x_1_0", seed=1, audio_s=10.0)      # 10 s: the blocks' times
    _write_pair(data, "001_Neutral_0_mirror_x_1_0", seed=1)             # 12 s of its mirror
    _write_pair(tmp_path / "motion", "002_Neutral_1_x_1_0", seed=3)
    (tmp_path / "motion" / "002_Neutral_1_x_1_0.wav").unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        folds = write_folds(data, tmp_path / "folds", n_folds=2, fold_s=3.0, holdout_s=3.0, min_piece_s=1.0,
                            motion_only=[tmp_path / "motion"])
    orig, mirror = "001_Neutral_0_x_1_0", "001_Neutral_0_mirror_x_1_0"
    src = read_bvh(data / f"{mirror}.bvh")
    # training part 7 s (10 s - 3 s); blocks at 0-3 s and 4-7 s, for the mirror too
    assert [f.blocks for f in folds] == [{orig: (0.0, 3.0)}, {orig: (4.0, 7.0)}]
    for fold in folds:
        assert fold.holdout_files == (f"{orig}__val",)
        assert fold.motion_only == (tmp_path / "motion" / "002_Neutral_1_x_1_0.bvh",)
        a_s, b_s = fold.blocks[orig]
        m = read_bvh(fold.data_dir / f"{mirror}__val.bvh")
        np.testing.assert_array_equal(m.values, src.values[int(a_s * SRC_FPS): int(b_s * SRC_FPS)])
        assert fold.takes[f"{mirror}__val"] == {"style": "Neutral", "mirror_of": f"{orig}__val"}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            corpus = build_corpus(fold.data_dir, holdout_files=fold.holdout_files, motion_only=fold.motion_only,
                                  takes=fold.takes, segments="whole", progress=False)
        # the mirror's piece of the block never trains, nor anything after the test hold-out's start
        trained = {s.recording for s in corpus.train_segments()}
        assert f"{mirror}__val" not in trained and "002_Neutral_1_x_1_0" in trained
        assert [s.recording for s in corpus.holdout_segments()] == [f"{orig}__val"]
        assert all(read_bvh(p).n_frames <= 7 * SRC_FPS for p in fold.data_dir.glob("*.bvh"))
