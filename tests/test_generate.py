"""Generation end to end on a model trained here: speech -> labels -> stack -> smoothing -> full
skeleton -> BVH (and MP4), its knobs, reproducibility, batching and the CLI."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
import soundfile as sf
from _models_synthetic import tiny_config
from _synthetic_pairs import GESTURES, SR, _tone_bursts, _write_pair

from gesturegen.cli import main
from gesturegen.data.prepare import prepare
from gesturegen.errors import ConfigError, ModelError
from gesturegen.generation import (
    correlation_track,
    generate,
    generate_many,
    seed_frames,
    speech_labels,
    wrist_acceleration,
    wrist_position_fn,
)
from gesturegen.generation.generate import nearest_stretches
from gesturegen.models import GestureModel, train
from gesturegen.motion.bvh import read_bvh, write_bvh


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """A tiny model trained on two synthetic recordings (tone bursts while the arms are up)."""
    root = tmp_path_factory.mktemp("gen")
    _write_pair(root / "data", "take1", seed=1)
    _write_pair(root / "data", "take2", seed=2)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        corpus = prepare(root / "data", root / "corpus", progress=False)
    cfg = tiny_config(crbm__epochs=200, fcrbm__epochs=150, crbm__learning_rate=1e-2,
                      crbm__learning_rate_ar=1e-3, fcrbm__learning_rate=1e-2)
    model = train(corpus, cfg, seed=0, progress=False)
    model.save(root / "model")
    return root / "model"


@pytest.fixture(scope="module")
def model(model_dir):
    return GestureModel.load(model_dir)


@pytest.fixture(scope="module")
def speech(tmp_path_factory):
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    sf.write(path, _tone_bursts([(0.5, 2.0), (3.0, 5.5)], duration_s=6.1, f0_hz=180.0), SR)
    return path


def test_output_is_the_full_skeleton_for_the_whole_speech(model, speech):
    motion = generate(model, speech, seed=0)
    assert motion.skeleton.names == model.skeleton.names
    assert motion.n_frames == round(6.1 * model.fps)
    assert motion.frame_time == pytest.approx(1.0 / model.fps)
    arm = np.zeros(model.skeleton.n_channels, bool)
    arm[model.channel_index] = True
    # everything but the arms is the neutral pose; the arms move and stay finite
    np.testing.assert_array_equal(motion.values[:, ~arm], np.broadcast_to(model.neutral_pose[~arm],
                                                                          (motion.n_frames, int((~arm).sum()))))
    arms = motion.values[:, arm]
    assert np.all(np.isfinite(arms))
    assert np.ptp(arms, axis=0).max() > 5.0          # degrees: the arms gesture


def test_same_seed_reproduces_and_other_seeds_differ(model, speech):
    a = generate(model, speech, seed=7).values
    b = generate(model, speech, seed=7).values
    c = generate(model, speech, seed=8).values
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3


def test_samples_and_arrays_give_the_same_motion(model, speech):
    samples, sr = sf.read(speech, dtype="float32")
    np.testing.assert_array_equal(generate(model, speech, seed=3).values,
                                  generate(model, samples, sr=sr, seed=3).values)


def test_labels_follow_the_speech_and_the_correlation_knob(model, speech):
    rng = np.random.default_rng(0)
    labels = speech_labels(model, speech, correlation=0.8, rng=rng)
    assert labels.shape == (round(6.1 * model.fps), model.n_labels)
    np.testing.assert_array_equal(labels[:, -4:], 0.8)
    w = model.label_window
    intensity_now = labels[:, 3 * w + 1]                    # intensity' at t (centre of its window)
    t = np.arange(labels.shape[0]) / model.fps
    loud = (t > 3.5) & (t < 5.0)
    quiet = (t > 2.3) & (t < 2.7)
    assert intensity_now[loud].mean() > intensity_now[quiet].mean() + 0.1


@pytest.mark.parametrize("mode", ["sample", "random"])
def test_sampled_correlations_are_stretches_of_training_values(model, mode):
    rng = np.random.default_rng(1)
    prosody = rng.random((200, 2))
    track = correlation_track(model, 200, mode, rng, prosody=prosody)
    pool = model.correlations.astype(np.float64)
    # the first rows are a stretch of consecutive training rows (rows repeat in the pool where
    # the arms are still, so the stretch is found as a whole)
    n = 20
    starts = [j for j in range(pool.shape[0] - n + 1) if np.array_equal(pool[j:j + n], track[:n])]
    assert starts
    assert np.all(np.abs(track) <= 1)


def test_nearest_stretches_match_brute_force():
    rng = np.random.default_rng(0)
    pool = rng.normal(size=(300, 2))
    query = pool[137:197] + rng.normal(scale=0.01, size=(60, 2))      # a noisy copy of one stretch
    near = nearest_stretches(pool, query, 7)
    brute = np.array([((pool[j:j + 60] - query) ** 2).sum() for j in range(241)])
    np.testing.assert_array_equal(near, np.argsort(brute, kind="stable")[:7])
    assert near[0] == 137
    assert nearest_stretches(pool[:65], query, 20).tolist() == np.argsort(brute[:6]).tolist()


def test_sample_draws_from_the_stretches_whose_prosody_matches():
    from dataclasses import dataclass

    # a training pool where the correlations are a function of the prosody: loud frames had
    # +0.9, quiet ones -0.9 (blocks of 60 frames, 2 s at 30 fps; 10 blocks of each)
    n = 1200
    loud = (np.arange(n) // 60) % 2 == 1
    pros = np.stack([np.zeros(n), np.where(loud, 1.5, 0.2)], axis=1)
    corr = np.repeat(np.where(loud, 0.9, -0.9)[:, None], 4, axis=1)

    @dataclass
    class Pool:
        fps: float
        correlations: np.ndarray
        prosody: np.ndarray

    fake = Pool(30.0, corr.astype(np.float32), pros.astype(np.float32))
    speech_loud = np.repeat(np.array([0, 1, 1, 0, 1]), 60).astype(bool)
    query = np.stack([np.zeros(300), np.where(speech_loud, 1.5, 0.2)], axis=1)
    hits = {"sample": [], "random": []}
    for seed in range(10):
        for mode in hits:
            track = correlation_track(fake, 300, mode, np.random.default_rng(seed), prosody=query)
            hits[mode].append(np.mean(np.sign(track[:, 2]) == np.where(speech_loud, 1, -1)))
    # matched: every stretch comes from training frames of the same loudness
    assert min(hits["sample"]) == 1.0
    # uniform draws: about half the frames disagree (a block straddles loud and quiet)
    assert 0.3 < np.mean(hits["random"]) < 0.7


def test_sample_with_the_wrong_prosody_shape_is_refused(model):
    with pytest.raises(ConfigError, match="prosody"):
        correlation_track(model, 50, "sample", np.random.default_rng(0), prosody=np.zeros((49, 2)))


@pytest.mark.parametrize("bad", ["often", 1.5, np.zeros((3, 4)), np.full(4, np.nan)])
def test_bad_correlation_values_are_refused(model, bad):
    with pytest.raises(ConfigError, match="correlation"):
        correlation_track(model, 10, bad, np.random.default_rng(0))


def test_correlation_curves_and_constants(model):
    rng = np.random.default_rng(0)
    per_param = correlation_track(model, 5, [0.1, 0.2, 0.3, 0.4], rng)
    np.testing.assert_array_equal(per_param, np.tile([0.1, 0.2, 0.3, 0.4], (5, 1)))
    curve = np.linspace(-1, 1, 5)
    np.testing.assert_array_equal(correlation_track(model, 5, curve, rng)[:, 2], curve)


def test_correlation_changes_the_motion(model, speech):
    hi = generate(model, speech, seed=0, correlation=0.9).values
    lo = generate(model, speech, seed=0, correlation=-0.9).values
    assert np.abs(hi - lo).max() > 1e-3


def test_smoothing_lowers_wrist_acceleration(model, speech):
    raw = generate(model, speech, seed=0, smooth=False, fps=model.fps)
    smooth = generate(model, speech, seed=0, smooth=True, fps=model.fps)
    fn = wrist_position_fn(model.skeleton, model.channel_index, model.neutral_pose, model.wrist_joints)
    acc_raw = wrist_acceleration(fn(raw.values[:, model.channel_index]), fps=model.fps)
    acc_smooth = wrist_acceleration(fn(smooth.values[:, model.channel_index]), fps=model.fps)
    assert acc_smooth.max() <= acc_raw.max()
    assert np.mean(acc_smooth) < np.mean(acc_raw)


@pytest.mark.bitwise
def test_smoothing_modes_match_the_smoothing_function(model, speech, tmp_path):
    import copy
    import dataclasses

    from gesturegen.generation import smooth_motion

    # a threshold among the raw motion's own wrist accelerations, so that its peaks are above
    # it and the low-pass filter of the frames beside them can push those over: the re-check has
    # frames to act on. Which percentile does that depends on the motion, and the motion on the
    # CPU (a model trained and sampled with another kernel's last bits draws other samples), so
    # the test takes the highest of a few at which the two modes differ by over a degree.
    own = {"retime": False, "rest": False, "emphasis": False}          # the model's own pace
    raw = generate(model, speech, seed=0, smooth=False, fps=model.fps, **own).values[:, model.channel_index]
    fn = wrist_position_fn(model.skeleton, model.channel_index, model.neutral_pose, model.wrist_joints)
    acc = wrist_acceleration(fn(raw), fps=model.fps)
    for percentile in (90, 80, 70, 60, 50):
        kw = dict(fps=model.fps, threshold=float(np.percentile(acc, percentile)))
        expect = {mode: smooth_motion(raw, fn, recheck=recheck, **kw) for mode, recheck in ((True, True),
                                                                                            ("paper", False))}
        if np.abs(expect[True] - expect["paper"]).max() > 1.0:          # degrees: the modes differ here
            break
    else:
        pytest.fail("no threshold among the motion's accelerations at which the two smoothing modes differ")
    low = copy.copy(model)
    low.arm_space = dataclasses.replace(model.arm_space, max_wrist_accel=kw["threshold"])
    for mode in (True, "paper"):
        got = generate(low, speech, seed=0, smooth=mode, fps=low.fps, **own).values[:, low.channel_index]
        np.testing.assert_allclose(got, expect[mode], atol=1e-9)
    with pytest.raises(ConfigError, match="smooth"):
        generate(low, speech, seed=0, smooth="yes")
    # the CLI's --paper-smoothing is smooth="paper" (the BVH holds 6 decimals)
    low_dir = low.save(tmp_path / "low_threshold_model")
    out = tmp_path / "paper.bvh"
    assert main(["generate", str(speech), "-o", str(out), "--model", str(low_dir), "--seed", "0",
                 "--paper-smoothing", "--no-retime", "--no-rest", "--no-emphasis", "--fps", str(low.fps),
                 "--quiet"]) == 0
    cols = [read_bvh(out).skeleton.channel_names.index(c) for c in low.channel_names]
    np.testing.assert_allclose(read_bvh(out).values[:, cols], expect["paper"], atol=1e-4)
    with pytest.raises(SystemExit) as info:
        main(["generate", str(speech), "-o", str(out), "--model", str(low_dir),
              "--paper-smoothing", "--no-smooth"])
    assert info.value.code == 2


def test_batched_chains_match_one_by_one(model, speech, tmp_path):
    short = tmp_path / "short.wav"
    sf.write(short, _tone_bursts([(0.2, 1.5)], duration_s=2.0), SR)
    batched = generate_many(model, [speech, short], seeds=[4, 5])
    single = [generate(model, speech, seed=4), generate(model, short, seed=5)]
    for b, s in zip(batched, single):
        assert b.n_frames == s.n_frames
        # float32 products in another order: equal up to rounding, which may flip a rare sample
        close = np.isclose(b.values, s.values, atol=1e-2).all(axis=1)
        assert close[: s.n_frames // 2].all()


def test_initial_pose_seeds_the_motion(model, model_dir, speech, tmp_path):
    pose = generate(model, speech, seed=0)
    lifted = pose.values.copy()
    lifted[:, model.channel_index] += 15.0
    pose_path = tmp_path / "pose.bvh"
    write_bvh(pose_path, pose.with_values(lifted))
    z = seed_frames(model, pose_path)
    assert z.shape == (model.order, len(model.channel_index))
    features = model.codec.encode(lifted[: model.order, model.channel_index])
    np.testing.assert_allclose(model.denormalise(z), features, atol=1e-9)
    seeded = generate(model, speech, seed=0, initial_pose=pose_path, smooth=False)
    neutral = generate(model, speech, seed=0, smooth=False)
    assert np.abs(seeded.values[0] - neutral.values[0]).max() > 1.0


def test_initial_pose_of_another_skeleton_is_refused(model, fixture_bvh):
    with pytest.raises(ModelError, match="arm channels"):
        seed_frames(model, fixture_bvh)


def _probe(path) -> str:
    proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                          capture_output=True, text=True)
    return proc.stderr


def test_cli_writes_bvh_and_video(model_dir, speech, tmp_path, capsys):
    out = tmp_path / "out.bvh"
    assert main(["generate", str(speech), "-o", str(out), "--model", str(model_dir), "--video",
                 "--seed", "2", "--quiet"]) == 0
    motion = read_bvh(out)
    assert motion.n_frames == round(6.1 * 30)
    info = _probe(tmp_path / "out.mp4")
    assert "Video: h264" in info and "Audio: aac" in info
    frames = sum(1 for _ in imageio_ffmpeg.read_frames(str(tmp_path / "out.mp4"))) - 1
    assert frames == motion.n_frames


def test_cli_many_inputs_go_to_a_folder(model_dir, speech, tmp_path):
    other = tmp_path / "other.wav"
    sf.write(other, _tone_bursts(GESTURES[:1], duration_s=3.0), SR)
    out = tmp_path / "many"
    assert main(["generate", str(speech), str(other), "-o", str(out), "--model", str(model_dir),
                 "--quiet"]) == 0
    assert read_bvh(out / "speech.bvh").n_frames == round(6.1 * 30)
    assert read_bvh(out / "other.bvh").n_frames == 90


def test_cli_one_input_into_a_new_folder(model_dir, speech, tmp_path):
    out = tmp_path / "fresh"
    assert main(["generate", str(speech), "-o", f"{out}/", "--model", str(model_dir), "--quiet"]) == 0
    assert read_bvh(out / "speech.bvh").n_frames == round(6.1 * 30)


@pytest.mark.parametrize("case", ["missing_model", "not_bvh", "text_wav", "bad_correlation"])
def test_cli_errors_are_one_line_and_leave_outputs_alone(model_dir, speech, tmp_path, capsys, case):
    out = tmp_path / "keep.bvh"
    out.write_text("existing")
    args = ["generate", str(speech), "-o", str(out), "--model", str(model_dir)]
    if case == "missing_model":
        args[args.index("--model") + 1] = str(tmp_path / "nope")
    elif case == "not_bvh":
        args[args.index("-o") + 1] = str(tmp_path / "x.txt")
    elif case == "text_wav":
        fake = tmp_path / "fake.wav"
        fake.write_text("not audio")
        args[1] = str(fake)
    elif case == "bad_correlation":
        args += ["--correlation", "2"]
    if case == "bad_correlation":                   # argparse refuses it before the command runs
        with pytest.raises(SystemExit) as info:
            main(args)
        assert info.value.code == 2
    else:
        assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert out.read_text() == "existing"
    assert not (tmp_path / "x.txt").exists()



def test_shipped_model_generates_without_training_data(tmp_path, capsys):
    """The default model ships inside the package (at most 20 MB), records where it came from,
    and turns the example speech into a full-skeleton BVH with no --model."""
    from gesturegen.defaults import default_model_path

    path = default_model_path()
    size = sum(f.stat().st_size for f in path.iterdir())
    assert size <= 20 * 2 ** 20
    model = GestureModel.load(path)
    assert "ZEGGS" in model.training["data"] and model.training["holdout_quality"]["seeds"]
    example = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"
    out = tmp_path / "hello.bvh"
    assert main(["generate", str(example), "-o", str(out), "--quiet"]) == 0
    motion = read_bvh(out)
    assert motion.skeleton.n_joints == 75 and motion.n_frames == round(sf.info(example).duration * 30)


def _angle_deg(q0, q1):
    return np.rad2deg(2 * np.arccos(np.clip(np.abs(np.sum(q0 * q1, axis=-1)), 0.0, 1.0)))


def test_at_frame_rate_turns_a_joint_past_gimbal_lock_the_short_way():
    """Ten frames of a raised upper arm (ZYX; the shipped model's Speech style at strength 2.4
    made them): its middle angle goes past 90 degrees and back, and the triple jumps to the
    other Euler solution and back (-55, 70, 12) -> (-165, 109, -97) while the rotation turns
    7-28 degrees a frame. At 30 fps each frame between two model frames stays within their
    arc; splined channel by channel, the one between the two solutions is 12-13 degrees from
    both frames 7 degrees apart: a flick of the wrist in one output frame."""
    from scipy.interpolate import CubicSpline

    from gesturegen.generation.stages.frame_rate import at_frame_rate
    from gesturegen.motion import rotations as R
    from gesturegen.motion.types import Motion, Skeleton

    e = np.array([[-60.649, 6.251, 4.189], [-59.581, 29.975, 0.288], [-64.824, 59.006, -2.433],
                  [-55.043, 70.078, 11.632], [-165.388, 109.165, -97.004], [-166.435, 109.433, -104.872],
                  [-60.228, 65.828, -5.193], [-57.38, 61.566, -4.202], [-54.709, 58.629, -3.557],
                  [-65.983, 53.785, -15.103]])
    sk = Skeleton(names=["Hips"], parents=[-1], offsets=np.zeros((1, 3)),
                  channels=[("Zrotation", "Yrotation", "Xrotation")])
    q = R.euler_to_quaternion(e, "ZYX")
    step = _angle_deg(q[:-1], q[1:])
    up = at_frame_rate(Motion(sk, e, 1 / 15.0), 30.0)
    np.testing.assert_allclose(up.values[::2], e, atol=1e-9)           # the model's frames kept
    mid = R.euler_to_quaternion(up.values[1:-1:2][:9], "ZYX")
    assert np.all(_angle_deg(mid, q[:-1]) <= step + 1.0) and np.all(_angle_deg(mid, q[1:]) <= step + 1.0)
    t = np.arange(10) / 15.0
    per_channel = CubicSpline(t, e, axis=0, bc_type="natural")(np.arange(1, 19, 2) / 30.0)
    off = _angle_deg(R.euler_to_quaternion(per_channel, "ZYX"), q[:-1]) - step
    assert off.max() > 4.0                                              # what the channels alone would do


def test_at_frame_rate_passes_through_the_frames_and_follows_a_smooth_curve():
    """15 -> 30 fps: the model's frames are kept, the frames between them lie on the curve
    (a slow rotation), the count is round(duration x fps), a wrap at 180 degrees stays
    continuous, and 30 -> 15 takes every other frame."""
    from gesturegen.generation.stages.frame_rate import at_frame_rate
    from gesturegen.motion.types import Motion, Skeleton

    sk = Skeleton(names=["Hips"], parents=[-1], offsets=np.zeros((1, 3)),
                  channels=[("Xposition", "Zrotation", "Xrotation", "Yrotation")])
    t15 = np.arange(30) / 15.0
    curve = lambda t: np.stack([10 * t, 40 * np.sin(t), 170 + 20 * t, 5 * np.cos(2 * t)], axis=1)  # noqa: E731
    values = curve(t15)
    values[:, 2] = (values[:, 2] + 180) % 360 - 180          # wraps from +180 to -180 on the way
    up = at_frame_rate(Motion(sk, values, 1 / 15.0), 30.0)
    assert up.n_frames == 60 and up.fps == pytest.approx(30.0)
    np.testing.assert_allclose(up.values[::2][:, [0, 1, 3]], values[:, [0, 1, 3]], atol=1e-9)
    # between frames, away from the ends (where the natural spline's zero curvature is an
    # assumption): the cubic's error is O(h^4), a linear interpolation's O(h^2), 0.02 here
    inner = np.arange(5, 51, 2)
    np.testing.assert_allclose(up.values[inner][:, [0, 1, 3]], curve(inner / 30.0)[:, [0, 1, 3]], atol=1e-3)
    wrapped = np.unwrap(np.deg2rad(up.values[:, 2]))
    assert np.abs(np.diff(np.rad2deg(wrapped))).max() < 2.0  # degrees per frame: no 360 jump
    down = at_frame_rate(up, 15.0)
    assert down.n_frames == 30
    np.testing.assert_allclose(down.values[:, [0, 1, 3]], values[:, [0, 1, 3]], atol=1e-9)
