"""What generation adds to a trained model, calibrated per style on its own training speech:
the spread of the style's poses (:func:`calibrate_variance`), the pose its arms settle in
during long pauses (:func:`calibrate_pause_pose`), how much the motion slows in its pauses
(:func:`calibrate_pause_pace`) and the strength of its strokes (:func:`calibrate_emphasis`),
in that order.

**Pause pace.** The retiming plays the motion at a fixed share of real time in quiet frames
(0.3 by default). People of one style slow in pauses more than those of another: in ZEGGS
the Neutral-style person's wrists move at 0.15-0.2 of their speech speed in pauses, the
Speech-style person's at 0.4-0.6. :func:`calibrate_pause_pace` gives each style the rate,
of a grid, whose motion on the style's training speech slows in the pauses as much as the
person's does there (the pause/speech speed ratio, as ``gesturegen evaluate-speech`` measures it).

**Pause pose.** People of one style lower their hands in a long pause; of another, hold
them up (in ZEGGS 067, a presenter's Speech style, the higher wrist stays at 127-168 cm in
every pause of 1.5 s or more, where the Neutral style's hangs at 91-111 cm). One rest pose
for all styles, the corpus's (the median pose of its frames with the wrists hanging and still),
would lower every style's hands. :func:`calibrate_pause_pose` gives each style the typical
pose of its own training motion in its long pauses, from 1 s in (the median over the pauses
of each pause's median), where the rest stage then takes the arms
(:mod:`gesturegen.generation.stages.rest`).

**Pose spread.** The model's output spreads less than the poses it learned from (a model
trained to predict the next frame regresses towards the mean).
:func:`calibrate_variance` generates for each style's training speech and sets, per normalised
arm feature, the gain that brings the output's standard deviation to the person's on the same
frames, within ``[1 / max_gain, max_gain]``, about the output's own mean
(:class:`~gesturegen.models.variance.VarianceScaling`).

**Strokes.**

The emphasis stage (:mod:`gesturegen.generation.stages.emphasis`) scales each stroke by a gain set
by the speech's loudness; ``EmphasisConfig.scale`` multiplies that gain. One setting for
every style leaves a style the model makes calmer than its person calmer still: on the
training speech of the ZEGGS takes, the shared model trained on them (before calibration)
moved its Speech style at 60 % of the person's mean wrist speed, its Neutral style at
85–91 % (docs/model-selection.md, "Emphasis strength per style"). :func:`calibrate_emphasis`
chooses, per style, from a grid of scales, the one whose motion on that style's training
speech is as diverse between its 2 s windows as the person's real motion on the same speech:
the field's kinetic diversity (the mean distance between the windows' AIST++ kinetic
features over the arm joints, z-scored by the person's windows there), their ratio nearest
1. Two other targets can be asked for. ``target="speed"``, the calibration of earlier
versions: the wrist-speed histogram nearest the person's (Hellinger distance, as
:func:`~gesturegen.evaluation.quality.training_check` measures it); it pools every frame, so
it says little about how one stretch of the motion differs from another, and on validation
folds it left the Speech style less diverse between windows than its person
(docs/model-selection.md, "Stroke strength matched to the person's diversity").
``target="fid_k"``: the windows nearest the person's in the Fréchet distance of those
features (FID_k), which weighs their typical energy and their spread together.
Only training speech and training motion are used: nothing held out.
"""

from __future__ import annotations

import numpy as np

from ..audio.prosody import extract_prosody
from ..defaults import EMPHASIS_TARGET, EMPHASIS_TARGETS, GIBBS_STEPS
from ..evaluation import aist as A
from ..evaluation import beats as BT
from ..evaluation import metrics as M
from ..evaluation.armbody import ArmBody
from ..evaluation.behaviour import LONG_PAUSE_S, REST_AFTER_S, pause_runs
from ..evaluation.heldout import prosody_config
from ..evaluation.quality import training_check, training_reference
from ..evaluation.speech_only import pause_frames
from ..generation.generate import generate_features
from ..models.variance import VarianceScaling

