"""Corpora of many takes (synthetic BVH + WAV pairs): hold-outs per take, the mirror split
rule, motion-only takes, whole takes, the style one-hot, and what training, generation and
evaluation do with them."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import soundfile as sf
from _models_synthetic import tiny_config
from _synthetic_pairs import _write_pair, quiet_build

from gesturegen.cli import main
from gesturegen.data.corpus import Corpus
from gesturegen.data.prepare import summary_table
from gesturegen.errors import ConfigError, CorpusError
from gesturegen.models import GestureModel, train
from gesturegen.motion.bvh import read_bvh, write_bvh
from gesturegen.motion.types import Motion

SPEECH, NEUTRAL, MIRROR, MOTION = ("067_Speech_2_x_1_0", "001_Neutral_0_x_1_0", "001_Neutral_0_mirror_x_1_0",
                                   "002_Neutral_1_x_1_0")
HOLDOUT_S = 3.0
FPS = 30.0
NEUTRAL_S = 10.0                     # the original of the mirror: 10 s of speech, held out from 7 s
MIRROR_FROM_S = NEUTRAL_S - HOLDOUT_S


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Two styles; a mirror, 2 s longer than its original, with wild motion from 8 s on (its
    original holds out 7-10 s; on its own the mirror would hold out 9-12 s); a motion-only take."""
    root = tmp_path_factory.mktemp("multi")
    _write_pair(root / "speech", SPEECH, seed=1)
    _write_pair(root / "neutral", NEUTRAL, seed=2, audio_s=NEUTRAL_S)
    _write_pair(root / "neutral", MIRROR, seed=2, tail_s=4.0)
    _write_pair(root / "motion", MOTION, seed=3)
    (root / "motion" / f"{MOTION}.wav").unlink()
    # the mirror cut where its original's hold-out starts: nothing after it may matter
    cut = root / "cut"
    cut.mkdir()
    src = read_bvh(root / "neutral" / f"{MIRROR}.bvh")
    keep = int(round(MIRROR_FROM_S * src.fps))
    write_bvh(cut / f"{MIRROR}.bvh", Motion(src.skeleton, src.values[:keep], src.frame_time))
    audio, sr = sf.read(root / "neutral" / f"{MIRROR}.wav", dtype="float32")
    sf.write(cut / f"{MIRROR}.wav", audio[:int(round(MIRROR_FROM_S * sr))], sr)
    return root


@pytest.fixture(scope="module")
def corpus(data):
    return quiet_build([data / "speech", data / "neutral"], motion_only=[data / "motion"], holdout_s=HOLDOUT_S)


# ---------------------------------------------------------------------- the corpus
def test_every_take_with_speech_gets_its_own_holdout(corpus):
    n, cut = int(12 * FPS), int(MIRROR_FROM_S * FPS)
    hold = {s.recording: (s.start_frame, s.n_frames) for s in corpus.holdout_segments()}
    assert hold == {SPEECH: (n - 90, 90), NEUTRAL: (cut, 90)}       # the mirror's part is not evaluated
    recs = {r.stem: r for r in corpus.recordings}
    assert [recs[k].split for k in (SPEECH, NEUTRAL, MIRROR, MOTION)] == \
        ["train+holdout", "train+holdout", "train+holdout", "train"]
    assert recs[MIRROR].mirror_of == NEUTRAL and recs[MIRROR].train_end_frame == cut
    assert recs[MIRROR].seconds_holdout == pytest.approx(12.0 - MIRROR_FROM_S)
    assert not recs[MOTION].paired and recs[MOTION].audio_path is None and recs[MOTION].style == "Neutral"
    for s in corpus.train_segments():
        assert s.start_frame + s.n_frames <= recs[s.recording].train_end_frame


