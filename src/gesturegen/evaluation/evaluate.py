"""``gesturegen evaluate``: the paper's original / generated / mismatched comparison, measured.

On the corpus's held-out speech (segments with ``split == "holdout"``), each condition gives
one motion of the whole held-out stretch:

* ``original``          — the real motion for that speech (``Segment.full_motion``);
* ``generated``         — ``model.generate`` on the held-out audio span (when a model is given);
* ``mismatched``        — real motion of the same speaker from another, non-overlapping part
  of the same recording, same length (the paper's "unmatched", section 4.1). It is read
  from the recording's source BVH (``Recording.bvh_path``, resampled to the corpus frame
  rate), so that it is the whole real body like ``original``. When the BVH cannot be read,
  the recording's training segments (arm channels on the neutral body) are used instead
  and the report says so;
* ``segment_selection`` — the nearest-prosody segment-selection baseline (Levine et al. 2009
  style, :mod:`gesturegen.evaluation.baselines`), arms on the neutral body;
* ``neutral``           — the neutral pose held still;
* ``original_arms``     — the original's arm channels on the neutral body: the control
  that says how much of the original's numbers come from arm motion alone, which is what
  ``generated`` and ``segment_selection`` produce.

Per clip (``n_clips`` random clips of ``clip_s`` seconds, seeded; the paper's user study
used 14 clips of 2–7 s) and per condition: synchrony (r at the best lag within ±0.5 s and
that lag), beat alignment, summed-wrist-speed std and mean, mean acceleration and jerk, and
Hellinger distances of the speed and acceleration histograms to the original's; means with
bootstrap 95 % intervals over clips and paired tests. Per condition over all clips: the
Fréchet distance of kinetic features to the original and the diversity. Over each whole
held-out stretch: the numbers of DESIGN.md's prototype table (r at best lag, wrist-speed
std, Hellinger to the original speed histogram).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .._atomic import check_output_dir
from ..errors import AudioError, BVHError, ConfigError, CorpusError, ModelError
from ..motion.types import Motion
from ..generation.generate import merge_arms
from . import baselines as B
from . import metrics as M
from . import stats as S

CONDITIONS = ("original", "generated", "mismatched", "segment_selection", "neutral", "original_arms")
CLIP_METRICS = ("sync_r", "sync_lag_s", "beat_alignment", "speed_std_cm_s", "mean_speed_cm_s",
                "mean_accel_cm_s2", "mean_jerk_cm_s3", "hellinger_speed", "hellinger_accel")
PAIRS = (("generated", "mismatched"), ("generated", "original"), ("generated", "segment_selection"),
         ("original", "mismatched"))
N_CLIPS = 40
CLIP_S = (2.0, 7.0)
FRECHET_N_BOOT = 200


def _prosody_config(corpus):
    from ..audio.prosody import ProsodyConfig

    d = corpus.config.get("prosody") if isinstance(corpus.config, dict) else None
    if not d:
        return ProsodyConfig()
    try:
        return ProsodyConfig.from_dict(d)
    except ConfigError as exc:
        raise CorpusError("corpus.json", f"prosody settings are invalid ({exc.message}); prepare again") from None


def _audio_span(recording, start_frame: int, n_frames: int, fps: float, *, cache: dict | None = None):
    """Samples of ``recording``'s audio from start_frame / fps for n_frames / fps s, and sr.

    ``cache`` (audio path -> (samples, sr)) keeps each file decoded once across calls.
    """
    from ..audio.load import load_audio

    if cache is None:
        samples, sr = load_audio(recording.audio_path)
    else:
        if recording.audio_path not in cache:
            cache[recording.audio_path] = load_audio(recording.audio_path)
        samples, sr = cache[recording.audio_path]
    a = int(round(start_frame / fps * sr))
    b = a + int(round(n_frames / fps * sr))
    if a >= samples.shape[0]:
        raise AudioError(recording.audio_path, f"shorter than the held-out stretch starting at "
                                               f"{start_frame / fps:.2f} s; prepare the corpus again")
    return samples[a:b], sr


def _fit_length(values: np.ndarray, n: int) -> np.ndarray:
    """Cut to n frames, or repeat the last frame up to n."""
    if values.shape[0] >= n:
        return values[:n]
    return np.concatenate([values, np.repeat(values[-1:], n - values.shape[0], axis=0)])


def _mismatch_source(corpus, recording, cache: dict) -> tuple[np.ndarray, list, str]:
    """Full-skeleton values of a recording for the mismatched condition, its holdout ranges, the source."""
    if recording.stem in cache:
        return cache[recording.stem]
    from ..data.resample import resample_motion
    from ..motion.bvh import read_bvh

    holdout = [(s.start_frame, s.start_frame + s.n_frames) for s in corpus.holdout_segments()
               if s.recording == recording.stem]
    try:
        motion = read_bvh(recording.bvh_path)
        if abs(motion.fps - corpus.fps) > 1e-6 * corpus.fps:
            motion = resample_motion(motion, fps=corpus.fps)
        if motion.values.shape[1] != corpus.skeleton.n_channels:
            raise BVHError(recording.bvh_path, "skeleton differs from the corpus's")
        out = (motion.values[: recording.n_frames], holdout, f"source BVH {Path(recording.bvh_path).name}")
    except BVHError as exc:
        train = [corpus.arm_degrees(s.motion) for s in corpus.train_segments() if s.recording == recording.stem]
        if not train:
            raise CorpusError(recording.bvh_path, f"cannot build the mismatched condition: {exc.message}, "
                                                  "and the recording has no training segments") from None
        arms = np.concatenate(train)
        full = merge_arms(arms, channel_index=corpus.channel_index, neutral_pose=corpus.neutral_pose)
        # the segments are not contiguous: no mismatched part may straddle a seam between them
        seams = [(int(b), int(b)) for b in np.cumsum([t.shape[0] for t in train])[:-1]]
        out = (full, seams, f"training segments of {recording.stem} (arms on the neutral body; BVH unreadable: "
                            f"{exc.message})")
    cache[recording.stem] = out
    return out


def _metric_bins(stretches: list[dict], fps: float) -> dict:
    """The keywords of :func:`_clip_metrics` for these stretches: ``fps`` and the speed and
    acceleration histogram bins, set by the original motion of all of them together."""
    orig_all = np.concatenate([s["positions"]["original"] for s in stretches])
    return {"fps": fps, "speed_edges": M.histogram_edges(M.wrist_speed(orig_all, fps=fps)),
            "accel_edges": M.histogram_edges(M.wrist_acceleration(orig_all, fps=fps))}


def _reference_histograms(ref: np.ndarray, *, fps: float, speed_edges: np.ndarray,
                          accel_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The original's wrist-speed and acceleration histograms, computed once for all the
    conditions compared with it."""
    return (M.histogram(M.wrist_speed(ref, fps=fps), bin_edges=speed_edges),
            M.histogram(M.wrist_acceleration(ref, fps=fps), bin_edges=accel_edges))


