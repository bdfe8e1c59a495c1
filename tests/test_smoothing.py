"""The paper's smoothing (section 3.5): spike branch, filter branch, boundaries, FK factory."""

from __future__ import annotations

import numpy as np
import pytest

from gesturegen.errors import ConfigError
from gesturegen.generation.stages.smoothing import (
    FILTER_WEIGHTS,
    RECHECK_STEPS,
    SPIKE_RATIOS,
    smooth_motion,
    wrist_acceleration,
    wrist_position_fn,
)
from gesturegen.motion.kinematics import forward_kinematics
from gesturegen.motion.types import Skeleton

FPS = 30.0
UPPER, LOWER = 30.0, 25.0   # planar arm segment lengths, cm


def planar_wrists(x: np.ndarray) -> np.ndarray:
    """Two planar two-link arms: channels (shoulder_r, elbow_r, shoulder_l, elbow_l), degrees.

    Returns (2, 3) or (n, 2, 3) wrist positions, cm (nonlinear in the angles, like FK).
    """
    x = np.asarray(x, dtype=float)
    single = x.ndim == 1
    a = np.deg2rad(x.reshape(-1, 4))
    out = np.zeros((a.shape[0], 2, 3))
    for w, (s, e, base) in enumerate([(0, 1, -20.0), (2, 3, 20.0)]):
        out[:, w, 0] = base + UPPER * np.cos(a[:, s]) + LOWER * np.cos(a[:, s] + a[:, e])
        out[:, w, 1] = 140.0 + UPPER * np.sin(a[:, s]) + LOWER * np.sin(a[:, s] + a[:, e])
    return out[0] if single else out