@pytest.mark.parametrize("segments", ["gesture", "whole"])
def test_nothing_of_a_held_out_span_reaches_training_through_its_mirror(data, segments):
    """The mirror's frames at its original's held-out times (wild motion here) change nothing:
    the corpus is the one made with the mirror cut where its original's hold-out starts."""
    full = quiet_build([data / "speech", data / "neutral"], holdout_s=HOLDOUT_S, segments=segments)
    shutil.copytree(data / "neutral", data / f"neutral_cut_{segments}")
    for ext in (".bvh", ".wav"):
        shutil.copy(data / "cut" / f"{MIRROR}{ext}", data / f"neutral_cut_{segments}" / f"{MIRROR}{ext}")
    cut = quiet_build([data / "speech", data / f"neutral_cut_{segments}"], holdout_s=HOLDOUT_S, segments=segments)
    for name in ("channel_index", "neutral_pose", "mean", "std"):
        np.testing.assert_array_equal(getattr(full, name), getattr(cut, name))
    assert full.max_wrist_accel == cut.max_wrist_accel
    assert full.config["threshold_cm"] == cut.config["threshold_cm"]
    a, b = full.train_segments(), cut.train_segments()
    assert [(s.recording, s.start_frame, s.n_frames) for s in a] == [(s.recording, s.start_frame, s.n_frames)
                                                                    for s in b]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.motion, y.motion)
    if segments == "whole":
        # and the wild motion would have shown: on its own the mirror trains up to 9 s, and its
        # wild 8-9 s raise the largest wrist acceleration (too short a run for a gesture segment)
        loose = quiet_build([data / "speech", data / "neutral"], holdout_s=HOLDOUT_S, segments=segments,
                       takes={MIRROR: {"mirror_of": "nothing"}})
        assert loose.max_wrist_accel > 2 * full.max_wrist_accel


def test_a_wholly_held_out_original_holds_out_its_mirror_whole(data):
    c = quiet_build([data / "speech", data / "neutral"], holdout_files=(NEUTRAL,))
    assert {s.recording for s in c.train_segments()} == {SPEECH}
    assert [s.recording for s in c.holdout_segments()] == [NEUTRAL]
    assert {r.stem: r.split for r in c.recordings}[MIRROR] == "holdout"
    assert c.styles == ("Speech",)                     # no Neutral frame trains: one style


