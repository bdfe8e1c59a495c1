"""Benchmark: training alone and beside a CPU-bound competitor, with the package's BLAS threads.

``gesturegen train`` runs both layers' products on one BLAS thread
(:mod:`gesturegen.models.threads`). This measures what that buys on a machine that has
other work: CRBM + FCRBM epochs (60 + 60 by default) on the ZEGGS training split, timed

1. alone;
2. beside one competitor process that keeps one core busy (a pure-Python loop, as another
   user's job would);

each with the package's setting (one thread) and with OpenBLAS's default threads (one per
core, what training used before), all four back to back in this run, so the ratios compare
like with like on whatever else the machine is doing. The load average is recorded with
them.

Corpus: ``--corpus DIR`` (from ``gesturegen prepare``), else ZEGGS is prepared into a
temporary folder (``zeggs`` in the data folder, ``$GESTUREGEN_DATA``; 20 s held out), else
the result says ``skipped``.

    .venv/bin/python benchmarks/bench_train_load.py [--corpus DIR] [--epochs 60] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_generate import emit  # noqa: E402

from gesturegen.data.corpus import Corpus  # noqa: E402
from gesturegen.defaults import data_dir  # noqa: E402
from gesturegen.models import TrainConfig, train  # noqa: E402
from gesturegen.models import threads as model_threads  # noqa: E402

ZEGGS_DIR = data_dir() / "zeggs"
EPOCHS = 60
GOAL_RATIO = 2.0        # beside one competitor, at most twice the time alone
# the competitor: one core kept busy by a pure-Python loop (no BLAS of its own)
COMPETITOR = "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"


@contextlib.contextmanager
def competitor(seconds: float = 600.0):
    """One CPU-bound process beside the caller for the span of the block."""
    proc = subprocess.Popen([sys.executable, "-c", COMPETITOR.format(seconds=seconds)])
    try:
        time.sleep(0.2)                       # let it start spinning
        yield proc
    finally:
        proc.kill()
        proc.wait()


@contextlib.contextmanager
def blas_threads(n: int | None):
    """Train with ``n`` BLAS threads (None: OpenBLAS's default, one per core)."""
    before = model_threads.BLAS_THREADS
    model_threads.BLAS_THREADS = n
    try:
        yield
    finally:
        model_threads.BLAS_THREADS = before


def _timed_train(corpus, cfg) -> float:
    t0 = time.perf_counter()
    train(corpus, cfg, seed=0, progress=False)
    return time.perf_counter() - t0


def run(*, corpus_dir: str | Path | None = None, epochs: int = EPOCHS, defaults_too: bool = True) -> dict:
    """Time training alone and beside a competitor; a JSON-ready dict (``ratio`` = beside / alone)."""
    with tempfile.TemporaryDirectory(prefix="bench-train-load-") as tmp:
        if corpus_dir is None:
            if not ZEGGS_DIR.is_dir():
                return {"benchmark": "train_load", "skipped": f"no corpus given and no ZEGGS data at {ZEGGS_DIR}"}
            from gesturegen.data.prepare import PrepareWarning, prepare

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PrepareWarning)
                prepare(ZEGGS_DIR, Path(tmp) / "corpus", holdout_s=20.0, progress=False)
            corpus_dir = Path(tmp) / "corpus"
        corpus = Corpus.load(corpus_dir)
    cfg = TrainConfig().replace({"crbm.epochs": epochs, "fcrbm.epochs": epochs})
    result = {"benchmark": "train_load", "epochs": [epochs, epochs], "cpus": os.cpu_count(),
              "load_average_start": list(os.getloadavg())}
    settings = [("one_thread", model_threads.BLAS_THREADS)] + ([("blas_default", None)] if defaults_too else [])
    for name, n in settings:
        with blas_threads(n):
            alone = _timed_train(corpus, cfg)
            with competitor():
                beside = _timed_train(corpus, cfg)
        result[name] = {"blas_threads": n, "alone_s": alone, "beside_competitor_s": beside,
                        "ratio": beside / alone}
    result["load_average_end"] = list(os.getloadavg())
    result["goal_ratio"] = GOAL_RATIO
    result["meets_goal"] = result["one_thread"]["ratio"] <= GOAL_RATIO
    return result


def format_result(r: dict) -> str:
    if "skipped" in r:
        return f"training-under-load benchmark skipped: {r['skipped']}"
    e = r["epochs"]
    lines = [f"training {e[0]} + {e[1]} epochs, alone and beside one CPU-bound process ({r['cpus']} cores, "
             f"load {r['load_average_start'][0]:.1f} at start, {r['load_average_end'][0]:.1f} at end)"]
    for name in ("one_thread", "blas_default"):
        if name in r:
            x = r[name]
            what = "one BLAS thread (the package)" if name == "one_thread" else "OpenBLAS default threads"
            lines.append(f"  {what}: alone {x['alone_s']:.1f} s, beside {x['beside_competitor_s']:.1f} s "
                         f"-> {x['ratio']:.2f}x")
    lines.append(f"  goal: at most {r['goal_ratio']:g}x with the package's setting: "
                 f"{'met' if r['meets_goal'] else 'NOT met'}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", help="corpus folder (default: ZEGGS prepared into a temporary folder)")
    ap.add_argument("--epochs", type=int, default=EPOCHS, help="epochs of each layer (default 60)")
    ap.add_argument("--no-defaults", action="store_true", help="skip the runs with OpenBLAS's default threads")
    ap.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    r = run(corpus_dir=args.corpus, epochs=args.epochs, defaults_too=not args.no_defaults)
    return emit(r, format_result(r), args.json)


if __name__ == "__main__":
    sys.exit(main())
