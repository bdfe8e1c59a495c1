"""The emphasis stage: known gains, the rule's arithmetic, strokes scaled and drifts kept, and
generation whose strokes grow where the speech is loud."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf
from _synthetic_pairs import SR, trained_pair_model

from gesturegen.cli import main
from gesturegen.errors import ConfigError
from gesturegen.generation import GestureStream, generate
from gesturegen.generation.stages.emphasis import EmphasisConfig, Emphasiser, emphasis_gain, emphasise
from gesturegen.motion.bvh import read_bvh
from gesturegen.motion.kinematics import joint_positions

FPS = 15.0


def test_the_gain_runs_from_low_to_high_over_the_configured_decibels():
    cfg = EmphasisConfig(below_db=12.0, range_db=12.0, low=0.6, high=1.2)
    db = np.array([70.0, 64.0, 58.0, 40.0, 80.0, 0.0, -np.inf, np.nan])
    g = emphasis_gain(db, level_db=70.0, config=cfg)
    np.testing.assert_allclose(g[:5], [1.2, 0.9, 0.6, 0.6, 1.2], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(g[5:], 0.6)                  # digital silence, and no value
    per_frame = emphasis_gain(np.array([64.0, 64.0]), level_db=np.array([70.0, 64.0]), config=cfg)
    np.testing.assert_allclose(per_frame, [0.9, 1.2], atol=1e-12)


def test_frame_by_frame_is_the_whole_and_a_gain_of_one_changes_nothing():
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.standard_normal((200, 6)), axis=0)
    g = rng.uniform(0.5, 1.3, 200)
    e = Emphasiser(fps=FPS)
    stepped = np.stack([e.step(x[t], g[t]) for t in range(200)])
    np.testing.assert_array_equal(stepped, emphasise(x, g, fps=FPS))
    np.testing.assert_allclose(emphasise(x, np.ones(200), fps=FPS), x, rtol=0, atol=1e-9)


def test_strokes_are_scaled_by_the_gain_and_slow_drifts_pass():
    t = np.arange(int(20 * FPS)) / FPS
    stroke = 10.0 * np.sin(2 * np.pi * 2.0 * t)                  # 2 Hz strokes of ±10 degrees
    drift = 3.0 * t                                               # 3 degrees a second
    x = np.stack([40.0 + stroke, 40.0 + drift], axis=1)
    g = np.where(t < 10.0, 0.6, 1.2)
    y = emphasise(x, g, fps=FPS, config=EmphasisConfig(centre_s=0.5))
    soft, loud = (t > 4) & (t < 10), t > 14

    def swing(m):
        return np.ptp(y[m, 0] - 40.0) / np.ptp(stroke[m])

    assert swing(soft) == pytest.approx(0.6, rel=0.1)
    assert swing(loud) == pytest.approx(1.2, rel=0.1)
    slope = np.polyfit(t[loud], y[loud, 1], 1)[0]
    assert slope == pytest.approx(3.0, rel=0.01)                  # the drift keeps its rate


def test_the_applied_gain_rises_smoothly_after_a_step_of_the_loudness():
    """A step of the target gain (a syllable onset) reaches the arms over a few frames, with
    no jump: the two averages in a row start slowly and settle without overshoot."""
    cfg = EmphasisConfig(gain_s=0.05)
    e = Emphasiser(fps=FPS, config=cfg)
    applied = []
    for t in range(20):
        e.step(np.zeros(3), 0.6 if t < 5 else 1.15)
        applied.append(e.gain[1])
    rise = np.diff(applied[4:])                                  # from the step on
    assert np.all(rise >= 0) and applied[-1] == pytest.approx(1.15, abs=1e-3)
    assert applied[5] - applied[4] < 0.6 * (1.15 - 0.6)          # not at once
    frames_to_90 = int(np.argmax(np.asarray(applied[5:]) > 0.6 + 0.9 * 0.55)) + 1
    assert 2 <= frames_to_90 <= 5                                 # 0.13-0.33 s at 15 fps
    assert Emphasiser(fps=FPS, config=EmphasisConfig(gain_s=0)).beta == 1.0      # 0: frame by frame


def test_the_scale_multiplies_both_gains():
    db = np.array([70.0, 64.0, 58.0, 0.0])
    base = emphasis_gain(db, level_db=70.0)
    np.testing.assert_allclose(emphasis_gain(db, level_db=70.0, config=EmphasisConfig(scale=1.5)), 1.5 * base,
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(emphasis_gain(db, level_db=70.0, config=EmphasisConfig(scale=1.0)), base)


@pytest.mark.parametrize("kwargs", [{"low": -0.1}, {"range_db": 0}, {"centre_s": 0}, {"high": float("nan")},
                                    {"below_db": True}, {"scale": 0}])
def test_bad_settings(kwargs):
    with pytest.raises(ConfigError):
        EmphasisConfig(**kwargs)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return trained_pair_model(tmp_path_factory.mktemp("emphasis"))[1]


@pytest.fixture(scope="module")
def loud_and_soft(tmp_path_factory):
    """A voiced tone whose loudness alternates: 2 s at full level, 1 s 15 dB softer."""
    t = np.arange(int(9.0 * SR)) / SR
    soft = (t % 3.0) >= 2.0
    amp = np.where(soft, 0.3 * 10 ** (-15 / 20), 0.3)
    x = (amp * np.sin(2 * np.pi * 180.0 * t)).astype(np.float32)
    path = tmp_path_factory.mktemp("speech") / "loud_soft.wav"
    sf.write(path, x, SR)
    return path, soft


def _streamed(model, x, sr, step, **kw):
    """The frames a GestureStream (seed 3) makes of samples ``x`` pushed ``step`` at a time."""
    st = GestureStream(model, sr=sr, seed=3, **kw)
    return np.concatenate([st.push(x[a:a + step]) for a in range(0, x.size, step)] + [st.close()])


def _speed(model, motion):
    w = joint_positions(model.skeleton, motion.values, list(model.wrist_joints))
    return np.linalg.norm(np.gradient(w, axis=0), axis=-1).sum(axis=1) * motion.fps


def test_generated_strokes_grow_where_the_speech_is_loud(model, loud_and_soft):
    path, soft_samples = loud_and_soft
    step = SR / model.fps
    n = int(round(9.0 * model.fps))
    soft = soft_samples[np.minimum((np.arange(n) * step).astype(int), soft_samples.size - 1)]
    inner = np.ones(n, bool)
    inner[: int(model.fps)] = False                               # past the blend-in from the seed
    for seed in (0, 1, 2):
        opts = dict(seed=seed, fps=model.fps, smooth=False, retime=False, rest=False)
        plain = _speed(model, generate(model, path, emphasis=False, **opts))
        emph = _speed(model, generate(model, path, **opts))
        ratio_plain = plain[inner & ~soft].mean() / plain[inner & soft].mean()
        ratio_emph = emph[inner & ~soft].mean() / emph[inner & soft].mean()
        assert ratio_emph > 1.3 * ratio_plain


@pytest.mark.bitwise
def test_options_the_cli_and_a_stream(model, loud_and_soft, tmp_path):
    path, _ = loud_and_soft
    with pytest.raises(ConfigError, match="emphasis"):
        generate(model, path, seed=0, emphasis="yes")
    out = tmp_path / "plain.bvh"
    assert main(["generate", str(path), "-o", str(out), "--model", str(model.folder), "--seed", "0",
                 "--no-emphasis", "--quiet"]) == 0
    np.testing.assert_allclose(read_bvh(out).values, generate(model, path, seed=0, emphasis=False).values,
                               atol=1e-4)
    assert np.abs(read_bvh(out).values - generate(model, path, seed=0).values).max() > 0.5
    x, sr = sf.read(path)
    np.testing.assert_array_equal(_streamed(model, x, sr, x.size), _streamed(model, x, sr, 1733))   # cut-independent
    assert np.abs(_streamed(model, x, sr, 1600) - _streamed(model, x, sr, 1600, emphasis=False)).max() > 0.5


def test_a_models_emphasis_scale_reaches_every_way_of_generating(model, loud_and_soft, tmp_path):
    path, soft_samples = loud_and_soft
    style = model.default_style
    stronger = model.with_emphasis_scale({style: 1.5})
    assert model.emphasis_scale == {} and stronger.emphasis_scale == {style: 1.5}
    opts = dict(seed=1, fps=model.fps, smooth=False, retime=False, rest=False)
    np.testing.assert_array_equal(generate(model.with_emphasis_scale({style: 1.0}), path, **opts).values,
                                  generate(model, path, **opts).values)
    n = int(round(9.0 * model.fps))
    loud = ~soft_samples[np.minimum((np.arange(n) * SR / model.fps).astype(int), soft_samples.size - 1)]
    loud[: int(model.fps)] = False
    plain, strong = _speed(model, generate(model, path, **opts)), _speed(model, generate(stronger, path, **opts))
    assert strong[loud].mean() > 1.3 * plain[loud].mean()
    x, sr = sf.read(path)
    assert np.abs(_streamed(stronger, x, sr, 1600) - _streamed(model, x, sr, 1600)).max() > 0.5
    back = type(model).load(stronger.save(tmp_path / "m"))
    assert back.emphasis_scale == {style: 1.5} and back.describe()["emphasis_scale"] == {style: 1.5}
    np.testing.assert_array_equal(generate(back, path, **opts).values, generate(stronger, path, **opts).values)
    with pytest.raises(ConfigError, match="unknown style 'Foo'"):
        model.with_emphasis_scale({"Foo": 1.2})
    with pytest.raises(ConfigError, match="must be a number > 0"):
        model.with_emphasis_scale({style: 0.0})
