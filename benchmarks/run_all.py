"""Every benchmark in one process, one table and one results.json (``make bench``).

Steps (each module's importable function; peers timed in the same run):

* BVH read vs ``bvhio.readAsHierarchy`` and ``bvhio.readAsBvh``, write vs ``bvhio.writeBvh``,
  world positions and wrist-only FK (``bench_bvh.run_benchmark``);
* 60 s of the 75-joint motion written as glTF (GLB and .gltf) (``bench_gltf.run_benchmark``);
* 60 s of that motion retargeted onto each built-in profile, and written as GLB on it
  (``bench_retarget.run_benchmark``);
* prosody of 60 s vs the per-timestamp parselmouth query loop (``bench_prosody.run``);
* corpus preparation of ZEGGS (``bench_prepare.run``);
* training with the default config on the ZEGGS training split (here, one run; ``--quick``
  skips it), whose model also stands in for generation when no default model is shipped;
* training 60 + 60 epochs alone and beside one CPU-bound process, with one BLAS thread and
  with OpenBLAS's default threads (``bench_train_load.run``; ``--quick`` skips it);
* the generation loop vs its flop bound, float32/float64, batched (``bench_model.run``);
* speech -> BVH end to end, real-time factor, batched ``generate_many`` (``bench_generate.run``);
* 64 files of 15 s: one by one, on all cores, through a local 2-worker Dask cluster (byte
  identity, a worker killed midway) (``bench_batch.run``);
* live generation, speech pushed in 100 ms pieces: compute per push and per frame beside the
  offline loop's, and delay (``bench_stream.run``);
* ``gesturegen serve`` at real-time pace: latency at 1 and 20 connections, worker processes vs
  threads, and a 10-minute soak with misbehaving clients (server memory); ``--quick``: 8 s per
  connection, no soak (``bench_serve.run``);
* smoothing 60 s and a 10 s three-panel video (``bench_smoothing.run_benchmark``);
* evaluation metrics and ``evaluate`` (``bench_evaluate.run``);
* with ``--long``: 30 minutes of speech, peak RSS and time (``bench_long_input.run``).

Modules that report the best of their repetitions are called ``--reps`` times with one
repetition each, so every row has a median and a spread (min..max over the calls). Steps
whose data (the data folder, ``$GESTUREGEN_DATA``) is missing are skipped with a note. The
machine (CPU model, cores, load average, library versions, BLAS) goes into results.json with
every raw result.

    .venv/bin/python benchmarks/run_all.py --out out/bench [--quick] [--long] [--reps 3] [--model DIR]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_batch  # noqa: E402
import bench_bvh  # noqa: E402
import bench_evaluate  # noqa: E402
import bench_generate  # noqa: E402
import bench_gltf  # noqa: E402
import bench_long_input  # noqa: E402
import bench_model  # noqa: E402
import bench_prepare  # noqa: E402
import bench_prosody  # noqa: E402
import bench_retarget  # noqa: E402
import bench_serve  # noqa: E402
import bench_smoothing  # noqa: E402
import bench_stream  # noqa: E402
import bench_train_load  # noqa: E402

from gesturegen._atomic import atomic_open  # noqa: E402
from gesturegen.defaults import data_dir  # noqa: E402

ZEGGS_DIR = data_dir() / "zeggs"
ZEGGS_BVH = ZEGGS_DIR / "067_Speech_2_x_1_0.bvh"


# ---------------------------------------------------------------------------- machine
def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def _cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def _blas_info() -> list[dict] | dict:
    try:
        from threadpoolctl import threadpool_info

        return [{k: d.get(k) for k in ("internal_api", "version", "num_threads", "threading_layer",
                                       "architecture", "filepath")} for d in threadpool_info()]
    except ImportError:
        cfg = np.show_config(mode="dicts")
        return cfg.get("Build Dependencies", {}).get("blas", {})


def machine() -> dict:
    """Platform, CPU, cores, load, library versions and BLAS of this run."""
    import scipy

    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "versions": {"gesturegen": _version("gesturegen"), "numpy": np.__version__, "scipy": scipy.__version__,
                     "praat-parselmouth": _version("praat-parselmouth"), "soundfile": _version("soundfile"),
                     "bvhio": _version("bvhio"), "threadpoolctl": _version("threadpoolctl")},
        "blas": _blas_info(),
        "thread_env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
    }


# ---------------------------------------------------------------------------- helpers
def _row(step: str, times: list[float] | None = None, *, median: float | None = None,
         spread: tuple[float, float] | None = None, n: int | None = None, unit: str = "s",
         peer: str | None = None, peer_median: float | None = None, note: str = "") -> dict:
    """One table row: ours (median and min..max) and, where one exists, the peer and peer/ours."""
    if times is not None:
        median, spread, n = statistics.median(times), (min(times), max(times)), len(times)
    ratio = None if peer_median is None or not median else peer_median / median
    return {"step": step, "median_s": median, "spread_s": spread, "n": n, "peer": peer,
            "peer_median_s": peer_median, "ratio_peer_over_ours": ratio, "note": note}


def _repeat(fn, reps: int) -> list[dict]:
    """``reps`` separate calls of a benchmark that reports the best of its own repetitions."""
    return [fn() for _ in range(reps)]


def _collect(results: list[dict], *path) -> list[float]:
    out = []
    for r in results:
        v = r
        for k in path:
            v = v[k]
        out.append(v)
    return out


def _time(fn, reps: int) -> list[float]:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


# ---------------------------------------------------------------------------- steps
def step_bvh(reps: int) -> tuple[dict, list[dict]]:
    r = bench_bvh.run_benchmark(repeats=max(reps, 5), peer_repeats=reps)
    if "skipped" in r:
        return r, []
    t = r["timings"]
    rows = []

    def from_timing(name, key, **kw):
        x = t[key]
        return _row(name, median=x["median_s"], spread=(x["min_s"], x["max_s"]), n=x["repeats"], **kw)

    peer = t.get("bvhio.readAsHierarchy")
    frames = f"{r['n_frames']} frames x {r['n_channels']} ch"
    rows.append(from_timing(f"BVH read ({frames})", "read_bvh", peer="bvhio.readAsHierarchy",
                            peer_median=None if peer is None else peer["median_s"]))
    extra = {}
    try:
        import bvhio
    except ImportError:
        bvhio = None
    if bvhio is not None:
        path = str(r["file"])
        raw = _time(lambda: bvhio.readAsBvh(path), reps)
        container = bvhio.readAsBvh(path)
        with tempfile.TemporaryDirectory() as tmp:
            wr = _time(lambda: bvhio.writeBvh(str(Path(tmp) / "peer.bvh"), container), reps)
        extra = {"bvhio.readAsBvh": raw, "bvhio.writeBvh": wr}
        rows.append(from_timing("BVH read vs raw parse", "read_bvh", peer="bvhio.readAsBvh",
                                peer_median=statistics.median(raw)))
    rows.append(from_timing("BVH write", "write_bvh", peer="bvhio.writeBvh" if extra else None,
                            peer_median=statistics.median(extra["bvhio.writeBvh"]) if extra else None))
    rows.append(from_timing("world positions, all joints", "world_positions"))
    rows.append(from_timing("wrist-only FK", "joint_positions_wrists"))
    r["peer_times_run_all"] = extra
    return r, rows


def step_gltf(reps: int) -> tuple[dict, list[dict]]:
    r = bench_gltf.run_benchmark(repeats=max(reps, 9))
    if "skipped" in r:
        return r, []
    rows = []
    for name, key in (("glTF write, GLB", "write_glb"), ("glTF write, .gltf", "write_gltf")):
        x = r["timings"][key]
        rows.append(_row(f"{name} ({r['n_frames']} frames x {r['n_joints']} joints)", median=x["median_s"],
                         spread=(x["min_s"], x["max_s"]), n=x["repeats"],
                         note=f"target < {r['targets']['write_glb_s'] * 1e3:.0f} ms" if key == "write_glb" else ""))
    return r, rows


def step_retarget(reps: int) -> tuple[dict, list[dict]]:
    r = bench_retarget.run_benchmark(repeats=max(reps, 9))
    if "skipped" in r:
        return r, []
    rows = []
    for key, x in r["timings"].items():
        name, measure = key.split("/")
        label = {"retarget": "retarget", "write_glb": "GLB write on", "retarget+glb": "retarget + GLB onto"}[measure]
        limit = {"retarget": r["targets"]["retarget_s"], "write_glb": r["targets"]["write_glb_s"]}.get(measure)
        rows.append(_row(f"{label} {name} ({r['n_frames']} frames, {r['target_joints'][name]} joints)",
                         median=x["median_s"], spread=(x["min_s"], x["max_s"]), n=x["repeats"],
                         note=f"target < {limit * 1e3:.0f} ms" if limit else ""))
    return r, rows


def step_prosody(reps: int) -> tuple[dict, list[dict]]:
    rs = _repeat(lambda: bench_prosody.run(repeats=1), max(reps, 3))
    note = f"{rs[0]['audio']}; voicing agrees {100 * rs[0]['voicing_agree']:.1f} %"
    rows = [
        _row(f"prosody {rs[0]['duration_s']:.0f} s -> {rs[0]['n_frames']} frames", _collect(rs, "time_s"),
             peer="parselmouth per-timestamp loop", peer_median=statistics.median(_collect(rs, "loop_time_s")),
             note=note),
        _row("prosody: sampling at frame times only", _collect(rs, "sampling_s"),
             peer="get_value loop", peer_median=statistics.median(_collect(rs, "loop_sampling_s"))),
    ]
    return {"calls": rs}, rows


def step_prepare(reps: int) -> tuple[dict, list[dict]]:
    rs = _repeat(lambda: bench_prepare.run(repeats=1), reps)
    if "skipped" in rs[0]:
        return rs[0], []
    note = f"{rs[0]['frames_kept']} frames kept in {rs[0]['n_segments']} segments"
    return {"calls": rs}, [_row("prepare ZEGGS corpus", _collect(rs, "time_s"), note=note)]


def step_train(corpus_dir: Path, model_dir: Path) -> tuple[dict, list[dict]]:
    """Train the default config once on the prepared ZEGGS corpus (minutes) and save it."""
    from gesturegen.data.corpus import Corpus
    from gesturegen.models import TrainConfig, train

    corpus = Corpus.load(corpus_dir)
    cfg = TrainConfig()
    t0 = time.perf_counter()
    model = train(corpus, cfg, seed=0, progress=False)
    secs = time.perf_counter() - t0
    model.save(model_dir)
    tr = model.training
    r = {"seconds": secs, "config": cfg.to_dict(), "crbm_frames": tr.get("crbm_frames"),
         "fcrbm_frames": tr.get("fcrbm_frames"), "crbm_epochs": cfg.crbm.epochs, "fcrbm_epochs": cfg.fcrbm.epochs,
         "crbm_final_recon_error": (tr.get("crbm_recon_error") or [None])[-1],
         "fcrbm_final_recon_error": (tr.get("fcrbm_recon_error") or [None])[-1]}
    note = (f"CRBM {cfg.crbm.epochs} + FCRBM {cfg.fcrbm.epochs} epochs on {r['crbm_frames']} frames; "
            "one run")
    return r, [_row("train, default config, ZEGGS split", [secs], note=note)]


def step_model(corpus_dir: Path | None, model_dir: Path | None, reps: int) -> tuple[dict, list[dict]]:
    r = bench_model.run(corpus_dir, model_dir=model_dir, do_train=False, reps=reps)
    g = r["generation"]
    rows = []
    for dt in ("float32", "float64"):
        d = g[dt]
        rows.append(_row(f"stack.generate 60 s, {dt}",
                         median=d["seconds_60s"], spread=tuple(d["seconds_spread"]), n=reps,
                         note=f"{d['per_frame_ms']:.3f} ms/frame = {d['ratio_to_flop_bound']:.2f}x the flop "
                              f"bound, {d['ratio_to_blas_calls']:.2f}x its BLAS calls alone"))
    b = g["batched"]
    rows.append(_row(f"loop: {b['B']} x 60 s batched chains", median=b["batched_s"], n=reps,
                     peer="one after the other", peer_median=b["sequential_s"], note="best of reps"))
    return r, rows


def step_generate(model_dir: Path | None, reps: int) -> tuple[dict, list[dict]]:
    r = bench_generate.run(model=model_dir, reps=reps)
    if "skipped" in r:
        return r, []
    e, p, b = r["end_to_end"], r["per_frame"], r["batched"]
    rows = [
        _row("speech 60 s -> BVH end to end", median=e["median_s"], spread=(e["min_s"], e["max_s"]), n=e["reps"],
             note=f"{r['realtime_factor']:.0f}x real time (goal >= {r['realtime_goal']:.0f}x)"),
        _row("  where the time goes (stages, median)", median=sum(r["stages_median_s"].values()), n=r["reps"],
             note=", ".join(f"{k[:-2].replace('_', ' ')} {1e3 * v:.0f} ms" for k, v in r["stages_median_s"].items())),
        _row("  generation loop per frame", median=p["ms"] / 1e3, spread=(p["ms_min"] / 1e3, p["ms_max"] / 1e3),
             n=r["reps"], peer="flop bound at mat-vec peak", peer_median=p["flop_bound_ms"] / 1e3,
             note=f"{p['ratio_to_flop_bound']:.2f}x the bound: {p['flops']['total'] / 1e6:.1f} MFLOP at "
                  f"{p['matvec_gflops_float32']:.1f} GFLOP/s; BLAS calls alone {p['blas_calls_only_ms']:.3f} ms "
                  f"({p['ratio_to_blas_calls']:.2f}x)"),
        _row(f"generate_many {b['utterances']} x {b['seconds_each']:g} s, batched",
             median=b["batched"]["median_s"], spread=(b["batched"]["min_s"], b["batched"]["max_s"]),
             n=b["batched"]["reps"], peer="batch=False", peer_median=b["sequential"]["median_s"]),
    ]
    for k, v in sorted(r["gibbs_steps_sweep"].items(), key=lambda kv: int(kv[0])):
        if int(k) != r["gibbs_steps"]:
            name = f"  loop per frame, {k} Gibbs step{'s' if int(k) != 1 else ''}"
            rows.append(_row(name, median=v["ms_per_frame"] / 1e3, n=r["reps"],
                             note=f"{v['loop_realtime_factor']:.0f}x real time; the motion at other step "
                                  "counts: docs/model-selection.md, \"Gibbs steps per frame\""))
    return r, rows


def step_train_load(corpus_dir: Path) -> tuple[dict, list[dict]]:
    r = bench_train_load.run(corpus_dir=corpus_dir)
    if "skipped" in r:
        return r, []
    rows = []
    for key, what in (("one_thread", "one BLAS thread"), ("blas_default", "OpenBLAS default threads")):
        x = r[key]
        rows.append(_row(f"train 60+60 beside a busy process, {what}", [x["beside_competitor_s"]],
                         peer="alone", peer_median=x["alone_s"],
                         note=f"{x['ratio']:.2f}x the time alone" + (" (goal <= 2x)" if key == "one_thread" else "")))
    return r, rows


def step_batch(model_dir: Path | None) -> tuple[dict, list[dict]]:
    r = bench_batch.run(model=model_dir)
    if "skipped" in r:
        return r, []
    one, many = r["one_by_one"], r["all_cores"]
    rows = [_row(f"{r['files']} x {r['seconds_each']:g} s -> BVH, all cores", [many["seconds"]],
                 peer="one by one", peer_median=one["seconds"],
                 note=f"{many['realtime_factor']:.0f}x real time (goal >= {r['goal_realtime']:.0f}x), one by one "
                      f"{one['realtime_factor']:.0f}x")]
    c = r.get("cluster", {})
    for name in ("plain", "one_worker_killed"):
        if name in c:
            x = c[name]
            rows.append(_row(f"  local Dask cluster, 2 workers{', one killed' if name != 'plain' else ''}",
                             [x["seconds"]], note=f"{x['files']} files, byte-identical to all cores: "
                                                  f"{x['byte_identical_to_local']}, each written once: "
                                                  f"{x['written_once']}"))
    return r, rows


def step_stream(model_dir: Path | None) -> tuple[dict, list[dict]]:
    r = bench_stream.run(model=model_dir)
    if "skipped" in r:
        return r, []
    p = r["push_ms"]
    return r, [_row(f"live stream 60 s, {r['chunk_ms']:.0f} ms pushes", median=p["median"] / 1e3,
                    spread=(p["min"] / 1e3, p["max"] / 1e3), n=r["pushes"],
                    note=f"per push; {100 * r['share_of_real_time']:.1f} % of real time in all; delay "
                         f"{1e3 * r['delay_s']:.0f} ms, a frame out at most {1e3 * r['latency_s_max']:.0f} ms "
                         "after its time"),
               _row("  live stream compute per frame", median=r["compute_ms_per_frame"] / 1e3,
                    peer="offline loop per frame", peer_median=r["offline_loop_ms_per_frame"] / 1e3,
                    note=f"{r['compute_over_offline_loop']:.2f}x the offline loop (goal <= 1 ms)")]


def step_serve(quick: bool, model_dir: Path | None) -> tuple[dict, list[dict]]:
    r = bench_serve.run(quick=quick, model=model_dir)
    if "skipped" in r:
        return r, []
    rows = []
    for name, p in r["phases"].items():
        if name == "soak":
            rs = p["rss_mb"]
            rows.append(_row(f"serve soak {p['soak_s'] / 60:.0f} min, {p['connections']}+{bench_serve.N_BAD} bad",
                             median=p["server"]["latency"]["median_s"], n=p["utterances"],
                             note=f"{p['utterances_complete']}/{p['utterances']} utterances complete, bad clients "
                                  f"closed as expected: {p['misbehaving_ok']}; RSS {rs['first']:.0f} -> "
                                  f"{rs['last']:.0f} MB ({rs['slope_mb_per_min']:+.2f} MB/min)"))
            continue
        rows.append(_row(f"serve latency, {p['connections']} conn. ({p['host']})", median=p["latency_median_s"],
                         n=p["connections"],
                         note=f"p99 {1e3 * p['latency_p99_s']:.0f} ms, max {1e3 * p['latency_max_s']:.0f} ms; "
                              f"{100 * p['share_of_real_time']:.1f} % of "
                              f"real time per stream; load {p['load_average'][0]:.1f}"))
    return r, rows


def step_smoothing(reps: int) -> tuple[dict, list[dict]]:
    rs = _repeat(lambda: bench_smoothing.run_benchmark(repeats=1), reps)
    n = rs[0]["n_frames"]
    rows = [_row(f"smoothing {n} frames (real motion)", _collect(rs, "smooth_real", "seconds")),
            _row(f"smoothing {n} frames (spike every 15)", _collect(rs, "smooth_spiky", "seconds"),
                 note=f"{rs[0]['smooth_spiky']['spike_frames']} spike frames"),
            _row("render 10 s, 3 panels, MP4", _collect(rs, "render_10s_3_panels", "seconds"))]
    return {"calls": rs}, rows


def step_evaluate(reps: int) -> tuple[dict, list[dict]]:
    rs = [bench_evaluate.run(repeats=1) for _ in range(reps)]
    rows = []
    labels = {"fk_s": "eval: wrist FK of 20 s", "clip_metrics_s": "eval: metrics of one 5 s clip",
              "whole_metrics_s": "eval: metrics of 20 s", "frechet_s": "eval: Fréchet of 40 clips",
              "bootstrap_s": "eval: bootstrap 2000 x 40", "evaluate_baselines_s": "evaluate, baselines only",
              "evaluate_model_s": "evaluate with the default model"}
    for key, name in labels.items():
        vals = [r.get(key) for r in rs if r.get(key) is not None]
        if vals:
            rows.append(_row(name, vals, note=rs[0]["data"] if key == "fk_s" else ""))
    return {"calls": rs}, rows


def step_long(model_dir: Path | None) -> tuple[dict, list[dict]]:
    r = bench_long_input.run(model=model_dir)
    if "skipped" in r:
        return r, []
    rows = [_row(f"long input {x['minutes']:g} min -> BVH", [x["total_s"]],
                 note=f"peak RSS {x['peak_rss_mb']:.0f} MB, {x['realtime_factor']:.0f}x real time")
            for x in r["runs"]]
    return r, rows


# ---------------------------------------------------------------------------- table
def _fmt_s(x: float | None) -> str:
    if x is None:
        return ""
    if x >= 1.0:
        return f"{x:.2f} s"
    if x >= 1e-3:
        return f"{x * 1e3:.1f} ms"
    return f"{x * 1e6:.0f} us"


def format_table(rows: list[dict], notes: list[str]) -> str:
    head = (f"{'step':44} {'ours (median)':>13} {'spread (min..max)':>21} {'n':>3}  "
            f"{'peer':30} {'peer':>9} {'peer/ours':>9}  note")
    lines = [head, "-" * len(head)]
    for r in rows:
        spread = "" if r["spread_s"] is None else f"{_fmt_s(r['spread_s'][0])}..{_fmt_s(r['spread_s'][1])}"
        ratio = "" if r["ratio_peer_over_ours"] is None else f"{r['ratio_peer_over_ours']:.2f}"
        lines.append(f"{r['step'][:44]:44} {_fmt_s(r['median_s']):>13} {spread:>21} {r['n'] or '':>3}  "
                     f"{(r['peer'] or '')[:30]:30} {_fmt_s(r['peer_median_s']):>9} {ratio:>9}  {r['note']}")
    lines += [f"note: {n}" for n in notes]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- main
def run_all(out_dir: Path, *, quick: bool = False, long: bool = False, reps: int = 3,
            model: Path | None = None) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    results = {"machine": machine(), "args": {"quick": quick, "long": long, "reps": reps,
                                              "model": None if model is None else str(model)},
               "steps": {}, "table": [], "notes": [], "errors": {}}
    notes, rows = results["notes"], results["table"]
    have_zeggs = ZEGGS_BVH.exists()
    if not have_zeggs:
        notes.append(f"no ZEGGS data at {ZEGGS_DIR}: BVH and prepare skipped, training skipped, "
                     "prosody/smoothing/evaluate/model use synthetic stand-ins")
    if model is None:
        model = bench_generate.default_model_dir()
        if model is not None:
            notes.append(f"generation uses the shipped default model {model}")
    else:
        notes.append(f"generation uses --model {model}")

    def do(name, fn, *a):
        print(f"[{time.time() - started:6.0f} s] {name} ...", file=sys.stderr, flush=True)
        try:
            raw, new_rows = fn(*a)
        except Exception as exc:  # a failing benchmark is reported, the others still run
            results["errors"][name] = traceback.format_exc()
            notes.append(f"{name} FAILED: {type(exc).__name__}: {exc}")
            return None
        results["steps"][name] = raw
        if isinstance(raw, dict) and "skipped" in raw:
            notes.append(f"{name} skipped: {raw['skipped']}")
        rows.extend(new_rows)
        return raw

    with tempfile.TemporaryDirectory(prefix="bench-all-") as tmp:
        tmp = Path(tmp)
        do("bvh", step_bvh, reps)
        do("gltf", step_gltf, reps)
        do("retarget", step_retarget, reps)
        do("prosody", step_prosody, reps)
        do("prepare", step_prepare, reps)
        corpus_dir = None
        if have_zeggs:
            from gesturegen.data.prepare import PrepareWarning, prepare

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PrepareWarning)
                prepare(ZEGGS_DIR, tmp / "corpus", holdout_s=20.0, progress=False)
            corpus_dir = tmp / "corpus"
        trained = None
        if quick:
            notes.append("--quick: training skipped")
        elif corpus_dir is None:
            notes.append("training skipped: needs the ZEGGS data")
        elif do("train", step_train, corpus_dir, tmp / "trained") is not None:
            trained = tmp / "trained"
        if not quick and corpus_dir is not None:
            do("train_load", step_train_load, corpus_dir)
        if model is None and trained is not None:
            model = trained
            notes.append("no default model shipped: generation uses the model trained in this run")
        do("model", step_model, corpus_dir, model, reps)
        do("generate", step_generate, model, reps)
        do("batch", step_batch, model)
        do("stream", step_stream, model)
        do("serve", step_serve, quick, model)
        do("smoothing", step_smoothing, reps)
        do("evaluate", step_evaluate, reps)
        if long:
            do("long_input", step_long, model)
    results["machine"]["load_average_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    results["wall_s"] = time.time() - started
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench"), help="folder for results.json and table.txt")
    ap.add_argument("--quick", action="store_true", help="skip training (minutes)")
    ap.add_argument("--long", action="store_true", help="also generate 30 minutes of speech (minutes)")
    ap.add_argument("--reps", type=int, default=3, help="repetitions per step (default 3)")
    ap.add_argument("--model", type=Path, help="model for the generation steps (default: the shipped one)")
    args = ap.parse_args(argv)
    if args.reps < 1:
        ap.error("--reps must be at least 1")
    res = run_all(args.out, quick=args.quick, long=args.long, reps=args.reps, model=args.model)
    m = res["machine"]
    text = (f"gesturegen benchmarks on {m['cpu_model']} ({m['cpus_usable']} usable cores, load "
            f"{m['load_average'][0]:.1f} at start, {res['machine']['load_average_end'][0]:.1f} at end), "
            f"numpy {m['versions']['numpy']}, {res['wall_s']:.0f} s\n" + format_table(res["table"], res["notes"]))
    print(text)
    with atomic_open(args.out / "results.json") as f:
        json.dump(res, f, indent=2, default=float)
    with atomic_open(args.out / "table.txt") as f:
        f.write(text + "\n")
    print(f"wrote {args.out / 'results.json'} and {args.out / 'table.txt'}")
    return 1 if res["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
