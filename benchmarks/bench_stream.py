"""Benchmark: live generation with :class:`gesturegen.generation.GestureStream`.

60 s of speech pushed in pieces of ``--chunk-ms`` (default 100 ms, as a microphone callback
might deliver them): the compute time of each push (median, 99th percentile, largest), the
share of the speech's duration they take, the compute per frame beside the offline loop's
per frame (the same chains in one call, measured in this run), and the stream's delay (how far past a frame's time
the audio must reach before the frame leaves). A frame's latency is at most the delay, plus one
piece (the wait for the push that brings the audio it needs), plus that push's compute time.

Model: ``--model DIR``, else the shipped default model, else the result says ``skipped``.
Speech: as ``bench_generate.py`` (ZEGGS, else examples/hello.wav looped).

    .venv/bin/python benchmarks/bench_stream.py [--model DIR] [--wav SPEECH.wav] [--chunk-ms 100]
                                                [--gibbs-steps K] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_generate import SECONDS, default_model_dir, emit, speech_samples  # noqa: E402

from gesturegen.defaults import GIBBS_STEPS  # noqa: E402
from gesturegen.generation import GestureStream, seed_frames  # noqa: E402
from gesturegen.models import GestureModel  # noqa: E402
from gesturegen.models.chains import run_chains  # noqa: E402

CHUNK_MS = 100.0
GOAL_MS_PER_FRAME = 1.0      # compute per frame, everything the stream does


def run(*, model: str | Path | None = None, wav: str | Path | None = None, seconds: float = SECONDS,
        chunk_ms: float = CHUNK_MS, gibbs_steps: int = GIBBS_STEPS) -> dict:
    """Time every push of a stream over ``seconds`` of speech; a JSON-ready dict."""
    model_dir = Path(model) if model is not None else default_model_dir()
    if model_dir is None:
        return {"benchmark": "stream", "skipped": "no model: pass --model DIR"}
    gm = GestureModel.load(model_dir)
    samples, sr, source = speech_samples(wav, seconds=seconds)
    step = max(1, int(round(chunk_ms / 1e3 * sr)))
    stream = GestureStream(gm, sr=sr, seed=0, gibbs_steps=gibbs_steps)
    times, frames = [], 0
    t_all = time.perf_counter()
    for a in range(0, samples.shape[0], step):
        t0 = time.perf_counter()
        frames += stream.push(samples[a:a + step]).shape[0]
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    frames += stream.close().shape[0]
    close_s = time.perf_counter() - t0
    total = time.perf_counter() - t_all
    ms = np.asarray(times) * 1e3
    # the offline loop's cost per frame in this run, the reference: the same chain settings as
    # the stream's, all frames in one call
    labels = np.random.default_rng(0).random((1, frames, gm.n_labels))
    t0 = time.perf_counter()
    run_chains(gm.stack, seed_frames(gm)[None], labels, gibbs_steps=gibbs_steps, rngs=[np.random.default_rng(0)],
               dtype=np.dtype("float32"), init_noise=0.01, mean_field_last=False)
    loop_ms = (time.perf_counter() - t0) / frames * 1e3
    compute_ms = (ms.sum() + close_s * 1e3) / frames
    return {"compute_ms_per_frame": compute_ms, "offline_loop_ms_per_frame": loop_ms,
            "compute_over_offline_loop": compute_ms / loop_ms, "goal_ms_per_frame": GOAL_MS_PER_FRAME,
            "load_average": list(os.getloadavg()),
            "benchmark": "stream", "model": str(model_dir), "speech": source, "speech_s": seconds,
            "chunk_ms": step / sr * 1e3, "gibbs_steps": gibbs_steps, "pushes": len(times), "frames": frames,
            "fps": gm.fps,
            "push_ms": {"median": float(np.median(ms)), "mean": float(ms.mean()), "min": float(ms.min()),
                        "p99": float(np.percentile(ms, 99)), "max": float(ms.max())},
            "close_ms": close_s * 1e3, "total_s": total,
            "share_of_real_time": float((ms.sum() / 1e3 + close_s) / seconds),
            "delay_s": stream.delay_s,
            # a frame waits for the push that brings the audio it needs, then for that push's compute
            "latency_s_max": stream.delay_s + step / sr + float(ms.max()) / 1e3}


def format_result(r: dict) -> str:
    if "skipped" in r:
        return f"stream benchmark skipped: {r['skipped']}"
    p = r["push_ms"]
    return "\n".join([
        f"stream benchmark: {r['speech']}, pushed in {r['chunk_ms']:.0f} ms pieces, {r['gibbs_steps']} Gibbs steps, "
        f"model {r['model']}",
        f"  {r['pushes']} pushes -> {r['frames']} frames in {r['total_s']:.2f} s",
        f"  compute per push: median {p['median']:.1f} ms, mean {p['mean']:.1f} ms, 99th percentile {p['p99']:.1f} ms, "
        f"largest {p['max']:.1f} ms; close {r['close_ms']:.1f} ms; in all {100 * r['share_of_real_time']:.1f} % "
        f"of the speech's duration",
        f"  compute per frame {r['compute_ms_per_frame']:.3f} ms (goal <= {r['goal_ms_per_frame']:g} ms) against "
        f"the offline loop's {r['offline_loop_ms_per_frame']:.3f} ms in this run "
        f"({r['compute_over_offline_loop']:.2f}x); "
        f"load {r['load_average'][0]:.1f}",
        f"  delay {1e3 * r['delay_s']:.0f} ms + one piece + the largest push's compute -> a frame leaves at most "
        f"{1e3 * r['latency_s_max']:.0f} ms after its time",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model folder (default: the shipped default model)")
    ap.add_argument("--wav", help="speech (default: ZEGGS, else examples/hello.wav looped)")
    ap.add_argument("--seconds", type=float, default=SECONDS)
    ap.add_argument("--chunk-ms", type=float, default=CHUNK_MS)
    ap.add_argument("--gibbs-steps", type=int, default=GIBBS_STEPS, help="top-layer Gibbs steps per frame")
    ap.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    r = run(model=args.model, wav=args.wav, seconds=args.seconds, chunk_ms=args.chunk_ms, gibbs_steps=args.gibbs_steps)
    return emit(r, format_result(r), args.json)


if __name__ == "__main__":
    sys.exit(main())
