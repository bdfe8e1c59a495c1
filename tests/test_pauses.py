"""Rest in pauses: speech activity, the rest weight's ramps, and the blend towards the rest pose."""

from __future__ import annotations

import numpy as np
import pytest

from gesturegen import ConfigError
from gesturegen.audio.prosody import SpeechReference
from gesturegen.generation.stages.rest import RestConfig, blend_to_rest, leave_rest_by, rest_weight, speech_activity
from gesturegen.generation.stages.speech import level_ramp
from gesturegen.motion.rotations import euler_to_quaternion

FPS = 30.0


def _track(segments):
    """Voiced speech at 200 Hz / 60 dB and pauses at `floor` dB: [(seconds, speaking, floor_db)]."""
    f0, db = [], []
    for dur, speaking, floor in segments:
        n = int(round(dur * FPS))
        f0.append(np.full(n, 200.0 if speaking else 0.0))
        db.append(np.full(n, 60.0 if speaking else floor))
    return np.concatenate(f0), np.concatenate(db)


def n(seconds: float) -> int:
    return int(round(seconds * FPS))


@pytest.mark.parametrize("floor_db", [0.0, 35.0])   # digital silence, or a noise floor 25 dB down
def test_pauses_are_pauses_in_any_recording(floor_db):
    f0, db = _track([(1.0, True, 0), (0.1, False, floor_db), (1.0, True, 0), (1.5, False, floor_db),
                     (0.05, True, 0), (1.0, False, floor_db), (1.0, True, 0)])
    active = speech_activity(f0, db, fps=FPS)
    assert active[:n(2.1)].all()                              # a 0.1 s gap between words is speech
    assert not active[n(2.1):n(4.65)].any()                   # the 0.05 s click inside the pause is not
    assert active[n(4.65):].all()
    louder = speech_activity(f0, db + 20.0, fps=FPS)          # 20 dB more gain: the same
    np.testing.assert_array_equal(active, louder)


def test_the_speech_level_is_the_voiced_median_unless_given():
    f0, db = _track([(1.0, True, 0), (1.0, False, 35.0), (1.0, False, 45.0)])
    active = speech_activity(f0, db, fps=FPS)
    assert not active[30:60].any()                            # 25 dB below the 60 dB speech: a pause
    assert active[60:].all()                                  # 15 dB below: still speech
    quiet_ref = SpeechReference(200.0, 50.0)                  # measured against a quieter voice...
    assert speech_activity(f0, db, fps=FPS, reference=quiet_ref)[30:].all()   # ...35 dB is speech


def test_weight_ramps_in_a_long_pause_and_dips_in_a_short_one():
    cfg = RestConfig()
    active = np.ones(n(10.0), dtype=bool)
    active[n(2.0):n(5.0)] = False          # 3 s pause
    short = slice(n(6.0), n(6.0 + cfg.delay_s + 0.3))
    active[short] = False                  # a pause just longer than the delay
    brief = slice(n(8.0), n(8.0 + cfg.delay_s - 0.1))
    active[brief] = False                  # a pause shorter than the delay
    w = rest_weight(active, fps=FPS, config=cfg, start_at_rest=False)
    assert w[:n(2.0)].max() == 0.0 and w[n(5.0):n(6.0)].max() == 0.0
    assert w[n(2.0) + n(cfg.delay_s) - 1] == 0.0                      # still moving just into the pause
    assert w[n(2.0) + n(cfg.delay_s + cfg.rise_s) + 1] == 1.0         # at rest after the rise
    assert w[n(5.0) - n(cfg.lead_s) - 1] == 1.0                       # until the lead before speech
    assert 0 < w[n(5.0) - 2] < 0.1                                    # almost up when the words come
    assert np.all(np.diff(w[n(2.0):n(3.5)]) >= 0) and np.all(np.diff(w[n(4.5):n(5.0)]) <= 0)
    assert 0 < w[short].max() < 0.5                                   # a short pause only dips
    assert w[brief].max() == 0.0                                      # a gap under the delay: none


def test_generation_starts_at_rest_and_a_silent_start_stays_there():
    active = np.ones(90, dtype=bool)
    w = rest_weight(active, fps=FPS)
    assert w[0] == 1.0 and w[int(RestConfig().blend_in_s * FPS)] == 0.0
    assert np.all(np.diff(w) <= 0)
    cfg = RestConfig()
    active[:75] = False
    w = rest_weight(active, fps=FPS)
    assert np.all(w[:75 - int(cfg.lead_s * FPS) - 1] == 1.0)
    # from a given initial pose a silent start comes to rest as any pause does
    w = rest_weight(active, fps=FPS, start_at_rest=False)
    assert w[0] == 0.0 and w[int(cfg.delay_s * FPS)] == 0.0 and w[int((cfg.delay_s + cfg.rise_s) * FPS) + 1] == 1.0


def test_a_stream_hearing_a_prefix_gets_the_offline_weights_but_for_the_lead():
    rng = np.random.default_rng(3)
    active = np.repeat(rng.random(40) < 0.6, 12)
    full = rest_weight(active, fps=FPS)
    lead = int(np.ceil(RestConfig().lead_s * FPS))
    for k in range(1, active.size, 7):
        prefix = rest_weight(active[:k], fps=FPS)
        ok = np.ones(k, dtype=bool)
        # frames within the lead of a speech onset the stream has not heard yet may differ
        onsets = np.flatnonzero(np.diff(active.astype(int)) == 1) + 1
        for b in onsets[onsets >= k]:
            ok[max(0, b - lead):] = False
        np.testing.assert_allclose(prefix[ok], full[:k][ok])