__all__ = ["DIVERSITY_SCALES", "EMPHASIS_SCALES", "EMPHASIS_TARGET", "EMPHASIS_TARGETS",
           "CALIBRATION_SEEDS", "MAX_EXCESS_PCT", "MAX_VARIANCE_GAIN", "PAUSE_POSE_MIN_S",
           "PAUSE_PACES", "calibrate", "calibrate_emphasis", "calibrate_pause_pace", "calibrate_pause_pose",
           "calibrate_variance", "format_calibration", "format_pause_pace", "format_pause_pose", "format_variance"]

# The scales tried, from a little softer than the emphasis stage's own gains to 60 % stronger.
# Chosen on validation folds (docs/model-selection.md, "Emphasis strength per style", "Pose
# spread per style"): the grid first stopped at 1.3 because beyond it the arm values went
# 13-15 % beyond the training range; with the range limit that cost is bounded, and up to 1.6
# the Speech style's speed histogram came nearer the person's, the Neutral style's as before.
EMPHASIS_SCALES = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6)
# The scales tried for the window targets (``"diversity"``, ``"fid_k"``): on validation folds a
# stroke strength set at 2.0 brought the Speech style's diversity near the person's elsewhere,
# 3.0 past it (docs/model-selection.md, "Stronger strokes, set rather than calibrated").
DIVERSITY_SCALES = (0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.4, 2.6)
# Frames between the windows the diversity target compares (2 s windows, as the field's measures).
DIVERSITY_HOP = 2
# Generation seeds per scale (the distance is their mean): one seed's motion varies.
CALIBRATION_SEEDS = (0, 1, 2)
# No bound on the training speech's excess over the training range by default: a bound of
# 10 % there held most scales near 1 on the folds, and the gains with them (the same section).
MAX_EXCESS_PCT = None


# The largest factor by which the variance compensation widens (or narrows) a feature's spread.
# Chosen on validation folds (docs/model-selection.md, "Pose spread per style"): up to 1.25 the
# speed histograms of both styles came nearer the person's; up to 1.5 one style's moved away.
MAX_VARIANCE_GAIN = 1.25


def _in_style_model(model, style: str, change):
    """``model`` with ``change`` applied to the model that generates ``style``."""
    own = model.style_models.get(style)
    if own is not None:
        return model.with_style_model(change(own))
    return change(model)


