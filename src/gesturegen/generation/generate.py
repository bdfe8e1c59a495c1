"""Speech -> full-skeleton arm gestures with a trained :class:`~gesturegen.models.GestureModel`.

The pipeline (docs/design "Generation", Chiu & Marsella section 3.4):

1. prosody of the new speech with the model's own Praat settings, one value per model frame
   (``round(duration * fps)`` frames);
2. the label vector per frame: pitch' and intensity' windows of ±w frames, then the four
   correlation parameters — sampled from the training corpus (the paper's "pseudo-random"
   values; by default from the training stretches whose prosody matches the new speech's,
   among the frames of the chosen style) or set by the user, the knob for how closely
   motion follows prosody — and the style, for a model of several styles (the model's
   :class:`~gesturegen.data.labels.LabelLayout` puts the parts together);
3. the stack generates normalised arm features frame by frame from a seed pose
   (:meth:`HFCRBM.generate`), which are de-normalised and decoded to the arm joints' Euler
   channels in degrees (:mod:`gesturegen.data.representation`);
4. pauses and emphasis (:mod:`.pauses`, :mod:`.emphasis`): the motion is retimed to slow down
   between words and catch up as speech resumes, its strokes grow with the speech's loudness
   and shrink when it is soft, and in the pauses between phrases the arms come to rest (for
   a model whose corpus measured a rest pose);
5. the paper's wrist-acceleration smoothing (section 3.5, :mod:`.smoothing`);
6. the arm channels are merged into the full training skeleton, every other channel from the
   model's neutral pose, giving a :class:`~gesturegen.motion.types.Motion` ready for BVH.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.interpolate import CubicSpline

from ..audio.prosody import Prosody, ProsodyConfig, extract_prosody, speech_reference
from ..data.channels import rotation_channel_index, unwrap_degrees
from ..data.resample import resample_motion
from ..defaults import GIBBS_STEPS
from ..errors import ConfigError, GestureGenError, ModelError
from ..models.ranges import FeatureRange, limit_arms
from ..models.variance import VarianceScaling
from ..motion.bvh import read_bvh
from ..motion.types import Motion
from .emphasis import EmphasisConfig, emphasis_gain, emphasise
from .pauses import (
    RestConfig,
    RetimeConfig,
    blend_to_rest,
    play_positions,
    rest_weight,
    retime,
    speech_activity,
    speech_level,
)
from .pool import BATCH_SIZE, audio_seconds, map_batches, plan_batches
from .smoothing import arm_space_wrist_fn, smooth_motion

# Sampled correlation parameters are drawn as contiguous stretches of the training frames'
# values, so they keep the smoothness real ones have (each is a ±1/6 s windowed Pearson r);
# frames drawn one by one would turn the labels into noise.
CORRELATION_BLOCK_S = 2.0
# "sample" draws each stretch from the CORRELATION_MATCHES training stretches whose prosody
# (pitch', intensity' frame by frame) is nearest the new speech's, which keeps prosody and
# correlations paired as in training; 5 sits in the middle of a flat range of counts and
# stretch lengths (docs/model-selection.md, "Correlation labels at generation").
CORRELATION_MATCHES = 5
CORRELATION_MODES = ("sample", "random")


def nearest_stretches(pool: np.ndarray, query: np.ndarray, k: int) -> np.ndarray:
    """Starts of the ``k`` stretches of ``pool`` nearest to ``query`` (sum of squared differences).

    Parameters
    ----------
    pool : np.ndarray [shape=(N, D)]
    query : np.ndarray [shape=(L, D)], L <= N
    k : int

    Returns
    -------
    np.ndarray [shape=(min(k, N - L + 1),), int], nearest first
        ``j`` such that ``pool[j:j + L]`` is among the nearest, by
        ``sum((pool[j:j+L] - query)**2)``, computed as ||a||² + ||b||² − 2 a·b with running sums
        and one FFT correlation per column (linear in N, whatever L).
    """
    pool = np.asarray(pool, dtype=np.float64)
    query = np.asarray(query, dtype=np.float64)
    L, n = query.shape[0], pool.shape[0] - query.shape[0] + 1
    sq = np.concatenate([[0.0], np.cumsum((pool * pool).sum(axis=1))])
    cross = sum(signal.correlate(pool[:, d], query[:, d], mode="valid", method="auto")
                for d in range(pool.shape[1]))
    dist = sq[L:L + n] - sq[:n] + float((query * query).sum()) - 2.0 * cross
    k = min(int(k), n)
    near = np.argpartition(dist, k - 1)[:k] if k < n else np.arange(n)
    return near[np.argsort(dist[near], kind="stable")]


def correlation_track(model, n_frames: int, correlation, rng: np.random.Generator,
                      prosody: np.ndarray | None = None, style: str | None = None) -> np.ndarray:
    """The four correlation parameters for every frame [shape=(n_frames, 4), float64].

    Parameters
    ----------
    correlation : "sample", "random", float, or array-like
        ``"sample"`` (default of generation): the new speech is cut into stretches of
        ``CORRELATION_BLOCK_S``; each takes the correlation values of a training stretch of
        the same length, drawn with ``rng`` from the ``CORRELATION_MATCHES`` whose prosody is
        nearest ``prosody`` (:func:`nearest_stretches` on pitch' and intensity'), so the
        labels pair prosody and correlations as the training frames did. ``"random"``: the
        training stretch is drawn uniformly (the paper's pseudo-random values; also what
        "sample" does when no ``prosody`` is given or the model holds no training prosody).
        A number in [-1, 1]: that value for all four parameters; shape (4,): one constant per
        parameter (pitch–speed, pitch–accel, intensity–speed, intensity–accel); shape
        (n_frames, 4) or (n_frames,): a curve.
    prosody : np.ndarray [shape=(n_frames, 2)], optional
        The new speech's pitch' and intensity' per frame (for "sample").
    style : str, optional
        Draw only from the training frames of this style (default: the model's default
        style, :meth:`GestureModel.correlation_pool`).
    """
    layout = getattr(model, "label_layout", None)
    n_corr = len(layout.correlation_names) if layout is not None else np.shape(model.correlations)[1]
    if isinstance(correlation, str):
        if correlation not in CORRELATION_MODES:
            raise ConfigError("correlation", f"expected 'sample', 'random', a number in [-1, 1] or an array, "
                                             f"got {correlation!r}")
        pool_of = getattr(model, "correlation_pool", None)      # a GestureModel: the style's frames
        pool, pool_prosody = (pool_of(style) if pool_of is not None
                              else (model.correlations, getattr(model, "prosody", None)))
        pool = np.asarray(pool, dtype=np.float64)
        if pool.shape[0] == 0:
            raise ModelError(None, "the model holds no training correlation values to sample; "
                                   "pass a correlation value instead")
        matched = correlation == "sample" and prosody is not None and pool_prosody is not None
        if matched:
            pool_prosody = np.asarray(pool_prosody, dtype=np.float64)     # once, not per stretch
            prosody = np.asarray(prosody, dtype=np.float64)
            if prosody.shape != (n_frames, 2):
                raise ConfigError("prosody", f"expected shape ({n_frames}, 2), got {prosody.shape}")
        block = max(1, min(pool.shape[0], int(round(CORRELATION_BLOCK_S * model.fps))))
        out = np.empty((n_frames, n_corr))
        for start in range(0, n_frames, block):
            k = min(block, n_frames - start)
            if matched:
                near = nearest_stretches(pool_prosody, prosody[start:start + k], CORRELATION_MATCHES)
                src = int(near[rng.integers(0, near.size)])
            else:
                src = int(rng.integers(0, pool.shape[0] - k + 1))
            out[start:start + k] = pool[src:src + k]
        return out
    c = np.asarray(correlation, dtype=np.float64)
    if c.ndim == 0:
        c = np.full((n_frames, n_corr), float(c))
    elif c.shape == (n_corr,):
        c = np.broadcast_to(c, (n_frames, n_corr)).copy()
    elif c.shape == (n_frames,):
        c = np.repeat(c[:, None], n_corr, axis=1)
    elif c.shape != (n_frames, n_corr):
        raise ConfigError("correlation", f"a correlation curve must have shape ({n_frames}, {n_corr}) or "
                                         f"({n_frames},) for this speech, got {c.shape}")
    if not np.all(np.isfinite(c)) or np.any(np.abs(c) > 1):
        raise ConfigError("correlation", "correlation values must be finite and within [-1, 1]")
    return c


def speech_labels(model, audio, *, sr: int | None = None, correlation="sample",
                  rng: np.random.Generator, n_frames: int | None = None, style: str | None = None) -> np.ndarray:
    """The FCRBM label vector of every model frame of ``audio`` [shape=(T, L), float64]:
    prosody windows, correlations (:func:`correlation_track`) and ``style`` (default: the
    model's default style), as the model's label layout puts them."""
    pros = extract_prosody(audio, sr=sr, fps=model.fps, config=model_prosody_config(model), n_frames=n_frames)
    return prosody_labels(model, pros, correlation=correlation, rng=rng, style=style)


def model_prosody_config(model) -> ProsodyConfig:
    """The Praat settings and normalisation the model was trained with."""
    return ProsodyConfig.from_dict(model.corpus_config.get("prosody", {}))


def prosody_labels(model, pros: Prosody, *, correlation="sample", rng: np.random.Generator,
                   style: str | None = None) -> np.ndarray:
    """:func:`speech_labels` of speech whose prosody is already extracted."""
    style = model.resolve_style(style)
    layout = model.label_layout
    tracks = {"pitch": pros.pitch, "intensity": pros.intensity}
    corr = correlation_track(model, pros.n_frames, correlation, rng,
                             prosody=np.stack([tracks[t] for t in layout.tracks], axis=1), style=style)
    labels = layout.build(layout.windows(tracks), corr, style=style)
    if labels.shape[1] != model.n_labels:
        raise ModelError(None, f"speech gives {labels.shape[1]} label columns, the model expects {model.n_labels}")
    return labels


def seed_frames(model, initial_pose=None) -> np.ndarray:
    """Normalised seed frames [shape=(S, C)] for generation.

    ``initial_pose`` None: the model's neutral pose (one frame, repeated as history). (With
    rest on, the output still starts at the rest pose: :mod:`.pauses` blends the model's motion
    in from it, while the chains start where they were trained.)
    A BVH path or a :class:`Motion` of the same skeleton: its first ``model.order`` frames
    (resampled to the model frame rate), arm channels matched by name.
    """
    space = model.arm_space
    if initial_pose is None:
        return space.normalise(space.encode(space.neutral_arms[None, :]))
    source = initial_pose if isinstance(initial_pose, Motion) else None
    path = None if source is not None else os.fspath(initial_pose)
    if source is None:
        source = read_bvh(path)
    names = source.skeleton.channel_names
    missing = [c for c in model.channel_names if c not in names]
    if missing:
        raise ModelError(path or "initial_pose",
                         f"the initial pose lacks the model's arm channels {', '.join(missing[:4])}"
                         f"{' …' if len(missing) > 4 else ''}; use a pose of the training skeleton")
    if abs(source.fps - model.fps) > 1e-6 * model.fps:
        source = resample_motion(source, fps=model.fps)
    cols = [names.index(c) for c in model.channel_names]
    arms = source.values[: model.order, cols]
    if space.representation == "euler":
        # bring each channel to the training range's turn (BVH angles are only defined mod 360)
        arms = arms + 360.0 * np.round((space.mean - arms[:1]) / 360.0)
    return space.normalise(space.encode(arms))


@dataclass(frozen=True)
class _Prepared:
    labels: np.ndarray
    seed: np.ndarray
    rng: np.random.Generator
    prosody: Prosody


def _prepare(model, audio, *, sr, seed, correlation, seed_pose: np.ndarray, style: str) -> _Prepared:
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    label_rng, chain_rng = rng.spawn(2)
    pros = extract_prosody(audio, sr=sr, fps=model.fps, config=model_prosody_config(model))
    labels = prosody_labels(model, pros, correlation=correlation, rng=label_rng, style=style)
    return _Prepared(labels, seed_pose, chain_rng, pros)


@dataclass(frozen=True)
class Pauses:
    """What generation does after the model: the style's global-variance compensation of the
    model's output (``variance``: :class:`~gesturegen.models.variance.VarianceScaling`, or None
    for none); with the speech's level (:mod:`.pauses`, :mod:`.emphasis`): ``retime``,
    ``emphasis`` and ``rest`` on or off, and their settings; and, after the emphasis and before
    the rest, the soft limit to the training range (``limit``:
    :class:`~gesturegen.models.ranges.FeatureRange`, or None)."""

    retime: bool = True
    rest: bool = True
    retime_config: RetimeConfig = RetimeConfig()
    rest_config: RestConfig = RestConfig()
    emphasis: bool = True
    emphasis_config: EmphasisConfig = EmphasisConfig()
    start_at_rest: bool = True     # the output blends in from rest (not when an initial pose is given)
    variance: VarianceScaling | None = None
    limit: FeatureRange | None = None
    rest_pose: np.ndarray | None = None    # the style's pause pose (degrees); None: the arm space's rest pose


def check_pauses(model, *, retime, rest, emphasis=True, initial_pose=None, style: str | None = None,
                 variance=True, limit=True) -> Pauses:
    """The options of the stages after the model: ``retime``, ``emphasis``, ``variance`` and
    ``limit`` True/False; ``rest`` True, False or None (None: when the model has a rest pose;
    True for a model without one is a ConfigError). With an ``initial_pose`` the output starts
    from it, not from rest. The emphasis stage takes ``style``'s strength from the model
    (``model.emphasis_scale``), ``variance`` its global-variance compensation
    (``model.variance_scaling``; none where the style has none; the default style for None),
    and ``limit`` its training range (``model.feature_range``; none for a model without one);
    the rest stage brings the arms to the style's pause pose (``model.rest_pose(style)``), and
    the retiming plays quiet frames at the style's pause pace (``model.pause_pace``)."""
    for name, v in (("retime", retime), ("rest", rest), ("emphasis", emphasis), ("variance", variance),
                    ("limit", limit)):
        if not (v is None or isinstance(v, (bool, np.bool_))):
            raise ConfigError(name, f"expected True or False, got {v!r}")
    has = model.arm_space.has_rest
    if rest and not has:
        raise ConfigError("rest", "the model has no rest pose (its corpus was prepared before rest poses were "
                                  "measured); prepare and train again, or generate without rest")
    style = model.resolve_style(style)
    scale = model.emphasis_scale.get(style, 1.0)
    pace = model.pause_pace.get(style)
    return Pauses(retime_config=RetimeConfig() if pace is None else RetimeConfig(slow=pace),
                  retime=bool(retime) if retime is not None else True, rest=has if rest is None else bool(rest),
                  emphasis=bool(emphasis) if emphasis is not None else True, start_at_rest=initial_pose is None,
                  emphasis_config=EmphasisConfig(scale=scale),
                  variance=model.variance_scaling.get(style) if variance in (None, True) else None,
                  limit=model.feature_range if limit in (None, True) else None,
                  rest_pose=model.rest_pose(style) if has else None)


