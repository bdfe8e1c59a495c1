"""Benchmark: 60 s of speech -> BVH end to end, the generation loop against its flop bound,
and batched generation of several utterances (the README's speed figures).

1. End to end: a 60 s speech WAV -> :func:`gesturegen.generation.generate` (prosody, labels,
   the default Gibbs steps per frame, smoothing, full skeleton) -> :func:`write_bvh`, median and
   spread over ``reps``; the real-time factor (speech seconds / compute seconds; goal >= 60x).
   The same run split into its stages (Praat, labels, the generation loop, decoding,
   smoothing, merging into the skeleton, writing) so the time per frame of the loop is known
   on its own, and where the rest goes.
2. The loop against its bound: :func:`gesturegen.models.chains.flops_per_frame` flops per
   frame, set against (a) this machine's float32 throughput for the Gibbs step's (1, V) x
   (V, F) mat-vec and (b) the time of exactly the loop's BLAS calls alone (same shapes, same
   ``out=`` buffers), both measured in this run (helpers of ``bench_model.py``).
3. Batching: 8 utterances (15 s slices of the speech) through
   :func:`gesturegen.generation.generate_many` with ``batch=True`` vs ``batch=False``, both in
   this process (``workers=1``; processes are ``bench_batch.py``'s).
4. Other Gibbs steps: the loop's time per frame at ``gibbs_steps`` 1, 10 and 30 beside the
   default 5 (one chain, the same labels); docs/model-selection.md, "Gibbs steps", has
   what they do to the motion.

Model: ``--model DIR``, else the shipped default model, else the result says ``skipped``.
Speech: ``--wav``, else the first 60 s of ``zeggs/067_Speech_2_x_1_0.wav`` in the data folder
(``$GESTUREGEN_DATA``), else
the repository's examples/hello.wav looped to 60 s.

    .venv/bin/python benchmarks/bench_generate.py [--model DIR] [--wav SPEECH.wav] [--reps 3] [--json OUT.json]

``run(...)`` returns the figures as a JSON-ready dict (used by ``benchmarks/run_all.py``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_model import _blas_only_frame_s, _matvec_gflops  # noqa: E402

from gesturegen._atomic import atomic_open  # noqa: E402
from gesturegen.audio.load import load_audio  # noqa: E402
from gesturegen.audio.prosody import ProsodyConfig, extract_prosody  # noqa: E402
from gesturegen.defaults import GIBBS_STEPS as DEFAULT_GIBBS_STEPS  # noqa: E402
from gesturegen.defaults import data_dir  # noqa: E402
from gesturegen.generation import (  # noqa: E402
    generate,
    generate_many,
    seed_frames,
    smooth_motion,
    speech_labels,
    wrist_position_fn,
)
from gesturegen.models import GestureModel  # noqa: E402
from gesturegen.models.chains import flops_per_frame  # noqa: E402
from gesturegen.motion.bvh import write_bvh  # noqa: E402
from gesturegen.motion.types import Motion  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ZEGGS_WAV = data_dir() / "zeggs" / "067_Speech_2_x_1_0.wav"
HELLO_WAV = REPO / "examples" / "hello.wav"
SECONDS = 60.0
GIBBS_STEPS = DEFAULT_GIBBS_STEPS
BATCH = 8
BATCH_SECONDS = 15.0
OTHER_STEPS = (1, 10, 30)
REALTIME_GOAL = 60.0


def emit(result: dict, text: str, json_path: str | None) -> int:
    """Print a benchmark's text and, with ``--json``, write its figures (atomically); exit code 0."""
    print(text)
    if json_path:
        with atomic_open(json_path) as f:
            json.dump(result, f, indent=2)
    return 0


def default_model_dir() -> Path | None:
    """The shipped default model's folder, or None when the package lacks it."""
    from gesturegen.defaults import default_model_path
    from gesturegen.errors import ModelError

    try:
        return Path(default_model_path())
    except ModelError:
        return None