def calibrate_variance(corpus, model, *, seeds=CALIBRATION_SEEDS, max_gain: float = MAX_VARIANCE_GAIN,
                       gibbs_steps: int = GIBBS_STEPS, match_mean: bool = True, reference: dict | None = None):
    """Set each style's global-variance compensation on the training speech of ``corpus``.

    For every style of ``model`` with training speech in ``corpus``: the model's own output
    (normalised arm features, :func:`~gesturegen.generation.generate.generate_features`) for
    each of that style's training segments with speech, seeds ``seeds`` (correlations drawn
    uniformly, as :func:`~gesturegen.evaluation.quality.training_check` draws them), against
    the person's arm features on the same segments in the same units. Per feature: ``centre``
    the output's mean, ``gain`` the person's standard deviation over the output's, clipped to
    ``[1 / max_gain, max_gain]``; with ``match_mean``, ``target`` such that the scaled
    output's mean over the speech frames (those not in a pause,
    :func:`~gesturegen.evaluation.speech_only.pause_frames`) is the person's there. Only the
    speech frames set the mean: in pauses the rest stage takes the arms to the style's pause
    pose, whatever the model makes there. ``reference``: the corpus's
    :func:`~gesturegen.evaluation.quality.training_reference`, when other calibrations share it.

    Returns
    -------
    (model, report)
        A copy of ``model`` with the scalings (``model.variance_scaling``; a style with a model
        of its own gets it there), and per style the feature names, the person's and the
        output's standard deviations, the gains, the ``shift`` of the centre (normalised units)
        and the frames measured.
    """
    if not (isinstance(max_gain, (int, float)) and not isinstance(max_gain, bool) and max_gain >= 1):
        raise ValueError(f"max_gain must be a number >= 1, got {max_gain!r}")
    fps = float(corpus.fps)
    ref = _with_pauses(corpus, training_reference(corpus) if reference is None else reference)
    segments = corpus.train_segments(paired=True)       # in the reference's order
    report: dict = {"seeds": [int(s) for s in seeds], "max_gain": float(max_gain), "match_mean": bool(match_mean),
                    "styles": {}}
    out = model
    for style in model.styles:
        style_ref = _style_reference(ref, style, fps)
        if style_ref is None:
            continue
        gen_model = model.for_style(style)
        real, made, speech = [], [], []
        for k, (i, (clip, sr), pause) in enumerate(zip(style_ref["segments"], style_ref["speech"],
                                                        style_ref["pauses"])):
            person = gen_model.normalise(segments[i].motion)
            for s in seeds:
                z = generate_features(gen_model, clip, sr=sr, seed=1000 * int(s) + k, correlation="random",
                                      gibbs_steps=gibbs_steps, style=style)
                n = min(z.shape[0], person.shape[0], pause.size)
                made.append(z[:n])
                real.append(person[:n])
                speech.append(~pause[:n])
        real, made, speech = np.concatenate(real), np.concatenate(made), np.concatenate(speech)
        sd_real, sd_made = real.std(axis=0), made.std(axis=0)
        gain = np.clip(sd_real / np.maximum(sd_made, 1e-12), 1.0 / max_gain, max_gain)
        centre = made.mean(axis=0)
        target = centre
        if match_mean and speech.any():
            target = real[speech].mean(axis=0) - gain * (made[speech].mean(axis=0) - centre)
        scaling = VarianceScaling(centre, gain, target)
        report["styles"][style] = {"features": list(gen_model.arm_space.feature_names),
                                   "person_std": [float(v) for v in sd_real], "model_std": [float(v) for v in sd_made],
                                   "gain": [float(v) for v in gain], "shift": [float(v) for v in scaling.shift],
                                   "frames": int(made.shape[0]), "speech_frames": int(speech.sum())}
        out = _in_style_model(out, style, lambda m, sc=scaling, st=style: m.with_variance_scaling({st: sc}))
    return out, report


# A style needs this much of its motion in long pauses (from 1 s in) for a pause pose of its own.
# Chosen on validation folds (docs/model-selection.md, "Pause pose per style"): at 1 s, one fold's
# Speech pose came from the last second of one pause, where the person was lowering the hands.
PAUSE_POSE_MIN_S = 2.0


def calibrate_pause_pose(corpus, model, *, min_s: float = PAUSE_POSE_MIN_S, reference: dict | None = None):
    """Give each style the pose its person settles in during long pauses (module docstring).

    For every style with training speech in ``corpus``: the pauses of that speech as
    ``gesturegen evaluate-speech`` finds them (:func:`~gesturegen.evaluation.speech_only.pause_frames`),
    those of at least ``LONG_PAUSE_S``, and in them the frames from ``REST_AFTER_S`` on; per
    arm feature, the median over the pauses of each pause's median, decoded to degrees, is the
    style's pause pose (each pause counts once, however long, so that no one pause's stance
    makes the pose: 067's opening, the arms spread 114 cm apart for 2.5 s before the first
    words, gave half the Speech style's frames)
    (:meth:`~gesturegen.models.GestureModel.with_pause_pose`). A style with fewer than
    ``min_s`` seconds of such frames keeps the shared rest pose. ``reference``: the corpus's
    :func:`~gesturegen.evaluation.quality.training_reference`, when other calibrations share it.

    Returns
    -------
    (model, report)
        A copy of ``model`` with the poses, and per style the long pauses, the frames, and
        the higher wrist's height in the pose and in the shared rest pose.
    """
    ref = _with_pauses(corpus, training_reference(corpus) if reference is None else reference)
    fps = float(corpus.fps)
    segments = corpus.train_segments(paired=True)       # in the reference's order
    space = corpus.arm_space
    skip = int(round(REST_AFTER_S * fps))
    report: dict = {"min_s": float(min_s), "styles": {}}
    out = model
    for style in model.styles:
        style_ref = _style_reference(ref, style, fps)
        if style_ref is None:
            continue
        held, n_pauses = [], 0
        for k, pause in zip(style_ref["segments"], style_ref["pauses"]):
            for a, b in pause_runs(pause, fps=fps, min_s=LONG_PAUSE_S):
                n_pauses += 1
                held.append(segments[k].motion[a + skip: b])
        frames = int(sum(h.shape[0] for h in held))
        entry = {"long_pauses": n_pauses, "frames": frames}
        if frames >= min_s * fps:
            typical = np.median([np.median(h, axis=0) for h in held if h.shape[0]], axis=0)   # each pause once
            pose = space.codec.decode(typical[None], reference_deg=space.neutral_arms)[0]
            out = _in_style_model(out, style, lambda m, p=pose, st=style: m.with_pause_pose({st: p}))
            entry["higher_wrist"] = model.higher_wrist(pose)
        report["styles"][style] = entry
    if space.rest_arms is not None:
        report["rest_higher_wrist"] = model.higher_wrist(space.rest_arms)
    return out, report