def apply_pauses(model, arms: np.ndarray, pros: Prosody, pauses: Pauses) -> np.ndarray:
    """Decoded arm channels (T, C) retimed, emphasised, kept near the training range and brought
    to rest in the pauses of ``pros``."""
    n = arms.shape[0]
    pitch_hz, intensity_db = pros.pitch_hz[:n], pros.intensity_db[:n]
    ref = speech_reference(pitch_hz, intensity_db)          # the recording's speech level, for all three
    if pauses.retime:
        level = speech_level(pitch_hz, intensity_db, config=pauses.retime_config, reference=ref)
        arms = retime(arms, play_positions(level, fps=model.fps, config=pauses.retime_config))
    if pauses.emphasis:
        gain = emphasis_gain(intensity_db, level_db=ref.level_db, config=pauses.emphasis_config)
        arms = emphasise(arms, gain, fps=model.fps, config=pauses.emphasis_config)
    if pauses.limit is not None:          # the model's motion, widened: not the rest pose
        arms, _ = limit_arms(arms, model.arm_space.codec, pauses.limit)
    if pauses.rest:
        space = model.arm_space
        active = speech_activity(pitch_hz, intensity_db, fps=model.fps, config=pauses.rest_config, reference=ref)
        w = rest_weight(active, fps=model.fps, config=pauses.rest_config, start_at_rest=pauses.start_at_rest)
        arms = blend_to_rest(arms, rest_of(pauses, space), w, joints=space.joint_rotations)
    return arms


