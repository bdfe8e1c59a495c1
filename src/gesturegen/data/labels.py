"""The FCRBM's label vector per frame: a prosody window and four correlation parameters.

Chiu & Marsella, "How to train your avatar", section 4: "the audio features for gesture
generators at each time frame also has a window of ±1/6 seconds", and "the correlation
parameters of each time frame is computed as the correlation of prosody sequence and motion
sequence with a window of ±1/6 seconds". docs/design ("Label vector") fixes the rest:

* window ``w = round(fps / 6)`` frames (5 at 30 fps);
* prosody part: pitch' and intensity' at frames ``t - w … t + w`` (``2(2w + 1)`` values),
  the edges of a sequence padded by repeating its first / last value;
* correlation part: Pearson correlation over the same window between each prosody track
  and each motion signal, in the order (pitch'–speed, pitch'–accel, intensity'–speed,
  intensity'–accel); a window in which either signal is constant gives 0.

The motion signals are the speed and the acceleration magnitude of the **z-scored** arm
channel vector (each channel divided by its training standard deviation, so that no channel
dominates because of its range), from central finite differences (:func:`motion_signals`).

A :class:`LabelLayout` is the one place that knows the columns: the prosody windows (one per
track, in its ``tracks`` order), the correlations, and, when a corpus has more than one
style, a one-hot style block at the end (the style label that gates Taylor & Hinton's
FCRBM, docs/design "Takes and styles"). Preparation builds label matrices with it, the
model stores it, and generation, the live stream and the baselines read columns through it. Generation has no
motion: it builds the prosody part from new speech and appends correlations sampled from the
corpus (or given by the user), so the functions here take plain arrays and know nothing
about corpora.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..errors import ConfigError

# The prosody tracks of the label vector, in column order; what each holds (today the
# paper's pitch' and intensity') is the prosody extraction's business, not the layout's.
PROSODY_TRACKS = ("pitch", "intensity")
CORRELATION_NAMES = ("pitch_speed", "pitch_accel", "intensity_speed", "intensity_accel")
N_CORRELATIONS = len(CORRELATION_NAMES)

# A window whose centred sum of squares is below this (relative to its level) counts as
# constant: Pearson correlation is undefined there and docs/design sets it to 0.
_ZERO_VARIANCE_RTOL = 1e-9


def label_window(fps: float) -> int:
    """Half-width ``w`` of the label window in frames: ``round(fps / 6)`` (±1/6 s, the paper's)."""
    return max(int(round(float(fps) / 6.0)), 0)


def n_label_columns(window: int) -> int:
    """Length of a label vector for half-width ``window`` and one style: ``2(2w + 1) + 4``."""
    return LabelLayout(window).n_columns


def _check_track(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"{name} must be one value per frame (shape (n,)), got shape {x.shape}")
    return x


def frame_windows(x: np.ndarray, *, window: int) -> np.ndarray:
    """Every frame's neighbourhood ``t - w … t + w``, edges padded by repetition.

    Parameters
    ----------
    x : np.ndarray [shape=(n,)]
    window : int
        Half-width ``w`` >= 0.

    Returns
    -------
    np.ndarray [shape=(n, 2w + 1), float64]
        Row t holds ``x[clip(t - w … t + w, 0, n - 1)]`` (a read-only view of a padded copy).
    """
    x = _check_track(x, "x")
    if window < 0:
        raise ValueError(f"window must be >= 0, got {window}")
    if x.size == 0:
        return np.zeros((0, 2 * window + 1))
    padded = np.pad(x, window, mode="edge")
    return sliding_window_view(padded, 2 * window + 1)


def prosody_windows(pitch: np.ndarray, intensity: np.ndarray, *, window: int) -> np.ndarray:
    """The prosody part of the label vector.

    Parameters
    ----------
    pitch, intensity : np.ndarray [shape=(n,)]
        Normalised pitch' and intensity' per motion frame (see docs/design "Prosody").
    window : int
        Half-width ``w`` in frames (:func:`label_window`).

    Returns
    -------
    np.ndarray [shape=(n, 2(2w + 1)), float64]
        ``[pitch'[t-w … t+w], intensity'[t-w … t+w]]`` per frame, edges padded by repetition.
    """
    pitch = _check_track(pitch, "pitch")
    intensity = _check_track(intensity, "intensity")
    if pitch.shape != intensity.shape:
        raise ValueError(f"pitch and intensity differ in length ({pitch.size} vs {intensity.size})")
    return np.concatenate([frame_windows(pitch, window=window),
                           frame_windows(intensity, window=window)], axis=1)


def motion_signals(arm: np.ndarray, *, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Speed and acceleration magnitude of the arm channel vector.

    Parameters
    ----------
    arm : np.ndarray [shape=(n, C)]
        Arm channels per frame; the corpus passes them z-scored (units / s then mean
        standard deviations per second).
    fps : float
        Frame rate, so the results are per second (correlations do not depend on it).

    Returns
    -------
    speed : np.ndarray [shape=(n,)]
        ``|dx/dt|`` from central differences (one-sided at the ends), units / s.
    accel : np.ndarray [shape=(n,)]
        ``|d²x/dt²|``: the central difference of that velocity, units / s².
    """
    arm = np.asarray(arm, dtype=np.float64)
    if arm.ndim != 2:
        raise ValueError(f"arm must have shape (n_frames, n_channels), got {arm.shape}")
    n = arm.shape[0]
    if n < 2:
        return np.zeros(n), np.zeros(n)
    vel = np.gradient(arm, axis=0) * fps                   # (n, C)
    acc = np.gradient(vel, axis=0) * fps                   # (n, C)
    return np.linalg.norm(vel, axis=1), np.linalg.norm(acc, axis=1)


def _window_pearson(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Pearson correlation of two (n, m) window arrays; constant rows give 0."""
    ac = a - a.mean(axis=1, keepdims=True)
    bc = b - b.mean(axis=1, keepdims=True)
    saa = np.einsum("ij,ij->i", ac, ac)
    sbb = np.einsum("ij,ij->i", bc, bc)
    sab = np.einsum("ij,ij->i", ac, bc)
    m = a.shape[1]
    # "constant" relative to the window's level, so 1e-17 rounding noise is not correlated
    tol_a = m * (_ZERO_VARIANCE_RTOL * (1.0 + np.abs(a).max(axis=1))) ** 2
    tol_b = m * (_ZERO_VARIANCE_RTOL * (1.0 + np.abs(b).max(axis=1))) ** 2
    ok = (saa > tol_a) & (sbb > tol_b)
    r = np.zeros(a.shape[0])
    r[ok] = sab[ok] / np.sqrt(saa[ok] * sbb[ok])
    return np.clip(r, -1.0, 1.0)


def correlation_parameters(pitch: np.ndarray, intensity: np.ndarray, speed: np.ndarray,
                           accel: np.ndarray, *, window: int) -> np.ndarray:
    """The four correlation parameters per frame (the paper's section 4).

    Parameters
    ----------
    pitch, intensity : np.ndarray [shape=(n,)]
        Normalised prosody per frame.
    speed, accel : np.ndarray [shape=(n,)]
        Motion signals per frame (:func:`motion_signals`).
    window : int
        Half-width ``w``: frame t correlates frames ``t - w … t + w``, edges padded by
        repetition as in :func:`prosody_windows`.

    Returns
    -------
    np.ndarray [shape=(n, 4), float64], in [-1, 1]
        Columns ``CORRELATION_NAMES``: corr(pitch', speed), corr(pitch', accel),
        corr(intensity', speed), corr(intensity', accel). 0 where a window is constant.
    """
    tracks = [_check_track(x, name) for x, name in
              ((pitch, "pitch"), (intensity, "intensity"), (speed, "speed"), (accel, "accel"))]
    n = tracks[0].size
    if any(t.size != n for t in tracks):
        raise ValueError("pitch, intensity, speed and accel must have the same length, got "
                         + ", ".join(str(t.size) for t in tracks))
    pw, iw, sw, aw = (frame_windows(t, window=window) for t in tracks)
    return np.stack([_window_pearson(pw, sw), _window_pearson(pw, aw),
                     _window_pearson(iw, sw), _window_pearson(iw, aw)], axis=1)


def label_vectors(pitch: np.ndarray, intensity: np.ndarray, speed: np.ndarray,
                  accel: np.ndarray, *, window: int, layout: LabelLayout | None = None,
                  style: str | None = None) -> np.ndarray:
    """The whole label vector per frame: prosody windows, the 4 correlations, the style.

    Parameters
    ----------
    layout : LabelLayout, optional
        The columns; default ``LabelLayout(window)`` (one style, no style block).
    style : str, optional
        The frames' style, for a layout with a style block (:meth:`LabelLayout.build`).

    Returns
    -------
    np.ndarray [shape=(n, layout.n_columns), float32]
        ``layout.correlations(labels)`` are :func:`correlation_parameters`.
    """
    layout = LabelLayout(window) if layout is None else layout
    if layout.window != window:
        raise ValueError(f"the layout's window is {layout.window} frames, not {window}")
    prosody = layout.windows({"pitch": pitch, "intensity": intensity})
    corr = correlation_parameters(pitch, intensity, speed, accel, window=window)
    return layout.build(prosody, corr, style=style, dtype=np.float32)


# ---------------------------------------------------------------------- the layout
class LabelParts(NamedTuple):
    """A label matrix cut into its parts (views of it): prosody windows, correlations, style."""

    prosody: np.ndarray        # (n, n_tracks * (2w + 1))
    correlations: np.ndarray   # (n, n_correlations)
    style: np.ndarray          # (n, n_style_columns); (n, 0) for one style


@dataclass(frozen=True)
class LabelLayout:
    """The columns of the FCRBM's label vector, and how to build and read a label matrix.

    Columns, in order: for each prosody track (``tracks``) its values at frames
    ``t - w … t + w``; the correlation parameters (``correlation_names``); and, when there is
    more than one style, a one-hot block over ``styles`` (the style the FCRBM is gated by).
    A layout of one style has no style columns, so its label vector is the paper's.

    Parameters
    ----------
    window : int
        Half-width ``w`` of the prosody windows, frames (:func:`label_window`).
    styles : tuple of str
        The styles the model knows, in one-hot column order (sorted by the corpus); one or
        none: no style columns.
    tracks : tuple of str
        Names of the prosody tracks, in column order.
    correlation_names : tuple of str
        Names of the correlation parameters, in column order.

    Examples
    --------
    >>> lay = LabelLayout(5, styles=("Neutral", "Speech"))
    >>> lay.n_columns, lay.correlation_slice, lay.style_slice
    (28, slice(22, 26, None), slice(26, 28, None))
    """

    window: int
    styles: tuple[str, ...] = ()
    tracks: tuple[str, ...] = PROSODY_TRACKS
    correlation_names: tuple[str, ...] = CORRELATION_NAMES

    def __post_init__(self):
        for name in ("styles", "tracks", "correlation_names"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(v, str) and v for v in value):
                raise ValueError(f"label layout: {name} must be a sequence of non-empty names, got {value!r}")
            if len(set(value)) != len(value):
                raise ValueError(f"label layout: {name} repeat: {list(value)}")
            object.__setattr__(self, name, tuple(value))
        if isinstance(self.window, bool) or int(self.window) != self.window or self.window < 0:
            raise ValueError(f"label layout: window must be a whole number >= 0, got {self.window!r}")
        object.__setattr__(self, "window", int(self.window))
        if not self.tracks:
            raise ValueError("label layout: needs at least one prosody track")

    # ------------------------------------------------------------------ columns
    @property
    def span(self) -> int:
        """Frames per prosody window: ``2w + 1``."""
        return 2 * self.window + 1

    @property
    def style_columns(self) -> tuple[str, ...]:
        """The styles that have a column: all of them when there are several, else none."""
        return self.styles if len(self.styles) > 1 else ()

    @property
    def n_prosody(self) -> int:
        return len(self.tracks) * self.span

    @property
    def n_columns(self) -> int:
        return self.n_prosody + len(self.correlation_names) + len(self.style_columns)

    @property
    def prosody_slice(self) -> slice:
        return slice(0, self.n_prosody)

    def track_slice(self, track: str) -> slice:
        """The window columns ``t - w … t + w`` of one prosody track."""
        k = self.tracks.index(track)
        return slice(k * self.span, (k + 1) * self.span)

    @property
    def centre_columns(self) -> tuple[int, ...]:
        """Column of each track's value at t itself (the centre of its window), in ``tracks`` order."""
        return tuple(k * self.span + self.window for k in range(len(self.tracks)))

    @property
    def correlation_slice(self) -> slice:
        return slice(self.n_prosody, self.n_prosody + len(self.correlation_names))

    @property
    def style_slice(self) -> slice:
        start = self.correlation_slice.stop
        return slice(start, start + len(self.style_columns))

    @property
    def names(self) -> list[str]:
        """One name per column: ``pitch[t-5]`` … ``corr.pitch_speed`` … ``style.Speech``."""
        offsets = [f"t{d:+d}" if d else "t" for d in range(-self.window, self.window + 1)]
        return ([f"{tr}[{o}]" for tr in self.tracks for o in offsets]
                + [f"corr.{c}" for c in self.correlation_names]
                + [f"style.{s}" for s in self.style_columns])

    # ------------------------------------------------------------------ build and read
    def windows(self, tracks: Mapping[str, np.ndarray]) -> np.ndarray:
        """The prosody part from per-frame tracks (``{name: (n,)}``, every name of ``tracks``),
        edges padded by repetition (:func:`frame_windows`) -> (n, n_prosody) float64."""
        missing = [t for t in self.tracks if t not in tracks]
        if missing:
            raise ValueError(f"prosody tracks missing: {', '.join(missing)}")
        parts = [frame_windows(tracks[t], window=self.window) for t in self.tracks]
        if len({p.shape[0] for p in parts}) > 1:
            raise ValueError("prosody tracks differ in length (" + ", ".join(str(p.shape[0]) for p in parts) + ")")
        return np.concatenate(parts, axis=1)

    def style_vector(self, style: str | None) -> np.ndarray:
        """The one-hot style block of ``style`` (shape (n_style_columns,)); all zeros for None.

        Raises
        ------
        ConfigError
            When ``style`` is not one of :attr:`styles` (naming those known).
        """
        vec = np.zeros(len(self.style_columns))
        if style is None:
            return vec
        if style not in self.styles:
            raise ConfigError("style", unknown_style_message(style, self.styles))
        if self.style_columns:
            vec[self.style_columns.index(style)] = 1.0
        return vec

    def build(self, prosody: np.ndarray, correlations: np.ndarray, *, style: str | None = None,
              dtype=np.float64) -> np.ndarray:
        """A label matrix from its parts.

        Parameters
        ----------
        prosody : np.ndarray [shape=(n, n_prosody)]
            The prosody windows (:meth:`windows`).
        correlations : np.ndarray [shape=(n, n_correlations)]
        style : str, optional
            Every frame's style; None gives a zero style block (no style, e.g. a held-out
            take of a style no training take has). Ignored by a layout without style columns,
            except that it must be a known style.
        dtype : numpy dtype

        Returns
        -------
        np.ndarray [shape=(n, n_columns), dtype]
        """
        prosody = np.asarray(prosody)
        correlations = np.asarray(correlations)
        n = prosody.shape[0]
        if prosody.ndim != 2 or prosody.shape[1] != self.n_prosody:
            raise ValueError(f"prosody part must have shape (n, {self.n_prosody}), got {prosody.shape}")
        if correlations.shape != (n, len(self.correlation_names)):
            raise ValueError(f"correlations must have shape ({n}, {len(self.correlation_names)}), "
                             f"got {correlations.shape}")
        parts = [prosody, correlations]
        style_vec = self.style_vector(style)
        if style_vec.size:
            parts.append(np.repeat(style_vec[None, :], n, axis=0))
        return np.concatenate(parts, axis=1).astype(dtype)

    def _check(self, labels) -> np.ndarray:
        labels = np.asarray(labels)
        if labels.shape[-1] != self.n_columns:
            raise ValueError(f"labels have {labels.shape[-1]} columns, the layout {self.n_columns}")
        return labels

    def split(self, labels: np.ndarray) -> LabelParts:
        """Cut label vectors (..., n_columns) into their parts (views)."""
        labels = self._check(labels)
        return LabelParts(labels[..., self.prosody_slice], labels[..., self.correlation_slice],
                          labels[..., self.style_slice])

    def centres(self, labels: np.ndarray) -> np.ndarray:
        """Each track's own value at every frame (the windows' centres) -> (..., n_tracks)
        float64, columns in ``tracks`` order (pitch', intensity')."""
        return np.asarray(self._check(labels), dtype=np.float64)[..., list(self.centre_columns)]

    def correlations(self, labels: np.ndarray) -> np.ndarray:
        """The correlation parameters of label vectors (a view) -> (..., n_correlations)."""
        return self.split(labels).correlations

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        return {"window": self.window, "tracks": list(self.tracks),
                "correlations": list(self.correlation_names), "styles": list(self.styles),
                "columns": self.n_columns}

    @classmethod
    def from_dict(cls, d: Mapping) -> LabelLayout:
        """The layout :meth:`to_dict` wrote (ValueError when it is not one)."""
        try:
            layout = cls(int(d["window"]), styles=tuple(d.get("styles", ())),
                         tracks=tuple(d.get("tracks", PROSODY_TRACKS)),
                         correlation_names=tuple(d.get("correlations", CORRELATION_NAMES)))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a label layout ({exc})") from None
        if "columns" in d and d["columns"] != layout.n_columns:
            raise ValueError(f"label layout says {d['columns']} columns but its parts make {layout.n_columns}")
        return layout


def unknown_style_message(style, known: Sequence[str]) -> str:
    """``unknown style 'Foo'; the model knows Neutral, Speech``."""
    return f"unknown style {style!r}; the model knows {', '.join(known) if known else 'no style'}"
