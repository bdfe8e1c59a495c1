"""Benchmark: the objective evaluation's metric computation and ``evaluate`` itself.

Times, best of ``repeats``:

* ``fk_s``: wrist positions (forward kinematics of the wrist chains) of the 20 s ZEGGS
  held-out stretch (600 frames at 30 fps, 75 joints);
* ``clip_metrics_s``: every per-clip metric (synchrony over ±0.5 s of lags, beats, speed,
  acceleration, jerk, both Hellinger distances) of one 5 s clip, and ``whole_metrics_s`` of
  the whole 20 s stretch;
* ``frechet_s``: kinetic features of 40 clips and their Fréchet distance to 40 others;
* ``bootstrap_s``: a 2000-resample bootstrap interval over 40 clips;
* ``evaluate_baselines_s``: ``evaluate`` with no model (40 clips, every baseline condition,
  prosody of the held-out audio, report not written) on the prepared ZEGGS corpus;
* ``evaluate_model_s``: the same with the shipped default model, when it exists.

Real ZEGGS data from ``zeggs`` in the data folder, ``$GESTUREGEN_DATA`` (or ``--data DIR``);
without it the FK and evaluate timings are skipped and the metric timings use a synthetic
random-walk motion.

    .venv/bin/python benchmarks/bench_evaluate.py [--data DIR] [--repeats 3] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from gesturegen import defaults
from gesturegen._atomic import atomic_open
from gesturegen.evaluation import metrics as M
from gesturegen.evaluation import stats as S

ZEGGS_DIR = defaults.data_dir() / "zeggs"
FPS = 30.0
HOLDOUT_S = 20.0


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _clip_metrics(pos, ref, intensity):
    """One clip's metrics as evaluate computes them: the bins and the original's histograms
    (which evaluate computes once per clip for all conditions), then the clip's metrics."""
    from gesturegen.evaluation.heldout import clip_metrics, reference_histograms

    kw = {"fps": FPS, "speed_edges": M.histogram_edges(M.wrist_speed(ref, fps=FPS)),
          "accel_edges": M.histogram_edges(M.wrist_acceleration(ref, fps=FPS))}
    return clip_metrics(pos, reference_histograms(ref, **kw), intensity, **kw)


def run(*, data_dir: str | Path | None = None, repeats: int = 3, n_clips: int = 40) -> dict:
    """Time the metric pieces and ``evaluate``; a JSON-ready dict of seconds (best of ``repeats``)."""
    data_dir = Path(ZEGGS_DIR if data_dir is None else data_dir)
    rng = np.random.default_rng(0)
    out: dict = {"benchmark": "evaluate", "fps": FPS, "repeats": repeats, "n_clips": n_clips}
    n = int(HOLDOUT_S * FPS)
    have_data = data_dir.is_dir() and any(data_dir.glob("*.bvh"))
    if have_data:
        from gesturegen.audio.prosody import extract_prosody
        from gesturegen.motion.bvh import read_bvh

        bvh = sorted(data_dir.glob("*_Speech_*.bvh"))[0]
        motion = read_bvh(bvh)
        hold = motion.with_values(motion.values[-n:])
        out["fk_s"] = _best(lambda: M.wrist_positions(hold, ("RightHand", "LeftHand")), repeats)
        pos = M.wrist_positions(hold, ("RightHand", "LeftHand"))
        intensity = extract_prosody(bvh.with_suffix(".wav"), fps=FPS, n_frames=motion.n_frames).intensity_db[-n:]
        out["data"] = str(data_dir)
    else:
        pos = 100.0 + np.cumsum(rng.normal(0.0, 1.5, (n, 2, 3)), axis=0)
        intensity = 60.0 + 10.0 * rng.random(n)
        out["data"] = "synthetic random walk (no ZEGGS data)"
    other = pos[::-1].copy()
    clip = slice(100, 100 + int(5 * FPS))
    out["clip_metrics_s"] = _best(lambda: _clip_metrics(other[clip], pos[clip], intensity[clip]), repeats)
    out["whole_metrics_s"] = _best(lambda: _clip_metrics(other, pos, intensity), repeats)

    starts = rng.integers(0, n - 150, n_clips)

    def frechet():
        a = np.concatenate([M.kinetic_features(pos[s: s + 150], fps=FPS) for s in starts])
        b = np.concatenate([M.kinetic_features(other[s: s + 150], fps=FPS) for s in starts])
        return M.kinetic_frechet(b, a)

    out["frechet_s"] = _best(frechet, repeats)
    vals = rng.normal(size=n_clips)
    out["bootstrap_s"] = _best(lambda: S.bootstrap_ci(vals, n_boot=2000, seed=0), repeats)

    if have_data:
        from gesturegen.data.prepare import PrepareWarning, prepare
        from gesturegen.evaluation.evaluate import evaluate

        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore", PrepareWarning)
            corpus = prepare(data_dir, Path(tmp) / "corpus", fps=FPS, holdout_s=HOLDOUT_S, progress=False)
            out["evaluate_baselines_s"] = _best(
                lambda: evaluate(corpus, None, n_clips=n_clips, seed=0, progress=False), repeats)
            from gesturegen.errors import ModelError
            from gesturegen.models import GestureModel

            try:
                from gesturegen.defaults import default_model_path
                model = GestureModel.load(default_model_path())
            except (ImportError, ModelError):
                model = None
            if model is not None:
                t0 = time.perf_counter()
                res = evaluate(corpus, model, n_clips=n_clips, seed=0, progress=False)
                out["evaluate_model_s"] = time.perf_counter() - t0
                out["generated_whole"] = {k: res["whole"][0]["conditions"]["generated"][k]
                                          for k in ("sync_r", "speed_std_cm_s", "hellinger_speed")}
            else:
                out["evaluate_model_s"] = None
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=None, help=f"data folder (default {ZEGGS_DIR})")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--clips", type=int, default=40)
    parser.add_argument("--json", metavar="OUT.json", default=None, help="also write the result")
    args = parser.parse_args(argv)
    r = run(data_dir=args.data, repeats=args.repeats, n_clips=args.clips)
    print(f"evaluation benchmark ({r['data']}), best of {r['repeats']}:")
    for k, v in r.items():
        if k.endswith("_s"):
            print(f"  {k:22s} " + ("skipped (no default model)" if v is None else f"{v * 1e3:10.2f} ms"))
    if args.json:
        with atomic_open(args.json) as f:
            json.dump(r, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