def rest_of(pauses: Pauses, space) -> np.ndarray:
    """The pose the rest stage blends to: the style's pause pose, else the shared rest pose."""
    return space.rest_arms if pauses.rest_pose is None else pauses.rest_pose


def check_smooth(smooth) -> bool | str:
    """The ``smooth`` option of generation: True, False or "paper" (ConfigError otherwise)."""
    if isinstance(smooth, (bool, np.bool_)):
        return bool(smooth)
    if isinstance(smooth, str) and smooth == "paper":
        return smooth
    raise ConfigError("smooth", f"expected True, False or 'paper', got {smooth!r}")


def check_fps(model, fps) -> float:
    """The output frame rate: ``fps``, or the model's :attr:`~gesturegen.models.GestureModel.output_fps`."""
    if fps is None:
        return model.output_fps
    try:
        out = float(fps)
    except (TypeError, ValueError):
        raise ConfigError("fps", f"expected a frame rate in frames per second, got {fps!r}") from None
    if not (math.isfinite(out) and 1.0 <= out <= 1000.0):
        raise ConfigError("fps", f"expected a frame rate between 1 and 1000 frames per second, got {fps!r}")
    return out


def at_frame_rate(motion: Motion, fps: float) -> Motion:
    """``motion`` at another frame rate, ``round(duration x fps)`` frames at ``t = k / fps``.

    Every channel (rotations unwrapped to continuous degrees) is interpolated by a natural
    cubic spline through the frames, so the wrists' acceleration stays continuous at the
    original frames (linear interpolation or slerp would put a kink there and double the
    measured acceleration); frames after the last one hold it. For generated motion, whose
    frames are close together, this is the curve the frames sample.
    """
    if abs(fps - motion.fps) <= 1e-6 * fps:
        return motion
    n = max(1, int(round(motion.n_frames * fps / motion.fps)))
    values = np.asarray(motion.values, dtype=np.float64)
    if values.shape[0] < 2:
        return motion.with_values(np.repeat(values[:1], n, axis=0), frame_time=1.0 / fps)
    # only the channels that move are interpolated (generated motion moves the arms alone);
    # the spline of a constant is that constant
    moving = np.flatnonzero((values != values[:1]).any(axis=0))
    out = np.repeat(values[:1], n, axis=0)
    if moving.size:
        rot = np.isin(moving, rotation_channel_index(motion.skeleton))
        cont = unwrap_degrees(values[:, moving], columns=np.flatnonzero(rot))
        t_src = np.arange(values.shape[0]) / motion.fps
        t = np.minimum(np.arange(n) / fps, t_src[-1])
        out[:, moving] = CubicSpline(t_src, cont, axis=0, bc_type="natural")(t)
    return motion.with_values(out, frame_time=1.0 / fps)


