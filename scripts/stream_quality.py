"""Measure live generation (GestureStream) on the held-out ZEGGS speech beside offline generation.

    .venv/bin/python scripts/stream_quality.py [--data DIR] [--model DIR] [--seeds 10]
                                               [--piece-ms 100] [--emphasis-scale X]

``prepare`` holds out the last 20 s of the recording (the project's split, as
``train_default_model.py`` does). Then the held-out quality table
(:func:`gesturegen.evaluation.quality.holdout_quality`) is computed over ``--seeds`` generation
seeds twice: once for the speech pushed through a :class:`~gesturegen.generation.GestureStream`
in pieces of ``--piece-ms``, and once offline with the same uniform correlation draw (a stream
cannot use the default prosody-matched draw). Both tables are printed, with the means.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
HOLDOUT_S = 20.0


class StreamedModel:
    """A model whose ``generate`` pushes the speech through a GestureStream piece by piece
    (everything else is the wrapped model's)."""

    def __init__(self, model, piece_s: float):
        self._model = model
        self._piece_s = piece_s

    def __getattr__(self, name):
        return getattr(self._model, name)

    def generate(self, audio, *, sr, seed=None, gibbs_steps=None, smooth=True, correlation="random", style=None):
        from gesturegen.defaults import GIBBS_STEPS
        from gesturegen.generation import stream_motion

        gibbs_steps = GIBBS_STEPS if gibbs_steps is None else gibbs_steps

        return stream_motion(self._model, audio, sr=sr, piece_s=self._piece_s, seed=seed,
                             gibbs_steps=gibbs_steps, smooth=smooth, correlation=correlation, style=style)


def _means(q: dict) -> str:
    rows, o = q["seeds"], q["reference"]["original"]
    return (f"mean r {np.mean([r['r'] for r in rows]):.3f}, wrist-speed std "
            f"{100 * np.mean([r['speed_std_cm_s'] for r in rows]) / o['speed_std_cm_s']:.0f} % of the original's, "
            f"Hellinger {np.mean([r['hellinger_speed'] for r in rows]):.3f}, largest range excess "
            f"{max(r['max_excess_pct'] for r in rows):.1f} %, largest accel / threshold "
            f"{max(r['max_accel_ratio'] for r in rows):.2f}")


def main(argv=None) -> int:
    from gesturegen.data.prepare import prepare
    from gesturegen.defaults import data_dir, default_model_path
    from gesturegen.evaluation.quality import format_quality, holdout_quality
    from gesturegen.models import GestureModel

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_dir() / "zeggs",
                    help="the ZEGGS takes (default: zeggs in the data folder, $GESTUREGEN_DATA: %(default)s)")
    ap.add_argument("--model", type=Path, default=None, help="model folder (default: the shipped model)")
    ap.add_argument("--seeds", type=int, default=10, help="generation seeds 0 .. N-1 (default 10)")
    ap.add_argument("--piece-ms", type=float, default=100.0, help="length of each push (default 100 ms)")
    ap.add_argument("--emphasis-scale", type=float, default=None, metavar="X",
                    help="every style's stroke strength X instead of its calibrated one, as generate "
                         "--emphasis-scale plays it (for a model without style models of its own)")
    args = ap.parse_args(argv)

    model = GestureModel.load(args.model if args.model is not None else default_model_path())
    if args.emphasis_scale is not None:           # as generation's emphasis=X makes it
        model = model.with_emphasis_scale({style: args.emphasis_scale for style in model.styles})
    with tempfile.TemporaryDirectory() as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # the pose-only BVH beside the pair has no audio
            corpus = prepare(args.data, Path(tmp) / "corpus", holdout_s=HOLDOUT_S, progress=False)
        seeds = range(args.seeds)
        live = holdout_quality(corpus, StreamedModel(model, args.piece_ms / 1e3), seeds=seeds, correlation="random")
        offline = holdout_quality(corpus, model, seeds=seeds, correlation="random")
    for name, q in ((f"live, {args.piece_ms:g} ms pushes", live), ("offline", offline)):
        print(f"## {name}, uniform correlation draw\n")
        print(format_quality(q))
        print(f"\n{name}: {_means(q)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