def _clip_metrics(pos: np.ndarray, ref_hists: tuple[np.ndarray, np.ndarray], intensity_db: np.ndarray, *,
                  fps: float, speed_edges: np.ndarray, accel_edges: np.ndarray) -> dict:
    """The per-clip metrics of wrist positions ``pos`` (n, J, 3) against the original, whose
    histograms are ``ref_hists`` (:func:`_reference_histograms`)."""
    speed = M.wrist_speed(pos, fps=fps)                       # (n, J)
    summed = speed.sum(axis=1)
    accel = M.wrist_acceleration(pos, fps=fps)
    sync = M.lagged_correlation(intensity_db, summed, fps=fps)
    beats = M.motion_beats(summed, fps=fps)
    peaks = M.prosody_peaks(intensity_db, fps=fps)
    hist = M.histogram(speed, bin_edges=speed_edges)
    h_speed = M.hellinger_distance(hist, ref_hists[0])
    h_accel = M.hellinger_distance(M.histogram(accel, bin_edges=accel_edges), ref_hists[1])
    return {"sync_r": sync["r"], "sync_lag_s": sync["lag_s"],
            "beat_alignment": M.beat_alignment(beats, peaks),
            "speed_std_cm_s": float(summed.std()), "mean_speed_cm_s": float(summed.mean()),
            "mean_accel_cm_s2": float(accel.mean()), "mean_jerk_cm_s3": M.mean_jerk(pos, fps=fps),
            "hellinger_speed": h_speed, "hellinger_accel": h_accel,
            "_r_per_lag": sync["r_per_lag"], "_lags_s": sync["lags_s"], "_speed_hist": hist}


