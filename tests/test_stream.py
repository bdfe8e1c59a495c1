"""Live generation (:class:`gesturegen.generation.GestureStream`) with the shipped model: the
chains continue exactly from a saved state, the output does not depend on how the audio is cut,
the smoothing done piece by piece equals smoothing the whole motion, the windowed prosody
follows Praat on the whole sound, and frames leave no later than the stated delay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesturegen.audio.load import load_audio
from gesturegen.audio.prosody import extract_prosody
from gesturegen.errors import AudioError, ConfigError
from gesturegen.generation import GestureStream, seed_frames, smooth_motion, speech_labels, wrist_position_fn
from gesturegen.generation.stages.frame_rate import at_frame_rate
from gesturegen.models import GestureModel
from gesturegen.models.chains import ChainRunner, run_chains
from gesturegen.motion.types import Motion

HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"


@pytest.fixture(scope="module")
def model():
    from gesturegen.defaults import default_model_path

    return GestureModel.load(default_model_path())          # shipped with the package: never absent


@pytest.fixture(scope="module")
def hello():
    x, sr = load_audio(HELLO)
    return x[: 4 * sr], sr


def _stream(model, x, sr, cuts, **kw):
    st = GestureStream(model, sr=sr, **kw)
    bounds = [0, *cuts, x.shape[0]]
    out = [st.push(x[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
    out.append(st.close())
    return np.concatenate(out), st


def test_chains_continue_exactly_from_their_state(model, hello):
    x, sr = hello
    labels = speech_labels(model, x, sr=sr, correlation="random", rng=np.random.default_rng(0))[None, :90]
    seed = seed_frames(model)[None]
    kw = dict(gibbs_steps=30, dtype=np.dtype("float64"), init_noise=0.0, mean_field_last=False)
    whole = run_chains(model.stack, seed, labels, rngs=[np.random.default_rng(5)], **kw)
    g, state, parts = np.random.default_rng(5), None, []
    for a, b in [(0, 1), (1, 33), (33, 34), (34, 90)]:
        z, state = run_chains(model.stack, seed if state is None else None, labels[:, a:b], rngs=[g],
                              state=state, return_state=True, **kw)
        parts.append(z)
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    assert state[0].shape == (1, model.stack.crbm.order, model.stack.n_channels)
    with pytest.raises(ValueError, match="state shapes"):
        run_chains(model.stack, None, labels[:, :2], rngs=[g], state=(state[0][:, :1], state[1]), **kw)


def test_frame_by_frame_draws_do_not_depend_on_how_the_frames_are_split(model, hello):
    """With init noise (two draws per frame) and draws="frame", calls of any length draw what
    calls of one frame each draw; the default chunked draws do not (the noise of a chunk comes
    after all its uniforms)."""
    x, sr = hello
    labels = speech_labels(model, x, sr=sr, correlation="random", rng=np.random.default_rng(0))[None, :80]
    seed = seed_frames(model)[None]
    kw = dict(gibbs_steps=5, dtype=np.dtype("float32"), init_noise=0.01, mean_field_last=False)

    def split(bounds, **extra):
        g, state, parts = np.random.default_rng(3), None, []
        for a, b in zip(bounds[:-1], bounds[1:]):
            z, state = run_chains(model.stack, seed if state is None else None, labels[:, a:b], rngs=[g],
                                  state=state, return_state=True, **kw, **extra)
            parts.append(z)
        return np.concatenate(parts, axis=1)

    singles = split(list(range(81)))
    np.testing.assert_array_equal(split([0, 2, 3, 70, 80], draws="frame"), singles)
    np.testing.assert_array_equal(split([0, 80], draws="frame"), singles)
    assert not np.array_equal(split([0, 80]), singles)
    with pytest.raises(ValueError, match="draws"):
        run_chains(model.stack, seed, labels[:, :2], rngs=[np.random.default_rng(0)], draws="batch", **kw)


def test_a_kept_chain_runner_gives_what_run_chains_gives(model, hello):
    """The stream keeps one ChainRunner (its buffers and ring of histories) from push to push:
    the same frames and the same final state as one run_chains call, bit for bit."""
    x, sr = hello
    labels = speech_labels(model, x, sr=sr, correlation="random", rng=np.random.default_rng(0))[None, :70]
    seed = seed_frames(model)[None]
    kw = dict(gibbs_steps=4, dtype=np.dtype("float32"), init_noise=0.01, mean_field_last=False, draws="frame")
    whole, state = run_chains(model.stack, seed, labels, rngs=[np.random.default_rng(8)], return_state=True, **kw)
    runner = ChainRunner(model.stack, seed, n_chains=1, rngs=[np.random.default_rng(8)], **kw)
    parts = [runner.advance(labels[:, a:b]) for a, b in [(0, 1), (1, 3), (3, 3), (3, 40), (40, 70)]]
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    for kept, expected in zip(runner.state(), state):
        np.testing.assert_array_equal(kept, expected)
    with pytest.raises(ValueError, match="columns"):
        runner.advance(labels[:, :2, :-1])


@pytest.mark.bitwise
def test_the_motion_does_not_depend_on_how_the_audio_is_cut(model, hello):
    x, sr = hello
    one, st = _stream(model, x, sr, [], seed=4)
    tenths, _ = _stream(model, x, sr, list(range(1600, x.shape[0], 1600)), seed=4)
    odd, _ = _stream(model, x, sr, np.sort(np.random.default_rng(1).integers(1, x.shape[0], 25)).tolist(), seed=4)
    np.testing.assert_array_equal(one, tenths)
    np.testing.assert_array_equal(one, odd)
    other, _ = _stream(model, x, sr, [], seed=5)
    assert np.abs(other - one).max() > 1.0                      # another seed, another motion
    assert one.shape == (round(x.shape[0] / sr * model.fps), model.neutral_pose.shape[0])
    assert st.frames_emitted == one.shape[0]
    rest = np.setdiff1d(np.arange(one.shape[1]), model.channel_index)
    np.testing.assert_array_equal(one[:, rest], np.broadcast_to(model.neutral_pose[rest], (one.shape[0], rest.size)))


@pytest.mark.parametrize("seconds", [0.07, 0.5, 1.234])
def test_a_stream_gives_as_many_frames_as_the_speech_lasts(model, hello, seconds):
    x, sr = hello
    n = int(round(seconds * sr))
    out, _ = _stream(model, x[:n], sr, list(range(700, n, 700)), seed=0)
    assert out.shape[0] == round(n / sr * model.fps)
    assert np.all(np.isfinite(out))


def test_piecewise_smoothing_equals_smoothing_the_whole_motion(model, hello):
    x, sr = hello
    cuts = list(range(1234, x.shape[0], 1234))
    raw, _ = _stream(model, x, sr, cuts, seed=2, smooth=False)
    smoothed, _ = _stream(model, x, sr, cuts, seed=2)
    cols = model.channel_index
    wrist = wrist_position_fn(model.skeleton, cols, model.neutral_pose, model.wrist_joints)
    whole = smooth_motion(raw[:, cols], wrist, fps=model.fps, threshold=model.max_wrist_accel)
    np.testing.assert_allclose(smoothed[:, cols], whole, rtol=0, atol=1e-9)
    assert np.abs(smoothed[:, cols] - raw[:, cols]).max() > 1e-3    # the smoothing did something
    paper, _ = _stream(model, x, sr, cuts, seed=2, smooth="paper")
    np.testing.assert_allclose(paper[:, cols], smooth_motion(raw[:, cols], wrist, fps=model.fps,
                                                             threshold=model.max_wrist_accel, recheck=False),
                               rtol=0, atol=1e-9)


def test_windowed_prosody_of_a_steady_tone_is_praats(model):
    """A 200 Hz tone at a known level: every streamed frame away from the ends reads what Praat
    reads on the whole sound (the only difference, where Praat's frames fall, does not matter
    for a steady signal), and both read the known pitch and level."""
    sr, seconds, amp = 16000, 3.0, 0.1
    t = np.arange(int(seconds * sr)) / sr
    x = (amp * np.sin(2 * np.pi * 200.0 * t)).astype(np.float32)
    st = GestureStream(model, sr=sr, seed=0)
    for a in range(0, x.shape[0], 800):
        st.push(x[a:a + 800])
    st.close()
    off = extract_prosody(x, sr=sr, fps=model.fps)
    inner = slice(5, off.n_frames - 5)
    streamed_pitch = st.prosody[inner, 0]
    np.testing.assert_allclose(streamed_pitch, off.pitch[inner], atol=1e-3)
    np.testing.assert_allclose(np.exp(streamed_pitch + 4) - 1, 200.0, rtol=5e-3)
    level = 20 * np.log10(amp / np.sqrt(2) / 2e-5)             # dB re 20 µPa, as Praat computes it
    np.testing.assert_allclose(np.exp(st.prosody[inner, 1] + 3), level, atol=0.2)


def test_windowed_prosody_of_speech_follows_praat_on_the_whole_sound(model, hello):
    """On speech the streamed windows see less than the whole sound (Praat sets its voicing
    thresholds from the loudest part it sees, and its frames fall elsewhere), so the values
    differ a little: most frames agree on voicing, pitch and level."""
    x, sr = hello
    st = GestureStream(model, sr=sr, seed=0)
    for a in range(0, x.shape[0], 1600):
        st.push(x[a:a + 1600])
    st.close()
    off = extract_prosody(x, sr=sr, fps=model.fps)
    p, i = st.prosody.T
    assert st.prosody.shape == (off.n_frames, 2)
    assert np.mean((p > 0) == (off.pitch > 0)) >= 0.9
    both = (p > 0) & (off.pitch > 0)
    assert np.median(np.abs(np.exp(p[both] + 4) - 1 - off.pitch_hz[both]) / off.pitch_hz[both]) < 0.02
    sound = off.intensity > 0
    assert np.median(np.abs(np.exp(i[sound] + 3) - off.intensity_db[sound])) < 1.5


def test_relative_prosody_of_a_stream_follows_the_voice_heard_so_far(model, hello):
    """With the relative normalisation a stream measures the voice on the audio heard so far:
    once a second of it is in, its pitch' and intensity' are those of the whole utterance."""
    import copy

    from gesturegen.audio.prosody import ProsodyConfig

    rel = copy.copy(model)
    rel.corpus_config = dict(model.corpus_config, prosody=dict(model.corpus_config.get("prosody", {}),
                                                              normalisation="relative"))
    x, sr = hello
    st = GestureStream(rel, sr=sr, seed=0)
    for a in range(0, x.shape[0], 1600):
        st.push(x[a:a + 1600])
    st.close()
    off = extract_prosody(x, sr=sr, fps=model.fps, config=ProsodyConfig(normalisation="relative"))
    later = np.arange(off.n_frames) >= int(1.0 * model.fps)
    p, i = st.prosody.T
    both = later & (p > 0) & (off.pitch > 0)
    assert np.median(np.abs(p[both] - off.pitch[both])) < 0.05          # octaves
    assert np.median(np.abs(i[later] - off.intensity[later])) < 0.075    # 1.5 dB of the 20 dB range
    paper = GestureStream(model, sr=sr, seed=0)
    paper.push(x)
    paper.close()
    assert np.median(np.abs(paper.prosody[later & (p > 0), 0] - p[later & (p > 0)])) > 0.2   # another scale


def test_frames_leave_no_later_than_the_stated_delay(model, hello):
    x, sr = hello
    st = GestureStream(model, sr=sr, seed=0)
    block = max(1, round(0.1 * model.fps))                      # frames per Praat call, about 0.1 s
    assert st.delay_s == pytest.approx((block - 1 + model.label_window + 2) / model.fps + 0.05)
    heard = 0
    for a in range(0, x.shape[0], 480):
        st.push(x[a:a + 480])
        heard = min(x.shape[0], a + 480)
        due = int(np.floor((heard / sr - st.delay_s) * model.fps))    # frames whose time + delay has passed
        assert st.frames_emitted >= due
        assert st.frames_emitted <= int(np.floor(heard / sr * model.fps)) + 1


def test_praats_window_holds_the_analysis_windows_of_the_model_settings(model, hello):
    """0.05 s either side of a block by default; settings with longer analysis windows (a
    50 Hz intensity minimum pitch: 6.4 / 50 = 0.128 s) get half the longest window, and the
    stream still gives every frame; values given are kept."""
    import copy

    x, sr = hello
    st = GestureStream(model, sr=sr, seed=0)
    assert (st.context_s, st.margin_s) == (0.05, 0.05)
    low = copy.copy(model)
    low.corpus_config = {**model.corpus_config,
                         "prosody": {**model.corpus_config.get("prosody", {}), "intensity_min_pitch_hz": 50.0}}
    wide = GestureStream(low, sr=sr, seed=0)
    assert wide.context_s == pytest.approx(0.064) and wide.margin_s == pytest.approx(0.064)
    assert wide.delay_s == pytest.approx(st.delay_s + 0.014)
    out, _ = _stream(low, x[:sr], sr, list(range(1600, sr, 1600)), seed=0)
    assert out.shape[0] == round(model.fps) and np.all(np.isfinite(out))
    given = GestureStream(low, sr=sr, seed=0, context_s=0.2, margin_s=0.0)
    assert (given.context_s, given.margin_s) == (0.2, 0.0)


def test_stream_errors(model, hello):
    x, sr = hello
    with pytest.raises(ConfigError, match="ahead"):
        GestureStream(model, sr=sr, correlation="sample")
    with pytest.raises(ConfigError, match="one value or 4"):
        GestureStream(model, sr=sr, correlation=np.zeros((10, 4)))
    with pytest.raises(ConfigError, match="within"):
        GestureStream(model, sr=sr, correlation=1.5)
    with pytest.raises(ConfigError, match="sr"):
        GestureStream(model, sr=0)
    with pytest.raises(ConfigError, match="gibbs_steps"):
        GestureStream(model, sr=sr, gibbs_steps=0)
    st = GestureStream(model, sr=sr, correlation=0.5)
    assert st.push(np.zeros(0, dtype=np.float32)).shape == (0, model.neutral_pose.shape[0])
    bad = x[:1000].copy()
    bad[10] = np.nan
    with pytest.raises(AudioError, match="NaN"):
        st.push(bad)
    with pytest.raises(AudioError, match="at least"):
        st.close()                                               # nothing usable heard yet
    st = GestureStream(model, sr=sr, correlation=0.5)
    st.push(x[:sr])
    st.close()
    with pytest.raises(ConfigError, match="closed"):
        st.push(x[:10])
    with pytest.raises(ConfigError, match="closed"):
        st.close()


def test_a_microphones_int16_buffer_streams_like_its_float_samples(model, hello):
    x, sr = hello
    pcm = np.round(x[: sr] * 32767).astype(np.int16)
    as_float, _ = _stream(model, pcm.astype(np.float32) / 32768, sr, [4000, 9000], seed=1)
    as_int, _ = _stream(model, pcm, sr, [4000, 9000], seed=1)
    np.testing.assert_array_equal(as_int, as_float)


def test_cli_live_writes_what_a_stream_makes(model, hello, tmp_path, capsys):
    import soundfile as sf

    from gesturegen.cli import main
    from gesturegen.motion.bvh import read_bvh

    x, sr = hello
    wav = tmp_path / "two.wav"
    sf.write(wav, x[: 2 * sr], sr, subtype="FLOAT")
    out = tmp_path / "live.bvh"
    assert main(["generate", str(wav), "-o", str(out), "--live", "--seed", "1", "--quiet"]) == 0
    api, _ = _stream(model, x[: 2 * sr], sr, list(range(1600, 2 * sr, 1600)), seed=1)
    written = read_bvh(out)
    assert api.shape[0] == round(2 * model.fps) and written.n_frames == round(2 * model.output_fps)
    # the BVH is the stream's frames at the output frame rate, to the BVH's printed precision
    expected = at_frame_rate(Motion(model.skeleton, api, 1.0 / model.fps), model.output_fps).values
    np.testing.assert_allclose(written.values, expected, atol=1e-3)
    bad = tmp_path / "bad.bvh"
    assert main(["generate", str(wav), "-o", str(bad), "--live", "--correlation", "sample"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --correlation: live generation")
    assert not bad.exists()


def test_a_stream_starts_from_the_initial_pose(model, hello, zeggs_pose_bvh):
    x, sr = hello
    neutral, _ = _stream(model, x[:sr], sr, [], seed=0)
    posed, _ = _stream(model, x[:sr], sr, [], seed=0, initial_pose=zeggs_pose_bvh)
    assert posed.shape == neutral.shape
    assert np.abs(posed[:3] - neutral[:3]).max() > 1.0          # the first frames start elsewhere