def speech_samples(wav: str | Path | None = None, *, seconds: float = SECONDS) -> tuple[np.ndarray, int, str]:
    """``seconds`` of mono speech (float32) and its rate: the file given, ZEGGS, or hello.wav looped."""
    path = Path(wav) if wav is not None else (ZEGGS_WAV if ZEGGS_WAV.exists() else HELLO_WAV)
    samples, sr = load_audio(path)
    n = int(round(seconds * sr))
    looped = samples.shape[0] < n
    if looped:
        samples = np.tile(samples, -(-n // samples.shape[0]))
    what = f"{path.name}, first {seconds:g} s" + (" (looped)" if looped else "")
    return np.ascontiguousarray(samples[:n]), int(sr), what


def _spread(times: list[float]) -> dict:
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "reps": len(times)}


def _stages(model: GestureModel, samples: np.ndarray, sr: int, *, seed: int, out: Path) -> dict:
    """One end-to-end run timed stage by stage (the steps :func:`generate` takes): Praat, the
    labels (correlation draw and windows), the loop, decoding, smoothing, merging, writing."""
    space = model.arm_space
    cfg = ProsodyConfig.from_dict(model.corpus_config.get("prosody", {}))
    t0 = time.perf_counter()
    extract_prosody(samples, sr=sr, fps=model.fps, config=cfg)
    t1 = time.perf_counter()
    rng = np.random.default_rng(seed)
    label_rng, chain_rng = rng.spawn(2)
    labels = speech_labels(model, samples, sr=sr, rng=label_rng)       # Praat again, then the labels
    seed_z = seed_frames(model)
    t2 = time.perf_counter()
    z = model.generate_normalised(seed_z, labels, gibbs_steps=GIBBS_STEPS, rng=chain_rng)
    t3 = time.perf_counter()
    arms = space.decode(space.denormalise(z))
    t4 = time.perf_counter()
    wrist_fn = wrist_position_fn(space.skeleton, space.channel_index, space.neutral_pose, space.wrist_joints)
    arms = smooth_motion(arms, wrist_fn, fps=model.fps, threshold=space.max_wrist_accel)
    t5 = time.perf_counter()
    motion = Motion(space.skeleton, space.merge(arms), 1.0 / model.fps)
    t6 = time.perf_counter()
    write_bvh(out, motion)
    t7 = time.perf_counter()
    praat = t1 - t0
    return {"praat_s": praat, "labels_s": max(0.0, (t2 - t1) - praat), "generation_loop_s": t3 - t2,
            "decode_s": t4 - t3, "smoothing_s": t5 - t4, "merge_s": t6 - t5, "write_bvh_s": t7 - t6,
            "n_frames": int(labels.shape[0])}


def run(*, model: str | Path | None = None, wav: str | Path | None = None, seconds: float = SECONDS,
        reps: int = 3, batch: int = BATCH) -> dict:
    """Time speech -> BVH, the loop vs its bound, and batched generation; a JSON-ready dict."""
    model_dir = Path(model) if model is not None else default_model_dir()
    if model_dir is None:
        return {"benchmark": "generate", "skipped": "no model: the package has no default model yet; pass --model DIR"}
    gm = GestureModel.load(model_dir)
    samples, sr, source = speech_samples(wav, seconds=seconds)
    st = gm.stack
    result = {"benchmark": "generate", "model": str(model_dir), "speech": source, "speech_s": seconds,
              "sr": sr, "fps": gm.fps, "gibbs_steps": GIBBS_STEPS, "reps": reps,
              "sizes": {"crbm_visible": st.crbm.n_visible, "crbm_hidden": st.crbm.n_hidden,
                        "crbm_order": st.crbm.order, "fcrbm_hidden": st.fcrbm.n_hidden,
                        "factors": st.fcrbm.factors, "features": st.fcrbm.features,
                        "fcrbm_order": st.fcrbm.order, "labels": st.n_labels}}
    with tempfile.TemporaryDirectory(prefix="bench-generate-") as tmp:
        wav_path = Path(tmp) / "speech.wav"
        sf.write(wav_path, samples, sr, subtype="PCM_16")
        out = Path(tmp) / "speech.bvh"
        # 1. the real path, file to file
        e2e = []
        for r in range(reps):
            t0 = time.perf_counter()
            write_bvh(out, generate(gm, wav_path, seed=r, gibbs_steps=GIBBS_STEPS))
            e2e.append(time.perf_counter() - t0)
        result["end_to_end"] = _spread(e2e)
        result["realtime_factor"] = seconds / statistics.median(e2e)
        result["realtime_goal"] = REALTIME_GOAL
        result["meets_realtime_goal"] = result["realtime_factor"] >= REALTIME_GOAL
        stages = [_stages(gm, samples, sr, seed=r, out=out) for r in range(reps)]
        result["stages_median_s"] = {k: statistics.median(s[k] for s in stages)
                                     for k in stages[0] if k.endswith("_s")}
        n_frames = stages[0]["n_frames"]
        result["n_frames"] = n_frames

    # 2. the loop against its bound (same process, same shapes)
    loop_s = [s["generation_loop_s"] for s in stages]
    per_frame = statistics.median(loop_s) / n_frames
    flops = flops_per_frame(st, gibbs_steps=GIBBS_STEPS)
    gflops = _matvec_gflops(st, dtype=np.float32, reps=reps)
    blas = _blas_only_frame_s(st, batch=1, dtype=np.float32, reps=reps)
    bound = flops["total"] / (gflops * 1e9)
    result["per_frame"] = {
        "ms": per_frame * 1e3, "ms_min": min(loop_s) / n_frames * 1e3, "ms_max": max(loop_s) / n_frames * 1e3,
        "flops": flops,
        "matvec_gflops_float32": gflops,
        "flop_bound_ms": bound * 1e3,
        "ratio_to_flop_bound": per_frame / bound,
        "blas_calls_only_ms": blas * 1e3,
        "blas_calls_gflops": flops["total"] / blas / 1e9,
        "ratio_to_blas_calls": per_frame / blas,
        "loop_realtime_factor": 1.0 / (per_frame * gm.fps),
    }

    # 3. batching: B utterances of BATCH_SECONDS, chains batched or one after the other
    n = int(round(BATCH_SECONDS * sr))
    starts = np.linspace(0, max(0, samples.shape[0] - n), batch).astype(int)
    utts = [samples[s:s + n] for s in starts]
    seq, bat = [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        generate_many(gm, utts, sr=sr, gibbs_steps=GIBBS_STEPS, batch=False, workers=1)
        seq.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        generate_many(gm, utts, sr=sr, gibbs_steps=GIBBS_STEPS, batch=True, workers=1)
        bat.append(time.perf_counter() - t0)
    result["batched"] = {"utterances": batch, "seconds_each": BATCH_SECONDS,
                         "sequential": _spread(seq), "batched": _spread(bat),
                         "speedup": statistics.median(seq) / statistics.median(bat),
                         "realtime_factor_batched": batch * BATCH_SECONDS / statistics.median(bat)}

    # 4. the loop at other Gibbs steps (same labels, one chain)
    labels = speech_labels(gm, samples, sr=sr, rng=np.random.default_rng(0))
    seed_z = seed_frames(gm)
    steps = {}
    for k in OTHER_STEPS:
        times = []
        for r in range(reps):
            t0 = time.perf_counter()
            gm.generate_normalised(seed_z, labels, gibbs_steps=k, rng=r)
            times.append(time.perf_counter() - t0)
        ms = statistics.median(times) / labels.shape[0] * 1e3
        steps[str(k)] = {"ms_per_frame": ms, "loop_realtime_factor": 1e3 / (ms * gm.fps),
                         "mflop_per_frame": flops_per_frame(st, gibbs_steps=k)["total"] / 1e6}
    steps[str(GIBBS_STEPS)] = {"ms_per_frame": per_frame * 1e3, "loop_realtime_factor": 1.0 / (per_frame * gm.fps),
                               "mflop_per_frame": flops["total"] / 1e6}
    result["gibbs_steps_sweep"] = steps
    return result


def format_result(r: dict) -> str:
    if "skipped" in r:
        return f"generation benchmark skipped: {r['skipped']}"
    s, p, b = r["sizes"], r["per_frame"], r["batched"]
    e = r["end_to_end"]
    lines = [
        f"generation benchmark: {r['speech']} -> BVH, model {r['model']}",
        f"  sizes: CRBM {s['crbm_visible']}->{s['crbm_hidden']} (order {s['crbm_order']}), FCRBM "
        f"{s['crbm_hidden']}->{s['fcrbm_hidden']}, {s['factors']} factors, {s['features']} features "
        f"(order {s['fcrbm_order']}), {s['labels']} labels; {r['gibbs_steps']} Gibbs steps",
        f"  end to end {e['median_s']:.2f} s (min {e['min_s']:.2f}, max {e['max_s']:.2f}, n={e['reps']}) "
        f"-> {r['realtime_factor']:.0f}x real time (goal >= {r['realtime_goal']:.0f}x: "
        f"{'met' if r['meets_realtime_goal'] else 'NOT met'})",
        "  stages (median s): " + ", ".join(f"{k[:-2]} {v:.3f}" for k, v in r["stages_median_s"].items()),
        f"  generation loop {p['ms']:.3f} ms/frame (min {p['ms_min']:.3f}, max {p['ms_max']:.3f}); "
        f"{p['flops']['total'] / 1e6:.2f} MFLOP/frame",
        f"  float32 mat-vec {p['matvec_gflops_float32']:.1f} GFLOP/s -> bound {p['flop_bound_ms']:.3f} ms/frame, "
        f"measured / bound = {p['ratio_to_flop_bound']:.2f}",
        f"  the loop's BLAS calls alone {p['blas_calls_only_ms']:.3f} ms/frame ({p['blas_calls_gflops']:.1f} GFLOP/s), "
        f"measured / BLAS-only = {p['ratio_to_blas_calls']:.2f}",
        f"  {b['utterances']} x {b['seconds_each']:g} s: one after the other {b['sequential']['median_s']:.2f} s, "
        f"batched {b['batched']['median_s']:.2f} s -> {b['speedup']:.2f}x faster "
        f"({b['realtime_factor_batched']:.0f}x real time)",
        "  the loop at each number of Gibbs steps: " + ", ".join(
            f"{k} step{'s' if int(k) != 1 else ''} {v['ms_per_frame']:.3f} ms/frame "
            f"({v['loop_realtime_factor']:.0f}x real time)"
            for k, v in sorted(r["gibbs_steps_sweep"].items(), key=lambda kv: int(kv[0]))),
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model folder (default: the shipped default model)")
    ap.add_argument("--wav", help="speech (default: ZEGGS, else examples/hello.wav looped)")
    ap.add_argument("--seconds", type=float, default=SECONDS)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    r = run(model=args.model, wav=args.wav, seconds=args.seconds, reps=args.reps)
    return emit(r, format_result(r), args.json)


if __name__ == "__main__":
    sys.exit(main())
