"""The held-out speech of a corpus and the motions compared on it, and the per-clip metrics.

Shared by ``gesturegen evaluate`` (:mod:`.evaluate`) and the model checks (:mod:`.quality`):

* :func:`heldout_stretches` builds, for every held-out segment, its speech, Praat intensity
  (and its noise floor, :func:`gesturegen.evaluation.metrics.noise_floor_db`), its take's
  style and the wrist positions of every condition (original, generated — in that style —,
  mismatched, segment selection, neutral, original arms; see :mod:`.evaluate` for what
  each one is);
* :func:`metric_bins`, :func:`reference_histograms` and :func:`clip_metrics` measure a
  stretch or a clip of it against the original motion;
* :func:`audio_span` cuts a recording's speech to a stretch of frames.

Beside the one mismatched part, every stretch also carries **the person elsewhere**: every
window of its length, a second apart, in the other speech of the same style (the take's own
training part and the other takes with speech of that style, mirrors left out, held-out
frames never). Measured against the stretch as the generated motion is
(:func:`gesturegen.evaluation.quality.holdout_quality`), they say how far the person's own
motion lies from this stretch's by each measure: how close a generator can be expected to
come; and each window's synchrony with its own speech (the take's intensity, cut to the
window) says how well the person follows speech elsewhere (docs/design "Evaluation").
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..audio.load import load_audio
from ..audio.prosody import ProsodyConfig, extract_prosody
from ..data.motionfiles import read_take_motion
from ..data.resample import resample_motion
from ..data.summary import HEAD_JOINT
from ..errors import AudioError, BVHError, ConfigError, CorpusError, GestureGenError, ModelError
from ..generation.generate import generator_for
from ..generation.stages.frame_rate import at_frame_rate
from ..motion.kinematics import joint_positions
from ..motion.types import Motion
from . import baselines as B
from . import metrics as M

__all__ = ["heldout_stretches", "metric_bins", "reference_histograms", "clip_metrics", "audio_span",
           "prosody_config", "style_options", "elsewhere_starts", "ELSEWHERE_HOP_S"]

# The person elsewhere: windows this far apart (overlapping, so the extremes are not one window's luck).
ELSEWHERE_HOP_S = 1.0


def prosody_config(corpus) -> ProsodyConfig:
    """The Praat settings the corpus was prepared with (CorpusError when they are invalid)."""
    d = corpus.config.get("prosody") if isinstance(corpus.config, dict) else None
    if not d:
        return ProsodyConfig()
    try:
        return ProsodyConfig.from_dict(d)
    except ConfigError as exc:
        raise CorpusError("corpus.json", f"prosody settings are invalid ({exc.message}); prepare again") from None


def audio_span(recording, start_frame: int, n_frames: int, fps: float, *, cache: dict | None = None):
    """Samples of ``recording``'s audio from start_frame / fps for n_frames / fps s, and sr.

    ``cache`` (audio path -> (samples, sr)) keeps each file decoded once across calls.
    """
    if recording.audio_path is None:
        raise CorpusError(recording.bvh_path, "is a motion-only take: it has no speech")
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


def fit_length(values: np.ndarray, n: int) -> np.ndarray:
    """Cut to n frames, or repeat the last frame up to n."""
    if values.shape[0] >= n:
        return values[:n]
    return np.concatenate([values, np.repeat(values[-1:], n - values.shape[0], axis=0)])


_FROM_BVH = "source BVH "     # how a source read from its own BVH is named (frames line up with its audio)


def _mismatch_source(corpus, recording, cache: dict) -> tuple[np.ndarray, list, str]:
    """Full-skeleton values of a recording for the mismatched condition, its holdout ranges, the source."""
    if recording.stem in cache:
        return cache[recording.stem]
    # its held-out frames (a mirror's: those at the times its original holds out) never stand in
    holdout = [(s.start_frame, s.start_frame + s.n_frames) for s in corpus.holdout_segments()
               if s.recording == recording.stem]
    if recording.train_end_frame < recording.n_frames:
        holdout.append((recording.train_end_frame, recording.n_frames))
    try:
        motion = read_take_motion(recording.bvh_path, corpus.skeleton)   # an SMPL-X take retargeted again
        if abs(motion.fps - corpus.fps) > 1e-6 * corpus.fps:
            motion = resample_motion(motion, fps=corpus.fps)
        if motion.values.shape[1] != corpus.skeleton.n_channels:
            raise BVHError(recording.bvh_path, "skeleton differs from the corpus's")
        out = (motion.values[: recording.n_frames], holdout, f"{_FROM_BVH}{Path(recording.bvh_path).name}")
    except GestureGenError as exc:
        train = [corpus.arm_degrees(s.motion) for s in corpus.train_segments() if s.recording == recording.stem]
        if not train:
            raise CorpusError(recording.bvh_path, f"cannot build the mismatched condition: {exc.message}, "
                                                  "and the recording has no training segments") from None
        arms = np.concatenate(train)
        full = corpus.arm_space.merge(arms)
        # the segments are not contiguous: no mismatched part may straddle a seam between them
        seams = [(int(b), int(b)) for b in np.cumsum([t.shape[0] for t in train])[:-1]]
        out = (full, seams, f"training segments of {recording.stem} (arms on the neutral body; BVH unreadable: "
                            f"{exc.message})")
    cache[recording.stem] = out
    return out


def elsewhere_starts(n_source: int, length: int, exclude: list[tuple[int, int]], hop: int) -> np.ndarray:
    """Starts of the windows of ``length`` frames, ``hop`` apart, in a source of ``n_source``
    frames that touch no ``exclude`` range (start, stop exclusive)."""
    starts = np.arange(0, max(int(n_source) - int(length) + 1, 0), max(int(hop), 1))
    ok = np.ones(starts.size, dtype=bool)
    for a, b in exclude:
        ok &= (starts + length <= a) | (starts >= b)
    return starts[ok]


def _elsewhere(corpus, rec, n: int, cache: dict, positions, prosody) -> list[dict]:
    """The person elsewhere for a stretch of ``n`` frames of ``rec``: per source recording
    (its other speech of the same style, mirrors left out), the wrist and head positions of
    the whole source, its Praat pitch (Hz) and intensity (dB) over the whole take (None where
    its motion was rebuilt from training segments and no longer lines up with them) and the
    starts of its windows (module docstring)."""
    hop = int(round(ELSEWHERE_HOP_S * corpus.fps))
    out = []
    for other in sorted(corpus.recordings, key=lambda r: (r.stem != rec.stem, r.stem)):
        if not other.paired or other.mirror_of is not None or other.style != rec.style:
            continue
        src, exclude, name = _mismatch_source(corpus, other, cache)
        starts = elsewhere_starts(src.shape[0], n, exclude, hop)
        if starts.size:
            wrists, head = positions(other.stem, src)
            pitch, db = prosody(other, src.shape[0]) if name.startswith(_FROM_BVH) else (None, None)
            out.append({"source": name, "recording": other.stem, "values": src, "positions": wrists,
                        "head_positions": head, "pitch_hz": pitch, "intensity_db": db, "starts": starts,
                        "aligned": name.startswith(_FROM_BVH)})
    return out


def _mismatched_part(corpus, rec, n: int, cache: dict) -> tuple[np.ndarray, list, str, int]:
    """Real motion of ``n`` frames outside the held-out parts: the same recording, else (a
    wholly held-out file, as ``prepare --holdout-files`` makes) the other recordings in name
    order. Returns the source's values, its excluded ranges, its name and the part's start."""
    others = sorted((r for r in corpus.recordings if r.stem != rec.stem), key=lambda r: r.stem)
    for source in [rec] + others:
        src, exclude, src_name = _mismatch_source(corpus, source, cache)
        try:
            return src, exclude, src_name, B.mismatched_start(src.shape[0], n, exclude=exclude)
        except ValueError:
            continue
    raise CorpusError(rec.bvh_path, f"no {n / corpus.fps:.1f} s of real motion outside the held-out "
                                    "parts for the mismatched condition")


def style_options(model, style: str) -> tuple[dict, str | None]:
    """The keywords that make ``model`` generate in ``style``, and a note when it cannot.

    A model with ``styles`` (a :class:`~gesturegen.models.GestureModel`) is asked for
    ``style`` when it knows it and for its default style otherwise; an object without
    ``styles`` (a stand-in) is passed no style.
    """
    styles = tuple(getattr(model, "styles", ()) or ())
    if not styles:
        return {}, None
    if style in styles:
        return {"style": style}, None
    other = getattr(model, "default_style", styles[0])
    return {"style": other}, (f"style {style!r} is not one the model knows ({', '.join(styles)}); "
                              f"generated in {other!r}")


def metric_bins(stretches: list[dict], fps: float) -> dict:
    """The keywords of :func:`clip_metrics` for these stretches: ``fps`` and the speed and
    acceleration histogram bins, set by the original motion of all of them together."""
    orig_all = np.concatenate([s["positions"]["original"] for s in stretches])
    return {"fps": fps, "speed_edges": M.histogram_edges(M.wrist_speed(orig_all, fps=fps)),
            "accel_edges": M.histogram_edges(M.wrist_acceleration(orig_all, fps=fps))}


def reference_histograms(ref: np.ndarray, *, fps: float, speed_edges: np.ndarray,
                         accel_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The original's wrist-speed and acceleration histograms, computed once for all the
    conditions compared with it."""
    return (M.histogram(M.wrist_speed(ref, fps=fps), bin_edges=speed_edges),
            M.histogram(M.wrist_acceleration(ref, fps=fps), bin_edges=accel_edges))