def _finish(model, z: np.ndarray, *, smooth: bool | str, prosody: Prosody, pauses: Pauses,
            fps: float | None = None) -> Motion:
    space = model.arm_space
    if pauses.variance is not None:
        z = pauses.variance.apply(z)                          # the output only: the chain ran on its own
    arms = space.decode(space.denormalise(z))                 # the first frame nearest the neutral pose
    arms = apply_pauses(model, arms, prosody, pauses)
    if smooth and arms.shape[0] >= 3:
        wrist_fn = arm_space_wrist_fn(space)
        arms = smooth_motion(arms, wrist_fn, fps=model.fps, threshold=space.max_wrist_accel,
                             recheck=smooth != "paper")
    motion = Motion(space.skeleton, space.merge(arms), 1.0 / model.fps)
    return motion if fps is None else at_frame_rate(motion, fps)


def check_gibbs_steps(gibbs_steps) -> int:
    """The ``gibbs_steps`` option of generation as an int >= 1 (ConfigError otherwise)."""
    k = int(gibbs_steps)
    if k < 1 or k != gibbs_steps:
        raise ConfigError("gibbs_steps", f"must be a positive whole number, got {gibbs_steps!r}")
    return k


def generate(model, audio, *, sr: int | None = None, seed=None, correlation="sample",
             initial_pose=None, gibbs_steps: int = GIBBS_STEPS, smooth: bool | str = True,
             style: str | None = None, retime: bool = True, rest: bool | None = None,
             emphasis: bool = True, variance: bool = True, limit: bool = True,
             fps: float | None = None) -> Motion:
    """Generate arm gestures for speech.

    Parameters
    ----------
    model : GestureModel
    audio : str or os.PathLike or np.ndarray [shape=(n,)]
        A sound file, or mono samples with ``sr``.
    sr : int, optional
        Sample rate (Hz) of an ``audio`` array.
    seed : int or numpy.random.Generator or None
        The same seed reproduces the motion exactly; None draws fresh entropy.
    correlation : "sample", "random", float in [-1, 1] or array
        See :func:`correlation_track`.
    initial_pose : str or os.PathLike or Motion, optional
        Seed pose (first ``model.order`` frames); the neutral pose when None.
    gibbs_steps : int
        Top-layer Gibbs steps per frame (default :data:`gesturegen.defaults.GIBBS_STEPS`).
    smooth : bool or "paper"
        True: the paper's section 3.5 smoothing with our re-check of filtered frames, so that
        no frame ends above the acceleration threshold except at the while-loop's limit;
        "paper": the paper's algorithm exactly as written; False: none
        (:func:`gesturegen.generation.smoothing.smooth_motion`).
    style : str, optional
        One of ``model.styles``: it gates the top layer, and the correlation labels are
        drawn from its training frames. Default: ``model.default_style``. A style with a
        model of its own (``model.style_models``) is generated by that model
        (:meth:`~gesturegen.models.GestureModel.for_style`).
    retime : bool
        Slow the motion down between words and let it catch up as speech resumes
        (:mod:`.pauses`).
    rest : bool or None
        Bring the arms to rest in the pauses between phrases; None (default): when the model
        has a rest pose.
    emphasis : bool
        Let the strokes grow with the speech's loudness and shrink when it is soft
        (:mod:`.emphasis`).
    variance : bool
        Restore the spread of the style's poses that the model's output lacks
        (global-variance compensation, :mod:`gesturegen.models.variance`), where the model
        keeps one for the style (``model.variance_scaling``).
    limit : bool
        Keep every arm feature within 5 % of the range of the training motion beyond it,
        compressing smoothly what lies beyond (:mod:`gesturegen.models.ranges`), where the
        model keeps that range.
    fps : float, optional
        Output frame rate; default ``model.output_fps`` (the frame rate of the motion the
        model learned from: a model trained at 15 fps from 30 fps capture gives 30 fps,
        its frames interpolated by a cubic spline, :func:`at_frame_rate`).

    Returns
    -------
    Motion
        The model's full skeleton, ``round(duration * fps)`` frames.

    Raises
    ------
    ConfigError
        For an unknown ``style`` (naming the model's styles), and bad options.
    """
    k = check_gibbs_steps(gibbs_steps)
    smooth = check_smooth(smooth)
    style = model.resolve_style(style)
    model = model.for_style(style)          # a style with a model of its own is generated by it
    fps = check_fps(model, fps)
    pauses = check_pauses(model, retime=retime, rest=rest, emphasis=emphasis, initial_pose=initial_pose,
                          style=style, variance=variance, limit=limit)
    z, prosody = _model_output(model, audio, sr=sr, seed=seed, correlation=correlation, gibbs_steps=k,
                               style=style, initial_pose=initial_pose)
    return _finish(model, z, smooth=smooth, prosody=prosody, pauses=pauses, fps=fps)


