"""Live generation: push speech as it arrives, get full-skeleton frames back with a fixed delay.

:func:`~gesturegen.generation.generate` needs the whole utterance. A :class:`GestureStream`
runs the same pipeline causally, for a microphone or a game's voice chat:

1. **prosody** in blocks of ``block_frames`` frames: Praat on a window of the audio heard so
   far, from ``context_s`` before the block to ``margin_s`` after it (the window depends only on
   the block, not on how the audio was cut into pushes);
2. **labels** of frame t once the prosody of frames up to t + w is known (w = the model's label
   window, ±1/6 s); correlation labels drawn as ``correlation="random"`` does offline (2 s
   training stretches of the chosen style drawn uniformly) or a constant, and the style.
   The default offline draw, matched to the speech's prosody, needs each 2 s of speech
   ahead, so a stream cannot use it;
3. **the chains** advance one frame at a time from the state the previous frame left
   (a :class:`gesturegen.models.chains.ChainRunner`, the loop of
   :func:`~gesturegen.models.chains.run_chains` with its buffers kept), so the random numbers
   are drawn frame by frame whatever the pushes;
4. **the stages after the model** in their one order (:class:`~gesturegen.generation.stages.LiveStages`,
   docs/design.md "The stages after the model"), each frame by frame as offline; the
   smoothing (the paper's section 3.5 with our re-check) of frame t once raw frames t + 1
   and t + 2 exist, from the two frames already smoothed: the same arithmetic as smoothing
   the whole motion at once.

So the output does not depend on how the audio is cut into pushes, and the same seed gives the
same motion. It is not the motion :func:`generate` gives for that seed: Praat's pitch tracker
sets its silence and voicing thresholds from the whole sound, so the windowed prosody differs
on some frames, and the chains draw their random numbers in another order.

The delay: a frame leaves the stream when the audio reaches ``block_frames - 1`` frames plus
``margin_s`` past the end of its prosody block, w more frames for its label window and two for
the smoothing's look-ahead (:attr:`GestureStream.delay_s`; with the defaults 0.35 s at 30
fps, 0.38 s at 15 fps), plus the compute time of the push.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..audio.load import as_mono, load_audio
from ..audio.prosody import ProsodyConfig, RunningReference, min_duration_s, normalise_prosody, praat_tracks
from ..defaults import GIBBS_STEPS
from ..errors import AudioError, ConfigError, GestureGenError, ModelError
from ..models.chains import ChainRunner
from ..motion.types import Motion
from .generate import CORRELATION_BLOCK_S, correlation_track
from .options import GenerationOptions, options_or
from .stages import LiveStages
from .stages.speech import LiveSpeech

__all__ = ["GestureStream", "stream_motion"]

# stream_motion pushes a recording in pieces of this length, as a microphone callback might
PIECE_S = 0.1


# Frames the chain runner prepares labels and random numbers for at once: a push makes a few
# ready (the last one more, in chunks of this); with frame-by-frame draws the size does not
# change the numbers, only the buffers each stream keeps (the loop's default, 64, is 0.4 MB).
STREAM_CHUNK_FRAMES = 8

# Seconds of prosody per Praat call by default (GestureStream's block_frames).
BLOCK_S = 0.1
# Audio before each block that Praat sees by default. On 60 s of ZEGGS and BEAT2 speech and
# the example speech, the windows agree with Praat on the whole sound alike from 0.05 s to
# 0.25 s of context (voicing on 97-99 % of frames, median level difference 0.03-0.04 dB) and
# much worse with none (65-77 %); Praat's cost grows with the window, so the shortest of
# those (docs/design "Speed"). It still holds the analysis windows of the block's first frame
# (pitch 0.02 s, intensity 0.032 s either side); a model whose Praat settings need longer
# windows gets half its longest window instead.
CONTEXT_S = 0.05
# Audio after each block's last frame that Praat sees by default (with 0.03 s the last frame's
# intensity window overruns it), or half the longest analysis window where that is more.
MARGIN_S = 0.05


class GestureStream:
    """Generate arm gestures for speech that arrives piece by piece.

    Parameters
    ----------
    model : GestureModel
    sr : int
        Sample rate (Hz) of the pushed samples.
    seed : int or None
        The same seed gives the same motion for the same audio, however it is pushed.
    correlation : "random", float in [-1, 1], or array-like of shape (4,)
        "random": 2 s stretches of training correlation values drawn uniformly (the paper's
        pseudo-random values); a number or four numbers: constants (see
        :func:`gesturegen.generation.correlation_track`).
    initial_pose, gibbs_steps, smooth, retime, rest, emphasis, variance, limit
        As for :func:`gesturegen.generation.generate`. The variance compensation and the range
        limit act on each frame alone, as offline; the retiming and the emphasis run frame
        by frame as offline (against the speech level heard so far); the rest weight of a
        frame sees the speech up to the label window's edge ahead of it, so the arms leave
        rest later than offline when speech resumes, no faster than the offline ramp
        (:func:`~gesturegen.generation.stages.rest.leave_rest_by`).
    options : GenerationOptions, optional
        The options already checked (:func:`~gesturegen.generation.options.generation_options`;
        a stream takes ``correlation`` "random" or values there too); the keywords from
        ``correlation`` to ``limit`` must then be left as they are.
    style : str, optional
        One of ``model.styles`` (default ``model.default_style``), as for
        :func:`gesturegen.generation.generate`: it gates the top layer, and the correlation
        stretches are drawn from its training frames; a style with a model of its own is
        generated by it (:attr:`model` is then that model).
    block_frames : int, optional
        Frames of prosody computed per Praat call; default about ``BLOCK_S`` (0.1 s) of
        frames: 3 at 30 fps, 2 at 15 fps.
    context_s, margin_s : float, optional
        Audio before and after each block that Praat sees; default ``CONTEXT_S`` and
        ``MARGIN_S`` (0.05 s), or half the longest of Praat's analysis windows for the model's
        prosody settings where that is longer, so that the windows of every frame of a block
        lie inside the audio given to Praat. Both are kept as attributes.

    Examples
    --------
    >>> stream = GestureStream(model, sr=16000, seed=0)        # doctest: +SKIP
    >>> for chunk in microphone_chunks():                       # doctest: +SKIP
    ...     frames = stream.push(chunk)      # (n, n_channels): full-skeleton channel values
    >>> frames = stream.close()              # the rest, up to round(duration * fps) frames
    """

    def __init__(self, model, *, sr: int, seed=None, correlation="random", initial_pose=None,
                 gibbs_steps: int = GIBBS_STEPS, smooth: bool | str = True, block_frames: int | None = None,
                 context_s: float | None = None, margin_s: float | None = None, style: str | None = None,
                 retime: bool = True, rest: bool | None = None, emphasis: bool | float = True, variance: bool = True,
                 limit: bool = True, options: GenerationOptions | None = None):
        if isinstance(sr, bool) or not isinstance(sr, (int, np.integer)) or sr <= 0:
            raise ConfigError("sr", f"must be a positive whole number of samples per second, got {sr!r}")
        if block_frames is None:
            block_frames = max(1, int(round(BLOCK_S * model.fps)))
        if isinstance(block_frames, bool) or not isinstance(block_frames, (int, np.integer)) or block_frames < 1:
            raise ConfigError("block_frames", f"must be a whole number >= 1, got {block_frames!r}")
        for key, v in (("context_s", context_s), ("margin_s", margin_s)):
            if v is None:
                continue
            if not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v) or v < 0:
                raise ConfigError(key, f"must be a number of seconds >= 0, got {v!r}")
        options = options_or(model, options, of=GestureStream, keywords=dict(
            correlation=correlation, style=style, initial_pose=initial_pose, gibbs_steps=gibbs_steps, smooth=smooth,
            retime=retime, rest=rest, emphasis=emphasis, variance=variance, limit=limit))
        self.style = options.style
        model = self.model = options.model_for(model)      # the style's own model where it has one
        self._layout = model.label_layout
        self.sr = int(sr)
        self.fps = float(model.fps)
        self._block = int(block_frames)
        self._prosody_cfg = ProsodyConfig.from_dict(model.corpus_config.get("prosody", {}))
        self._need_s = min_duration_s(self._prosody_cfg)     # the shortest audio Praat analyses
        self.context_s = max(CONTEXT_S, self._need_s / 2) if context_s is None else float(context_s)
        self.margin_s = max(MARGIN_S, self._need_s / 2) if margin_s is None else float(margin_s)
        # the relative normalisation's reference: the voice heard so far (causal)
        self._reference = RunningReference()
        self._w = int(model.label_window)
        self._pool = np.asarray(model.correlation_pool(self.style)[0], dtype=np.float64)   # this style's
        self._corr_mode, self._corr_const = _check_stream_correlation(model, options.correlation, self._pool)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._label_rng, self._chain_rng = rng.spawn(2)         # as generate() splits its generator
        self._corr_block = max(1, min(self._pool.shape[0], int(round(CORRELATION_BLOCK_S * self.fps))))
        self._corr_values = np.empty((0, len(self._layout.correlation_names)))   # the current stretch
        self._seed_z = options.seed_pose[None]          # (1, S, C)
        # what has arrived and what has been made of it
        self._audio = np.empty(0, dtype=np.float64)   # samples from _audio_start on
        self._audio_start = 0                          # index (in the whole stream) of _audio[0]
        self._n_samples = 0
        self._peak, self._peak_end = 0.0, 0          # largest |sample| of the audio before _peak_end
        self._pitch: list[float] = []                  # normalised pitch' and intensity', per frame
        self._intensity: list[float] = []
        # what the stages read: the speech per frame as heard by then (the lists grow as it arrives)
        self._speech = LiveSpeech(pitch_hz=[], intensity_db=[], level_db=[], ahead=self._w)
        self._stages = LiveStages(model, options.stages, self._speech)
        self._n_staged = 0                             # the model's frames through the stages
        tracks = {"pitch": self._pitch, "intensity": self._intensity}
        self._tracks = [tracks[t] for t in self._layout.tracks]      # in the label layout's order
        self._n_labels = 0                             # frames whose chain step has run
        # the chains' buffers and histories, kept from push to push; made here, so that the
        # first push does not wait for the parameters to be prepared
        self._runner = ChainRunner(model.stack, self._seed_z, n_chains=1, gibbs_steps=options.gibbs_steps,
                                   rngs=[self._chain_rng], dtype=np.dtype("float32"), init_noise=0.01,
                                   mean_field_last=False, draws="frame", chunk_frames=STREAM_CHUNK_FRAMES)
        self._emitted = 0
        self._closed = False

    # ------------------------------------------------------------------ public
    @property
    def delay_s(self) -> float:
        """How far past a frame's time the audio must reach before the frame can leave."""
        frames = (self._block - 1) + self._w + self._stages.delay_frames
        return frames / self.fps + self.margin_s

    @property
    def frames_emitted(self) -> int:
        return self._emitted

    @property
    def prosody(self) -> np.ndarray:
        """The normalised pitch' and intensity' computed so far [shape=(n, 2)], one row per frame."""
        return np.stack([np.asarray(self._pitch, dtype=np.float64),
                         np.asarray(self._intensity, dtype=np.float64)], axis=1).reshape(-1, 2)

    def push(self, samples) -> np.ndarray:
        """Add speech samples; return the frames that became final [shape=(n, n_channels)].

        ``samples``: shape (n,) or (n, channels); floats at full scale ±1, or integer PCM such
        as a microphone's int16 buffer (scaled as a WAV of that depth is read).
        """
        if self._closed:
            raise ConfigError("stream", "the stream is closed; start a new GestureStream")
        if np.size(samples) == 0:
            return np.empty((0, self.model.neutral_pose.shape[0]))
        x, _ = as_mono(samples, sr=self.sr, name="stream")
        self._audio = np.concatenate([self._audio, np.asarray(x, dtype=np.float64)])
        self._n_samples += x.shape[0]
        return self._advance(final=False)

    def close(self) -> np.ndarray:
        """End of speech: return the remaining frames, so that the stream has given
        ``round(duration * fps)`` frames in all."""
        if self._closed:
            raise ConfigError("stream", "the stream is already closed")
        need = self._need_s
        if self._n_samples / self.sr < need * (1 - 1e-9):
            raise AudioError("stream", f"audio is {self._n_samples / self.sr:.3f} s long; Praat needs at least "
                                       f"{need:.3f} s")
        out = self._advance(final=True)
        self._closed = True
        return out

    # ------------------------------------------------------------------ stages
    def _advance(self, *, final: bool) -> np.ndarray:
        total = int(round(self._n_samples / self.sr * self.fps)) if final else None
        self._prosody(total)
        z = self._chains(total)
        return self._finish(z, final=final)

    def _prosody(self, total: int | None) -> None:
        """Prosody blocks whose window the audio now covers (all of them, up to ``total``, at the end).

        Each window holds ``context_s`` before its block and ``margin_s`` after it; its voicing
        is judged against the peak of all the audio up to the window's end, as Praat judges
        the frames of a whole sound against its peak (:func:`praat_tracks`'s ``global_peak``).
        """
        need = int(math.ceil(self._need_s * self.sr))                           # samples Praat needs
        while True:
            k0 = len(self._pitch)
            k1 = k0 + self._block if total is None else min(k0 + self._block, total)
            if k1 <= k0:
                break
            # the window depends on the block only: context before it, margin after its last frame
            left = max(0, int(math.floor((k0 / self.fps - self.context_s) * self.sr)))
            right = max(int(math.ceil(((k1 - 1) / self.fps + self.margin_s) * self.sr)), left + need)
            if total is None and right > self._n_samples:
                break
            if total is not None:                                  # the end: all the audio there is
                right = self._n_samples
                left = max(0, min(left, right - need))
            seg = self._audio[left - self._audio_start:right - self._audio_start]
            # the peak of all audio up to the window's end: the window's voicing is judged
            # against it, as Praat judges the whole sound's frames against the whole's peak
            if right > self._peak_end:
                new = self._audio[max(self._peak_end, self._audio_start) - self._audio_start:right - self._audio_start]
                self._peak = max(self._peak, float(np.abs(new).max()) if new.size else 0.0)
                self._peak_end = right
            times = np.arange(k0, k1) / self.fps
            pitch_hz, intensity_db = praat_tracks(seg, self.sr, times, config=self._prosody_cfg, fps=self.fps,
                                                  start_s=left / self.sr, name="stream", global_peak=self._peak)
            self._reference.add(pitch_hz, intensity_db)
            ref = self._reference.reference()
            pitch, intensity = normalise_prosody(pitch_hz, intensity_db, config=self._prosody_cfg, reference=ref)
            self._pitch.extend(pitch.tolist())
            self._intensity.extend(intensity.tolist())
            self._speech.pitch_hz.extend(pitch_hz.tolist())
            self._speech.intensity_db.extend(intensity_db.tolist())
            self._speech.level_db.extend([ref.level_db] * len(pitch_hz))
            # drop audio no later block's window reaches (the last one may reach back `need`)
            keep_from = min(int(math.floor((len(self._pitch) / self.fps - self.context_s) * self.sr)),
                            self._n_samples - need) - 1
            if keep_from > self._audio_start:
                self._audio = self._audio[keep_from - self._audio_start:]
                self._audio_start = keep_from

    def _labels(self, t0: int, t1: int, last: int | None) -> np.ndarray:
        """The label vectors of frames t0 .. t1 - 1 (edges padded by repetition, as offline)."""
        top = len(self._pitch) - 1 if last is None else last
        windows, corr = [], []
        for t in range(t0, t1):
            idx = [min(max(i, 0), top) for i in range(t - self._w, t + self._w + 1)]
            windows.append([track[i] for track in self._tracks for i in idx])   # O(w), however long the stream
            corr.append(self._correlation(t))           # in frame order: the draws do not depend on the pushes
        return self._layout.build(np.asarray(windows), np.asarray(corr), style=self.style)

    def _correlation(self, t: int) -> np.ndarray:
        if self._corr_mode == "constant":
            return self._corr_const
        k = t % self._corr_block
        if k == 0:
            src = int(self._label_rng.integers(0, self._pool.shape[0] - self._corr_block + 1))
            self._corr_values = self._pool[src:src + self._corr_block]
        return self._corr_values[k]

    def _chains(self, total: int | None) -> np.ndarray:
        """Run the chains for every frame whose label window is known, in one call: the random
        numbers are drawn frame by frame (``draws="frame"``), so however the pushes cut the
        frames, the chains draw the same numbers."""
        ready = len(self._pitch) - self._w if total is None else total
        st = self.model.stack
        if self._n_labels >= ready:
            return np.empty((0, st.n_channels))
        y = self._labels(self._n_labels, ready, None if total is None else total - 1)[None]
        z = self._runner.advance(y)
        self._n_labels = ready
        return z[0]

    def _finish(self, z: np.ndarray, *, final: bool) -> np.ndarray:
        """The stages after the model on the new frames: the frames that are final."""
        self._speech.t0, self._speech.final = self._n_staged, final
        out = self._stages.step(z)
        self._n_staged += z.shape[0]
        if not out.shape[0]:
            return np.empty((0, self.model.neutral_pose.shape[0]))
        self._emitted += out.shape[0]
        return out