def clip_metrics(pos: np.ndarray, ref_hists: tuple[np.ndarray, np.ndarray], intensity_db: np.ndarray, *,
                 fps: float, speed_edges: np.ndarray, accel_edges: np.ndarray,
                 noise_floor_db: float | None = None) -> dict:
    """The per-clip metrics of wrist positions ``pos`` (n, J, 3) against the original, whose
    histograms are ``ref_hists`` (:func:`reference_histograms`).

    Synchrony correlates the intensity clipped at ``noise_floor_db`` (the noise floor of the
    whole held-out stretch, :func:`gesturegen.evaluation.metrics.noise_floor_clip`; None: no
    clip, digital silence at Praat's 0 dB floor) with the summed wrist speed.
    """
    speed = M.wrist_speed(pos, fps=fps)                       # (n, J)
    summed = speed.sum(axis=1)
    accel = M.wrist_acceleration(pos, fps=fps)
    sync_db = intensity_db if noise_floor_db is None else M.noise_floor_clip(intensity_db, floor_db=noise_floor_db)
    sync = M.lagged_correlation(sync_db, summed, fps=fps)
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


def heldout_stretches(corpus, model, *, seed: int, gibbs_steps: int, progress: bool,
                      correlation="sample") -> tuple[list[dict], list[str]]:
    """Per held-out segment: speech, intensity, and wrist positions of every condition.

    ``model`` is a GestureModel, any object with ``generate(audio, **options)``
    (:func:`gesturegen.generation.generator_for`), or None (no ``generated`` condition);
    stretch k is generated with seed ``seed + k``, in its take's style when the model has
    ``styles`` (a model without that style: its default style, with a note). The segment
    selection baseline selects from the training takes of the same style when there are
    any. Returns the stretches and notes for the report (a condition left out, and why).
    """
    ctx = _Stretching.of(corpus)
    run = None if model is None else _Generating(model=model, generate=generator_for(model), seed=seed,
                                                 gibbs_steps=gibbs_steps, correlation=correlation,
                                                 progress=progress)
    notes, out = [], []
    for k, seg in enumerate(corpus.holdout_segments()):
        _check_holdout(ctx, seg)
        rec, n = ctx.recs[seg.recording], seg.n_frames
        audio, sr = audio_span(rec, seg.start_frame, n, ctx.fps, cache=ctx.audio_cache)
        pros = extract_prosody(audio, sr=sr, fps=ctx.fps, config=ctx.pcfg, n_frames=n)
        values = _reference_values(ctx, seg, notes)
        made = None
        if run is not None:
            values["generated"], made = run.stretch(ctx, k, seg, (audio, sr), notes)
        out.append(_stretch_record(ctx, k, seg, (audio, sr), pros, values, made))
    return out, notes