# The retiming rates tried in quiet frames, from the default 0.3 to real time.
PAUSE_PACES = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


def _pooled_pause_ratio(speeds: list[np.ndarray], pauses: list[np.ndarray]) -> float:
    """Mean summed wrist speed in the pause frames over that in the others, over all clips
    (each clip's speed and pause frames cut to the shorter of the two)."""
    cut = [min(a.size, b.size) for a, b in zip(speeds, pauses)]
    s = np.concatenate([a[:n] for a, n in zip(speeds, cut)])
    p = np.concatenate([b[:n] for b, n in zip(pauses, cut)])
    if p.sum() < 1 or (~p).sum() < 1 or s[~p].mean() <= 0:
        return float("nan")
    return float(s[p].mean() / s[~p].mean())


def calibrate_pause_pace(corpus, model, *, paces=PAUSE_PACES, seeds=CALIBRATION_SEEDS,
                         gibbs_steps: int = GIBBS_STEPS, reference: dict | None = None):
    """Choose each style's pause pace (module docstring) on the training speech of ``corpus``.

    For every style of ``model`` with training speech and pauses in it, and every pace of
    ``paces``: generate for that style's training segments as :func:`calibrate_emphasis` does
    (:func:`~gesturegen.evaluation.quality.training_check`, seeds ``seeds``) and measure the summed wrist speed in
    the pause frames (:func:`~gesturegen.evaluation.speech_only.pause_frames`) over that in
    the others, pooled over the segments and seeds; the pace whose ratio is nearest the
    person's on the same speech (in log ratio; ties: the slower) is kept.

    Returns
    -------
    (model, report)
        A copy of ``model`` with the paces (``model.pause_pace``; a style with a model of its
        own gets it there), and per style the person's ratio, the rows of the grid (``pace``,
        ``pause_ratio``) and the ``chosen`` pace.
    """
    ref = _with_pauses(corpus, training_reference(corpus) if reference is None else reference)
    fps = float(corpus.fps)
    report: dict = {"paces": [float(c) for c in paces], "seeds": [int(s) for s in seeds], "styles": {}}
    out = model
    for style in model.styles:
        style_ref = _style_reference(ref, style, fps)
        if style_ref is None:
            continue
        pauses = style_ref["pauses"]
        real = [M.summed_wrist_speed(pos, fps=fps) for pos in style_ref["real_positions"]]
        person = _pooled_pause_ratio(real, pauses)
        if not np.isfinite(person):
            continue
        rows = []
        for c in paces:
            trial = _in_style_model(model, style, lambda m, st=style, v=float(c): m.with_pause_pace({st: v}))
            made = [speed for s in seeds
                    for speed in training_check(corpus, trial, seed=1000 * s, gibbs_steps=gibbs_steps,
                                                reference=style_ref)["summed_speeds"]]
            rows.append({"pace": float(c), "pause_ratio": _pooled_pause_ratio(made, pauses * len(seeds))})
        usable = [r for r in rows if np.isfinite(r["pause_ratio"]) and r["pause_ratio"] > 0]
        if not usable:
            continue
        best = min(usable, key=lambda r: (round(abs(np.log(r["pause_ratio"] / person)), 12), r["pace"]))
        report["styles"][style] = {"person_pause_ratio": person, "rows": rows, "chosen": best["pace"]}
        out = _in_style_model(out, style, lambda m, st=style, v=best["pace"]: m.with_pause_pace({st: v}))
    return out, report