def stream_motion(model, audio, *, sr: int | None = None, piece_s: float = PIECE_S, **kwargs):
    """The motion a :class:`GestureStream` makes when a recording is pushed piece by piece.

    ``audio``: a sound file, or samples with ``sr``; ``piece_s``: the length of each push;
    ``kwargs``: :class:`GestureStream`'s settings. Returns a :class:`~gesturegen.motion.types.Motion`
    of ``round(duration * fps)`` frames (what ``gesturegen generate --live`` writes).
    """
    if isinstance(audio, (str, os.PathLike)):
        samples, sr = load_audio(audio)
    else:
        samples, sr = as_mono(audio, sr=sr)
    try:
        stream = GestureStream(model, sr=sr, **kwargs)
        step = max(1, int(round(piece_s * sr)))
        frames = [stream.push(samples[a:a + step]) for a in range(0, samples.shape[0], step)]
        frames.append(stream.close())
    except GestureGenError as exc:
        if isinstance(audio, (str, os.PathLike)) and exc.path in (None, "stream"):
            raise type(exc)(audio, exc.message) from None     # name the file, not "stream"
        raise
    return Motion(model.skeleton, np.concatenate(frames), 1.0 / model.fps)


def _check_stream_correlation(model, correlation, pool: np.ndarray) -> tuple[str, np.ndarray | None]:
    n_corr = len(model.label_layout.correlation_names)
    if isinstance(correlation, str):
        if correlation == "random":
            if pool.shape[0] == 0:
                raise ModelError(None, "the model holds no training correlation values to sample; "
                                       "pass a correlation value instead")
            return "random", None
        if correlation == "sample":
            raise ConfigError("correlation", "the prosody-matched draw ('sample') needs each 2 s of speech "
                                             "ahead; a stream takes 'random' or a value in [-1, 1]")
        raise ConfigError("correlation", f"expected 'random', a number in [-1, 1] or four numbers, got {correlation!r}")
    shape = np.shape(correlation)
    if shape not in ((), (n_corr,)):
        raise ConfigError("correlation", f"a stream takes one value or {n_corr} values, got shape {shape}")
    return "constant", correlation_track(model, 1, correlation, rng=None)[0]      # checks the values