def _stretches(corpus, model, *, seed: int, gibbs_steps: int, progress: bool,
               correlation="sample") -> tuple[list[dict], list[str]]:
    """Per held-out segment: intensity, prosody tracks, and wrist positions of every condition."""
    from ..audio.prosody import extract_prosody

    fps, skel, wrists = corpus.fps, corpus.skeleton, list(corpus.wrist_joints)
    recs = {r.stem: r for r in corpus.recordings}
    train = corpus.train_segments()
    db_pros = [B.prosody_tracks(s.labels, label_window=corpus.label_window) for s in train]
    db_mot = [s.motion for s in train]
    pcfg = _prosody_config(corpus)
    cache, audio_cache, notes, out = {}, {}, [], []

    def wpos(values):
        return M.wrist_positions(Motion(skel, values, 1.0 / fps), wrists)

    def arms_on_body(arms):
        return merge_arms(arms, channel_index=corpus.channel_index, neutral_pose=corpus.neutral_pose)

    for k, seg in enumerate(corpus.holdout_segments()):
        if seg.full_motion is None:
            raise CorpusError(seg.recording, "held-out segment has no full_motion; prepare the corpus again")
        if seg.recording not in recs:
            raise CorpusError(seg.recording, "held-out segment names a recording the corpus does not list")
        rec, n = recs[seg.recording], seg.n_frames
        audio, sr = _audio_span(rec, seg.start_frame, n, fps, cache=audio_cache)
        pros = extract_prosody(audio, sr=sr, fps=fps, config=pcfg, n_frames=n)
        made = None
        values = {"original": np.asarray(seg.full_motion, dtype=np.float64),
                  "neutral": arms_on_body(B.neutral_arms(n, channel_index=corpus.channel_index,
                                                         neutral_pose=corpus.neutral_pose)),
                  "original_arms": arms_on_body(np.asarray(seg.full_motion)[:, corpus.channel_index])}
        query = B.prosody_tracks(seg.labels, label_window=corpus.label_window)
        try:
            # selected in the corpus's feature space (crossfades there), then back to degrees
            chosen = B.segment_selection(query, db_pros, db_mot, fps=fps, align=corpus.codec.align)
            values["segment_selection"] = arms_on_body(corpus.arm_degrees(chosen))
        except ValueError as exc:
            notes.append(f"segment selection left out: {exc}")
        if model is not None:
            if progress:
                print(f"generating {n / fps:.1f} s for {seg.recording} (held-out stretch {k})",
                      file=sys.stderr)
            gen = model.generate(audio, sr=sr, seed=seed + k, gibbs_steps=gibbs_steps, correlation=correlation)
            if abs(gen.fps - fps) > 1e-6 * fps or gen.values.shape[1] != skel.n_channels:
                raise ModelError("model", f"generates {gen.values.shape[1]} channels at {gen.fps:g} fps; "
                                          f"the corpus has {skel.n_channels} at {fps:g} fps — evaluate a "
                                          "model trained on this corpus")
            values["generated"] = _fit_length(np.asarray(gen.values, dtype=np.float64), n)
            made = {"values": gen.values, "seed": seed + k, "gibbs_steps": gibbs_steps, "correlation": correlation}
        # the same recording outside its held-out part, else (a wholly held-out file, as
        # `prepare --holdout-files` makes) the other recordings in name order
        for source in [rec] + sorted((r for r in corpus.recordings if r.stem != rec.stem), key=lambda r: r.stem):
            src, exclude, src_name = _mismatch_source(corpus, source, cache)
            try:
                m0 = B.mismatched_start(src.shape[0], n, exclude=exclude)
                break
            except ValueError:
                continue
        else:
            raise CorpusError(rec.bvh_path, f"no {n / fps:.1f} s of real motion outside the held-out "
                                            "parts for the mismatched condition") from None
        values["mismatched"] = src[m0: m0 + n]
        out.append({"segment": k, "recording": seg.recording, "start_frame": int(seg.start_frame),
                    "n_frames": n, "audio": (audio, sr), "made": made,
                    "intensity_db": np.asarray(pros.intensity_db, dtype=np.float64),
                    "positions": {c: wpos(v) for c, v in values.items()},
                    "mismatch_positions": wpos(src), "mismatch_exclude": exclude,
                    "mismatch_source": src_name, "mismatch_whole_start": m0})
    return out, notes


