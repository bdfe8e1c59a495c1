"""Pictures to check speech and motion at a glance.

:func:`plot_prosody` (``gesturegen plot-prosody``, ``gesturegen evaluate-speech --plots``):
panels that share the time axis: pitch (Hz, voiced frames only), intensity (dB) and, with a
motion, the summed speed of both wrists (file units per second: cm/s for ZEGGS), with the
zero-lag Pearson r of intensity and wrist speed, measured as the evaluation measures it
(:mod:`gesturegen.evaluation.metrics`); given the pause frames, they are shaded, and the
speed under which the arms count as still is drawn.

:func:`plot_hands` (``gesturegen evaluate-speech --plots``): where the hands are, as
distributions: the higher wrist's height and the wrists' horizontal spread of each motion
(cumulative, one line a motion), beside the percentiles of a model's training motion.

Drawn with matplotlib's Agg canvas directly (no pyplot, no global state, no display needed)
and written atomically.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..audio.prosody import Prosody, ProsodyConfig, extract_prosody
from ..errors import ConfigError
from ..evaluation.behaviour import REST_SPEED_CM_S, pause_runs
from ..evaluation.metrics import pearson, summed_wrist_speed
from ..motion.kinematics import joint_positions

__all__ = ["plot_prosody", "plot_hands", "wrist_speed_track", "find_wrists", "DEFAULT_WRIST_PATTERN"]

# Wrist joints by name: ZEGGS calls them RightHand/LeftHand, other skeletons (e.g. the
# CMU-style mocapbank fixture) RightWrist/LeftWrist. Matched against the whole name, so
# finger joints such as RightHandThumb1 are not wrists.
DEFAULT_WRIST_PATTERN = r"(Right|Left)(Hand|Wrist)"


def find_wrists(skeleton, *, pattern: str = DEFAULT_WRIST_PATTERN) -> list[int]:
    """Indices of the joints whose whole name matches ``pattern`` (a regular expression).

    Raises
    ------
    ConfigError
        When ``pattern`` is not a valid regular expression or matches no joint.
    """
    try:
        rx = re.compile(pattern)
    except re.error as exc:
        raise ConfigError("wrist_pattern", f"{pattern!r} is not a regular expression: {exc}") from None
    joints = [j for j, name in enumerate(skeleton.names) if rx.fullmatch(name)]
    if not joints:
        raise ConfigError("wrist_pattern", f"no joint name matches {pattern!r}; joints are "
                                           f"{', '.join(skeleton.names)}")
    return joints


def wrist_speed_track(motion, *, pattern: str = DEFAULT_WRIST_PATTERN) -> tuple[np.ndarray, np.ndarray]:
    """Summed world-space speed of the wrist joints of a motion, per frame.

    Parameters
    ----------
    motion : gesturegen.Motion
    pattern : str
        Regular expression matched against whole joint names (:func:`find_wrists`).

    Returns
    -------
    times : np.ndarray [shape=(n_frames,)], s
        Frame times k * frame_time.
    speed : np.ndarray [shape=(n_frames,)], file units / s (cm/s for ZEGGS)
        :func:`gesturegen.evaluation.metrics.summed_wrist_speed` of the wrists' world
        positions (central differences, one-sided at the ends); zeros for a single frame.
    """
    joints = find_wrists(motion.skeleton, pattern=pattern)
    times = np.arange(motion.n_frames) * motion.frame_time
    gpos = joint_positions(motion.skeleton, motion.values, joints)   # (F, W, 3), only their chains
    return times, summed_wrist_speed(gpos, fps=motion.fps)


def plot_prosody(audio, out_path: str | os.PathLike, *, sr: int | None = None,
                 motion=None, fps: float = 30.0, config: ProsodyConfig | None = None,
                 wrist_pattern: str = DEFAULT_WRIST_PATTERN, title: str | None = None,
                 pauses: np.ndarray | None = None,
                 width_px: int = 1200, height_px: int | None = None, dpi: int = 100) -> Path:
    """Plot pitch, intensity and (with ``motion``) wrist speed over time to a PNG.

    Parameters
    ----------
    audio : str or os.PathLike or array_like or Prosody
        Speech, as :func:`~gesturegen.audio.prosody.extract_prosody` takes it, or prosody
        already extracted.
    out_path : str or os.PathLike
        The PNG to write (replaced only once complete).
    sr : int, optional
        Sample rate of an array ``audio``.
    motion : gesturegen.Motion, optional
        The motion recorded with the speech; adds the summed wrist speed panel and the
        zero-lag Pearson r of intensity and wrist speed. Prosody is then taken on the
        motion's own frame grid (``fps`` is ignored).
    fps : float
        Prosody frame rate without motion.
    config : ProsodyConfig, optional
        Praat settings.
    wrist_pattern : str
        Regular expression for the wrist joint names.
    title : str, optional
        Figure title; default the file name and a summary.
    pauses : np.ndarray [shape=(n,), bool], optional
        Pause frames on the prosody's frame grid (e.g.
        :func:`gesturegen.evaluation.speech_only.pause_frames`): shaded in every panel, and the
        wrist-speed panel marks the speed under which the arms count as still.
    width_px, height_px : int
        Image size in pixels; height defaults to 300 per panel.
    dpi : int
        Resolution the sizes are drawn at.

    Returns
    -------
    pathlib.Path
        ``out_path``.
    """
    out_path = _png_path(out_path, width_px=width_px, dpi=dpi)

    if motion is not None:
        speed_times, speed = wrist_speed_track(motion, pattern=wrist_pattern)
        fps = motion.fps
    if isinstance(audio, Prosody):
        prosody = audio
    else:
        prosody = extract_prosody(audio, sr=sr, fps=fps, config=config)
    n_panels = 2 if motion is None else 3
    height_px = 300 * n_panels if height_px is None else height_px
    fig = _figure(width_px, height_px, dpi)
    axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]

    _pitch_panel(axes[0], prosody)
    axes[1].plot(prosody.times, prosody.intensity_db, color="tab:orange", linewidth=1)
    axes[1].set_ylabel("intensity (dB)")
    if motion is not None:
        _wrist_speed_panel(axes[2], prosody, speed_times, speed, pauses=pauses)
    if pauses is not None:
        for a, b in pause_runs(np.asarray(pauses, dtype=bool), fps=prosody.fps, min_s=0.0):
            for ax in axes:
                ax.axvspan(a / prosody.fps, b / prosody.fps, color="0.85", linewidth=0, zorder=0)
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title is None:
        name = Path(audio).name if isinstance(audio, (str, os.PathLike)) else "speech"
        title = f"{name}: {prosody.n_frames / prosody.fps:.2f} s at {prosody.fps:g} fps"
    fig.suptitle(title)
    return _save(fig, out_path, dpi)


def _pitch_panel(ax, prosody: Prosody) -> None:
    """Pitch over time, with its median and the voiced share in the panel's title."""
    t = prosody.times
    # Gaps where unvoiced: NaN only for drawing, the data keeps its 0.
    f0 = np.where(prosody.voiced, prosody.pitch_hz, np.nan)
    ax.plot(t, f0, ".-", color="tab:blue", markersize=3, linewidth=1)
    ax.set_ylabel("pitch (Hz)")
    voiced_pct = 100.0 * float(np.mean(prosody.voiced)) if prosody.n_frames else 0.0
    if np.any(prosody.voiced):
        median = float(np.median(prosody.pitch_hz[prosody.voiced]))
        ax.axhline(median, color="tab:blue", alpha=0.3, linewidth=1)
        ax.set_title(f"voiced {voiced_pct:.0f} % of frames, median {median:.0f} Hz",
                     fontsize=9, loc="left")
    else:
        ax.set_title("no voiced frames", fontsize=9, loc="left")


