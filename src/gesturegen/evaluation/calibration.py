"""The strength of a style's strokes, calibrated on the model's own training speech.

The emphasis stage (:mod:`gesturegen.generation.emphasis`) scales each stroke by a gain set
by the speech's loudness; ``EmphasisConfig.scale`` multiplies that gain. One setting for
every style leaves a style the model makes calmer than its person calmer still: on the
training speech of the ZEGGS takes, the shared model trained on them (before calibration)
moved its Speech style at 60 % of the person's mean wrist speed, its Neutral style at
85–91 % (docs/model-selection.md, "Emphasis strength per style"). :func:`calibrate_emphasis`
chooses, per style, the scale whose motion on that style's training speech has the
wrist-speed histogram nearest the person's real motion on the same speech (Hellinger
distance, as :func:`~gesturegen.evaluation.quality.training_check` measures it), from a
grid of scales.
Only training speech and training motion are used: nothing held out.
"""

from __future__ import annotations

import numpy as np

from ..defaults import GIBBS_STEPS
from . import metrics as M
from .quality import training_check, training_reference

__all__ = ["EMPHASIS_SCALES", "CALIBRATION_SEEDS", "MAX_EXCESS_PCT", "calibrate_emphasis", "format_calibration"]

# The scales tried, from a little softer than the emphasis stage's own gains to 30 % stronger.
# Chosen on validation folds (docs/model-selection.md, "Emphasis strength per style"): up to
# 1.6 the styles grew livelier still, but their arm values went 13-15 % beyond the training
# range on average over the folds, against 5-8 % without calibration and 10-11 % up to 1.3.
EMPHASIS_SCALES = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3)
# Generation seeds per scale (the distance is their mean): one seed's motion varies.
CALIBRATION_SEEDS = (0, 1, 2)
# No bound on the training speech's excess over the training range by default: a bound of
# 10 % there held most scales near 1 on the folds, and the gains with them (the same section).
MAX_EXCESS_PCT = None


def _style_reference(ref: dict, style: str, fps: float) -> dict | None:
    """The part of a :func:`training_reference` of one style's takes, with that style's own
    histogram bins; None when the style has no training speech."""
    keep = [k for k, st in enumerate(ref["styles"]) if st == style]
    if not keep:
        return None
    real = [ref["real_positions"][k] for k in keep]
    return {"speech": [ref["speech"][k] for k in keep], "styles": [style] * len(keep), "real_positions": real,
            "edges": M.histogram_edges(np.concatenate([M.wrist_speed(p, fps=fps) for p in real])),
            "range": ref["range"]}


def _with_scale(model, style: str, scale: float):
    """``model`` with ``style``'s emphasis scale set, in the model that generates the style."""
    own = model.style_models.get(style)
    if own is not None:
        return model.with_style_model(own.with_emphasis_scale({style: scale}))
    return model.with_emphasis_scale({style: scale})


def calibrate_emphasis(corpus, model, *, scales=EMPHASIS_SCALES, seeds=CALIBRATION_SEEDS,
                       gibbs_steps: int = GIBBS_STEPS, reference: dict | None = None,
                       max_excess_pct: float | None = MAX_EXCESS_PCT):
    """Choose each style's emphasis scale on the training speech of ``corpus``.

    For every style of ``model`` with training speech in ``corpus`` and every scale of
    ``scales``: generate for that style's training segments (seeds ``seeds``; correlations
    drawn uniformly, as :func:`~gesturegen.evaluation.quality.training_check` does) and
    measure the wrist-speed histogram's Hellinger distance to the person's real motion and the
    ratio of summed-wrist-speed stds, and how far its arm features go beyond their training
    range. Of the scales (with ``max_excess_pct``, those that stay within that many percent of
    the range beyond it, the largest over the seeds; scale 1 when none does), the one with the
    smallest mean distance is kept (ties: the scale nearest 1).

    Returns
    -------
    (model, report)
        A copy of ``model`` with the chosen scales (``model.emphasis_scale``; a style with a
        model of its own gets it there), and per style the rows of the grid (``scale``,
        ``hellinger_speed``, ``speed_std_ratio``, ``max_excess_pct``) and the ``chosen`` scale.
    """
    ref = training_reference(corpus) if reference is None else reference
    fps = float(corpus.fps)
    report: dict = {"scales": [float(c) for c in scales], "seeds": [int(s) for s in seeds], "styles": {},
                    "max_excess_pct": max_excess_pct}

    out = model
    for style in model.styles:
        style_ref = _style_reference(ref, style, fps)
        if style_ref is None:
            continue
        rows = []
        for c in scales:
            trial = _with_scale(model, style, float(c))
            checks = [training_check(corpus, trial, seed=1000 * s, gibbs_steps=gibbs_steps, reference=style_ref)
                      for s in seeds]
            rows.append({"scale": float(c),
                         "hellinger_speed": float(np.mean([ch["hellinger_speed"] for ch in checks])),
                         "speed_std_ratio": float(np.mean([ch["speed_std_ratio"] for ch in checks])),
                         "max_excess_pct": float(max(ch["max_excess_pct"] for ch in checks))})
        allowed = [r for r in rows if max_excess_pct is None or r["max_excess_pct"] <= max_excess_pct]
        if allowed:
            best = min(allowed, key=lambda r: (round(r["hellinger_speed"], 12), abs(np.log(r["scale"]))))
        else:
            best = {"scale": 1.0}
        report["styles"][style] = {"rows": rows, "chosen": best["scale"]}
        out = _with_scale(out, style, best["scale"])
    return out, report


def format_calibration(report: dict) -> str:
    """The grid of :func:`calibrate_emphasis` per style, as a Markdown table, the chosen scale marked."""
    lines = ["| style | scale | Hellinger speed | speed std ratio | max excess over the training range |",
             "| --- | --- | --- | --- | --- |"]
    for style, got in report["styles"].items():
        for r in got["rows"]:
            mark = " (chosen)" if r["scale"] == got["chosen"] else ""
            lines.append(f"| {style} | {r['scale']:g}{mark} | {r['hellinger_speed']:.3f} | "
                         f"{r['speed_std_ratio']:.2f} | {r['max_excess_pct']:.1f} % |")
    return "\n".join(lines)