@dataclass(frozen=True, eq=False)
class _Stretching:
    """What the held-out stretches of one corpus share: its skeleton, recordings, prosody settings,
    training segments and the caches that read each source once."""

    corpus: object
    fps: float
    skel: object
    wrists: list[str]
    recs: dict                       # stem -> Recording
    db: list                         # (style, label centres, motion) per paired training segment
    pcfg: ProsodyConfig
    cache: dict = field(default_factory=dict)                # _mismatch_source's
    audio_cache: dict = field(default_factory=dict)          # audio_span's
    source_positions: dict = field(default_factory=dict)     # the person elsewhere: each source once
    source_intensity: dict = field(default_factory=dict)

    @classmethod
    def of(cls, corpus) -> _Stretching:
        """The shared parts of ``corpus``, caches empty."""
        layout = corpus.label_layout
        recs = {r.stem: r for r in corpus.recordings}
        train = corpus.train_segments(paired=True)
        db = [(recs[s.recording].style if s.recording in recs else None, layout.centres(s.labels), s.motion)
              for s in train]
        return cls(corpus=corpus, fps=corpus.fps, skel=corpus.skeleton, wrists=list(corpus.wrist_joints),
                   recs=recs, db=db, pcfg=prosody_config(corpus))

    def wpos(self, values):
        """The wrist positions of motion ``values`` at the corpus's rate."""
        return M.wrist_positions(Motion(self.skel, values, 1.0 / self.fps), self.wrists)

    def hpos(self, values):
        """The head positions of ``values`` where the skeleton has a head: for the hand height."""
        return joint_positions(self.skel, values, [HEAD_JOINT])[:, 0] if HEAD_JOINT in self.skel.names else None

    def positions_of(self, stem: str, values: np.ndarray):
        """Wrist and head positions of source ``stem`` (computed once)."""
        if stem not in self.source_positions:
            self.source_positions[stem] = (self.wpos(values), self.hpos(values))
        return self.source_positions[stem]

    def prosody_of(self, recording, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
        """Pitch (Hz) and intensity (dB) of the first ``n_frames`` of ``recording`` (computed once)."""
        if recording.stem not in self.source_intensity:
            audio, sr = audio_span(recording, 0, n_frames, self.fps, cache=self.audio_cache)
            pros_all = extract_prosody(audio, sr=sr, fps=self.fps, config=self.pcfg, n_frames=n_frames)
            self.source_intensity[recording.stem] = (np.asarray(pros_all.pitch_hz, dtype=np.float64),
                                                     np.asarray(pros_all.intensity_db, dtype=np.float64))
        return self.source_intensity[recording.stem]


def _check_holdout(ctx: _Stretching, seg) -> None:
    """A held-out segment must keep its whole motion and name a recording of the corpus."""
    if seg.full_motion is None:
        raise CorpusError(seg.recording, "held-out segment has no full_motion; prepare the corpus again")
    if seg.recording not in ctx.recs:
        raise CorpusError(seg.recording, "held-out segment names a recording the corpus does not list")


def _reference_values(ctx: _Stretching, seg, notes: list[str]) -> dict:
    """The motion of the conditions that need no model: the original, the neutral pose, the
    original arms on the neutral body and (where it can) the segment selection baseline."""
    corpus, n = ctx.corpus, seg.n_frames
    arms_on_body = corpus.arm_space.merge
    values = {"original": np.asarray(seg.full_motion, dtype=np.float64),
              "neutral": arms_on_body(B.neutral_arms(n, channel_index=corpus.channel_index,
                                                     neutral_pose=corpus.neutral_pose)),
              "original_arms": arms_on_body(np.asarray(seg.full_motion)[:, corpus.channel_index])}
    query = corpus.label_layout.centres(seg.labels)
    same = [d for d in ctx.db if d[0] == ctx.recs[seg.recording].style] or ctx.db
    try:
        # selected in the corpus's feature space (crossfades there), then back to degrees
        chosen = B.segment_selection(query, [d[1] for d in same], [d[2] for d in same], fps=ctx.fps,
                                     align=corpus.codec.align)
        values["segment_selection"] = arms_on_body(corpus.arm_degrees(chosen))
    except ValueError as exc:
        notes.append(f"segment selection left out: {exc}")
    return values


@dataclass(frozen=True, eq=False)
class _Generating:
    """The model's generate and the settings every held-out stretch is generated with."""

    model: object
    generate: object                 # generator_for(model)
    seed: int
    gibbs_steps: int
    correlation: object
    progress: bool

    def stretch(self, ctx: _Stretching, k: int, seg, audio: tuple, notes: list[str]) -> tuple[np.ndarray, dict]:
        """Stretch ``k`` generated in its take's style (seed ``seed + k``): its values at the
        corpus's rate and length, and what was made (for :func:`.quality.holdout_quality`)."""
        fps, skel, n = ctx.fps, ctx.skel, seg.n_frames
        options, note = style_options(self.model, ctx.recs[seg.recording].style)
        style = options.get("style")
        if note:
            notes.append(f"{seg.recording}: {note}")
        if self.progress:
            print(f"generating {n / fps:.1f} s for {seg.recording} (held-out stretch {k}"
                  f"{f', style {style}' if style else ''})", file=sys.stderr)
        gen = self.generate(audio[0], sr=audio[1], seed=self.seed + k, gibbs_steps=self.gibbs_steps,
                            correlation=self.correlation, **options)
        if gen.values.shape[1] == skel.n_channels and abs(gen.fps - fps) > 1e-6 * fps:
            gen = at_frame_rate(gen, fps)     # a model of another frame rate, as it would write here
        if gen.values.shape[1] != skel.n_channels:
            raise ModelError("model", f"generates {gen.values.shape[1]} channels at {gen.fps:g} fps; "
                                      f"the corpus has {skel.n_channels} at {fps:g} fps — evaluate a "
                                      "model trained on this corpus")
        made = {"values": gen.values, "seed": self.seed + k, "gibbs_steps": self.gibbs_steps,
                "correlation": self.correlation, "style": style}
        return fit_length(np.asarray(gen.values, dtype=np.float64), n), made


def _stretch_record(ctx: _Stretching, k: int, seg, audio: tuple, pros, values: dict, made: dict | None) -> dict:
    """Held-out stretch ``k`` as the measures read it: its speech, the mismatched condition
    (added to ``values``), every condition's wrist and head positions, the person elsewhere."""
    corpus, rec, n = ctx.corpus, ctx.recs[seg.recording], seg.n_frames
    src, exclude, src_name, m0 = _mismatched_part(corpus, rec, n, ctx.cache)
    values["mismatched"] = src[m0: m0 + n]
    intensity_db = np.asarray(pros.intensity_db, dtype=np.float64)
    take, _, take_name = _mismatch_source(corpus, rec, ctx.cache)
    return {"segment": k, "recording": seg.recording, "start_frame": int(seg.start_frame),
            "n_frames": n, "audio": audio, "made": made, "style": rec.style,
            "generation_style": None if made is None else made["style"], "intensity_db": intensity_db,
            "pitch_hz": np.asarray(pros.pitch_hz, dtype=np.float64),
            "noise_floor_db": M.noise_floor_db(intensity_db),
            "positions": {c: ctx.wpos(v) for c, v in values.items()},
            "head_positions": {c: ctx.hpos(v) for c, v in values.items()},
            "mismatch_positions": ctx.wpos(src), "mismatch_exclude": exclude,
            "mismatch_source": src_name, "mismatch_whole_start": m0,
            "values": values, "mismatch_values": src,
            "take_values": take if take_name.startswith(_FROM_BVH) else None,
            "elsewhere": _elsewhere(corpus, rec, n, ctx.cache, ctx.positions_of, ctx.prosody_of)}
