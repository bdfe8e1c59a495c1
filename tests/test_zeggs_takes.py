"""The real ZEGGS takes (in the data folder, ``gesturegen.defaults.data_dir``; skipped
without it): a corpus of the takes the shipped model was trained on reproduces that model's
arrays, and the larger corpus (two styles, a mirror, motion-only takes) splits as
docs/design says."""

from __future__ import annotations

import numpy as np
import pytest
from _synthetic_pairs import quiet_build
from conftest import DATA_DIR, _need_all

from gesturegen.defaults import default_model_path
from gesturegen.models import GestureModel

ZEGGS, MORE, MOTION = (DATA_DIR / n for n in ("zeggs", "zeggs-more", "zeggs-motion"))


def test_the_shipped_models_takes_reproduce_its_arrays():
    """The shipped model was trained on the ZEGGS takes (067 and 001 with speech, 001's
    mirror, the motion-only 002, its mirror and 004's mirror) at 15 fps, whole takes, the last
    20 s of every take with speech held out; preparing them again gives its arrays. The
    z-score mean and std may differ in the last bits: numpy's reduction over the same numbers
    rounds differently on another machine."""
    _need_all(ZEGGS, MORE, MOTION)
    corpus = quiet_build([ZEGGS, MORE], motion_only=[MOTION], holdout_s=20.0, segments="whole", fps=15.0)
    model = GestureModel.load(default_model_path())
    assert corpus.fps == model.fps == 15.0 and model.output_fps == 30.0
    np.testing.assert_array_equal(corpus.channel_index, model.channel_index)
    np.testing.assert_array_equal(corpus.neutral_pose, model.neutral_pose)
    np.testing.assert_allclose(corpus.mean, model.mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(corpus.std, model.std, rtol=1e-12)
    assert corpus.max_wrist_accel == pytest.approx(model.max_wrist_accel, rel=1e-12)
    assert corpus.label_layout.n_columns == model.n_labels == 16
    assert corpus.styles == model.styles == ("Neutral", "Speech")
    layout = corpus.label_layout
    train = corpus.train_segments(paired=True)
    assert sum(s.n_frames for s in train) == 2 * 1521 + 732          # 001 and its mirror, 067
    assert sum(s.n_frames for s in corpus.train_segments()) == 9830   # and the motion-only takes
    np.testing.assert_array_equal(np.concatenate([layout.correlations(s.labels) for s in train]), model.correlations)
    np.testing.assert_array_equal(np.concatenate([layout.centres(s.labels) for s in train]).astype(np.float32),
                                  model.prosody)
    from gesturegen.data.summary import motion_reference

    ref, kept = motion_reference(corpus), model.corpus_summary["motion_reference"]
    assert ref["higher_wrist_height"] == pytest.approx(kept["higher_wrist_height"], rel=1e-9)
    assert ref["wrist_spread"] == pytest.approx(kept["wrist_spread"], rel=1e-9)
    hold = {s.recording: (s.start_frame, s.n_frames) for s in corpus.holdout_segments()}
    assert hold["067_Speech_2_x_1_0"] == (732, 300) and hold["001_Neutral_0_x_1_0"] == (1521, 300)


def test_the_larger_zeggs_corpus_splits_takes_styles_and_mirrors():
    _need_all(ZEGGS, MORE, MOTION)
    corpus = quiet_build([ZEGGS, MORE], motion_only=[MOTION], holdout_s=20.0, segments="whole")
    recs = {r.stem: r for r in corpus.recordings}
    assert sorted(recs) == ["001_Neutral_0_mirror_x_1_0", "001_Neutral_0_x_1_0", "002_Neutral_1_mirror_x_1_0",
                            "002_Neutral_1_x_1_0", "004_Neutral_3_mirror_x_1_0", "067_Speech_2_x_1_0"]
    assert corpus.styles == ("Neutral", "Speech") and corpus.n_labels == 28
    mirror = recs["001_Neutral_0_mirror_x_1_0"]
    # DATA.md: hold out 001 from frame 3043 (101.433 s), and the mirror's frames from there on
    assert recs["001_Neutral_0_x_1_0"].train_end_frame == 3043 == mirror.train_end_frame
    assert mirror.mirror_of == "001_Neutral_0_x_1_0" and recs["067_Speech_2_x_1_0"].train_end_frame == 1465
    assert recs["002_Neutral_1_mirror_x_1_0"].mirror_of == "002_Neutral_1_x_1_0"
    assert recs["004_Neutral_3_mirror_x_1_0"].mirror_of is None             # its original is not here
    assert [r.paired for r in corpus.recordings] == [True, True, False, False, False, True]
    assert {(s.recording, s.start_frame, s.n_frames) for s in corpus.holdout_segments()} == \
        {("001_Neutral_0_x_1_0", 3043, 600), ("067_Speech_2_x_1_0", 1465, 600)}
    for s in corpus.train_segments():
        assert s.start_frame + s.n_frames <= recs[s.recording].train_end_frame
    # every frame not held out trains: whole takes
    assert sum(s.n_frames for s in corpus.train_segments()) == sum(r.train_end_frame for r in corpus.recordings)
