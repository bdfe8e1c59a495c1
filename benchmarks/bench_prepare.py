"""Benchmark: ``gesturegen prepare`` on the ZEGGS recording (goal: under 10 s).

Times the whole preparation as the command runs it (pairing, BVH reading, resampling,
Praat prosody, forward kinematics, thresholds, labels, writing the npz + JSON corpus into
a temporary folder), best of ``repeats``, with the ZEGGS hold-out of the last 20 s. Also
reports what the corpus holds: the threshold chosen, frames and seconds kept, arm channels.

Needs ``zeggs`` in the data folder, ``$GESTUREGEN_DATA`` (or ``--data DIR``); without it the
result says ``skipped``.

    .venv/bin/python benchmarks/bench_prepare.py [--data DIR] [--holdout-s 20] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

from gesturegen import defaults
from gesturegen._atomic import atomic_open
from gesturegen.data.prepare import PrepareWarning, prepare

ZEGGS_DIR = defaults.data_dir() / "zeggs"
LIMIT_S = 10.0


def run(*, data_dir: str | Path | None = None, holdout_s: float = 20.0, fps: float = 30.0,
        repeats: int = 3) -> dict:
    """Prepare the corpus ``repeats`` times into a temporary folder and time it.

    Returns
    -------
    dict
        JSON-ready: ``time_s`` (best), ``mean_time_s``, ``limit_s``, ``ok``, and the corpus
        figures ``threshold_cm``, ``threshold_method``, ``frames_kept``, ``seconds_kept``,
        ``n_segments``, ``arm_channels``, ``dropped_channels``, ``holdout_frames``,
        ``max_wrist_accel``; ``skipped`` with a reason when the data is missing.
    """
    data_dir = Path(ZEGGS_DIR if data_dir is None else data_dir)
    if not data_dir.is_dir():
        return {"benchmark": "prepare", "skipped": f"no data folder {data_dir}", "ok": True}
    times, corpus = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PrepareWarning)   # the unpaired pose file
                t0 = time.perf_counter()
                corpus = prepare(data_dir, Path(tmp) / f"corpus{i}", fps=fps, holdout_s=holdout_s,
                                 progress=False)
                times.append(time.perf_counter() - t0)
    cfg = corpus.config
    hold = corpus.holdout_segments()
    return {
        "benchmark": "prepare",
        "data": str(data_dir),
        "recordings": [r.stem for r in corpus.recordings],
        "fps": fps,
        "holdout_s": holdout_s,
        "repeats": repeats,
        "time_s": min(times),
        "mean_time_s": sum(times) / len(times),
        "limit_s": LIMIT_S,
        "ok": min(times) < LIMIT_S,
        "threshold_cm": cfg["threshold_cm"],
        "threshold_method": cfg["threshold_method"],
        "frames_kept": cfg["frames_kept"],
        "seconds_kept": cfg["seconds_kept"],
        "n_segments": len(corpus.train_segments()),
        "arm_channels": int(len(corpus.channel_index)),
        "dropped_channels": cfg["dropped_channels"],
        "holdout_frames": [[s.start_frame, s.start_frame + s.n_frames - 1] for s in hold],
        "max_wrist_accel": corpus.max_wrist_accel,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=None, help=f"data folder (default {ZEGGS_DIR})")
    parser.add_argument("--holdout-s", type=float, default=20.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", metavar="OUT.json", default=None, help="also write the result")
    args = parser.parse_args(argv)
    r = run(data_dir=args.data, holdout_s=args.holdout_s, fps=args.fps, repeats=args.repeats)
    if "skipped" in r:
        print(f"prepare benchmark skipped: {r['skipped']}")
    else:
        print(f"prepare {', '.join(r['recordings'])} (hold-out {r['holdout_s']:g} s), best of "
              f"{r['repeats']}: {r['time_s']:.2f} s (mean {r['mean_time_s']:.2f} s)   "
              f"limit {r['limit_s']:.0f} s: {'ok' if r['ok'] else 'TOO SLOW'}")
        print(f"  threshold {r['threshold_cm']:.2f} cm ({r['threshold_method']}), kept "
              f"{r['frames_kept']} frames = {r['seconds_kept']:.2f} s in {r['n_segments']} segments, "
              f"{r['arm_channels']} arm channels ({len(r['dropped_channels'])} dropped), "
              f"hold-out frames {r['holdout_frames']}")
    if args.json:
        with atomic_open(args.json) as f:
            json.dump(r, f, indent=2)
    return 0 if r["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