def _draw_clips(stretches: list[dict], *, n_clips: int, clip_s: tuple[float, float], fps: float,
                rng: np.random.Generator) -> list[dict]:
    lengths = np.array([s["n_frames"] for s in stretches])
    lo, hi = int(round(clip_s[0] * fps)), int(round(clip_s[1] * fps))
    if lengths.max() < lo:
        raise CorpusError("holdout", f"the longest held-out stretch ({lengths.max() / fps:.1f} s) is shorter "
                                     f"than the shortest clip ({clip_s[0]:g} s); use a smaller --clip-s")
    ok = lengths >= lo
    p = np.where(ok, lengths, 0) / np.where(ok, lengths, 0).sum()
    clips = []
    for _ in range(int(n_clips)):
        k = int(rng.choice(len(stretches), p=p))
        st = stretches[k]
        length = int(rng.integers(lo, min(hi, st["n_frames"]) + 1))
        start = int(rng.integers(0, st["n_frames"] - length + 1))
        src_n = st["mismatch_positions"].shape[0]
        m = B.mismatched_start(src_n, length, exclude=st["mismatch_exclude"], rng=rng)
        clips.append({"segment": k, "start_frame": start, "n_frames": length, "mismatch_start": m})
    return clips


def _is_gesture_model(model) -> bool:
    from ..models.model import GestureModel

    return isinstance(model, GestureModel)


def _check_correlation(correlation):
    """"sample", "random" or a number in [-1, 1] (one value for every held-out stretch)."""
    if isinstance(correlation, str):
        if correlation in ("sample", "random"):
            return correlation
    elif isinstance(correlation, (int, float)) and not isinstance(correlation, bool) \
            and np.isfinite(correlation) and -1.0 <= correlation <= 1.0:
        return float(correlation)
    raise ConfigError("--correlation", f"expected 'sample', 'random' or a number in [-1, 1], got {correlation!r}")


