"""Benchmark: many files at once, on this machine's cores and through a local Dask cluster.

64 speech files of 15 s (slices of the ZEGGS speech, else examples/hello.wav looped), speech ->
BVH files, measured in one run:

1. one by one: :func:`gesturegen.generation.generate` + :func:`write_bvh` per file, in this process;
2. all cores: :func:`gesturegen.generation.files.generate_files` (batches of 16, their files'
   stages and their chains over one worker process per core), what ``gesturegen generate *.wav
   -o dir/`` runs (benchmarks/bench_workers.py sets 1 against 2 processes);
3. a local Dask cluster of 2 worker processes (one thread each): the same batches through
   :func:`gesturegen.generation.cluster.generate_files_on_cluster`; its files are compared byte
   for byte with run 2's;
4. the same again, killing one busy worker when the first batch comes back: every file must
   still arrive, written once, byte-identical.

Real-time factors are speech seconds over wall seconds (aggregate). The load average is
recorded: other processes on the machine slow every run alike, not the ratios between them.

    .venv/bin/python benchmarks/bench_batch.py [--model DIR] [--files 64] [--seconds 15] [--no-cluster] [--json OUT]
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import soundfile as sf

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_generate import default_model_dir, emit, speech_samples  # noqa: E402

from gesturegen.defaults import GIBBS_STEPS  # noqa: E402
from gesturegen.generation import generate, generation_options  # noqa: E402
from gesturegen.generation.files import FileJob, FileOptions, generate_files  # noqa: E402
from gesturegen.generation.pool import BATCH_SIZE, usable_cores  # noqa: E402
from gesturegen.models import GestureModel  # noqa: E402
from gesturegen.motion.bvh import write_bvh  # noqa: E402

FILES = 64
SECONDS = 15.0
GOAL_REALTIME = 200.0      # aggregate, all cores


def _write_inputs(folder: Path, n: int, seconds: float) -> list[Path]:
    samples, sr, _ = speech_samples(seconds=max(seconds, 60.0))
    step = int(seconds * sr)
    span = samples.shape[0] - step
    paths = []
    for k in range(n):
        a = (k * int(1.3 * sr)) % max(1, span)             # overlapping slices: 64 different files
        paths.append(folder / f"line{k:03d}.wav")
        sf.write(paths[-1], samples[a:a + step], sr, subtype="PCM_16")
    return paths


def _jobs(paths, out: Path):
    return [FileJob(str(p), str(p), out / f"{p.stem}.bvh") for p in paths]


def _files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def run(*, model: str | Path | None = None, files: int = FILES, seconds: float = SECONDS,
        cluster: bool = True) -> dict:
    """Time the four runs; a JSON-ready dict."""
    model_dir = Path(model) if model is not None else default_model_dir()
    if model_dir is None:
        return {"benchmark": "batch", "skipped": "no model: pass --model DIR"}
    gm = GestureModel.load(model_dir)
    speech_s = files * seconds
    r = {"benchmark": "batch", "files": files, "seconds_each": seconds, "speech_s": speech_s,
         "batch_size": BATCH_SIZE, "cores": usable_cores(), "load_average_start": list(os.getloadavg())}
    options = FileOptions(generation_options(gm, gibbs_steps=GIBBS_STEPS))
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        tmp = Path(tmp)
        (tmp / "in").mkdir()
        paths = _write_inputs(tmp / "in", files, seconds)

        out = tmp / "one_by_one"
        out.mkdir()
        t0 = time.perf_counter()
        for p in paths:
            write_bvh(out / f"{p.stem}.bvh", generate(gm, p, seed=0))
        one = time.perf_counter() - t0

        out = tmp / "all_cores"
        out.mkdir()
        t0 = time.perf_counter()
        results = generate_files(gm, _jobs(paths, out), options=options)
        many = time.perf_counter() - t0
        assert all(x.error is None for x in results)
        local = _files(out)
        r["one_by_one"] = {"seconds": one, "realtime_factor": speech_s / one}
        r["all_cores"] = {"seconds": many, "realtime_factor": speech_s / many, "workers": min(usable_cores(), files)}
        r["all_cores_over_one_by_one"] = one / many
        r["meets_goal"] = speech_s / many >= GOAL_REALTIME
        r["goal_realtime"] = GOAL_REALTIME
        if cluster:
            r["cluster"] = _cluster_runs(gm, paths, tmp, options, local, speech_s)
    r["load_average_end"] = list(os.getloadavg())
    return r


def _cluster_runs(gm, paths, tmp: Path, options, local: dict, speech_s: float) -> dict:
    try:
        import distributed
    except ImportError:
        return {"skipped": "Dask distributed is not installed (pip install 'gesturegen[cluster]')"}
    from gesturegen.generation import cluster as on_cluster

    out_r = {}
    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as lc, distributed.Client(lc) as client:
        client.wait_for_workers(2)
        out_r["start_s"] = time.perf_counter() - t0
        writes: list = []
        real_write = on_cluster.write_result

        def counting(res):
            writes.extend(res.outputs)
            real_write(res)

        on_cluster.write_result = counting
        try:
            for name, kill in (("plain", False), ("one_worker_killed", True)):
                out = tmp / f"cluster_{name}"
                out.mkdir()
                writes.clear()
                killed = []

                def hook(c, kill=kill, killed=killed):
                    if kill and not killed:
                        busy = [w for w, keys in c.processing().items() if keys]
                        if busy:
                            pid = c.run(os.getpid, workers=[busy[0]])[busy[0]]
                            os.kill(pid, signal.SIGKILL)
                            killed.append(busy[0])

                t0 = time.perf_counter()
                results = on_cluster.generate_files_on_cluster(gm, _jobs(paths, out), address=client,
                                                               options=options, on_batch=hook)
                secs = time.perf_counter() - t0
                got = _files(out)
                out_r[name] = {"seconds": secs, "realtime_factor": speech_s / secs,
                               "failed": sum(x.error is not None for x in results),
                               "files": len(got), "byte_identical_to_local": got == local,
                               "writes": len(writes), "written_once": sorted(writes) == sorted(set(writes))
                               and len(writes) == len(local), "worker_killed": bool(killed)}
                if kill and killed:
                    client.wait_for_workers(2)        # the nanny's new worker, before leaving
        finally:
            on_cluster.write_result = real_write
    return out_r


def format_result(r: dict) -> str:
    if "skipped" in r:
        return f"batch benchmark skipped: {r['skipped']}"
    one, many = r["one_by_one"], r["all_cores"]
    lines = [f"batch benchmark: {r['files']} files x {r['seconds_each']:g} s = {r['speech_s']:.0f} s of speech, "
             f"{r['cores']} cores, load {r['load_average_start'][0]:.1f} at start, "
             f"{r['load_average_end'][0]:.1f} at end",
             f"  one by one: {one['seconds']:.1f} s ({one['realtime_factor']:.0f}x real time)",
             f"  all cores ({many['workers']} processes, batches of {r['batch_size']}): {many['seconds']:.1f} s "
             f"({many['realtime_factor']:.0f}x real time, {r['all_cores_over_one_by_one']:.2f}x one by one; goal >= "
             f"{r['goal_realtime']:.0f}x: {'met' if r['meets_goal'] else 'NOT met'})"]
    c = r.get("cluster")
    if c and "skipped" in c:
        lines.append(f"  cluster skipped: {c['skipped']}")
    elif c:
        lines.append(f"  local Dask cluster, 2 workers (started in {c['start_s']:.1f} s):")
        for name in ("plain", "one_worker_killed"):
            x = c[name]
            lines.append(f"    {name}: {x['seconds']:.1f} s ({x['realtime_factor']:.0f}x), {x['files']} files, "
                         f"{x['failed']} failed, byte-identical to local: {x['byte_identical_to_local']}, "
                         f"each written once: {x['written_once']}"
                         + (f", a worker killed: {x['worker_killed']}" if name != "plain" else ""))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model folder (default: the shipped default model)")
    ap.add_argument("--files", type=int, default=FILES)
    ap.add_argument("--seconds", type=float, default=SECONDS)
    ap.add_argument("--no-cluster", action="store_true", help="skip the Dask runs")
    ap.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    r = run(model=args.model, files=args.files, seconds=args.seconds, cluster=not args.no_cluster)
    return emit(r, format_result(r), args.json)


if __name__ == "__main__":
    sys.exit(main())