@pytest.mark.parametrize("start_at_rest", [True, False])
def test_one_frames_weight_is_the_whole_arrays_element(start_at_rest):
    # what a stream asks for, frame by frame: the same number as the whole computation's
    rng = np.random.default_rng(11)
    for trial in range(40):
        active = np.repeat(rng.random(12) < rng.random(), rng.integers(1, 9))
        if trial % 5 == 0:
            active[:] = trial % 10 == 0               # all speech, or all pause
        full = rest_weight(active, fps=FPS, start_at_rest=start_at_rest)
        one = [rest_weight(active, fps=FPS, start_at_rest=start_at_rest, at=k) for k in range(active.size)]
        assert all(isinstance(w, float) for w in one)
        np.testing.assert_array_equal(one, full)
    with pytest.raises(IndexError):
        rest_weight(np.ones(4, dtype=bool), fps=FPS, at=4)


def test_a_pushs_loudness_ramp_is_the_vectorised_rule(monkeypatch):
    """Up to 64 frames (a stream's push) the loudness ramp takes a plain-Python path: the same
    numbers as the numpy rule, for per-frame and single speech levels, non-finite levels and
    digital silence included."""
    from gesturegen.generation.stages import speech as pauses
    rng = np.random.default_rng(4)
    windows = []
    for _ in range(200):
        n_frames = int(rng.integers(1, 65))
        db = np.where(np.repeat(rng.random(12) < 0.6, 6)[:n_frames], 62.0, rng.choice([0.0, 30.0, 45.0]))
        db = db + rng.normal(0.0, 4.0, n_frames)
        db[rng.random(n_frames) < 0.03] = rng.choice([np.nan, np.inf, -np.inf])
        windows.append(db)
    levels = [rng.normal(60.0, 5.0, db.size) for db in windows]
    ramps = [level_ramp(db, level_db=lv, below_db=12.0, ramp_db=6.0) for db, lv in zip(windows, levels)]
    ramps1 = [level_ramp(db, level_db=61.5, below_db=12.0, ramp_db=6.0) for db in windows]
    with pytest.raises(ValueError, match="level_db"):
        level_ramp(windows[0][:3], level_db=[60.0, 61.0], below_db=12.0, ramp_db=6.0)
    monkeypatch.setattr(pauses, "_FEW_FRAMES", 0)
    for db, lv, got, got1 in zip(windows, levels, ramps, ramps1):
        np.testing.assert_array_equal(got, level_ramp(db, level_db=lv, below_db=12.0, ramp_db=6.0))
        np.testing.assert_array_equal(got1, level_ramp(db, level_db=61.5, below_db=12.0, ramp_db=6.0))
    values = np.concatenate(ramps)
    assert (values == 0.0).any() and (values == 1.0).any() and ((values > 0) & (values < 1)).any()


def test_blend_is_the_rotation_halfway_and_leaves_weight_zero_frames_alone():
    joints = [(np.array([0, 1, 2]), "ZYX")]
    arms = np.array([[0.0, 0.0, 0.0], [90.0, 0.0, 0.0], [10.0, 20.0, 30.0], [370.0, 0.0, 0.0]])
    rest = np.array([0.0, 0.0, 0.0])
    out = blend_to_rest(arms, rest, np.array([0.5, 0.5, 0.0, 1.0]), joints=joints)
    np.testing.assert_allclose(out[1], [45.0, 0.0, 0.0], atol=1e-9)         # halfway about Z
    np.testing.assert_array_equal(out[2], arms[2])                           # untouched
    q = euler_to_quaternion(out[3], "ZYX")
    assert abs(abs(q[0]) - 1.0) < 1e-9                                       # exactly the rest pose...
    assert abs(out[3, 0] - 360.0) < 1e-6                                     # ...written near its frame
    with pytest.raises(ValueError, match="shapes"):
        blend_to_rest(arms, rest[:2], np.zeros(4), joints=joints)


def test_channels_outside_joints_blend_linearly():
    out = blend_to_rest(np.array([[10.0, 4.0]]), np.array([0.0, 0.0]), np.array([0.25]), joints=[])
    np.testing.assert_allclose(out, [[7.5, 3.0]])


@pytest.mark.parametrize("kwargs", [{"below_db": 0}, {"rise_s": -1.0}, {"lead_s": float("nan")}, {"delay_s": True}])
def test_bad_settings(kwargs):
    with pytest.raises(ConfigError, match="rest"):
        RestConfig(**kwargs)


def test_a_live_weight_leaves_rest_no_faster_than_the_offline_ramp():
    cfg = RestConfig()
    step = 1.5 / (cfg.lead_s * FPS)
    # offline weights fall at most that fast, so the limit leaves them as they are
    rng = np.random.default_rng(5)
    active = np.repeat(rng.random(30) < 0.5, 20)
    offline = rest_weight(active, fps=FPS, config=cfg)
    assert np.diff(offline).min() >= -step - 1e-12
    prev, limited = 1.0, []
    for w in offline:
        prev = leave_rest_by(w, prev, fps=FPS, config=cfg)
        limited.append(prev)
    np.testing.assert_array_equal(limited, offline)
    # a stream that sees the words only 0.2 s ahead would jump from rest: the limit ramps it
    late = np.concatenate([np.ones(10), [0.5, 0.2, 0.0, 0.0], np.zeros(20)])
    prev, out = 1.0, []
    for w in late:
        prev = leave_rest_by(w, prev, fps=FPS, config=cfg)
        out.append(prev)
    out = np.array(out)
    assert np.diff(out).min() >= -step - 1e-12 and out[-1] == 0.0
    assert np.all(out >= late)                          # never closer to the motion than asked