def test_motion_only_takes_train_the_statistics_but_have_no_labels(corpus):
    motion_only = corpus.train_segments(paired=False)
    assert motion_only and {s.recording for s in motion_only} == {MOTION}
    assert all(s.labels is None for s in motion_only)
    assert all(s.labels.shape[1] == corpus.n_labels for s in corpus.train_segments(paired=True))
    every = np.concatenate([s.motion for s in corpus.train_segments()])
    np.testing.assert_allclose(corpus.mean, every.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(corpus.std, np.maximum(every.std(axis=0), 1e-6), atol=1e-12)


def test_the_style_one_hot(corpus, data):
    assert corpus.styles == ("Neutral", "Speech") and corpus.n_labels == 26 + 2
    style = {r.stem: r.style for r in corpus.recordings}
    for s in corpus.train_segments(paired=True) + corpus.holdout_segments():
        want = [1.0, 0.0] if style[s.recording] == "Neutral" else [0.0, 1.0]
        np.testing.assert_array_equal(s.labels[:, corpus.label_layout.style_slice], np.tile(want, (s.n_frames, 1)))
    # the prosody part is the take's own, as in a corpus of that take alone
    alone = quiet_build(data / "speech", holdout_s=HOLDOUT_S)
    assert alone.styles == ("Speech",) and alone.n_labels == 26
    mine = next(s for s in corpus.holdout_segments() if s.recording == SPEECH)
    np.testing.assert_array_equal(mine.labels[:, corpus.label_layout.prosody_slice],
                                  alone.holdout_segments()[0].labels[:, alone.label_layout.prosody_slice])
    # the default style: the most paired training frames (the mirror's count for Neutral)
    frames = {st: sum(s.n_frames for s in corpus.train_segments(paired=True) if style[s.recording] == st)
              for st in corpus.styles}
    assert corpus.default_style == max(frames, key=frames.get)


def test_one_style_over_several_takes_has_no_style_columns(data, tmp_path):
    _write_pair(tmp_path, "067_Speech_2_x_1_0", seed=1)
    _write_pair(tmp_path, "068_Speech_3_x_1_0", seed=5)
    c = quiet_build(tmp_path, holdout_s=HOLDOUT_S)
    assert c.styles == ("Speech",) and c.n_labels == 26 and c.label_layout.style_columns == ()


def test_whole_takes_train_on_every_frame_not_held_out_or_excluded(data, tmp_path):
    (tmp_path / "exclude.csv").write_text(f"file,start_s,end_s\n{SPEECH},4.0,5.0\n")
    c = quiet_build([data / "speech", data / "neutral"], motion_only=[data / "motion"], holdout_s=HOLDOUT_S,
               segments="whole", exclude_path=tmp_path / "exclude.csv")
    pieces = {}
    for s in c.train_segments():
        pieces.setdefault(s.recording, []).append((s.start_frame, s.start_frame + s.n_frames))
    n, end, cut = int(12 * FPS), int((12 - HOLDOUT_S) * FPS), int(MIRROR_FROM_S * FPS)
    assert pieces == {SPEECH: [(0, 120), (150, end)], NEUTRAL: [(0, cut)], MIRROR: [(0, cut)], MOTION: [(0, n)]}
    assert c.config["segments"] == "whole" and c.config["threshold_cm"] is None
    assert "whole takes" in summary_table(c)
    with pytest.raises(ConfigError, match="whole-takes"):
        quiet_build(data / "speech", segments="whole", threshold_cm=100.0)
    with pytest.raises(ConfigError, match="segments"):
        quiet_build(data / "speech", segments="all")


def test_the_summary_lists_every_take(corpus):
    text = summary_table(corpus)
    for name in (SPEECH, NEUTRAL, MIRROR, MOTION):
        assert name in text
    line = next(ln for ln in text.splitlines() if ln.startswith(MIRROR))
    assert NEUTRAL in line and "Neutral" in line and "held out from 7.0 s*" in line
    assert "no (motion only)" in next(ln for ln in text.splitlines() if ln.startswith(MOTION))
    assert "not evaluated" in text and "styles Neutral, Speech" in text


def test_a_multi_take_corpus_round_trips(corpus, tmp_path):
    back = Corpus.load(corpus.save(tmp_path / "c"))
    assert back.label_layout == corpus.label_layout and back.default_style == corpus.default_style
    assert back.recordings == corpus.recordings
    for a, b in zip(back.segments, corpus.segments):
        assert (a.recording, a.start_frame, a.split, a.paired) == (b.recording, b.start_frame, b.split, b.paired)
        if a.labels is not None:
            np.testing.assert_array_equal(a.labels, b.labels)


def test_holdout_files_cannot_name_a_motion_only_take(data):
    with pytest.raises(CorpusError, match="without speech"):
        quiet_build(data / "speech", motion_only=[data / "motion"], holdout_files=(MOTION,))


def test_a_corpus_of_version_1_asks_to_prepare_again(corpus, tmp_path, capsys):
    import json

    path = corpus.save(tmp_path / "old")
    meta = json.loads((path / "corpus.json").read_text())
    meta["format_version"] = 1
    (path / "corpus.json").write_text(json.dumps(meta))
    assert main(["train", str(path), "-o", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "version 1 is not 2" in err[0] and "prepare the corpus again" in err[0]


# ---------------------------------------------------------------------- training and the model
@pytest.fixture(scope="module")
def trained(corpus):
    from gesturegen.models import hfcrbm

    seen = []
    original = hfcrbm.HFCRBM.top_windows

    def spy(self, x, labels):
        seen.append(np.asarray(x).copy())
        return original(self, x, labels)

    hfcrbm.HFCRBM.top_windows = spy
    try:
        model = train(corpus, tiny_config(crbm__epochs=3, fcrbm__epochs=3), seed=0, progress=False)
    finally:
        hfcrbm.HFCRBM.top_windows = original
    return model, seen


def test_motion_only_takes_reach_the_crbm_but_not_the_fcrbm(corpus, trained):
    model, seen = trained
    n, m = model.stack.crbm.order, model.stack.fcrbm.order
    every = [s for s in corpus.train_segments() if s.n_frames > n + m]
    paired = [s for s in every if s.paired]
    assert model.training["crbm_frames"] == sum(s.n_frames - n for s in every)
    assert model.training["fcrbm_frames"] == sum(s.n_frames - n - m for s in paired)
    # the top layer's training windows come from the takes with speech only
    z = [corpus.normalise(s.motion).astype(np.float32) for s in paired]
    assert len(seen) == len(paired) and all(np.array_equal(a, b) for a, b in zip(seen, z))
    # the correlation and prosody pools too, each frame with its style
    assert model.correlations.shape[0] == sum(s.n_frames for s in corpus.train_segments(paired=True))
    style = {r.stem: r.style for r in corpus.recordings}
    want = np.concatenate([np.full(s.n_frames, model.styles.index(style[s.recording]))
                           for s in corpus.train_segments(paired=True)])
    np.testing.assert_array_equal(model.pool_style, want)


def test_the_model_knows_its_styles_and_keeps_them(trained, corpus, tmp_path):
    model, _ = trained
    assert model.styles == ("Neutral", "Speech") and model.default_style == corpus.default_style
    assert "styles Neutral, Speech" in repr(model)
    back = GestureModel.load(model.save(tmp_path / "m"))
    assert back.styles == model.styles and back.default_style == model.default_style
    assert back.label_layout == model.label_layout
    np.testing.assert_array_equal(back.pool_style, model.pool_style)
    takes = {t["name"]: t for t in back.describe()["takes"]}
    assert not takes[MOTION]["speech"] and takes[MIRROR]["mirror_of"] == NEUTRAL


def test_correlations_are_drawn_from_the_chosen_styles_frames(trained):
    from gesturegen.generation import correlation_track

    model, _ = trained
    for style in model.styles:
        mine = model.correlations[model.pool_style == model.styles.index(style)].astype(np.float64)
        rows = {tuple(r) for r in mine}
        for mode in ("random", "sample"):
            query = np.random.default_rng(1).uniform(0, 1.5, (150, 2))
            track = correlation_track(model, 150, mode, np.random.default_rng(7), prosody=query, style=style)
            assert all(tuple(r) in rows for r in track), (style, mode)


def test_generation_picks_the_style(trained, data):
    from gesturegen.generation import GestureStream, generate, generate_many, stream_motion

    model, _ = trained
    wav = data / "speech" / f"{SPEECH}.wav"
    a = generate(model, wav, seed=0, style="Neutral").values
    b = generate(model, wav, seed=0, style="Speech").values
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(generate(model, wav, seed=0).values,
                                  generate(model, wav, seed=0, style=model.default_style).values)
    many = generate_many(model, [wav], seeds=[0], style="Neutral")
    np.testing.assert_allclose(many[0].values, a, atol=1e-9)
    live = stream_motion(model, wav, seed=0, style="Neutral")
    assert live.n_frames == a.shape[0]
    for call in (lambda: generate(model, wav, style="Foo"), lambda: GestureStream(model, sr=16000, style="Foo")):
        with pytest.raises(ConfigError, match="unknown style 'Foo'; the model knows Neutral, Speech"):
            call()


def test_the_cli_lists_styles_and_refuses_an_unknown_one(trained, data, tmp_path, capsys):
    model, _ = trained
    mdir = model.save(tmp_path / "model")
    assert main(["info", str(mdir)]) == 0
    out = capsys.readouterr().out
    assert "styles      Neutral" in out and "Speech" in out and MOTION in out
    target = tmp_path / "x.bvh"
    wav = data / "speech" / f"{SPEECH}.wav"
    for extra in ([], ["--live"]):
        assert main(["generate", str(wav), "-o", str(target), "--model", str(mdir), "--style", "Foo", *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == ["error: --style: unknown style 'Foo'; the model knows Neutral, Speech"]
        assert not target.exists()
    assert main(["generate", str(wav), "-o", str(target), "--model", str(mdir), "--style", "Neutral"]) == 0
    assert target.exists()


class _StyledReplay:
    """A stand-in that knows styles, replays the original motion and records each call's style."""

    def __init__(self, corpus):
        self.styles, self.default_style, self.calls = ("Neutral", "Speech"), "Speech", []
        self.corpus = corpus
        self.stretches = {s.start_frame: s for s in corpus.holdout_segments()}

    def generate(self, audio, *, sr, seed=None, style=None, **kw):
        self.calls.append(style)
        seg = self.corpus.holdout_segments()[len(self.calls) - 1]
        return Motion(self.corpus.skeleton, seg.full_motion, 1.0 / self.corpus.fps)


def test_evaluate_generates_each_held_out_take_in_its_own_style(corpus):
    from gesturegen.evaluation import evaluate

    model = _StyledReplay(corpus)
    res = evaluate(corpus, model, n_clips=4, clip_s=(1, 2), n_boot=20, seed=0, progress=False)
    style = {r.stem: r.style for r in corpus.recordings}
    assert model.calls == [style[s.recording] for s in corpus.holdout_segments()] == ["Neutral", "Speech"]
    assert [(w["recording"], w["style"]) for w in res["whole"]] == [(NEUTRAL, "Neutral"), (SPEECH, "Speech")]
    for w in res["whole"]:             # the replayed original measures as the original
        assert w["conditions"]["generated"]["sync_r"] == pytest.approx(w["conditions"]["original"]["sync_r"])
        assert w["noise_floor_db"] > 0
    assert "noise floor" in res["config"]["sync_intensity"]
