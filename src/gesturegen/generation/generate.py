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
4. the stages after the model, in the one order of :data:`gesturegen.generation.stages.STAGES`
   (docs/design.md, "The stages after the model"): the style's pose spread, decoding, the
   retiming of pauses, the emphasis of strokes by loudness, the limit to the training range,
   rest in the pauses between phrases, the paper's wrist-acceleration smoothing (section
   3.5), the merge into the full training skeleton (every other channel from the model's
   neutral pose) and the output frame rate, giving a :class:`~gesturegen.motion.types.Motion`
   ready for BVH.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from ..audio.prosody import Prosody, ProsodyConfig, extract_prosody
from ..defaults import GIBBS_STEPS
from ..errors import ConfigError, GestureGenError, ModelError
from ..motion.types import Motion
from .options import GenerationOptions, generation_options, options_or
from .pool import BATCH_SIZE, audio_seconds, map_batches, plan_batches
from .stages import run_offline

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


def generate(model, audio, *, sr: int | None = None, seed=None, correlation="sample",
             initial_pose=None, gibbs_steps: int = GIBBS_STEPS, smooth: bool | str = True,
             style: str | None = None, retime: bool = True, rest: bool | None = None,
             emphasis: bool | float = True, variance: bool = True, limit: bool = True,
             fps: float | None = None, options: GenerationOptions | None = None) -> Motion:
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
        (:func:`gesturegen.generation.stages.smoothing.smooth_motion`).
    style : str, optional
        One of ``model.styles``: it gates the top layer, and the correlation labels are
        drawn from its training frames. Default: ``model.default_style``. A style with a
        model of its own (``model.style_models``) is generated by that model
        (:meth:`~gesturegen.models.GestureModel.for_style`).
    retime : bool
        Slow the motion down between words and let it catch up as speech resumes
        (:mod:`.stages.retime`).
    rest : bool or None
        Bring the arms to rest in the pauses between phrases; None (default): when the model
        has a rest pose.
    emphasis : bool or float
        Let the strokes grow with the speech's loudness and shrink when it is soft
        (:mod:`.stages.emphasis`), each style at the strength calibrated for it; a positive
        number: every style's strokes at that strength instead (1: the stage's own gains).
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
        its frames interpolated by a cubic spline, :mod:`.stages.frame_rate`).

    options : GenerationOptions, optional
        The options already checked (:func:`~gesturegen.generation.options.generation_options`,
        for this model); the keywords from ``correlation`` to ``fps`` must then be left as
        they are.

    Returns
    -------
    Motion
        The model's full skeleton, ``round(duration * fps)`` frames.

    Raises
    ------
    ConfigError
        For an unknown ``style`` (naming the model's styles), and bad options.
    """
    options = options_or(model, options, of=generate, keywords=dict(
        correlation=correlation, initial_pose=initial_pose, gibbs_steps=gibbs_steps, smooth=smooth, style=style,
        retime=retime, rest=rest, emphasis=emphasis, variance=variance, limit=limit, fps=fps))
    model = options.model_for(model)          # a style with a model of its own is generated by it
    z, prosody = _model_output(model, audio, sr=sr, seed=seed, options=options)
    return run_offline(model, z, prosody, options.stages)


def _model_output(model, audio, *, sr, seed, options: GenerationOptions) -> tuple[np.ndarray, Prosody]:
    """The chain of :func:`generate`: the model's normalised frames for ``audio``, and its prosody."""
    p = _prepare(model, audio, sr=sr, seed=seed, correlation=options.correlation, seed_pose=options.seed_pose,
                 style=options.style)
    return model.generate_normalised(p.seed, p.labels, gibbs_steps=options.gibbs_steps, rng=p.rng), p.prosody


def generate_features(model, audio, *, sr: int | None = None, seed=None, correlation="sample",
                      gibbs_steps: int = GIBBS_STEPS, style: str | None = None) -> np.ndarray:
    """The model's own output for speech: its normalised arm features [shape=(T, F)], before
    every stage after the model (:mod:`.stages`); the same chain as :func:`generate` with the
    same arguments runs (from the neutral pose).
    ``model`` must generate ``style`` itself (``model.for_style(style)``)."""
    options = generation_options(model, style=style, correlation=correlation, gibbs_steps=gibbs_steps)
    if options.model_for(model) is not model:
        raise ConfigError("model", f"the style {options.style!r} has a model of its own: pass model.for_style(style)")
    z, _ = _model_output(model, audio, sr=sr, seed=seed, options=options)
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


def generate_batch(model, audios: Sequence, *, sr: int | None = None, seeds: Sequence,
                   options: GenerationOptions) -> list[Motion | GestureGenError]:
    """Generate for one batch of utterances, their chains advancing together.

    Three steps, which :mod:`.files` also runs as tasks of their own over processes: each
    utterance's speech (:func:`prepare_speech`), the batch's chains in the same matrix
    products (:func:`batch_chains`), and each utterance's stages after them
    (:func:`finish_frames`). Returns, per utterance in order, its :class:`Motion`, or the
    :class:`GestureGenError` that stopped it (naming the file). A failed utterance keeps its
    place in the batch with a stand-in chain whose frames are dropped, so the others are
    computed exactly as they would be without the failure. One utterance alone is exactly
    :func:`generate`. ``model`` is the one that generates the options' style
    (``options.model_for(model)``: :func:`generate_many` passes it).
    """
    if options.model_for(model) is not model:
        raise ConfigError("model", f"the style {options.style!r} has a model of its own: "
                                   f"pass options.model_for(model)")
    prepared = [prepare_speech(model, a, sr=sr, seed=s, options=options) for a, s in zip(audios, seeds)]
    frames = batch_chains(model, prepared, options)
    return [p if z is None else finish_frames(model, z, p.prosody, options) for p, z in zip(prepared, frames)]


def prepare_speech(model, audio, *, sr: int | None = None, seed, options: GenerationOptions):
    """The step of :func:`generate_batch` before the chains, for one utterance (Praat, labels):
    what its chain needs (``labels``, ``seed``, ``rng``) and its ``prosody``; or the
    :class:`GestureGenError` that stops it (naming the file), returned, not raised."""
    try:
        return _prepare(model, audio, sr=sr, seed=seed, correlation=options.correlation, seed_pose=options.seed_pose,
                        style=options.style)
    except GestureGenError as exc:
        named = exc.path is None and isinstance(audio, (str, os.PathLike))
        return type(exc)(audio, exc.message) if named else exc


def batch_chains(model, prepared: Sequence, options: GenerationOptions) -> list[np.ndarray | None]:
    """The step of :func:`generate_batch` that runs the chains: every prepared utterance's
    chain in the same matrix products, padded to the longest by repeating its last label
    frame (a chain never looks ahead, so the padding changes no frame kept); the normalised
    frames (T_i, C) per utterance, None for a failed one (:func:`prepare_speech`'s error)."""
    ok = [p for p in prepared if isinstance(p, _Prepared)]
    if not ok:
        return [None] * len(prepared)
    k = options.gibbs_steps
    if len(prepared) == 1:
        p = ok[0]
        return [model.generate_normalised(p.seed, p.labels, gibbs_steps=k, rng=p.rng)]
    pose = options.seed_pose
    stand_in = _Prepared(ok[0].labels, pose, np.random.default_rng(0), ok[0].prosody)   # a row of its own
    slots = [p if isinstance(p, _Prepared) else stand_in for p in prepared]
    T = max(p.labels.shape[0] for p in slots)
    labels = np.stack([np.concatenate([p.labels, np.repeat(p.labels[-1:], T - p.labels.shape[0], 0)])
                       for p in slots])
    z = model.generate_normalised(pose, labels, gibbs_steps=k, rng=[p.rng for p in slots])
    return [z[i, : p.labels.shape[0]] if isinstance(p, _Prepared) else None for i, p in enumerate(prepared)]


def finish_frames(model, z: np.ndarray, prosody: Prosody, options: GenerationOptions) -> Motion:
    """The step of :func:`generate_batch` after the chains, for one utterance: every stage
    after the model (:func:`~gesturegen.generation.stages.run_offline`) on its frames ``z``."""
    return run_offline(model, z, prosody, options.stages)


def _batch_task(model, batch: list, options: GenerationOptions, *, sr: int | None = None) -> list:
    """One batch of :func:`generate_many` (run by :func:`gesturegen.generation.pool.map_batches`)."""
    audios, seeds = zip(*batch)
    return generate_batch(model, audios, sr=sr, seeds=seeds, options=options)


def generate_many(model, audios: Sequence, *, sr: int | None = None, seeds: Sequence | None = None,
                  correlation="sample", initial_pose=None, gibbs_steps: int = GIBBS_STEPS,
                  smooth: bool | str = True, batch: bool = True, style: str | None = None,
                  batch_size: int = BATCH_SIZE, workers: int | None = None,
                  retime: bool = True, rest: bool | None = None, emphasis: bool | float = True,
                  variance: bool = True, limit: bool = True, fps: float | None = None,
                  options: GenerationOptions | None = None) -> list[Motion]:
    """Generate for several utterances: batches of chains in matrix products, batches over processes.

    Every utterance gets ``style``; ``options`` as for :func:`generate` (default: the model's default style).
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
    options = options_or(model, options, of=generate_many, keywords=dict(
        correlation=correlation, initial_pose=initial_pose, gibbs_steps=gibbs_steps, smooth=smooth, style=style,
        retime=retime, rest=rest, emphasis=emphasis, variance=variance, limit=limit, fps=fps))
    model = options.model_for(model)          # as generate(): the style's own model where it has one
    audios = list(audios)
    seeds = list(range(len(audios))) if seeds is None else list(seeds)
    if len(seeds) != len(audios):
        raise ConfigError("seeds", f"{len(seeds)} seeds for {len(audios)} utterances")
    if not audios:
        return []
    plan = plan_batches([audio_seconds(a, sr) for a in audios], batch_size=batch_size if batch else 1)
    results = map_batches(functools.partial(_batch_task, sr=sr), model,
                          [[(audios[i], seeds[i]) for i in b] for b in plan], options, workers=workers)
    motions: list = [None] * len(audios)
    for b, rs in zip(plan, results):
        for i, r in zip(b, rs):
            motions[i] = r
    for r in motions:
        if isinstance(r, GestureGenError):
            raise r
    return motions
