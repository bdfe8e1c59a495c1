"""Benchmark: many files on 1 and on N worker processes, alternating, and what the machine gives.

Speech files of 15 s (bench_batch's slices of the ZEGGS speech, else examples/hello.wav looped)
to BVH files through :func:`gesturegen.generation.files.generate_files`, what ``gesturegen
generate *.wav -o dir/ --workers N`` runs after loading the model, for 64 files (four
batches of 16) and 16 files (one batch): runs alternate 1, N, 1, N, ... so that the load of
other processes falls on both alike; medians are reported. Each run's CPU seconds (this
process, or its workers) over wall seconds times the processes says how busy the processes
were: below 1 they waited, for work or for a core that someone else held. Above 1 for one
process: Praat's pitch analysis runs on threads of its own (on 2 cores it keeps about 1.7
busy), so one process already uses more than a core for part of each file, and N processes
gain less than N times on that part.

A fixed pure-Python loop in 1 and N processes, in the same alternation, measures what the
machine gives meanwhile: the best speed-up any work could reach (on a shared machine,
often well below N). The outputs of the 1 and N runs are compared byte for byte.

    .venv/bin/python benchmarks/bench_workers.py [--model DIR] [--files 64 16] [--seconds 15]
                                                  [--workers 2] [--repeats 3] [--json OUT]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_batch import _files, _jobs, _write_inputs  # noqa: E402
from bench_bvh import machine_info, report  # noqa: E402
from bench_generate import default_model_dir  # noqa: E402

from gesturegen.defaults import GIBBS_STEPS  # noqa: E402
from gesturegen.generation import generation_options  # noqa: E402
from gesturegen.generation.files import FileOptions, file_batches, generate_files  # noqa: E402
from gesturegen.generation.pool import BATCH_SIZE  # noqa: E402
from gesturegen.models import GestureModel  # noqa: E402

FILES = (64, 16)
SECONDS = 15.0
WORKERS = 2
REPEATS = 3
GOAL_SPEEDUP = 1.8          # 1 -> 2 workers, 64 files
CONTROL_LOOP = 10_000_000   # iterations of the machine's control loop per process (about 0.5 s)


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished children."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _control(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def _alternate(runs: dict, repeats: int) -> dict:
    """Each of ``runs`` (name -> (processes, fn)) ``repeats`` times, in turn; per name the
    median, min and max wall time and the median busy share."""
    wall: dict = {k: [] for k in runs}
    busy: dict = {k: [] for k in runs}
    for _ in range(repeats):
        for name, (procs, fn) in runs.items():
            c0, t0 = _cpu_s(), time.perf_counter()
            fn()
            t, c = time.perf_counter() - t0, _cpu_s() - c0
            wall[name].append(t)
            busy[name].append(c / (t * procs))
    return {k: {"median_s": statistics.median(v), "min_s": min(v), "max_s": max(v), "repeats": repeats,
                "busy": statistics.median(busy[k]), "runs_s": v} for k, v in wall.items()}


def _control_run(processes: int, workers: int, loop: int):
    """The control: ``workers`` loops of ``loop`` steps on ``processes`` processes."""
    ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else None)

    def go():
        with ctx.Pool(processes) as pool:
            pool.map(_control, [loop] * workers, chunksize=1)
    return go


def run(*, model: str | Path | None = None, files: tuple[int, ...] = FILES, seconds: float = SECONDS,
        workers: int = WORKERS, repeats: int = REPEATS, control_loop: int = CONTROL_LOOP) -> dict:
    """Time 1 against ``workers`` processes for each count of ``files``; a JSON-ready dict."""
    model_dir = Path(model) if model is not None else default_model_dir()
    if model_dir is None:
        return {"benchmark": "workers", "skipped": "no model: pass --model DIR"}
    gm = GestureModel.load(model_dir)
    options = FileOptions(generation_options(gm, gibbs_steps=GIBBS_STEPS))
    r = {"benchmark": "workers", "seconds_each": seconds, "workers": workers, "batch_size": BATCH_SIZE,
         "repeats": repeats, "goal_speedup_64_files": GOAL_SPEEDUP, "machine": machine_info(), "runs": {}}
    with tempfile.TemporaryDirectory(prefix="bench-workers-") as tmp:
        tmp = Path(tmp)
        runs = {"control 1": (1, _control_run(1, workers, control_loop)),
                f"control {workers}": (workers, _control_run(workers, workers, control_loop))}
        outs: dict = {}
        batches = {}
        for n in files:                    # every run in one alternation: the control beside the files
            speech = tmp / f"in{n}"
            speech.mkdir()
            paths = _write_inputs(speech, n, seconds)
            batches[n] = len(file_batches(_jobs(paths, tmp), batch_size=BATCH_SIZE))
            for w in (1, workers):
                def go(n=n, w=w, paths=paths):
                    out = tmp / f"out{n}-{w}"
                    out.mkdir(exist_ok=True)
                    results = generate_files(gm, _jobs(paths, out), options=options, workers=w)
                    assert all(x.error is None for x in results)
                    outs[n, w] = _files(out)
                runs[f"{n} files {w}"] = (w, go)
        t = _alternate(runs, repeats)
    r["machine_control"] = {"timings": {"1": t["control 1"], str(workers): t[f"control {workers}"]},
                            "speedup": t["control 1"]["median_s"] / t[f"control {workers}"]["median_s"]}
    for n in files:
        one, many = t[f"{n} files 1"], t[f"{n} files {workers}"]
        r["runs"][str(n)] = {"files": n, "speech_s": n * seconds, "batches": batches[n],
                             "timings": {"1": one, str(workers): many}, "speedup": one["median_s"] / many["median_s"],
                             "byte_identical": outs[n, 1] == outs[n, workers], "outputs": len(outs[n, 1])}
    r["load_average_end"] = list(os.getloadavg())
    if "64" in r["runs"]:
        r["meets_goal"] = r["runs"]["64"]["speedup"] >= GOAL_SPEEDUP
    return r


def format_result(r: dict) -> str:
    if "skipped" in r:
        return f"workers benchmark skipped: {r['skipped']}"
    w, m = r["workers"], r["machine_control"]
    load = r["machine"]["load_average"]
    lines = [f"workers benchmark: files of {r['seconds_each']:g} s, 1 against {w} processes, alternating, "
             f"{r['repeats']} runs each (medians); {r['machine']['cpu_count']} cores, load "
             f"{load[0]:.2f} at start, {r['load_average_end'][0]:.2f} at end",
             f"  machine control (a pure-Python loop per process): {m['speedup']:.2f}x "
             f"({m['timings']['1']['median_s']:.2f} s -> {m['timings'][str(w)]['median_s']:.2f} s, "
             f"busy {m['timings']['1']['busy']:.2f} / {m['timings'][str(w)]['busy']:.2f})"]
    for x in r["runs"].values():
        one, many = x["timings"]["1"], x["timings"][str(w)]
        lines.append(f"  {x['files']} files ({x['batches']} batch{'es' if x['batches'] > 1 else ''} of <= "
                     f"{r['batch_size']}): 1 process {one['median_s']:.2f} s [{one['min_s']:.2f}-{one['max_s']:.2f}], "
                     f"{w} processes {many['median_s']:.2f} s [{many['min_s']:.2f}-{many['max_s']:.2f}]: "
                     f"{x['speedup']:.2f}x; busy {one['busy']:.2f} / {many['busy']:.2f}; "
                     f"{x['outputs']} outputs byte-identical: {x['byte_identical']}")
    if "meets_goal" in r:
        met = "met" if r["meets_goal"] else "NOT met"
        lines.append(f"  goal >= {r['goal_speedup_64_files']:g}x on 64 files: {met}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model folder (default: the shipped default model)")
    ap.add_argument("--files", type=int, nargs="+", default=list(FILES))
    ap.add_argument("--seconds", type=float, default=SECONDS)
    ap.add_argument("--workers", type=int, default=WORKERS)
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    r = run(model=args.model, files=tuple(args.files), seconds=args.seconds, workers=args.workers,
            repeats=args.repeats)
    return report(r, format_result(r), args.json)


if __name__ == "__main__":
    sys.exit(main())