def evaluate(corpus, model=None, *, n_clips: int = N_CLIPS, clip_s: tuple[float, float] = CLIP_S,
             seed: int = 0, out_dir=None, gibbs_steps: int = 30, n_boot: int = S.N_BOOT,
             progress: bool = True, model_label: str | None = None, correlation="sample") -> dict:
    """Evaluate a model (or only the baselines, with ``model=None``) on the held-out speech.

    Parameters
    ----------
    corpus : gesturegen.data.corpus.Corpus
        A prepared corpus with held-out segments.
    model : gesturegen.models.GestureModel or None
        Anything with ``generate(audio, *, sr, seed, gibbs_steps, correlation) -> Motion`` (full
        skeleton at the corpus fps). None evaluates the other conditions only.
    n_clips : int
        Random clips cut from the held-out stretches.
    clip_s : (float, float), s
        Shortest and longest clip.
    seed : int
        Seeds the clip draw, the mismatched parts, generation (seed + stretch index) and the
        bootstrap.
    out_dir : path, optional
        Folder written atomically with ``report.md``, ``report.json`` and PNG plots.
    gibbs_steps : int
        Passed to ``model.generate``.
    n_boot : int
        Bootstrap resamples of the per-clip intervals.
    progress : bool
        A tqdm bar over clips (stderr) and a line before generating.
    model_label : str, optional
        How the report names the model (e.g. its folder); default the model's class name.
    correlation : "sample", "random" or float
        The correlation labels of generation (:func:`gesturegen.generation.correlation_track`):
        the default draw by prosody, the paper's uniform draw, or a constant.

    Returns
    -------
    dict — the content of ``report.json`` (see :mod:`gesturegen.evaluation.report`); for a
    :class:`~gesturegen.models.GestureModel` also ``model_checks``: the whole-stretch quality
    over seeds ``seed .. seed + 2`` (:func:`.quality.holdout_quality`) and the CRBM's one-step
    prediction errors (:func:`.quality.one_step_prediction`).
    """
    lo_s, hi_s = (float(clip_s[0]), float(clip_s[1]))
    if not (0.0 < lo_s <= hi_s):
        raise ConfigError("--clip-s", f"needs 0 < shortest <= longest seconds, got {lo_s:g}..{hi_s:g}")
    if int(n_clips) < 2:
        raise ConfigError("--clips", f"needs at least 2 clips for intervals and tests, got {n_clips}")
    if not corpus.holdout_segments():
        raise CorpusError("corpus", "has no held-out segments; prepare it with a hold-out (e.g. the last 20 s)")
    if out_dir is not None:
        check_output_dir(out_dir)       # fail now, not after generating every clip
    fps = float(corpus.fps)
    rng = np.random.default_rng(seed)
    correlation = _check_correlation(correlation)
    stretches, notes = _stretches(corpus, model, seed=seed, gibbs_steps=gibbs_steps, progress=progress,
                                  correlation=correlation)
    conds = [c for c in CONDITIONS if all(c in s["positions"] for s in stretches)]

    kw = _metric_bins(stretches, fps)

    whole = []
    for st in stretches:
        ref = _reference_histograms(st["positions"]["original"], **kw)
        res = {c: _clip_metrics(st["positions"][c], ref, st["intensity_db"], **kw) for c in conds}
        whole.append({"recording": st["recording"], "start_frame": st["start_frame"],
                      "n_frames": st["n_frames"], "seconds": st["n_frames"] / fps,
                      "mismatch_source": st["mismatch_source"],
                      "mismatch_start_frame": st["mismatch_whole_start"], "conditions": res})

    clips = _draw_clips(stretches, n_clips=n_clips, clip_s=(lo_s, hi_s), fps=fps, rng=rng)
    per_clip = {c: {m: [] for m in CLIP_METRICS} for c in conds}
    feats = {c: [] for c in conds}
    try:
        from tqdm import tqdm
        it = tqdm(clips, desc="clips", file=sys.stderr, disable=not progress)
    except ImportError:   # tqdm is a dependency; keep evaluation usable without it
        it = clips
    for clip in it:
        st = stretches[clip["segment"]]
        a, n = clip["start_frame"], clip["n_frames"]
        intensity = st["intensity_db"][a: a + n]
        ref = _reference_histograms(st["positions"]["original"][a: a + n], **kw)
        for c in conds:
            if c == "mismatched":
                m = clip["mismatch_start"]
                pos = st["mismatch_positions"][m: m + n]
            else:
                pos = st["positions"][c][a: a + n]
            res = _clip_metrics(pos, ref, intensity, **kw)
            for name in CLIP_METRICS:
                per_clip[c][name].append(res[name])
            feats[c].append(M.kinetic_features(pos, fps=fps))

    summary = {c: {m: S.bootstrap_ci(per_clip[c][m], n_boot=n_boot, seed=seed) for m in CLIP_METRICS}
               for c in conds}
    clip_mean = {c: np.stack([f.mean(axis=0) for f in feats[c]]) for c in conds}
    scale = clip_mean["original"].std(axis=0)
    set_level = {}
    for c in conds:
        def fd(idx, c=c):
            return M.kinetic_frechet(np.concatenate([feats[c][i] for i in idx]),
                                     np.concatenate([feats["original"][i] for i in idx]))
        set_level[c] = {"frechet_kinetic": S.bootstrap_ci_of(fd, len(clips), n_boot=FRECHET_N_BOOT, seed=seed),
                        "diversity": M.diversity(clip_mean[c], scale=scale)}
    tests = {f"{a}_vs_{b}": {m: S.paired_tests(per_clip[a][m], per_clip[b][m]) for m in CLIP_METRICS}
             for a, b in PAIRS if a in conds and b in conds}

    result = {
        "config": {"n_clips": int(n_clips), "clip_s": [lo_s, hi_s], "seed": int(seed), "fps": fps,
                   "gibbs_steps": int(gibbs_steps), "correlation": correlation, "n_boot": int(n_boot),
                   "wrist_joints": list(corpus.wrist_joints),
                   "sync_max_lag_s": M.SYNC_MAX_LAG_S, "beat_sigma_s": M.BEAT_SIGMA_S,
                   "motion_beat_prominence_cm_s": M.MOTION_BEAT_PROMINENCE_CM_S,
                   "prosody_peak_prominence_db": M.PROSODY_PEAK_PROMINENCE_DB,
                   "kinetic_window_s": M.KINETIC_WINDOW_S, "kinetic_hop_s": M.KINETIC_HOP_S,
                   "speed_bin_edges_cm_s": kw["speed_edges"].tolist(), "accel_bin_edges_cm_s2": kw["accel_edges"].tolist(),
                   "model": None if model is None else (model_label or type(model).__name__)},
        "conditions": conds,
        "clips": [dict(c, recording=stretches[c["segment"]]["recording"],
                       start_s=(stretches[c["segment"]]["start_frame"] + c["start_frame"]) / fps) for c in clips],
        "per_clip": per_clip,
        "summary": summary,
        "set_level": set_level,
        "tests": tests,
        "whole": whole,
        "notes": notes + [f"mismatched: {s['mismatch_source']}" for s in stretches],
    }
    if _is_gesture_model(model):
        # the checks of issues 4 and 8 on this corpus: liveliness over three seeds and the
        # bottom layer's one-step prediction against "repeat the last frame" and linear AR
        from .quality import holdout_quality, one_step_prediction

        result["model_checks"] = {
            "quality": holdout_quality(corpus, model, seeds=(seed, seed + 1, seed + 2), gibbs_steps=gibbs_steps,
                                       correlation=correlation, stretches=stretches),
            "one_step": one_step_prediction(corpus, model)}
    if out_dir is not None:
        from .report import write_report

        write_report(result, out_dir)
    return result
