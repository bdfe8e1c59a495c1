"""Write the outputs of every way of generating into one folder, to compare two versions.

    python scripts/reference_outputs.py -o before/      # on the old commit
    python scripts/reference_outputs.py -o after/       # on the new one
    cmp -s before/x after/x ... (the script prints a SHA-256 per file; diff the two listings)

``--variants`` adds every stage switch, the other style, another frame rate, a constant
correlation, an initial pose, live generation with switches and many files on a local Dask
cluster (the script drives only the
command line and ``stream_motion``, so it runs unchanged against an older checkout's
``src`` on ``PYTHONPATH``).

What it writes, all from the shipped model and the shipped example speech (seed 0 unless
named): ``generate`` (BVH), ``generate --live`` (BVH), many files at once with two workers
(BVH per file), a stream pushed in pieces of 1, 3, 7 and 50 ms and 1.6 s (the frames' exact
bits as ``.npy``), and ``gesturegen serve`` through the example client (BVH). A refactoring or
a fix that promises unchanged outputs must leave every file byte for byte the same on the
same machine (the bits of numpy's kernels depend on the CPU: docs/design.md, "The same
numbers on every CPU").
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf

REPO = Path(__file__).resolve().parents[1]
HELLO = REPO / "examples" / "hello.wav"


def _gesturegen(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "gesturegen", *args, "--quiet"], check=True)


def _streams(out: Path) -> None:
    from gesturegen.defaults import default_model_path
    from gesturegen.generation.stream import stream_motion
    from gesturegen.models import GestureModel

    model = GestureModel.load(default_model_path())
    for piece_s in (0.001, 0.003, 0.007, 0.05, 1.6):
        motion = stream_motion(model, HELLO, piece_s=piece_s, seed=0)
        np.save(out / f"stream-{piece_s * 1000:g}ms.npy", motion.values)


def _served(out: Path, work: Path) -> None:
    """The example client against a server on a free loopback port, the speech sent at once."""
    sys.path.insert(0, str(REPO / "tests"))
    from _serve import running_server

    with running_server() as server:
        subprocess.run([sys.executable, str(REPO / "examples" / "stream_client.py"), server.urls[1], str(HELLO),
                        "-o", str(out / "serve.bvh"), "--seed", "0"], check=True, capture_output=True)


# (name, extra arguments of `gesturegen generate`) for --variants
VARIANTS = (
    ("speech-style", ["--style", "Speech"]), ("no-retime", ["--no-retime"]), ("no-rest", ["--no-rest"]),
    ("no-emphasis", ["--no-emphasis"]), ("no-limit", ["--no-limit"]), ("no-variance", ["--no-variance"]),
    ("no-smooth", ["--no-smooth"]), ("paper-smoothing", ["--paper-smoothing"]), ("fps-15", ["--fps", "15"]),
    ("correlation-0.5", ["--correlation", "0.5"]), ("gibbs-5", ["--gibbs-steps", "5"]),
    ("all-off", ["--no-retime", "--no-rest", "--no-emphasis", "--no-limit", "--no-variance", "--no-smooth"]),
    ("live-speech-no-rest", ["--live", "--style", "Speech", "--no-rest"]),
    ("live-paper-no-emphasis", ["--live", "--paper-smoothing", "--no-emphasis", "--seed", "3"]),
    ("live-all-off", ["--live", "--no-retime", "--no-rest", "--no-emphasis", "--no-limit", "--no-variance",
                      "--no-smooth"]),
)


def _variants(out: Path, speech: Path) -> None:
    for name, extra in VARIANTS:
        _gesturegen("generate", str(HELLO), "-o", str(out / f"variant-{name}.bvh"), *extra)
    pose = out / "variant-no-retime.bvh"            # an initial pose of the training skeleton
    _gesturegen("generate", str(HELLO), "-o", str(out / "variant-initial-pose.bvh"), "--initial-pose", str(pose))
    _gesturegen("generate", str(HELLO), "-o", str(out / "variant-live-initial-pose.bvh"), "--live",
                "--initial-pose", str(pose))
    _gesturegen("generate", str(speech), "-o", str(out / "many-speech"), "--workers", "2", "--style", "Speech",
                "--no-emphasis", "--batch-size", "3")
    _on_a_cluster(out, speech)


def _on_a_cluster(out: Path, speech: Path) -> None:
    """Many files on a local Dask cluster of two worker processes (skipped without dask)."""
    try:
        import distributed
    except ImportError:
        print("no dask: the cluster variant is skipped", file=sys.stderr)
        return
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        _gesturegen("generate", str(speech), "-o", str(out / "many-cluster"), "--cluster", cluster.scheduler_address,
                    "--style", "Speech", "--paper-smoothing", "--batch-size", "2")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--out", required=True, type=Path, help="folder to write (emptied first)")
    parser.add_argument("--variants", action="store_true",
                        help="also every stage switch, style, frame rate and live variant (about a minute more)")
    args = parser.parse_args()
    out = args.out
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        _gesturegen("generate", str(HELLO), "-o", str(out / "generate.bvh"))
        _gesturegen("generate", str(HELLO), "-o", str(out / "live.bvh"), "--live")
        x, sr = sf.read(HELLO)
        speech = work / "speech"
        speech.mkdir()
        for k in range(4):                           # four files of different lengths
            sf.write(speech / f"part{k}.wav", x[: int(sr * (1.5 + k))], sr)
        _gesturegen("generate", str(speech), "-o", str(out / "many"), "--workers", "2")
        _streams(out)
        _served(out, work)
        if args.variants:
            _variants(out, speech)
    for path in sorted(p for p in out.rglob("*") if p.is_file()):
        print(hashlib.sha256(path.read_bytes()).hexdigest(), path.relative_to(out).as_posix())
    return 0


if __name__ == "__main__":
    sys.exit(main())
