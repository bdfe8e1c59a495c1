"""How the arms behave around speech: slowing in pauses, coming to rest, hand height and spread.

Measures that need no real motion for the same speech, so they apply to any voice
(``gesturegen evaluate-speech``) as well as to the held-out takes of a corpus, where the
person's own motion gives the reference values (docs/design "Evaluation").

Positions are world positions in the file's units (cm for the project's data): wrists
``(F, 2, 3)`` (right, left), and a head joint ``(F, 3)``; the up axis is Y.

* :func:`pause_speed_ratio` — mean summed wrist speed in pause frames over that in speech
  frames (people slow down in pauses: 0.3–0.5 on the ZEGGS takes);
* :func:`rest_share` — share of frames at rest: summed wrist speed under ``REST_SPEED_CM_S``
  and the higher wrist under a rest height;
* :func:`pauses_coming_to_rest` — of the pauses longer than ``LONG_PAUSE_S``, the share in
  which the arms come to rest later than ``REST_AFTER_S`` into the pause;
* :func:`above_head_share` — share of frames with a wrist above the head joint;
* :func:`wrist_spread` — horizontal distance between the two wrists, per frame.
"""

from __future__ import annotations

import numpy as np

from ..data.summary import above_head_share, higher_wrist_height, wrist_spread
from ..motion.trajectory import speed

REST_SPEED_CM_S = 20.0     # summed speed of both wrists under which the arms are still
LONG_PAUSE_S = 1.5         # pauses at least this long should see the arms come to rest
REST_AFTER_S = 1.0         # ... at some frame later than this into the pause
PAUSE_DB = 45.0            # frames below this (Praat dB) are pause frames of the ZEGGS measure

__all__ = ["summed_speed", "pause_speed_ratio", "rest_share", "pauses_coming_to_rest",
           "above_head_share", "wrist_spread", "pause_runs", "REST_SPEED_CM_S", "LONG_PAUSE_S",
           "REST_AFTER_S", "PAUSE_DB"]


def summed_speed(wrists: np.ndarray, *, fps: float) -> np.ndarray:
    """Summed speed of the wrists [shape=(F,)], cm/s, from positions (F, J, 3)."""
    return speed(np.asarray(wrists, dtype=np.float64), fps=fps).sum(axis=1)


def pause_speed_ratio(wrists: np.ndarray, pause: np.ndarray, *, fps: float) -> float:
    """Mean summed wrist speed in pause frames over that in the other frames (NaN without both)."""
    s = summed_speed(wrists, fps=fps)
    pause = np.asarray(pause, dtype=bool)[: s.size]
    if pause.sum() < 1 or (~pause).sum() < 1:
        return float("nan")
    den = float(s[~pause].mean())
    return float(s[pause].mean() / den) if den > 0 else float("nan")


def _at_rest(wrists: np.ndarray, *, fps: float, rest_height: float | None) -> np.ndarray:
    still = summed_speed(wrists, fps=fps) < REST_SPEED_CM_S
    if rest_height is None:
        return still
    return still & (higher_wrist_height(wrists) < rest_height)


def rest_share(wrists: np.ndarray, *, fps: float, rest_height: float | None = None,
               frames: np.ndarray | None = None) -> float:
    """Share of frames (of ``frames``, a boolean mask, default all) at rest.

    At rest: summed wrist speed under ``REST_SPEED_CM_S`` and, when ``rest_height`` is given,
    the higher wrist under it (file units).
    """
    rest = _at_rest(wrists, fps=fps, rest_height=rest_height)
    if frames is not None:
        rest = rest[np.asarray(frames, dtype=bool)[: rest.size]]
    return float(rest.mean()) if rest.size else float("nan")


def pause_runs(pause: np.ndarray, *, fps: float, min_s: float) -> list[tuple[int, int]]:
    """(start, stop) frames of the runs of pause frames at least ``min_s`` long."""
    p = np.asarray(pause, dtype=bool)
    d = np.diff(np.concatenate([[0], p.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops) if (b - a) >= min_s * fps]


def pauses_coming_to_rest(wrists: np.ndarray, pause: np.ndarray, *, fps: float,
                          rest_height: float | None = None, min_pause_s: float = LONG_PAUSE_S,
                          after_s: float = REST_AFTER_S) -> tuple[float, int]:
    """Share of the long pauses in which the arms come to rest, and how many long pauses there are.

    A pause of at least ``min_pause_s`` counts when some frame later than ``after_s`` into it
    is at rest (see :func:`rest_share`). NaN share when there is no long pause.
    """
    rest = _at_rest(wrists, fps=fps, rest_height=rest_height)
    runs = pause_runs(pause, fps=fps, min_s=min_pause_s)
    if not runs:
        return float("nan"), 0
    came = [bool(rest[a + int(round(after_s * fps)) + 1:b].any()) for a, b in runs]
    return float(np.mean(came)), len(runs)