def _grid_table(report: dict, key: str, columns: list[str], cells) -> str:
    """A calibration grid as a Markdown table: per style and tried value of ``key`` one row,
    the chosen value marked, then ``cells(style's entry, row)``, the cells of ``columns``."""
    lines = ["| style | " + " | ".join([key, *columns]) + " |", "|" + " --- |" * (len(columns) + 2)]
    for style, got in report["styles"].items():
        for r in got["rows"]:
            mark = " (chosen)" if r[key] == got["chosen"] else ""
            lines.append(f"| {style} | {r[key]:g}{mark} | " + " | ".join(cells(got, r)) + " |")
    return "\n".join(lines)


def format_pause_pace(report: dict) -> str:
    """:func:`calibrate_pause_pace`'s report as a Markdown table."""
    return _grid_table(report, "pace", ["pause/speech speed", "the person's"],
                       lambda got, r: [f"{r['pause_ratio']:.3f}", f"{got['person_pause_ratio']:.3f}"])


def format_pause_pose(report: dict) -> str:
    """:func:`calibrate_pause_pose`'s report, one line per style."""
    rest = report.get("rest_higher_wrist")
    lines = []
    for style, got in report["styles"].items():
        where = (f"settles with the higher wrist at {got['higher_wrist']:.0f}" if "higher_wrist" in got
                 else "keeps the shared rest pose" + (f" (higher wrist at {rest:.0f})" if rest is not None else ""))
        lines.append(f"{style}: {got['long_pauses']} long pauses, {got['frames']} frames from 1 s in; {where}")
    return "\n".join(lines)


def calibrate(corpus, model, *, seeds=CALIBRATION_SEEDS, gibbs_steps: int = GIBBS_STEPS,
              emphasis_target: str = EMPHASIS_TARGET):
    """What ``gesturegen train`` calibrates after training, in order: each style's pose spread
    (:func:`calibrate_variance`), its pause pose (:func:`calibrate_pause_pose`) and pace
    (:func:`calibrate_pause_pace`), then, on that model, its emphasis strength
    (:func:`calibrate_emphasis`, matched to the person by ``emphasis_target``). Returns the
    model and ``{"variance": ..., "pause_pose": ..., "pause_pace": ..., "emphasis": ...}``, the
    four reports."""
    reference = training_reference(corpus)
    model, variance = calibrate_variance(corpus, model, seeds=seeds, gibbs_steps=gibbs_steps, reference=reference)
    model, pause_pose = calibrate_pause_pose(corpus, model, reference=reference)
    model, pause_pace = calibrate_pause_pace(corpus, model, seeds=seeds, gibbs_steps=gibbs_steps, reference=reference)
    model, emphasis = calibrate_emphasis(corpus, model, seeds=seeds, gibbs_steps=gibbs_steps, reference=reference,
                                         target=emphasis_target)
    return model, {"variance": variance, "pause_pose": pause_pose, "pause_pace": pause_pace, "emphasis": emphasis}


def format_variance(report: dict) -> str:
    """:func:`calibrate_variance`'s report as a Markdown table: per style, the ratio of the
    model's standard deviation to the person's (its median and range over the features) and
    the gains."""
    lines = ["| style | frames | model std / person's (median, range) | gain (median, range) | "
             "centre moved by (median, largest) |", "| --- | --- | --- | --- | --- |"]
    for style, got in report["styles"].items():
        ratio = np.asarray(got["model_std"]) / np.maximum(np.asarray(got["person_std"]), 1e-12)
        gain = np.asarray(got["gain"])
        shift = np.abs(np.asarray(got.get("shift", [0.0])))
        lines.append(f"| {style} | {got['frames']} | {np.median(ratio):.2f} ({ratio.min():.2f}-{ratio.max():.2f}) | "
                     f"{np.median(gain):.2f} ({gain.min():.2f}-{gain.max():.2f}) | "
                     f"{np.median(shift):.2f}, {shift.max():.2f} |")
    return "\n".join(lines)


