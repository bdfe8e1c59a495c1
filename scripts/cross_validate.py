"""Measure training settings on validation folds inside the training part (never the test hold-out).

    .venv/bin/python scripts/cross_validate.py [--data DIR [MORE ...]] [--motion-only DIR ...]
        [--takes MAP.toml] [--whole-takes] [--folds 4] [--fold-s 10]
        [--holdout-s 20] [--representation expmap|euler] [--threshold-cm X] [--train-seeds 0 1]
        [--gen-seeds 3] [--config CFG.toml] [--set KEY=VALUE ...] [--fps 30] [--style-model STYLE ...]
        [--calibrate-emphasis] [--emphasis-scales S ...] [--emphasis-target speed|diversity|fid_k]
        [--max-excess PCT]
        [--variance-gains G ...] [--without-limit] [--shared-rest] [--centre-kept]
        [--extra-takes PATH ... [--extra-style STYLE]] [--voices PATH ... [--voice-seeds N]
        [--voice-styles STYLE ...]] [--field [--gen-variants KEY=VALUE[,...] ...]] [--json OUT.json]

Per fold (:mod:`gesturegen.data.folds`): ``prepare`` with the fold's validation blocks
held out (one per take with speech; a mirror's pieces at the same times never train), the
motion-only takes whole, ``train`` with the settings, then the held-out quality measures over
``--gen-seeds`` generation seeds and the one-step prediction errors on the blocks. Prints
one row per fold and training seed (the quality averaged over the validation blocks), one
row per fold, training seed and validation take, and the means. This is how the defaults should be chosen:
a single 10 s validation stretch disagreed with the test hold-out by 28–45 points of
wrist-speed std.

``--extra-takes`` adds takes that train in every fold whole (a second person's, say: an
SMPL-X ``.npz`` is retargeted onto the corpus's skeleton); ``--voices`` measures every fold's
models on speech without motion (other voices) as ``evaluate-speech`` does. ``--field``
measures every fold's last model as the field measures (as ``gesturegen evaluate`` does, on
the validation blocks), and ``--gen-variants`` the same model generated otherwise (without
the smoothing, more Gibbs steps, without the range limit or the pose spread, with another
stroke strength), not retrained.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
COLUMNS = ("r", "r_min", "std_pct", "hellinger", "max_excess_pct", "max_accel_ratio", "above_head_pct",
           "one_step_crbm", "one_step_repeat", "one_step_linear", "original_r", "original_above_head_pct",
           "train_s")


def run_fold(fold, *, cfg, train_seed: int, gen_seeds: int, prepare_kw: dict, style_models=(),
             calibrate: bool = False, calibrate_kw: dict | None = None, variance_gains=(),
             unlimited: bool = False, shared_rest: bool = False, centre_kept: bool = False,
             extra=(), voices=(), voice_seeds: int = 0, voice_styles=(), field: bool = False,
             gen_variants=()) -> list[dict]:
    """The fold's rows: the model trained on the fold's corpus; with ``calibrate`` the same
    model with its emphasis strength calibrated per style on the fold's training speech
    (:func:`gesturegen.training.calibration.calibrate_emphasis`); for each of
    ``variance_gains`` the same model with its variance compensation calibrated on that speech
    with that largest gain (:func:`~gesturegen.training.calibration.calibrate_variance`),
    then its pause pose and pace per style and its emphasis strength (as ``gesturegen train``
    does; with ``shared_rest`` also without them; with ``centre_kept`` also with the
    compensation's centre left where the model's output has it); with ``unlimited`` the model (and
    with ``calibrate`` the model calibrated) without the soft limit to the training range; and
    with ``style_models``
    (styles) the same model with, for each, a model trained on that style's pieces alone
    (prepared in the same way) attached: how generation then makes those styles (with
    ``variance_gains``, calibrated as the last variance row is, as ``gesturegen train`` calibrates
    a model with style models: each style's stages in the model that generates it; with only
    ``calibrate``, its emphasis calibrated). Every row's
    one-step columns are the shared model's bottom layer (a style model's own is not measured).
    ``extra``: more takes (files or folders) that train in every fold whole (in ``fold.takes``
    with their style). ``voices``: speech files the last row's model (the most calibrated one
    asked for) generates for over ``voice_seeds`` seeds, in its default style and in each of
    ``voice_styles`` it has, measured as ``evaluate-speech`` measures (:func:`voice_columns`).
    ``field``: the last row's model also measured as the field measures on the validation
    blocks, as it generates and as each of ``gen_variants`` (:func:`parse_variant`) generates,
    without retraining (:func:`field_columns`)."""
    from gesturegen.data.prepare import prepare
    from gesturegen.evaluation.quality import holdout_quality, one_step_prediction
    from gesturegen.models import train
    from gesturegen.training.calibration import (
        calibrate_emphasis,
        calibrate_pause_pace,
        calibrate_pause_pose,
        calibrate_variance,
    )

    def prepared(data, name, *, holdout_files, motion_only):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return prepare(data, fold.data_dir.parent / name, holdout_files=holdout_files, motion_only=motion_only,
                           takes=fold.takes, progress=False, **prepare_kw)

    corpus = prepared([fold.data_dir, *extra], f"corpus{fold.index}", holdout_files=fold.holdout_files,
                      motion_only=fold.motion_only)
    t0 = time.perf_counter()
    model = train(corpus, cfg, seed=train_seed, progress=False)
    seconds = time.perf_counter() - t0
    o = one_step_prediction(corpus, model)
    out = [_rows(fold, train_seed, "shared", holdout_quality(corpus, model, seeds=range(gen_seeds)), o, seconds)]
    models = [model]                  # each row's model, for the voices

    def calibrated_row(base, name: str, gain: float | None = None, pause_pose: bool = False,
                       match_mean: bool = True) -> dict:
        """``base`` with its emphasis calibrated on the fold's training speech (with ``gain``,
        its pose spread up to that gain first, its centre moved to the person's mean unless not
        ``match_mean``; with ``pause_pose``, each style's pause pose and pace next, as
        ``gesturegen train`` does), measured."""
        t0 = time.perf_counter()
        widened, variance_report = ((base, None) if gain is None else
                                    calibrate_variance(corpus, base, max_gain=gain, match_mean=match_mean))
        if pause_pose:
            widened, _ = calibrate_pause_pose(corpus, widened)
            widened, _ = calibrate_pause_pace(corpus, widened)
        calibrated, report = calibrate_emphasis(corpus, widened, **(calibrate_kw or {}))
        took = time.perf_counter() - t0
        row = _rows(fold, train_seed, name, holdout_quality(corpus, calibrated, seeds=range(gen_seeds)), o,
                    seconds + took)
        # each style's scale where it acts (a style with a model of its own: in that model)
        scales = {st: calibrated.for_style(st).emphasis_scale.get(st) for st in calibrated.styles}
        row.update(emphasis_scale={st: v for st, v in scales.items() if v is not None}, calibration=report)
        if variance_report is not None:
            row["variance"] = variance_report
        models.append(calibrated)
        return row

    if calibrate:
        out.append(calibrated_row(model, "calibrated"))
    if unlimited:
        free = model.with_feature_range(None)
        out.append(_rows(fold, train_seed, "shared, no limit", holdout_quality(corpus, free, seeds=range(gen_seeds)),
                         o, seconds))
        models.append(free)
        if calibrate:
            out.append(calibrated_row(free, "calibrated, no limit"))
    for gain in variance_gains:
        out.append(calibrated_row(model, f"variance <= {gain:g}, calibrated", float(gain), pause_pose=True))
        if centre_kept:
            out.append(calibrated_row(model, f"variance <= {gain:g}, centre kept, calibrated", float(gain),
                                      pause_pose=True, match_mean=False))
        if shared_rest:
            out.append(calibrated_row(model, f"variance <= {gain:g}, calibrated, shared rest pose", float(gain)))
    if style_models:
        combined = model
        for style in style_models:
            takes = [r for r in corpus.recordings if r.style == style]
            stems = {r.stem for r in takes}
            own_corpus = prepared([r.bvh_path for r in takes if r.paired], f"corpus{fold.index}-{style}",
                                  holdout_files=[f for f in fold.holdout_files if Path(f).stem in stems],
                                  motion_only=[r.bvh_path for r in takes if not r.paired])
            t0 = time.perf_counter()
            combined = combined.with_style_model(train(own_corpus, cfg, seed=train_seed, progress=False))
            seconds += time.perf_counter() - t0
        name = "+".join(style_models) + " own"
        if variance_gains:            # calibrated as the last variance row (as `gesturegen train` does)
            gain = float(variance_gains[-1])
            out.append(calibrated_row(combined, f"{name}, variance <= {gain:g}, calibrated", gain, pause_pose=True))
        elif calibrate:
            out.append(calibrated_row(combined, f"{name}, calibrated"))
        else:
            q = holdout_quality(corpus, combined, seeds=range(gen_seeds))
            out.append(_rows(fold, train_seed, name, q, o, seconds))
            models.append(combined)
    if voices:                        # the last row's model: the most calibrated one asked for
        out[-1].update(voice_columns(models[-1], voices, seeds=range(voice_seeds or gen_seeds), styles=voice_styles))
    if field:                         # the same model, as generated with each variant
        got = field_columns(corpus, models[-1], variants=gen_variants, gen_seeds=gen_seeds)
        for t in out[-1]["per_take"]:                # the person elsewhere's r with their own speech
            if "elsewhere" in got["field"].get(t["take"], {}):
                got["field"][t["take"]]["elsewhere"]["r"] = t["elsewhere_own_r"]
        out[-1].update(got)
    return out


VARIANT_KEYS = {"smooth": ("on", "off", "paper"), "gibbs": None, "limit": ("on", "off"), "spread": ("on", "off"),
                "emphasis": None}
FIELD_COLUMNS = ("r", "fid_k", "fid_g", "fgd", "bc", "div_k", "div_fgd", "accel")


# how the model generates when a variant names nothing (parse_variant's starting point)
AS_SHIPPED = {"smooth": True, "gibbs_steps": None, "limit": True, "spread": True, "emphasis": None}


def parse_variant(text: str) -> dict:
    """A generation variant of ``--gen-variants``: comma-separated ``KEY=VALUE`` from
    ``smooth=on|off|paper``, ``gibbs=N`` (Gibbs steps per frame), ``limit=on|off`` (the soft
    limit to the training range), ``spread=on|off`` (the variance compensation, the pose
    spread), ``emphasis=X`` (every style's stroke strength X instead of its calibrated one);
    what is not named stays as the model has it. Returns ``{"name", "smooth", "gibbs_steps",
    "limit", "spread", "emphasis"}``; ValueError names what is wrong."""
    out = {"name": text, **AS_SHIPPED}
    for part in text.split(","):
        key, sep, value = part.strip().partition("=")
        if not sep or key not in VARIANT_KEYS:
            raise ValueError(f"{part!r}: expected KEY=VALUE with KEY one of {', '.join(VARIANT_KEYS)}")
        allowed = VARIANT_KEYS[key]
        if key == "emphasis":
            try:
                strength = float(value)
            except ValueError:
                strength = 0.0
            if not (np.isfinite(strength) and strength > 0):
                raise ValueError(f"{part!r}: an emphasis strength is a number > 0")
            out["emphasis"] = strength
        elif allowed is None:
            try:
                steps = int(value)
            except ValueError:
                steps = 0
            if steps < 1:
                raise ValueError(f"{part!r}: Gibbs steps must be a whole number >= 1")
            out["gibbs_steps"] = steps
        elif value not in allowed:
            raise ValueError(f"{part!r}: expected {key}={'|'.join(allowed)}")
        elif key == "smooth":
            out["smooth"] = {"on": True, "off": False}.get(value, value)
        else:
            out[key] = value == "on"
    return out


def variant_model(model, variant: dict):
    """``model`` as ``variant`` (:func:`parse_variant`) generates: without its range limit,
    without its variance compensation, with another stroke strength, as asked (its training
    and calibration otherwise kept)."""
    if variant["emphasis"] is not None:
        model = model.with_emphasis_scale({st: variant["emphasis"] for st in model.styles})
    if not variant["limit"]:
        model = model.with_feature_range(None)
    if not variant["spread"]:
        model = model.with_variance_scaling({st: None for st in model.variance_scaling})
    return model


def field_columns(corpus, model, *, variants, gen_seeds: int, encoder_seed: int = 0) -> dict:
    """The field's measures (:func:`gesturegen.evaluation.field.field_measures`, as
    ``gesturegen evaluate`` takes them) on the fold's validation blocks, for ``model`` as it
    generates (``generated``) and as each of ``variants`` (:func:`parse_variant`) generates,
    beside the mismatched motion, segment selection and the person elsewhere (the median over
    their windows): an FGD encoder trained on the fold corpus's training motion (seed
    ``encoder_seed``), each generated motion over ``gen_seeds`` seeds (stretch k with seed
    s + k; the measures averaged over the seeds) and its synchrony r over the same seeds
    (r as :func:`~gesturegen.evaluation.quality.holdout_quality` measures it; the person
    elsewhere's, their own speech's, is left to the caller: NaN here), and ``accel``: its
    largest wrist acceleration over the training motion's largest (the smoothing stage's
    threshold; the largest over the seeds). Returns ``{"field": {take: {condition: {column:
    value}}}, "encoder_sha256"}`` with the columns of :data:`FIELD_COLUMNS`."""
    from gesturegen.defaults import GIBBS_STEPS
    from gesturegen.evaluation import metrics as M
    from gesturegen.evaluation.encoder import train_encoder
    from gesturegen.evaluation.field import field_measures
    from gesturegen.evaluation.heldout import (
        clip_metrics,
        fit_length,
        heldout_stretches,
        metric_bins,
        reference_histograms,
        style_options,
    )
    from gesturegen.generation import generator_for
    from gesturegen.generation.stages.smoothing import wrist_acceleration
    from gesturegen.motion.types import Motion

    encoder = train_encoder(corpus, seed=encoder_seed)
    stretches, _ = heldout_stretches(corpus, None, seed=0, gibbs_steps=GIBBS_STEPS, progress=False)
    runs = [{"name": "generated", **AS_SHIPPED}, *variants]
    def wrists(values: np.ndarray) -> np.ndarray:
        return M.wrist_positions(Motion(corpus.skeleton, values, 1.0 / fps), list(corpus.wrist_joints))

    def sync_r(st: dict, pos: np.ndarray) -> float:      # as holdout_quality measures r
        kw = metric_bins([st], fps)
        ref = reference_histograms(st["positions"]["original"], **kw)
        return float(clip_metrics(pos, ref, st["intensity_db"], noise_floor_db=st["noise_floor_db"], **kw)["sync_r"])

    def accel(pos: np.ndarray) -> float:        # the largest wrist acceleration, over the training motion's
        return float(wrist_acceleration(pos, fps=fps).max() / corpus.max_wrist_accel)

    fps = float(corpus.fps)
    real = [c for c in ("original", "mismatched", "segment_selection") if all(c in st["values"] for st in stretches)]
    pos_of = {c: {st["recording"]: wrists(st["values"][c]) for st in stretches} for c in real}
    r_of = {c: {st["recording"]: sync_r(st, pos_of[c][st["recording"]]) for st in stretches} for c in real}
    accel_of = {c: {name: accel(pos) for name, pos in pos_of[c].items()} for c in real}
    for v in runs:
        m = variant_model(model, v)
        steps = v["gibbs_steps"] or GIBBS_STEPS
        generate = generator_for(m)
        r_of[v["name"]], accel_of[v["name"]] = {}, {}
        for k, st in enumerate(stretches):
            options, _ = style_options(m, st.get("style"))
            audio, sr = st["audio"]
            rs = []
            for s in range(gen_seeds):
                gen = generate(audio, sr=sr, seed=s + k, gibbs_steps=steps, smooth=v["smooth"], **options)
                values = fit_length(np.asarray(gen.values, dtype=np.float64), st["n_frames"])
                st["values"][f"{v['name']}#{s}"] = values
                pos = wrists(values)
                rs.append(sync_r(st, pos))
                accel_of[v["name"]][st["recording"]] = max(accel_of[v["name"]].get(st["recording"], 0.0), accel(pos))
            r_of[v["name"]][st["recording"]] = float(np.mean(rs))
    conds = ["original", "mismatched", "segment_selection",
             *[f"{v['name']}#{s}" for v in runs for s in range(gen_seeds)]]
    conds = [c for c in conds if all(c in st["values"] for st in stretches)]
    f = field_measures(corpus, stretches, conds, encoders={"fold": encoder}, seed=0)

    def cols(row: dict) -> dict:
        return {"fid_k": row.get("fid_k", float("nan")), "fid_g": row.get("fid_g", float("nan")),
                "fgd": row.get("fgd:fold", float("nan")), "bc": row.get("bc", float("nan")),
                "div_k": row.get("div_k", float("nan")), "div_fgd": row.get("div_fgd", float("nan"))}

    out = {}
    for take in f["takes"]:
        name, rows = take["recording"], take["rows"]
        got = {c: dict(cols({m: x["mean"] for m, x in rows[c].items()}), r=r_of[c][name], accel=accel_of[c][name])
               for c in ("mismatched", "segment_selection") if c in rows}
        got["original"] = {"r": r_of["original"][name], "accel": accel_of["original"][name],
                           "bc": rows["original"]["bc"]["mean"],
                           "div_k": rows["original"]["div_k"]["mean"],
                           "div_fgd": rows["original"].get("div_fgd", {}).get("mean", float("nan"))}
        if take.get("elsewhere"):
            got["elsewhere"] = dict(cols(take["elsewhere"]["median"]), r=float("nan"))   # r: run_fold's
        for v in runs:
            per = [cols({m: x["mean"] for m, x in rows[f"{v['name']}#{s}"].items()}) for s in range(gen_seeds)]
            got[v["name"]] = dict({c: _finite_mean(p[c] for p in per) for c in per[0]}, r=r_of[v["name"]][name],
                                  accel=accel_of[v["name"]][name])
        out[name] = got
    return {"field": out, "encoder_sha256": encoder.sha256}


def field_table(rows: list[dict]) -> str:
    """One row per validation take and condition: the field's measures averaged over the
    folds and training seeds that have them (:func:`field_columns`)."""
    rows = [r for r in rows if "field" in r]
    if not rows:
        return ""
    lines = ["| take | condition | " + " | ".join(FIELD_COLUMNS) + " | folds |",
             "|" + " --- |" * (len(FIELD_COLUMNS) + 3)]
    takes = dict.fromkeys(t for r in rows for t in r["field"])
    for take in takes:
        mine = [r["field"][take] for r in rows if take in r["field"]]
        for cond in dict.fromkeys(c for m in mine for c in m):
            have = [m[cond] for m in mine if cond in m]
            lines.append(f"| {take} | {cond} | " + " | ".join(
                f"{_finite_mean(h.get(c, float('nan')) for h in have):.3f}" for c in FIELD_COLUMNS)
                + f" | {len(have)} |")
    return "\n".join(lines)


def voice_groups(voices) -> list[tuple[str, list[Path]]]:
    """The speech files of ``voices`` (files; folders: every audio file under them), grouped:
    a folder is one group (its name), a file its own (its stem)."""
    from gesturegen.audio.load import AUDIO_SUFFIXES

    groups = []
    for v in map(Path, voices):
        if v.is_dir():
            files = sorted(p for p in v.rglob("*") if p.suffix.lower() in AUDIO_SUFFIXES)
            groups.append((v.name, files))
        else:
            groups.append((v.stem, [v]))
    return groups


def voice_columns(model, voices, *, seeds, styles=()) -> dict:
    """Per voice group and style generated in, the means over its files and ``seeds`` of the
    synchrony r, the same with the motion turned half the clip round (``r_shifted``, the
    mismatched reference) and the pause/speech wrist-speed ratio
    (:func:`gesturegen.evaluation.speech_only.speech_report`); ``voices`` as
    :func:`voice_groups`. Keys ``voice_r``, ``voice_r_shifted``, ``voice_pause_ratio``:
    ``{"GROUP" or "GROUP @ STYLE": value}``."""
    from gesturegen.evaluation.speech_only import speech_report

    out = {"voice_r": {}, "voice_r_shifted": {}, "voice_pause_ratio": {}}
    for style in (None, *[st for st in styles if st in model.styles]):
        for name, files in voice_groups(voices):
            rows = speech_report(model, files, seeds=list(seeds), **({} if style is None else {"style": style}))
            key = name if style is None else f"{name} @ {style}"
            out["voice_r"][key] = _finite_mean(r.r for r in rows)
            out["voice_r_shifted"][key] = _finite_mean(r.r_shifted for r in rows)
            out["voice_pause_ratio"][key] = _finite_mean(r.pause_speed_ratio for r in rows)
    return out


def voice_table(rows: list[dict]) -> str:
    """One row per model and voice group: the means over folds and training seeds."""
    rows = [r for r in rows if "voice_r" in r]
    if not rows:
        return ""
    lines = ["| model | voices | r | r shifted (mismatched) | pause / speech speed | folds x seeds |",
             "| --- | --- | --- | --- | --- | --- |"]
    for model in dict.fromkeys(r["model"] for r in rows):
        mine = [r for r in rows if r["model"] == model]
        for key in mine[0]["voice_r"]:
            lines.append(f"| {model} | {key} | {_finite_mean(r['voice_r'][key] for r in mine):.3f} | "
                         f"{_finite_mean(r['voice_r_shifted'][key] for r in mine):.3f} | "
                         f"{_finite_mean(r['voice_pause_ratio'][key] for r in mine):.3f} | {len(mine)} |")
    return "\n".join(lines)


def _rows(fold, train_seed: int, model: str, q: dict, o: dict, seconds: float) -> dict:
    rows, ref = q["seeds"], q["reference"]["original"]
    per_take = [{"fold": fold.index, "train_seed": train_seed, "model": model, "take": t["recording"],
                 "style": t["style"],
                 "r": float(np.mean([r["r"] for r in t["seeds"]])), "r_min": float(min(r["r"] for r in t["seeds"])),
                 "std_pct": float(100 * np.mean([r["speed_std_cm_s"] for r in t["seeds"]])
                                  / t["reference"]["original"]["speed_std_cm_s"]),
                 "hellinger": float(np.mean([r["hellinger_speed"] for r in t["seeds"]])),
                 "max_excess_pct": float(max(r["max_excess_pct"] for r in t["seeds"])),
                 "above_head_pct": float(np.mean([r.get("above_head_pct", np.nan) for r in t["seeds"]])),
                 "original_r": t["reference"]["original"]["r"],
                 "original_above_head_pct": t["reference"]["original"].get("above_head_pct", float("nan")),
                 "mismatched_r": t["reference"].get("mismatched", {}).get("r", float("nan")),
                 "height_w1_cm": _finite_mean(r["height_w1_cm"] for r in t["seeds"]),
                 "spread_w1_cm": _finite_mean(r["spread_w1_cm"] for r in t["seeds"]),
                 "pause_ratio": _finite_mean(r["pause_ratio"] for r in t["seeds"]),
                 "original_pause_ratio": t["reference"]["original"]["pause_ratio"],
                 "pauses_to_rest_pct": _finite_mean(r["pauses_to_rest_pct"] for r in t["seeds"]),
                 "original_pauses_to_rest_pct": t["reference"]["original"]["pauses_to_rest_pct"],
                 **_elsewhere_columns(t["reference"])}
                for t in q["takes"]]
    return {"fold": fold.index, "train_seed": train_seed, "model": model, "per_take": per_take,
            "r": float(np.mean([r["r"] for r in rows])), "r_min": float(min(r["r"] for r in rows)),
            "std_pct": float(100 * np.mean([r["speed_std_cm_s"] for r in rows]) / ref["speed_std_cm_s"]),
            "hellinger": float(np.mean([r["hellinger_speed"] for r in rows])),
            "max_excess_pct": float(max(r["max_excess_pct"] for r in rows)),
            "max_accel_ratio": float(max(r["max_accel_ratio"] for r in rows)),
            "above_head_pct": float(np.mean([r.get("above_head_pct", np.nan) for r in rows])),
            "original_above_head_pct": ref.get("above_head_pct", float("nan")),
            "one_step_crbm": o["crbm"], "one_step_repeat": o["repeat_last_frame"], "one_step_linear": o["linear_ar"],
            "original_r": ref["r"], "original_max_excess_pct": ref["max_excess_pct"], "train_s": seconds}


def _finite_mean(values) -> float:
    v = np.asarray(list(values), dtype=np.float64)
    return float(v[np.isfinite(v)].mean()) if np.isfinite(v).any() else float("nan")


def _elsewhere_columns(reference: dict) -> dict:
    """The person elsewhere (the median over their windows) in the units of the take row:
    their synchrony with their own speech, the std as a share of the original's."""
    e = reference.get("elsewhere")
    if e is None:
        return {name: float("nan") for name in ELSEWHERE_COLUMNS}
    return {"elsewhere_own_r": e["median"].get("own_r", float("nan")),
            "elsewhere_std_pct": float(100 * e["median"]["speed_std_cm_s"] / reference["original"]["speed_std_cm_s"]),
            "elsewhere_hellinger": e["median"]["hellinger_speed"],
            "elsewhere_above_head_pct": e["median"].get("above_head_pct", float("nan")),
            "elsewhere_height_w1_cm": e["median"].get("height_w1_cm", float("nan")),
            "elsewhere_spread_w1_cm": e["median"].get("spread_w1_cm", float("nan"))}