def _wrist_speed_panel(ax, prosody: Prosody, speed_times: np.ndarray, speed: np.ndarray, *,
                       pauses: np.ndarray | None) -> None:
    """Summed wrist speed over time, its zero-lag r with intensity in the title, and (with
    ``pauses``) the speed under which the arms count as still."""
    ax.plot(speed_times, speed, color="tab:green", linewidth=1)
    ax.set_ylabel("wrist speed (cm/s)")
    n = min(prosody.n_frames, speed.shape[0])
    r = pearson(prosody.intensity_db[:n], speed[:n])
    r = 0.0 if np.isnan(r) else r          # no correlation defined (e.g. the hands stand still)
    note = ""
    if pauses is not None:
        ax.axhline(REST_SPEED_CM_S, color="0.3", linestyle="--", linewidth=0.8)
        note = f"; grey: pauses, dashed: still below {REST_SPEED_CM_S:g}"
    ax.set_title(f"sum of both wrists; r(intensity, wrist speed) = {r:.2f} at zero lag{note}",
                 fontsize=9, loc="left")


def plot_hands(runs, out_path: str | os.PathLike, *, reference: dict | None = None,
               reference_label: str = "the training motion", rest_height: float | None = None,
               title: str | None = None,
               width_px: int = 1200, height_px: int = 450, dpi: int = 100) -> Path:
    """Plot the distributions of hand height and spread of one or more motions to a PNG.

    Parameters
    ----------
    runs : sequence of (label, height, spread, above_head_share)
        Per motion: its name, per frame the higher wrist's height and the wrists' horizontal
        spread (file units; :func:`gesturegen.data.summary.wrist_spread`) and the share of its
        frames with a wrist above the head (NaN when unknown). Each is drawn as a cumulative
        distribution.
    out_path : str or os.PathLike
        The PNG to write (replaced only once complete).
    reference : dict, optional
        :func:`gesturegen.data.summary.hand_measures` of the motion to compare with (a model's
        ``corpus_summary["motion_reference"]``, its training motion): its percentiles are drawn
        as points on the same axes.
    reference_label : str
        What the legend calls it.
    rest_height : float, optional
        Drawn on the height panel: the height under which a still hand counts as at rest.
    title : str, optional
    width_px, height_px, dpi : int
        Image size in pixels and the resolution it is drawn at.

    Returns
    -------
    pathlib.Path
        ``out_path``.
    """
    out_path = _png_path(out_path, width_px=width_px, dpi=dpi)
    runs = list(runs)
    if not runs:
        raise ConfigError("runs", "give at least one motion to plot")
    fig = _figure(width_px, height_px, dpi)
    axes = fig.subplots(1, 2, squeeze=False)[0]
    panels = (("higher wrist's height (cm)", 1, "higher_wrist_height"),
              ("horizontal distance of the wrists (cm)", 2, "wrist_spread"))
    for ax, (xlabel, col, key) in zip(axes, panels):
        for k, run in enumerate(runs):
            label, values, above = run[0], np.sort(np.asarray(run[col], dtype=np.float64)), run[3]
            if values.size == 0:
                continue
            if col == 1 and np.isfinite(above):
                label = f"{label} (a hand above the head {100 * above:.1f} %)"
            ax.plot(values, np.arange(1, values.size + 1) / values.size, linewidth=1.2 if k == 0 else 0.9,
                    alpha=1.0 if len(runs) == 1 else 0.8, label=label)
        if reference:
            q = np.asarray(reference["percentiles"], dtype=np.float64) / 100.0
            label = f"{reference_label} (percentiles)"
            above = reference.get("above_head_share")
            if col == 1 and above is not None and np.isfinite(above):
                label = f"{reference_label}, percentiles (a hand above the head {100 * above:.1f} %)"
            ax.plot(reference[key], q, "o--", color="black", markersize=5, linewidth=0.8, label=label)
        if col == 1 and rest_height is not None:
            ax.axvline(rest_height, color="0.3", linestyle=":", linewidth=0.8, label=f"at rest below {rest_height:.0f}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("share of frames at or below")
        ax.set_ylim(0.0, 1.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(title or "where the hands are")
    return _save(fig, out_path, dpi)


def _png_path(out_path, *, width_px, dpi) -> Path:
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".png":
        raise ConfigError(out_path, "only PNG images are written; name the output *.png")
    for name, value in (("width_px", width_px), ("dpi", dpi)):
        if int(value) != value or value <= 0:
            raise ConfigError(name, f"must be a positive whole number, got {value!r}")
    return out_path


def _figure(width_px, height_px, dpi):
    # Imported here: matplotlib is slow to import and only plotting needs it.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if int(height_px) != height_px or height_px <= 0:
        raise ConfigError("height_px", f"must be a positive whole number, got {height_px!r}")
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, out_path: Path, dpi) -> Path:
    fig.tight_layout()
    with atomic_path(out_path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return out_path