def _style_reference(ref: dict, style: str, fps: float) -> dict | None:
    """The part of a :func:`training_reference` of one style's takes, with that style's own
    histogram bins (and its pause frames, when :func:`_with_pauses` has found them); None when
    the style has no training speech."""
    keep = [k for k, st in enumerate(ref["styles"]) if st == style]
    if not keep:
        return None
    real = [ref["real_positions"][k] for k in keep]
    out = {"speech": [ref["speech"][k] for k in keep], "styles": [style] * len(keep), "real_positions": real,
           "edges": M.histogram_edges(np.concatenate([M.wrist_speed(p, fps=fps) for p in real])),
           "range": ref["range"], "segments": list(keep)}
    if "pauses" in ref:
        out["pauses"] = [ref["pauses"][k] for k in keep]
    return out


def _with_pauses(corpus, ref: dict) -> dict:
    """``ref`` (a :func:`training_reference`) with the pause frames of its every clip
    (:func:`~gesturegen.evaluation.speech_only.pause_frames`, one per model frame), found once
    for the calibrations that need them."""
    if "pauses" not in ref:
        fps, pcfg = float(corpus.fps), prosody_config(corpus)
        ref["pauses"] = []
        for clip, sr in ref["speech"]:
            pros = extract_prosody(clip, sr=sr, fps=fps, config=pcfg, n_frames=int(round(clip.shape[0] / sr * fps)))
            ref["pauses"].append(pause_frames(pros.pitch_hz, pros.intensity_db, fps=fps))
    return ref


def _with_scale(model, style: str, scale: float):
    """``model`` with ``style``'s emphasis scale set, in the model that generates the style."""
    return _in_style_model(model, style, lambda m: m.with_emphasis_scale({style: scale}))


# How far a grid row is from the person, per target (the smallest is kept; not finite: not usable).
_MISMATCH = {
    "speed": lambda r: r["hellinger_speed"],
    "diversity": lambda r: abs(np.log(r["diversity_ratio"])) if r["diversity_ratio"] > 0 else float("nan"),
    "fid_k": lambda r: r["fid_k"],
}


def _window_kinetics(body: ArmBody, values: list[np.ndarray], fps: float) -> np.ndarray:
    """The AIST++ kinetic features of every 2 s window (``DIVERSITY_HOP`` frames apart) of each
    motion of ``values`` (full-skeleton channel values), the arm joints on the neutral body."""
    feats = [A.kinetic_features(w, fps=fps) for v in values
             if (w := A.windows(body.positions(v), fps=fps, hop_frames=DIVERSITY_HOP)).shape[0]]
    return np.concatenate(feats) if feats else np.zeros((0, 3 * body.n_joints))


