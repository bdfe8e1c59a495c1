"""The pause stage of generation on a model trained here: rest in long pauses, a start from
rest, the motion slowed between words, the same in a stream, and the options' errors."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf
from _synthetic_pairs import SR, _tone_bursts, trained_pair_model

from gesturegen.cli import main
from gesturegen.data.segments import rest_frames
from gesturegen.errors import ConfigError
from gesturegen.generation import GestureStream, generate
from gesturegen.generation.stages.rest import RestConfig, speech_activity
from gesturegen.models import GestureModel
from gesturegen.motion.kinematics import joint_positions


@pytest.fixture(scope="module")
def corpus_and_model(tmp_path_factory):
    return trained_pair_model(tmp_path_factory.mktemp("pauses"))


@pytest.fixture(scope="module")
def speech(tmp_path_factory):
    """Speech, a 3 s pause, speech."""
    path = tmp_path_factory.mktemp("speech") / "pause.wav"
    sf.write(path, _tone_bursts([(0.0, 1.5), (4.5, 6.0)], duration_s=6.0, f0_hz=180.0), SR)
    return path


def _arms(motion, model):
    return motion.values[:, model.channel_index]


def test_the_corpus_measures_a_rest_pose_below_the_rest_height(corpus_and_model):
    corpus, model = corpus_and_model
    space = corpus.arm_space
    assert space.has_rest and model.arm_space.has_rest
    np.testing.assert_array_equal(model.arm_space.rest_arms, space.rest_arms)     # saved and loaded
    rest = joint_positions(space.skeleton, space.merge(space.rest_arms[None]), list(space.wrist_joints))
    assert rest[0, :, 1].max() < space.rest_height
    # the synthetic arms hang down (hands at y = 90) at rest, and rise to gesture
    assert rest[0, :, 1].max() < 95.0 < space.rest_height


def test_rest_frames_need_low_and_still_wrists():
    w = np.zeros((60, 2, 3))
    w[:, :, 1] = 90.0
    w[30:, 0, 0] = np.arange(30) * 2.0          # the right wrist moves 60 cm/s from frame 30
    low = rest_frames(w, threshold=100.0, fps=30.0)
    assert low[:28].all() and not low[31:].any()
    assert not rest_frames(w, threshold=80.0, fps=30.0).any()


def test_arms_come_to_rest_in_a_long_pause_and_start_from_it(corpus_and_model, speech):
    _, model = corpus_and_model
    fps, cfg = model.fps, RestConfig()
    rest = model.arm_space.rest_arms
    motion = generate(model, speech, seed=0, smooth=False, retime=False)
    moving = generate(model, speech, seed=0, smooth=False, retime=False, rest=False)
    arms, free = _arms(motion, model), _arms(moving, model)
    np.testing.assert_allclose(arms[0], rest, atol=1e-6)                       # starts at rest
    settled = slice(int((1.5 + cfg.delay_s + cfg.rise_s) * fps) + 2, int((4.5 - cfg.lead_s) * fps) - 2)
    np.testing.assert_allclose(arms[settled], np.broadcast_to(rest, arms[settled].shape), atol=1e-6)
    assert np.abs(free[settled] - rest).max() > 1.0                            # the model alone does not rest
    speaking = slice(int(cfg.blend_in_s * fps) + 1, int(1.5 * fps))
    np.testing.assert_array_equal(arms[speaking], free[speaking])              # untouched in speech
    with_smoothing = generate(model, speech, seed=0)
    wrists = joint_positions(model.skeleton, with_smoothing.values, list(model.wrist_joints))
    assert wrists[settled, :, 1].max() < model.arm_space.rest_height


def test_retiming_slows_the_motion_between_words(corpus_and_model, tmp_path):
    _, model = corpus_and_model
    bursts = [(0.1 + 0.5 * k, 0.4 + 0.5 * k) for k in range(10)]      # words 0.3 s long, 0.2 s gaps
    path = tmp_path / "words.wav"
    sf.write(path, _tone_bursts(bursts, duration_s=5.2, f0_hz=180.0), SR)
    own = generate(model, path, seed=1, smooth=False, retime=False, rest=False)
    timed = generate(model, path, seed=1, smooth=False, rest=False)
    from gesturegen.audio.prosody import extract_prosody
    pros = extract_prosody(path, fps=model.fps)
    quiet = ~speech_activity(pros.pitch_hz, pros.intensity_db, fps=model.fps,
                             config=RestConfig(min_gap_s=0.0))[: own.n_frames]

    def speed(m):
        w = joint_positions(model.skeleton, m.values, list(model.wrist_joints))
        return np.linalg.norm(np.gradient(w, axis=0), axis=-1).sum(axis=1) * model.fps

    s_own, s_timed = speed(own), speed(timed)
    ratio_own = s_own[quiet].mean() / s_own[~quiet].mean()
    ratio_timed = s_timed[quiet].mean() / s_timed[~quiet].mean()
    assert ratio_timed < 0.7 * ratio_own
    assert timed.n_frames == own.n_frames


@pytest.mark.bitwise
def test_a_stream_with_pauses_does_not_depend_on_how_the_audio_is_cut(corpus_and_model, speech):
    _, model = corpus_and_model
    x, sr = sf.read(speech)

    def run(step):
        st = GestureStream(model, sr=sr, seed=2)
        out = [st.push(x[a:a + step]) for a in range(0, x.size, step)]
        return np.concatenate(out + [st.close()])

    whole, pieces = run(x.size), run(1601)
    np.testing.assert_array_equal(whole, pieces)
    assert whole.shape[0] == round(6.0 * model.fps)
    arms = whole[:, model.channel_index]
    cfg = RestConfig()
    settled = slice(int((1.5 + cfg.delay_s + cfg.rise_s) * model.fps) + 4, int((4.5 - cfg.lead_s) * model.fps))
    wrists = joint_positions(model.skeleton, whole[settled], list(model.wrist_joints))
    assert wrists[:, :, 1].max() < model.arm_space.rest_height                 # at rest live too
    np.testing.assert_allclose(arms[0], model.arm_space.rest_arms, atol=1e-6)


def test_pause_options_and_their_errors(corpus_and_model, speech, tmp_path, capsys):
    from gesturegen.defaults import default_model_path

    _, model = corpus_and_model
    old = GestureModel.load(default_model_path())
    if not old.arm_space.has_rest:
        with pytest.raises(ConfigError, match="rest pose"):
            generate(old, speech, seed=0, rest=True)
    for bad in ({"retime": "yes"}, {"rest": 1.5}):
        with pytest.raises(ConfigError):
            generate(model, speech, seed=0, **bad)
    # the CLI's --no-retime --no-rest is the model's own pace without rest (the BVH holds 6 decimals)
    from gesturegen.motion.bvh import read_bvh

    out = tmp_path / "free.bvh"
    assert main(["generate", str(speech), "-o", str(out), "--model", str(model.folder), "--seed", "0",
                 "--no-retime", "--no-rest", "--quiet"]) == 0
    expect = generate(model, speech, seed=0, retime=False, rest=False).values
    np.testing.assert_allclose(read_bvh(out).values, expect, atol=1e-4)
    assert np.abs(read_bvh(out).values - generate(model, speech, seed=0).values).max() > 1.0


def test_a_file_of_silence_alone_rests(corpus_and_model):
    """No voice at all: every frame is a pause, so the arms stay at rest (the rest pose), not
    wherever the model's motion would take them."""
    from gesturegen.audio.prosody import extract_prosody
    from gesturegen.generation.stages.retime import speech_level

    _, model = corpus_and_model
    silence = np.zeros(5 * 16000, np.float32)
    pros = extract_prosody(silence, sr=16000, fps=model.fps)
    assert not speech_activity(pros.pitch_hz, pros.intensity_db, fps=model.fps).any()
    assert not speech_level(pros.pitch_hz, pros.intensity_db).any()
    motion = generate(model, silence, sr=16000, seed=2, fps=model.fps)
    w = joint_positions(motion.skeleton, motion.values, list(model.wrist_joints))
    speed = np.linalg.norm(np.diff(w, axis=0), axis=-1).sum(axis=1) * model.fps
    assert np.all(speed < 20.0)                            # summed wrist speed, cm/s: still
    rest = model.arm_space.merge(model.arm_space.rest_arms[None])
    w_rest = joint_positions(motion.skeleton, rest, list(model.wrist_joints))
    assert np.abs(w - w_rest).max() < 1.0                  # cm: at the rest pose
