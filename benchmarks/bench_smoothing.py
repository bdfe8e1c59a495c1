"""Benchmark: the paper's smoothing on 60 s of arm motion at 30 fps, and a preview video.

1. ``smooth_motion`` on 1800 frames (60 s at 30 fps) of the ZEGGS arm channels (the 8
   shoulder/arm/forearm/hand joints, 24 Euler channels), wrist positions by chain-only
   forward kinematics (``wrist_position_fn``), threshold = the largest wrist acceleration
   of the training split (frames 0-1464). Two inputs: the real motion as it is (nearly
   every frame takes the filter branch) and the same with a jerk injected into one channel
   every 15 frames (spike branch on those). Best of ``repeats``.
2. ``render_video`` of 10 s, three panels of 360x480, with the speech (numpy drawing +
   libx264/AAC through the bundled ffmpeg), to a temporary folder.

Without the data folder (``$GESTUREGEN_DATA``) a seeded synthetic skeleton and motion stand
in (and the video has a synthetic tone).

    .venv/bin/python benchmarks/bench_smoothing.py [--bvh MOTION.bvh] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gesturegen._atomic import atomic_open
from gesturegen.defaults import data_dir
from gesturegen.generation.stages.smoothing import smooth_motion, wrist_acceleration, wrist_position_fn
from gesturegen.motion.types import Motion, Skeleton
from gesturegen.render.video import render_video

ZEGGS = data_dir() / "zeggs"
ZEGGS_BVH = ZEGGS / "067_Speech_2_x_1_0.bvh"
ZEGGS_WAV = ZEGGS / "067_Speech_2_x_1_0.wav"
ARM_JOINTS = ("RightShoulder", "RightArm", "RightForeArm", "RightHand",
              "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand")
WRISTS = ("RightHand", "LeftHand")
TRAIN_FRAMES = 1465          # DATA.md: frames 0-1464 are the training split
SECONDS = 60.0
VIDEO_SECONDS = 10.0
SPIKE_EVERY = 15             # frames between injected jerks
SPIKE_DEG = 20.0


def _synthetic_motion(n_frames: int, fps: float, seed: int = 0) -> Motion:
    """A ZEGGS-like chain (root, 3 spine joints, two 4-joint arms) with slow random arm motion."""
    rot = ("Zrotation", "Yrotation", "Xrotation")
    names = ["Hips", "Spine", "Spine1", "Neck", *ARM_JOINTS]
    parents = np.array([-1, 0, 1, 2, 2, 4, 5, 6, 2, 8, 9, 10])
    offsets = np.array([[0, 87, 0], [0, 9, 0], [0, 32, 0], [0, 17, 0],
                        [-3, 11, 0], [-10, 0, 0], [-29, 0, 0], [-27, 0, 0],
                        [3, 11, 0], [10, 0, 0], [29, 0, 0], [27, 0, 0]], float)
    sk = Skeleton(names, parents, offsets, [("Xposition", "Yposition", "Zposition") + rot]
                  + [rot] * (len(names) - 1))
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / fps
    freq = rng.uniform(0.2, 1.2, size=sk.n_channels)
    amp = rng.uniform(2.0, 25.0, size=sk.n_channels)
    v = amp * np.sin(2 * np.pi * freq * t[:, None] + rng.uniform(0, 2 * np.pi, sk.n_channels))
    v[:, :3] = [0.0, 87.0, 0.0]
    return Motion(sk, v, 1.0 / fps)


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run_benchmark(bvh: str | Path | None = None, *, repeats: int = 3) -> dict:
    """Time smoothing (60 s at 30 fps) and a 10 s three-panel preview video.

    Returns
    -------
    dict
        JSON-ready figures: seconds, frames per second, microseconds per frame, spike
        counts, and the largest wrist acceleration before/after relative to the threshold.
    """
    bvh = Path(bvh) if bvh is not None else (ZEGGS_BVH if ZEGGS_BVH.exists() else None)
    if bvh is not None:
        from gesturegen.motion.bvh import read_bvh

        motion, source = read_bvh(bvh), str(bvh)
    else:
        motion, source = _synthetic_motion(int(SECONDS * 30) + 300, 30.0), "synthetic"
    sk, fps = motion.skeleton, motion.fps
    offs = sk.channel_offsets
    arm = np.concatenate([np.arange(offs[sk.index(j)], offs[sk.index(j) + 1]) for j in ARM_JOINTS])
    train = motion.values[: min(TRAIN_FRAMES, motion.n_frames)]
    neutral = np.median(train, axis=0)
    wrist_fn = wrist_position_fn(sk, arm, neutral, WRISTS)
    threshold = float(wrist_acceleration(wrist_fn(train[:, arm]), fps=fps).max())

    n = int(round(SECONDS * fps))
    x = motion.values[:n, arm]
    spiky = x.copy()
    spiky[SPIKE_EVERY::SPIKE_EVERY, 0] += SPIKE_DEG      # a jerk of the first arm channel

    result = {"source": source, "fps": fps, "n_frames": int(x.shape[0]),
              "n_arm_channels": int(arm.size), "threshold": threshold, "repeats": repeats}
    t_one, _ = _best(lambda: [wrist_fn(x[k]) for k in range(200)], repeats)
    t_nine, _ = _best(lambda: [wrist_fn(x[k:k + 9]) for k in range(200)], repeats)
    result["wrist_fn_us_one_frame"] = t_one / 200 * 1e6
    result["wrist_fn_us_nine_frames"] = t_nine / 200 * 1e6
    for name, data in (("real", x), ("spiky", spiky)):
        secs, (out, spikes) = _best(lambda d=data: smooth_motion(
            d, wrist_fn, fps=fps, threshold=threshold, return_spikes=True), repeats)
        result[f"smooth_{name}"] = {
            "seconds": secs,
            "frames_per_s": x.shape[0] / secs,
            "us_per_frame": secs / x.shape[0] * 1e6,
            "realtime_factor": SECONDS / secs,
            "spike_frames": int(spikes.sum()),
            "max_accel_before_over_threshold":
                float(wrist_acceleration(wrist_fn(data), fps=fps).max() / threshold),
            "max_accel_after_over_threshold":
                float(wrist_acceleration(wrist_fn(out), fps=fps).max() / threshold),
            "frames_after_above_threshold":
                int((wrist_acceleration(wrist_fn(out), fps=fps) > threshold).sum()),
        }

    if bvh is not None and ZEGGS_WAV.exists() and source == str(ZEGGS_BVH):
        audio, sr = ZEGGS_WAV, None
    else:
        sr = 16000
        audio = (0.2 * np.sin(2 * np.pi * 220 * np.arange(int(VIDEO_SECONDS * sr)) / sr)).astype(np.float32)
    shifted = motion.with_values(np.roll(motion.values, -int(20 * fps), axis=0))
    smoothed = motion.values.copy()
    smoothed[:n, arm] = smooth_motion(spiky, wrist_fn, fps=fps, threshold=threshold)
    panels = [motion, motion.with_values(smoothed), shifted]
    with tempfile.TemporaryDirectory(prefix="bench-render-") as tmp:
        out = Path(tmp) / "three.mp4"
        secs, _ = _best(lambda: render_video(panels, out, audio=audio, sr=sr, size=(360, 480),
                                             duration_s=VIDEO_SECONDS), 1)
        size_mb = out.stat().st_size / 1e6
    n_video = int(round(VIDEO_SECONDS * fps))
    result["render_10s_3_panels"] = {"seconds": secs, "frames": n_video,
                                     "frames_per_s": n_video / secs,
                                     "realtime_factor": VIDEO_SECONDS / secs,
                                     "frame_size": [3 * 360, 480], "mp4_mb": size_mb}
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bvh", help="motion to smooth (default: the ZEGGS BVH, else synthetic)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    result = run_benchmark(args.bvh, repeats=args.repeats)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        with atomic_open(args.json) as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