ELSEWHERE_COLUMNS = ("elsewhere_own_r", "elsewhere_std_pct", "elsewhere_hellinger", "elsewhere_above_head_pct",
                     "elsewhere_height_w1_cm", "elsewhere_spread_w1_cm")
TAKE_COLUMNS = ("r", "r_min", "std_pct", "hellinger", "max_excess_pct", "above_head_pct", "original_r",
                "original_above_head_pct", "mismatched_r", "height_w1_cm", "spread_w1_cm",
                *ELSEWHERE_COLUMNS, "pause_ratio", "original_pause_ratio",
                "pauses_to_rest_pct", "original_pauses_to_rest_pct")


def take_table(rows: list[dict]) -> str:
    """One row per fold, training seed, model and validation take, then the means per model
    and take."""
    head = "| fold | train seed | model | take | style | " + " | ".join(TAKE_COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (len(TAKE_COLUMNS) + 5)]
    for r in rows:
        lines.append(f"| {r['fold']} | {r['train_seed']} | {r['model']} | {r['take']} | {r['style']} | "
                     + " | ".join(f"{r[c]:.3f}" for c in TAKE_COLUMNS) + " |")
    for key in dict.fromkeys((r["model"], r["take"]) for r in rows):
        mine = [r for r in rows if (r["model"], r["take"]) == key]
        lines.append(f"| mean | | {key[0]} | {key[1]} | {mine[0]['style']} | "
                     + " | ".join(f"{_finite_mean(r[c] for r in mine):.3f}" for c in TAKE_COLUMNS) + " |")
    return "\n".join(lines)