def _model_output(model, audio, *, sr, seed, correlation, gibbs_steps: int, style: str,
                  initial_pose=None) -> tuple[np.ndarray, Prosody]:
    """The chain of :func:`generate`: the model's normalised frames for ``audio``, and its prosody."""
    p = _prepare(model, audio, sr=sr, seed=seed, correlation=correlation,
                 seed_pose=seed_frames(model, initial_pose), style=style)
    return model.generate_normalised(p.seed, p.labels, gibbs_steps=gibbs_steps, rng=p.rng), p.prosody


def generate_features(model, audio, *, sr: int | None = None, seed=None, correlation="sample",
                      gibbs_steps: int = GIBBS_STEPS, style: str | None = None) -> np.ndarray:
    """The model's own output for speech: its normalised arm features [shape=(T, F)], before
    every stage after the model (variance compensation, pauses, emphasis, smoothing); the
    same chain as :func:`generate` with the same arguments runs (from the neutral pose).
    ``model`` must generate ``style`` itself (``model.for_style(style)``)."""
    k = check_gibbs_steps(gibbs_steps)
    style = model.resolve_style(style)
    if model.for_style(style) is not model:
        raise ConfigError("model", f"the style {style!r} has a model of its own: pass model.for_style(style)")
    z, _ = _model_output(model, audio, sr=sr, seed=seed, correlation=correlation, gibbs_steps=k, style=style)
    return np.asarray(z, dtype=np.float64)


