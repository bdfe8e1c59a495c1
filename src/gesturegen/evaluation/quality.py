"""Issue 8's quality check of a model on the held-out speech, over several seeds.

For every held-out stretch of a corpus and every seed: the numbers of DESIGN.md's prototype
table, computed exactly as ``gesturegen evaluate`` computes its whole-stretch numbers
(:func:`gesturegen.evaluation.evaluate._clip_metrics`: Pearson r of intensity against the
summed wrist speed at the best lag within ±0.5 s, summed-wrist-speed std, Hellinger distance
of the wrist-speed histogram to the original's), plus two checks of "lively but human":

* ``out_of_range_pct`` — share of generated arm values outside the training range of their
  channel, and ``max_excess_pct`` — the largest excursion beyond that range, in % of the
  channel's range (the bar: at most 10 %); channels are the model's arm features (Euler
  channels or per-joint exponential maps, :mod:`gesturegen.data.representation`), where a
  range is meaningful (an Euler angle is only defined up to whole turns);
* ``max_accel_ratio`` — the largest wrist acceleration of the generated motion over the
  smoothing threshold (the training motion's largest, same measure:
  :func:`gesturegen.generation.smoothing.wrist_acceleration`); the bar: at most 1.
"""

from __future__ import annotations

import numpy as np

from ..generation.smoothing import wrist_acceleration
from . import metrics as M
from .evaluate import _audio_span, _clip_metrics, _stretches

REFERENCE_CONDITIONS = ("original", "mismatched", "segment_selection")


def _row(res: dict) -> dict:
    return {"r": res["sync_r"], "lag_s": res["sync_lag_s"], "speed_std_cm_s": res["speed_std_cm_s"],
            "hellinger_speed": res["hellinger_speed"]}


def holdout_quality(corpus, model, *, seeds=(0, 1, 2), gibbs_steps: int = 30, smooth: bool = True,
                    correlation="sample") -> dict:
    """Measure ``model`` on ``corpus``'s held-out speech for each seed.

    Returns
    -------
    dict with ``reference`` (per condition of :data:`REFERENCE_CONDITIONS`: r, lag, speed
    std, Hellinger, averaged over held-out stretches) and ``seeds`` (one row per seed with the
    same numbers for the generated motion plus ``out_of_range_pct``, ``max_excess_pct``,
    ``max_accel_ratio``).
    """
    fps = float(corpus.fps)
    stretches, _ = _stretches(corpus, None, seed=0, gibbs_steps=gibbs_steps, progress=False)
    recs = {r.stem: r for r in corpus.recordings}
    orig_all = np.concatenate([s["positions"]["original"] for s in stretches])
    kw = {"fps": fps, "speed_edges": M.histogram_edges(M.wrist_speed(orig_all, fps=fps)),
          "accel_edges": M.histogram_edges(M.wrist_acceleration(orig_all, fps=fps))}
    train = np.concatenate([s.motion for s in corpus.train_segments()])
    lo, hi = train.min(axis=0), train.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)

    reference = {}
    for c in REFERENCE_CONDITIONS:
        rows = [_row(_clip_metrics(st["positions"][c], st["positions"]["original"], st["intensity_db"], **kw))
                for st in stretches if c in st["positions"]]
        if rows:
            reference[c] = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}

    per_seed = []
    cols = np.asarray(model.channel_index)
    for seed in seeds:
        rows, arms_all, acc_max = [], [], 0.0
        for k, st in enumerate(stretches):
            seg = corpus.holdout_segments()[k]
            audio, sr = _audio_span(recs[seg.recording], seg.start_frame, seg.n_frames, fps)
            gen = model.generate(audio, sr=sr, seed=int(seed) + k, gibbs_steps=gibbs_steps,
                                 smooth=smooth, correlation=correlation)
            n = min(gen.n_frames, st["n_frames"])
            pos = M.wrist_positions(gen, corpus.wrist_joints)[:n]
            rows.append(_row(_clip_metrics(pos, st["positions"]["original"][:n], st["intensity_db"][:n], **kw)))
            arms_all.append(model.codec.encode(gen.values[:n][:, cols]))
            acc_max = max(acc_max, float(wrist_acceleration(pos, fps=fps).max()))
        arms = np.concatenate(arms_all)
        excess = np.maximum(lo - arms, arms - hi) / span                  # > 0 outside the range
        row = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
        row.update(seed=int(seed), out_of_range_pct=float(100 * np.mean(excess > 0)),
                   max_excess_pct=float(100 * max(excess.max(), 0.0)),
                   max_accel_ratio=acc_max / float(model.max_wrist_accel))
        per_seed.append(row)
    return {"reference": reference, "seeds": per_seed, "gibbs_steps": int(gibbs_steps),
            "smooth": bool(smooth), "correlation": correlation if isinstance(correlation, str) else float(correlation)}


def format_quality(q: dict) -> str:
    """The quality dict as a Markdown table."""
    lines = ["| motion | r (best lag) | lag s | wrist-speed std cm/s | Hellinger speed | outside range % | max excess % | max accel / threshold |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c, r in q["reference"].items():
        lines.append(f"| {c} | {r['r']:.3f} | {r['lag_s']:+.2f} | {r['speed_std_cm_s']:.1f} | "
                     f"{r['hellinger_speed']:.3f} | | | |")
    for r in q["seeds"]:
        lines.append(f"| generated, seed {r['seed']} | {r['r']:.3f} | {r['lag_s']:+.2f} | {r['speed_std_cm_s']:.1f} | "
                     f"{r['hellinger_speed']:.3f} | {r['out_of_range_pct']:.1f} | {r['max_excess_pct']:.1f} | "
                     f"{r['max_accel_ratio']:.2f} |")
    return "\n".join(lines)