def table(rows: list[dict]) -> str:
    head = "| fold | train seed | model | " + " | ".join(COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (len(COLUMNS) + 3)]
    for r in rows:
        lines.append(f"| {r['fold']} | {r['train_seed']} | {r['model']} | "
                     + " | ".join(f"{r[c]:.3f}" for c in COLUMNS) + " |")
    for model in dict.fromkeys(r["model"] for r in rows):
        mean = {c: float(np.mean([r[c] for r in rows if r["model"] == model])) for c in COLUMNS}
        lines.append(f"| mean | | {model} | " + " | ".join(f"{mean[c]:.3f}" for c in COLUMNS) + " |")
    return "\n".join(lines)


def _extra_take_map(extra, style, takes_path) -> dict:
    """The fold take map's entries for the ``--extra-takes``: each take's style (``style``, else
    what the take map or its name gives)."""
    from gesturegen.data.takes import find_takes, read_take_map

    if not extra:
        return {}
    take_map = read_take_map(takes_path) if takes_path is not None else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        found = find_takes(list(extra), take_map=take_map)
    return {t.name: {"style": style or t.style} for t in found}


def _write_json(args, cfg, calibrate_kw: dict, rows: list[dict]) -> None:
    """The rows and settings, written whole (a temporary file renamed over ``args.json``)."""
    tmp = args.json.with_name(args.json.name + ".tmp")
    tmp.write_text(json.dumps({"settings": args.settings, "config": cfg.to_dict(), "fps": args.fps,
                               "style_models": args.style_models, "calibration": calibrate_kw,
                               "variance_gains": args.variance_gains, "representation": args.representation,
                               "extra_takes": [str(p) for p in args.extra_takes], "extra_style": args.extra_style,
                               "voices": [str(p) for p in args.voices], "field": args.field,
                               "gen_variants": args.gen_variants, "rows": rows}, indent=1))
    tmp.replace(args.json)