def generator_for(model) -> Callable[..., Motion]:
    """The generation function of ``model``: ``f(audio, **options) -> Motion``.

    For a :class:`~gesturegen.models.GestureModel`, :func:`generate` with the model bound to
    it, at the model frame rate (that of the corpus it learned from). An object with a
    ``generate(audio, **options)`` method of its own (a stand-in that replays recorded
    motion, say) is used through that method, so the evaluation and the study take either.
    """
    own = getattr(model, "generate", None)
    return own if callable(own) else functools.partial(generate, model, fps=model.fps)


def generate_batch(model, audios: Sequence, *, sr: int | None = None, seeds: Sequence, pose: np.ndarray,
                   correlation="sample", gibbs_steps: int = GIBBS_STEPS, smooth: bool | str = True,
                   style: str | None = None, pauses: Pauses | None = None,
                   fps: float | None = None) -> list[Motion | GestureGenError]:
    """Generate for one batch of utterances, their chains advancing together.

    The per-file stages run one utterance after the other; the loop runs every chain of the
    batch in the same matrix products. ``pose``: normalised seed frames (:func:`seed_frames`).
    Returns, per utterance in order, its :class:`Motion`, or the :class:`GestureGenError` that
    stopped it (naming the file). A failed utterance keeps its place in the batch with a
    stand-in chain whose frames are dropped, so the others are computed exactly as they would
    be without the failure. One utterance alone is exactly :func:`generate`. ``pauses``: the
    pause stage (:func:`check_pauses`; default: retime, and rest where the model can).
    ``fps``: the output frame rate (default ``model.output_fps``). ``model`` is the one that
    generates ``style``: ``model.for_style(style)`` (:func:`generate_many` passes it).
    """
    if model.for_style(style) is not model:
        raise ConfigError("model", f"the style {model.resolve_style(style)!r} has a model of its own: "
                                   f"pass model.for_style(style), with a pose of its seed_frames")
    fps = check_fps(model, fps)
    pauses = check_pauses(model, retime=True, rest=None, style=style) if pauses is None else pauses
    prepared: list = []
    for a, s in zip(audios, seeds):
        try:
            prepared.append(_prepare(model, a, sr=sr, seed=s, correlation=correlation, seed_pose=pose,
                                     style=style))
        except GestureGenError as exc:
            named = exc.path is None and isinstance(a, (str, os.PathLike))
            prepared.append(type(exc)(a, exc.message) if named else exc)
    ok = [p for p in prepared if isinstance(p, _Prepared)]
    if not ok:
        return prepared
    if len(prepared) == 1:
        p = ok[0]
        return [_finish(model, model.generate_normalised(p.seed, p.labels, gibbs_steps=gibbs_steps, rng=p.rng),
                        smooth=smooth, prosody=p.prosody, pauses=pauses, fps=fps)]
    stand_in = _Prepared(ok[0].labels, pose, np.random.default_rng(0), ok[0].prosody)   # a row of its own
    slots = [p if isinstance(p, _Prepared) else stand_in for p in prepared]
    T = max(p.labels.shape[0] for p in slots)
    labels = np.stack([np.concatenate([p.labels, np.repeat(p.labels[-1:], T - p.labels.shape[0], 0)])
                       for p in slots])
    z = model.generate_normalised(pose, labels, gibbs_steps=gibbs_steps, rng=[p.rng for p in slots])
    return [_finish(model, z[i, : p.labels.shape[0]], smooth=smooth, prosody=p.prosody, pauses=pauses, fps=fps)
            if isinstance(p, _Prepared) else p for i, p in enumerate(prepared)]