def calibrate_emphasis(corpus, model, *, scales=None, seeds=CALIBRATION_SEEDS,
                       gibbs_steps: int = GIBBS_STEPS, reference: dict | None = None,
                       max_excess_pct: float | None = MAX_EXCESS_PCT, target: str = EMPHASIS_TARGET):
    """Choose each style's emphasis scale on the training speech of ``corpus``.

    For every style of ``model`` with training speech in ``corpus`` and every scale of
    ``scales`` (default :data:`EMPHASIS_SCALES`, or :data:`DIVERSITY_SCALES` for the window
    targets): generate for that style's training segments (seeds ``seeds``; correlations
    drawn uniformly, as :func:`~gesturegen.evaluation.quality.training_check` does) and
    measure the wrist-speed histogram's Hellinger distance to the person's real motion and the
    ratio of summed-wrist-speed stds, how far its arm features go beyond their training
    range, and between its 2 s windows the kinetic diversity over the person's
    (``diversity_ratio``) and the kinetic Fréchet distance to the person's windows
    (``fid_k``), both z-scored by the person's windows. Of the scales (with
    ``max_excess_pct``, those that stay within that many percent of the range beyond it, the
    largest over the seeds; scale 1 when none does), the one kept is, for ``target``
    ``"speed"``, the one with the smallest mean distance; for ``"diversity"``, the one whose
    mean diversity ratio is nearest 1; for ``"fid_k"``, the one with the smallest mean FID_k
    (ties: the scale nearest 1).

    Returns
    -------
    (model, report)
        A copy of ``model`` with the chosen scales (``model.emphasis_scale``; a style with a
        model of its own gets it there), and per style the rows of the grid (``scale``,
        ``hellinger_speed``, ``speed_std_ratio``, ``max_excess_pct``, ``diversity_ratio``,
        ``fid_k``), the person's own kinetic diversity there (``person_diversity``) and the
        ``chosen`` scale.
    """
    if target not in EMPHASIS_TARGETS:
        raise ValueError(f"target must be one of {', '.join(EMPHASIS_TARGETS)}, got {target!r}")
    if scales is None:
        scales = EMPHASIS_SCALES if target == "speed" else DIVERSITY_SCALES
    ref = training_reference(corpus) if reference is None else reference
    fps = float(corpus.fps)
    body = ArmBody.from_arm_space(corpus.arm_space)
    segments = corpus.train_segments(paired=True)       # in the reference's order
    report: dict = {"scales": [float(c) for c in scales], "seeds": [int(s) for s in seeds], "styles": {},
                    "max_excess_pct": max_excess_pct, "target": target}

    out = model
    for style in model.styles:
        style_ref = _style_reference(ref, style, fps)
        if style_ref is None:
            continue
        person = _window_kinetics(body, [corpus.arm_space.merge(corpus.arm_degrees(segments[i].motion))
                                         for i in style_ref["segments"]], fps)
        stats = A.feature_stats(person) if person.shape[0] else None
        person_div = BT.feature_diversity((person - stats[0]) / stats[1]) if stats else float("nan")
        rows = []
        for c in scales:
            trial = _with_scale(model, style, float(c))
            checks = [training_check(corpus, trial, seed=1000 * s, gibbs_steps=gibbs_steps, reference=style_ref)
                      for s in seeds]
            ratios, fids = [], []
            for ch in checks:
                made = _window_kinetics(body, ch["values"], fps)
                if stats is None or made.shape[0] < 2:
                    continue
                ratios.append(BT.feature_diversity((made - stats[0]) / stats[1]) / max(person_div, 1e-12))
                fids.append(A.fid(made, person, stats=stats))
            rows.append({"scale": float(c),
                         "hellinger_speed": float(np.mean([ch["hellinger_speed"] for ch in checks])),
                         "speed_std_ratio": float(np.mean([ch["speed_std_ratio"] for ch in checks])),
                         "max_excess_pct": float(max(ch["max_excess_pct"] for ch in checks)),
                         "diversity_ratio": float(np.mean(ratios)) if ratios else float("nan"),
                         "fid_k": float(np.mean(fids)) if fids else float("nan")})
        miss = _MISMATCH[target]
        allowed = [r for r in rows if (max_excess_pct is None or r["max_excess_pct"] <= max_excess_pct)
                   and np.isfinite(miss(r))]
        best = (min(allowed, key=lambda r: (round(miss(r), 12), abs(np.log(r["scale"])))) if allowed
                else {"scale": 1.0})
        report["styles"][style] = {"rows": rows, "chosen": best["scale"], "person_diversity": float(person_div)}
        out = _with_scale(out, style, best["scale"])
    return out, report


def format_calibration(report: dict) -> str:
    """The grid of :func:`calibrate_emphasis` per style, as a Markdown table, the chosen scale marked."""
    return _grid_table(report, "scale", ["Hellinger speed", "speed std ratio", "max excess over the training range",
                                         "diversity / the person's", "FID_k"],
                       lambda got, r: [f"{r['hellinger_speed']:.3f}", f"{r['speed_std_ratio']:.2f}",
                                       f"{r['max_excess_pct']:.1f} %", f"{r.get('diversity_ratio', np.nan):.2f}",
                                       f"{r.get('fid_k', np.nan):.2f}"])