def main(argv=None) -> int:
    from gesturegen.data.folds import write_folds
    from gesturegen.data.representation import DEFAULT_REPRESENTATION, REPRESENTATIONS
    from gesturegen.defaults import EMPHASIS_TARGETS, data_dir
    from gesturegen.models import load_config, parse_overrides

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, nargs="+", default=[data_dir() / "zeggs"],
                    help="folders (or BVH files) of takes with speech (default: zeggs in the data folder, "
                         "$GESTUREGEN_DATA)")
    ap.add_argument("--motion-only", type=Path, action="append", default=[], metavar="DIR",
                    help="a folder or BVH file of motion without speech (repeatable): in every fold whole")
    ap.add_argument("--takes", type=Path, default=None, metavar="MAP.toml", help="take map (styles, mirrors)")
    ap.add_argument("--whole-takes", action="store_true", help="train on every frame, not only gesture segments")
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--fold-s", type=float, default=10.0)
    ap.add_argument("--holdout-s", type=float, default=20.0, help="test hold-out left out of every fold")
    ap.add_argument("--representation", default=DEFAULT_REPRESENTATION, choices=REPRESENTATIONS)
    ap.add_argument("--threshold-cm", type=float, default=None, help="gesture threshold; default Otsu")
    ap.add_argument("--train-seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--gen-seeds", type=int, default=3)
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--fps", type=float, default=30.0, help="model frame rate (default 30; the shipped model: 15)")
    ap.add_argument("--style-model", dest="style_models", action="append", default=[], metavar="STYLE",
                    help="also measure the model with a model of its own for STYLE, trained on that style's "
                         "pieces of the fold alone (repeatable)")
    ap.add_argument("--calibrate-emphasis", action="store_true",
                    help="also measure the model with its emphasis strength calibrated per style on the "
                         "fold's training speech")
    ap.add_argument("--emphasis-scales", type=float, nargs="+", default=None, metavar="SCALE",
                    help="the scales the calibration tries (default: the package's)")
    ap.add_argument("--emphasis-target", default=None, choices=EMPHASIS_TARGETS,
                    help="what the emphasis calibration matches to the person on the training speech: the "
                         "wrist-speed histogram (speed), the kinetic diversity between 2 s windows "
                         "(diversity, the default) or those windows' kinetic Fréchet distance (fid_k)")
    ap.add_argument("--max-excess", type=float, default=None, metavar="PCT",
                    help="the calibration's bound on the training speech's excess over the training range "
                         "(default: none)")
    ap.add_argument("--variance-gains", type=float, nargs="+", default=[], metavar="G",
                    help="also measure the model with its variance compensation calibrated on the fold's "
                         "training speech, gains up to G (one row per G), then its emphasis strength")
    ap.add_argument("--without-limit", action="store_true",
                    help="also measure the model (and with --calibrate-emphasis the calibrated model) without "
                         "the soft limit to the training range")
    ap.add_argument("--shared-rest", action="store_true",
                    help="with --variance-gains, also measure the calibrated model without the pause pose and "
                         "pace per style (every style resting in the corpus's one rest pose, at one pace)")
    ap.add_argument("--centre-kept", action="store_true",
                    help="with --variance-gains, also measure the calibrated model with the pose spread's "
                         "centre left at the model's own mean (not moved to the person's)")
    ap.add_argument("--extra-takes", type=Path, nargs="+", default=[], metavar="PATH",
                    help="more takes with speech (files or folders; BVH or SMPL-X .npz, retargeted onto the "
                         "corpus's skeleton) that train in every fold whole: no validation block, no hold-out")
    ap.add_argument("--extra-style", default=None, metavar="STYLE",
                    help="the style of the --extra-takes (default: from their names, else 'default')")
    ap.add_argument("--voices", type=Path, nargs="+", default=[], metavar="PATH",
                    help="speech without motion (files; a folder is one group of voices) every fold's last "
                         "model (the most calibrated) generates for, measured as evaluate-speech measures "
                         "(r, r shifted, pause speed)")
    ap.add_argument("--voice-seeds", type=int, default=0, help="generation seeds for the voices (default --gen-seeds)")
    ap.add_argument("--voice-styles", nargs="+", default=[], metavar="STYLE",
                    help="also generate the voices in these styles (where a fold's model has them)")
    ap.add_argument("--field", action="store_true",
                    help="also measure every fold's last model (the most calibrated) as the field measures on "
                         "the validation blocks (FID_k, FID_g, FGD in an encoder trained on the fold's training "
                         "motion, BC, diversities) beside mismatched motion, segment selection and the person "
                         "elsewhere")
    ap.add_argument("--gen-variants", nargs="+", default=[], metavar="KEY=VALUE[,KEY=VALUE]",
                    help="with --field, the same model also generated with each variant, not retrained: "
                         "smooth=on|off|paper, gibbs=N, limit=on|off, spread=on|off (the variance compensation), "
                         "emphasis=X (every style's stroke strength)")
    ap.add_argument("--json", type=Path, default=None, help="write the rows and settings here (after every fold)")
    args = ap.parse_args(argv)
    try:
        gen_variants = [parse_variant(v) for v in args.gen_variants]
    except ValueError as exc:
        print(f"error: --gen-variants: {exc}", file=sys.stderr)
        return 2
    if gen_variants and not args.field:
        print("error: --gen-variants: needs --field", file=sys.stderr)
        return 2
    calibrate_kw = {k: v for k, v in (("scales", args.emphasis_scales), ("max_excess_pct", args.max_excess),
                                      ("target", args.emphasis_target)) if v is not None}

    cfg = load_config(args.config, overrides=parse_overrides(args.settings))
    prepare_kw = {"representation": args.representation, "threshold_cm": args.threshold_cm, "fps": args.fps,
                  "segments": "whole" if args.whole_takes else "gesture"}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folds = write_folds(args.data, tmp, n_folds=args.folds, fold_s=args.fold_s, holdout_s=args.holdout_s,
                            fps=args.fps, motion_only=args.motion_only, takes=args.takes)
        extra_map = _extra_take_map(args.extra_takes, args.extra_style, args.takes)
        for fold in folds:
            fold = dataclasses.replace(fold, takes={**fold.takes, **extra_map})
            for seed in args.train_seeds:
                got = run_fold(fold, cfg=cfg, train_seed=seed, gen_seeds=args.gen_seeds, prepare_kw=prepare_kw,
                               style_models=tuple(args.style_models), calibrate=args.calibrate_emphasis,
                               calibrate_kw=calibrate_kw, variance_gains=tuple(args.variance_gains),
                               unlimited=args.without_limit, shared_rest=args.shared_rest,
                               centre_kept=args.centre_kept, extra=tuple(args.extra_takes),
                               voices=tuple(args.voices), voice_seeds=args.voice_seeds,
                               voice_styles=tuple(args.voice_styles), field=args.field,
                               gen_variants=tuple(gen_variants))
                rows.extend(got)
                if args.json is not None:             # what has been measured so far
                    _write_json(args, cfg, calibrate_kw, rows)
                if args.field:
                    print(field_table(got), file=sys.stderr)
                blocks = ", ".join(f"{name} {a:.1f}-{b:.1f} s" for name, (a, b) in fold.blocks.items())
                for row in got:
                    scales = "".join(f", {st} emphasis x{v:g}" for st, v in row.get("emphasis_scale", {}).items())
                    print(f"fold {fold.index} ({blocks}), train seed {seed}, {row['model']}: r {row['r']:.3f}, "
                          f"std {row['std_pct']:.0f} %, Hellinger {row['hellinger']:.3f}{scales}", file=sys.stderr)
    print(f"settings: {' '.join(args.settings) or 'defaults'}; representation {args.representation}; "
          f"{args.fps:g} fps; {args.gen_seeds} generation seeds per fold")
    print(table(rows))
    print()
    print(take_table([t for r in rows for t in r["per_take"]]))
    if args.voices:
        print()
        print(voice_table(rows))
    if args.field:
        print()
        print(field_table(rows))
    if args.json is not None:
        _write_json(args, cfg, calibrate_kw, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