def prepare_speech(model, audio, *, sr: int | None = None, seed, correlation="sample", pose: np.ndarray,
                   style: str | None = None):
    """The stages of :func:`generate_batch` before the chains, for one utterance (Praat, labels):
    what its chain needs (``labels``, ``seed``, ``rng``) and ``prosody``, as generate_batch
    prepares them (for callers that run the chains in another process, :mod:`.files`)."""
    return _prepare(model, audio, sr=sr, seed=seed, correlation=correlation, seed_pose=pose, style=style)


def finish_frames(model, z: np.ndarray, *, smooth: bool | str, prosody: Prosody, pauses: Pauses,
                  fps: float | None = None) -> Motion:
    """The stages of :func:`generate_batch` after the chains, for one utterance: its normalised
    frames ``z`` (T, C) to a :class:`Motion`, as generate_batch finishes them."""
    return _finish(model, z, smooth=smooth, prosody=prosody, pauses=pauses, fps=fps)


def _batch_task(model, batch: list, options: dict) -> list:
    """One batch of :func:`generate_many` (run by :func:`gesturegen.generation.pool.map_batches`)."""
    audios, seeds = zip(*batch)
    return generate_batch(model, audios, seeds=seeds, **options)


def generate_many(model, audios: Sequence, *, sr: int | None = None, seeds: Sequence | None = None,
                  correlation="sample", initial_pose=None, gibbs_steps: int = GIBBS_STEPS,
                  smooth: bool | str = True, batch: bool = True, style: str | None = None,
                  batch_size: int = BATCH_SIZE, workers: int | None = None,
                  retime: bool = True, rest: bool | None = None, emphasis: bool = True,
                  variance: bool = True, limit: bool = True, fps: float | None = None) -> list[Motion]:
    """Generate for several utterances: batches of chains in matrix products, batches over processes.

    Every utterance gets ``style`` (default: the model's default style).
    Each utterance ``i`` uses ``seeds[i]`` (default ``i``) exactly as :func:`generate` would:
    the output equals one :func:`generate` call per utterance up to floating-point rounding of
    the batched products. The utterances are sorted by length and cut into batches of
    ``batch_size`` (``batch=False``: one per batch, exactly :func:`generate`); the batches run
    in ``workers`` processes (default: one per usable core; 1: in this process), and the
    result does not depend on how many (:mod:`gesturegen.generation.pool`). Within a batch,
    utterances of different lengths are padded (by repeating the last label frame) to the
    longest and cut back afterwards; a chain never looks ahead, so the padding does not change
    the frames kept.

    With ``workers`` above 1, a script that calls this at its top level needs the usual
    ``if __name__ == "__main__":`` guard on platforms that spawn processes (macOS, Windows).

    Raises
    ------
    GestureGenError
        The first failing utterance's error (in input order), naming its file.
    """
    k = check_gibbs_steps(gibbs_steps)
    smooth = check_smooth(smooth)
    style = model.resolve_style(style)
    model = model.for_style(style)          # as generate(): the style's own model where it has one
    pauses = check_pauses(model, retime=retime, rest=rest, emphasis=emphasis, initial_pose=initial_pose,
                          style=style, variance=variance, limit=limit)
    fps = check_fps(model, fps)
    audios = list(audios)
    seeds = list(range(len(audios))) if seeds is None else list(seeds)
    if len(seeds) != len(audios):
        raise ConfigError("seeds", f"{len(seeds)} seeds for {len(audios)} utterances")
    if not audios:
        return []
    pose = seed_frames(model, initial_pose)       # one initial pose for every utterance, read once
    plan = plan_batches([audio_seconds(a, sr) for a in audios], batch_size=batch_size if batch else 1)
    options = dict(sr=sr, pose=pose, correlation=correlation, gibbs_steps=k, smooth=smooth, style=style,
                   pauses=pauses, fps=fps)
    results = map_batches(_batch_task, model, [[(audios[i], seeds[i]) for i in b] for b in plan], options,
                          workers=workers)
    motions: list = [None] * len(audios)
    for b, rs in zip(plan, results):
        for i, r in zip(b, rs):
            motions[i] = r
    for r in motions:
        if isinstance(r, GestureGenError):
            raise r
    return motions