def smooth_arms(n_frames: int = 120, seed: int = 0) -> np.ndarray:
    """Slow random sinusoids on the 4 channels, degrees."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / FPS
    freq = rng.uniform(0.3, 1.0, size=4)
    phase = rng.uniform(0, 2 * np.pi, size=4)
    return -60.0 + 20.0 * np.sin(2 * np.pi * freq * t[:, None] + phase)


def accel_of(x: np.ndarray) -> np.ndarray:
    return wrist_acceleration(planar_wrists(x), fps=FPS)


def filter_formula(out: np.ndarray, x: np.ndarray, t: int) -> np.ndarray:
    xa = np.concatenate([x, x[-1:], x[-1:]])
    return 0.8 * x[t] + (out[t - 1] + xa[t + 1]) / 15 + (out[t - 2] + xa[t + 2]) / 30


def test_filter_weights_sum_to_one_and_constant_is_unchanged():
    w0, w1, w2 = FILTER_WEIGHTS
    assert w0 + 2 * w1 + 2 * w2 == pytest.approx(1.0, abs=1e-15)
    x = np.full((40, 4), -45.0)
    out = smooth_motion(x, planar_wrists, fps=FPS, threshold=1.0)
    np.testing.assert_allclose(out, x, atol=1e-12)


def test_wrist_acceleration_of_a_parabola_is_its_acceleration():
    t = np.arange(20) / FPS
    acc_true = np.array([3.0, -4.0, 0.0])            # |a| = 5 units/s^2
    p = 0.5 * acc_true * t[:, None] ** 2 + np.array([1.0, 2.0, 3.0])
    still = np.zeros_like(p)
    acc = wrist_acceleration(np.stack([p, still], axis=1), fps=FPS)
    assert acc[:2].tolist() == [0.0, 0.0]
    np.testing.assert_allclose(acc[2:], 5.0, rtol=1e-6)


def test_one_frame_under_threshold_by_hand():
    x = smooth_arms(10)
    out, spikes = smooth_motion(x, planar_wrists, fps=FPS, threshold=1e9, return_spikes=True)
    assert not spikes.any()
    np.testing.assert_array_equal(out[:2], x[:2])          # boundary: kept as they are
    f2 = 0.8 * x[2] + (x[1] + x[3]) / 15 + (x[0] + x[4]) / 30
    np.testing.assert_allclose(out[2], f2, rtol=0, atol=1e-12)
    f3 = 0.8 * x[3] + (f2 + x[4]) / 15 + (x[1] + x[5]) / 30
    np.testing.assert_allclose(out[3], f3, rtol=0, atol=1e-12)
    # last frame: x_{t+1}, x_{t+2} are the last input frame repeated
    f9 = 0.8 * x[9] + (out[8] + x[9]) / 15 + (out[7] + x[9]) / 30
    np.testing.assert_allclose(out[9], f9, rtol=0, atol=1e-12)


def test_smooth_motion_under_threshold_is_only_filtered():
    x = smooth_arms(150, seed=3)
    threshold = 1.5 * accel_of(x).max()
    out, spikes = smooth_motion(x, planar_wrists, fps=FPS, threshold=threshold, return_spikes=True)
    assert not spikes.any()
    for t in range(2, len(x)):
        np.testing.assert_allclose(out[t], filter_formula(out, x, t), rtol=0, atol=1e-10)
    # a low-pass filter of a slow motion changes it only a little
    assert np.abs(out - x).max() < 1.0


@pytest.mark.parametrize("jump_deg, last_r", [(3.0, 0.8), (6.0, 0.9), (12.0, 1.0)])
def test_injected_spike_is_brought_under_threshold(jump_deg, last_r):
    x = smooth_arms(120, seed=1)
    threshold = accel_of(x).max()                      # "largest in the training motion"
    spiky = x.copy()
    spiky[60, 0] += jump_deg                           # a one-frame jerk of the right shoulder
    assert accel_of(spiky)[60] > 1.5 * threshold
    out, spikes = smooth_motion(spiky, planar_wrists, fps=FPS, threshold=threshold,
                                return_spikes=True)
    assert spikes[60]
    acc = accel_of(out)
    e = 2 * out[59] - out[58]
    # the while loop stops at the first r whose frame is under the threshold, or at its limit
    r = 1 - (out[60, 0] - e[0]) / (spiky[60, 0] - e[0])
    k = int(np.argmin(np.abs(SPIKE_RATIOS - r)))
    assert SPIKE_RATIOS[k] == pytest.approx(last_r)
    np.testing.assert_allclose(out[60], e + (1 - SPIKE_RATIOS[k]) * (spiky[60] - e), atol=1e-9)
    if k < len(SPIKE_RATIOS) - 1:
        assert acc[60] <= threshold
    for rr in SPIKE_RATIOS[:k]:
        cand = out.copy()
        cand[60] = e + (1 - rr) * (spiky[60] - e)
        assert accel_of(cand)[60] > threshold
    assert np.abs(out[60, 0] - x[60, 0]) < 0.5 * jump_deg


def _filter_pushed_over(seed: int = 1):
    """A slow motion with a spike at frame 61 that makes the filtered frame 59 (x_{t+2} enters
    its filter at 1/30) end above the threshold although its own acceleration is under it."""
    x = smooth_arms(120, seed=seed)
    threshold = accel_of(x).max()
    spiky = x.copy()
    spiky[61, 0] += 30.0
    return spiky, threshold


def test_paper_filter_can_end_above_the_threshold_and_recheck_pulls_it_back():
    spiky, threshold = _filter_pushed_over()
    paper, spikes = smooth_motion(spiky, planar_wrists, fps=FPS, threshold=threshold,
                                  recheck=False, return_spikes=True)
    assert not spikes[59] and accel_of(paper)[59] > threshold        # the paper's branch, unchecked
    np.testing.assert_allclose(paper[59], filter_formula(paper, spiky, 59), atol=1e-10)

    out, spikes2 = smooth_motion(spiky, planar_wrists, fps=FPS, threshold=threshold,
                                 return_spikes=True)
    np.testing.assert_array_equal(out[:59], paper[:59])               # nothing earlier changes
    assert not spikes2[59]
    assert accel_of(out)[59] <= threshold
    # the first share s of the way back to the raw frame whose frame passes
    f = filter_formula(out, spiky, 59)
    steps = np.append(RECHECK_STEPS, 1.0)                             # 1: the raw frame
    s = (out[59, 0] - f[0]) / (spiky[59, 0] - f[0])
    k = int(np.argmin(np.abs(steps - s)))
    assert s == pytest.approx(steps[k], abs=1e-9)
    np.testing.assert_allclose(out[59], f + steps[k] * (spiky[59] - f), atol=1e-9)
    for ss in steps[:k]:
        cand = out.copy()
        cand[59] = f + ss * (spiky[59] - f)
        assert accel_of(cand)[59] > threshold


def test_with_recheck_only_frames_at_the_loop_limit_stay_above():
    paper_above = 0
    for seed in range(6):
        rng = np.random.default_rng(seed)
        x = smooth_arms(200, seed=seed)
        threshold = accel_of(x).max()
        spiky = x.copy()
        frames = rng.choice(np.arange(5, 195), size=12, replace=False)
        spiky[frames] += rng.normal(0.0, 12.0, size=(12, 4))
        assert accel_of(spiky).max() > 2 * threshold
        paper = smooth_motion(spiky, planar_wrists, fps=FPS, threshold=threshold, recheck=False)
        paper_above += int(np.sum(accel_of(paper) > threshold))
        out, spikes = smooth_motion(spiky, planar_wrists, fps=FPS, threshold=threshold,
                                    return_spikes=True)
        extrapolated = np.zeros(len(out), dtype=bool)
        extrapolated[2:] = np.all(np.abs(out[2:] - (2 * out[1:-1] - out[:-2])) < 1e-9, axis=1)
        at_limit = spikes & extrapolated
        assert np.all(accel_of(out)[~at_limit] <= threshold * (1 + 1e-9))
    assert paper_above > 0          # the paper's algorithm alone leaves some frames above


def test_spike_branch_ends_at_the_extrapolation_when_nothing_passes():
    x = smooth_arms(30, seed=2)
    x[15] += 40.0
    out, spikes = smooth_motion(x, planar_wrists, fps=FPS, threshold=1e-9, return_spikes=True)
    assert spikes[2:].all() and not spikes[:2].any()
    np.testing.assert_allclose(out[2:], 2 * out[1:-1] - out[:-2], atol=1e-9)


def test_deterministic_and_input_untouched():
    x = smooth_arms(90, seed=5)
    x[40] += 15.0
    before = x.copy()
    thr = accel_of(smooth_arms(90, seed=5)).max()
    a = smooth_motion(x, planar_wrists, fps=FPS, threshold=thr)
    b = smooth_motion(x, planar_wrists, fps=FPS, threshold=thr)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(x, before)
    assert a.dtype == np.float64 and a.shape == x.shape


def spiked_arms(n: int, *, seed: int, rng_seed: int, n_spikes: int) -> tuple[np.ndarray, float]:
    """Smooth arms with ``n_spikes`` frames (away from the ends) jolted by ~12 degrees, and the
    largest acceleration of the smooth ones as the threshold."""
    rng = np.random.default_rng(rng_seed)
    x = smooth_arms(n, seed=seed)
    threshold = accel_of(x).max()
    frames = rng.choice(np.arange(5, n - 5), size=n_spikes, replace=False)
    x[frames] += rng.normal(0.0, 12.0, size=(n_spikes, x.shape[1]))
    return x, threshold


@pytest.mark.parametrize("recheck", [True, False])
def test_batched_runs_give_the_frames_of_one_at_a_time(monkeypatch, recheck):
    # the loop filters runs of frames ahead and batches their forward kinematics; with runs of
    # one frame it is the algorithm frame by frame: spikes, re-checks and all, bit for bit
    from gesturegen.generation.stages import smoothing

    x, threshold = spiked_arms(300, seed=7, rng_seed=11, n_spikes=20)
    batched, spikes_b = smooth_motion(x, planar_wrists, fps=FPS, threshold=threshold, recheck=recheck,
                                      return_spikes=True)
    monkeypatch.setattr(smoothing, "RUN_FRAMES", 1)
    single, spikes_s = smooth_motion(x, planar_wrists, fps=FPS, threshold=threshold, recheck=recheck,
                                     return_spikes=True)
    assert spikes_s.sum() >= 10                          # the runs are cut by spikes
    np.testing.assert_array_equal(batched, single)
    np.testing.assert_array_equal(spikes_b, spikes_s)


@pytest.mark.parametrize("recheck", [True, False])
def test_smoothing_the_first_frames_gives_those_frames_of_the_whole(recheck):
    # frames=k smooths frames 0..k-1 and reads the rest only as look-ahead (a stream smooths
    # what its look-ahead allows): spikes included, the same numbers as the whole motion's
    x, threshold = spiked_arms(80, seed=3, rng_seed=12, n_spikes=8)
    whole, spikes = smooth_motion(x, planar_wrists, fps=FPS, threshold=threshold, recheck=recheck,
                                  return_spikes=True)
    assert spikes.any()
    for k in (0, 2, 3, 17, 79, 80):
        part, part_spikes = smooth_motion(x, planar_wrists, fps=FPS, threshold=threshold, recheck=recheck,
                                          return_spikes=True, frames=k)
        np.testing.assert_array_equal(part, whole[:k])
        np.testing.assert_array_equal(part_spikes, spikes[:k])
    for bad in (81, -1, 2.5, True):
        with pytest.raises(ConfigError, match="frames"):
            smooth_motion(x, planar_wrists, fps=FPS, threshold=threshold, frames=bad)


def test_short_inputs_are_returned_unchanged():
    x = smooth_arms(2)
    np.testing.assert_array_equal(smooth_motion(x, planar_wrists, fps=FPS, threshold=1.0), x)


@pytest.mark.parametrize("kwargs, match", [
    (dict(threshold=0.0), "threshold"),
    (dict(threshold=-1.0), "threshold"),
    (dict(threshold=np.nan), "threshold"),
    (dict(fps=0.0), "frame rate"),
    (dict(x=np.zeros(10)), "shape"),
    (dict(x=np.full((10, 4), np.nan)), "NaN"),
    (dict(wrist_fn=lambda v: np.zeros((3,))), "wrist_fn|shape"),
])
def test_bad_inputs(kwargs, match):
    args = dict(x=smooth_arms(10), wrist_fn=planar_wrists, fps=FPS, threshold=100.0)
    args.update(kwargs)
    with pytest.raises(ConfigError, match=match):
        smooth_motion(args.pop("x"), args.pop("wrist_fn"), **args)


def tiny_skeleton() -> Skeleton:
    """Hips (6 ch) -> Spine -> {RightArm -> RightHand, LeftArm -> LeftHand, Head}."""
    names = ["Hips", "Spine", "RightArm", "RightHand", "LeftArm", "LeftHand", "Head"]
    parents = np.array([-1, 0, 1, 2, 1, 4, 1])
    offsets = np.array([[0, 90, 0], [0, 40, 0], [-15, 10, 0], [-30, 0, 0],
                        [15, 10, 0], [30, 0, 0], [0, 20, 0]], float)
    rot = ("Zrotation", "Yrotation", "Xrotation")
    channels = [("Xposition", "Yposition", "Zposition") + rot] + [rot] * 6
    return Skeleton(names, parents, offsets, channels)


def _columns(sk: Skeleton, joints, keep=slice(None)) -> np.ndarray:
    return np.concatenate([np.arange(sk.channel_offsets[sk.index(j)],
                                     sk.channel_offsets[sk.index(j) + 1])[keep] for j in joints])


@pytest.mark.parametrize("arm_joints, keep, position_channels", [
    (("RightArm", "RightHand", "LeftArm", "LeftHand"), slice(None), False),
    (("RightArm", "LeftArm"), slice(None), False),       # wrists move only through parents
    (("RightArm", "RightHand", "LeftArm"), slice(0, 2), False),   # dropped channels
    (("Spine", "RightArm", "LeftArm", "LeftHand"), slice(None), False),
    (("RightArm", "RightHand", "LeftArm", "LeftHand"), slice(None), True),   # general path
])
def test_wrist_position_fn_matches_full_forward_kinematics(rng, arm_joints, keep, position_channels):
    sk = tiny_skeleton()
    if position_channels:
        chans = list(sk.channels)
        chans[sk.index("RightArm")] = ("Xposition",) + chans[sk.index("RightArm")]
        sk = Skeleton(sk.names, sk.parents, sk.offsets, chans)
    values = rng.normal(0, 30, size=(12, sk.n_channels))
    arm = _columns(sk, arm_joints, keep)
    neutral = values[0].copy()
    fn = wrist_position_fn(sk, arm, neutral, ("RightHand", "LeftHand"))
    full = np.repeat(neutral[None], 12, axis=0)
    full[:, arm] = values[:, arm]
    expect = forward_kinematics(sk, full)[1][:, [sk.index("RightHand"), sk.index("LeftHand")]]
    np.testing.assert_allclose(fn(values[:, arm]), expect, atol=1e-9)
    np.testing.assert_allclose(fn(values[4, arm]), expect[4], atol=1e-9)   # single frame
    assert fn(values[4, arm]).shape == (2, 3)


def test_wrist_position_fn_bad_arguments():
    sk = tiny_skeleton()
    with pytest.raises(ConfigError, match="wrist_joints"):
        wrist_position_fn(sk, [6, 7], np.zeros(sk.n_channels), ("RightWrist", "LeftHand"))
    with pytest.raises(ConfigError, match="neutral_pose"):
        wrist_position_fn(sk, [6, 7], np.zeros(3), ("RightHand", "LeftHand"))
    with pytest.raises(ConfigError, match="channel_index"):
        wrist_position_fn(sk, [6, 99], np.zeros(sk.n_channels), ("RightHand", "LeftHand"))


def test_smoothing_real_zeggs_arms_with_injected_spike(zeggs_bvh):
    from gesturegen.motion.bvh import read_bvh

    motion = read_bvh(zeggs_bvh)
    sk = motion.skeleton
    arm_joints = ["RightShoulder", "RightArm", "RightForeArm", "RightHand",
                  "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"]
    offs = sk.channel_offsets
    arm = np.concatenate([np.arange(offs[sk.index(j)], offs[sk.index(j) + 1]) for j in arm_joints])
    values = motion.values[300:420]
    neutral = np.median(values, axis=0)
    fn = wrist_position_fn(sk, arm, neutral, ("RightHand", "LeftHand"))
    x = values[:, arm]
    full = np.repeat(neutral[None], len(x), axis=0)
    full[:, arm] = x
    expect = forward_kinematics(sk, full)[1][:, [sk.index("RightHand"), sk.index("LeftHand")]]
    np.testing.assert_allclose(fn(x), expect, atol=1e-8)
    threshold = wrist_acceleration(fn(x), fps=motion.fps).max()
    spiky = x.copy()
    spiky[50, arm_joints.index("RightForeArm") * 3] += 25.0
    out, spikes = smooth_motion(spiky, fn, fps=motion.fps, threshold=threshold, return_spikes=True)
    assert spikes[50]
    acc = wrist_acceleration(fn(out), fps=motion.fps)
    e = 2 * out[49] - out[48]
    assert acc[50] <= threshold or np.allclose(out[50], e, atol=1e-9)
