"""Baselines a user could pick instead of the generator, as arm-channel arrays.

* **neutral pose** — the corpus's neutral pose held still;
* **mismatched** — real motion of the same speaker from another, non-overlapping part of the
  recording, cut to the same length (the paper's "unmatched" condition, section 4.1);
* **segment selection** — for each window of the new speech's prosody, the training motion
  segment whose prosody is nearest, concatenated with short crossfades: a simple
  data-driven stand-in for the prosody-driven motion selection of Levine, Theobalt &
  Koltun, "Real-time prosody-driven synthesis of body language" (SIGGRAPH Asia 2009), the
  prior work the paper compares itself with (Levine et al. select segments with an HMM over
  prosody features; this baseline keeps only the nearest-neighbour selection).

Arm arrays have the corpus's arm channels as columns (``corpus.channel_index``);
:meth:`gesturegen.data.armspace.ArmSpace.merge` puts them back into the full skeleton with the
neutral pose for every other channel, as the generator does for its own output. The prosody
of a corpus's segments is read from their labels by the corpus's label layout
(:meth:`gesturegen.data.labels.LabelLayout.centres`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..data.representation import whole_turns

SELECTION_WINDOW_S = 1.0     # prosody window compared per step
SELECTION_HOP_S = 0.5        # a new segment is chosen every hop
CROSSFADE_FRAMES = 5         # linear blend between consecutive segments (1/6 s at 30 fps)


def neutral_arms(n_frames: int, *, channel_index: np.ndarray, neutral_pose: np.ndarray) -> np.ndarray:
    """The neutral pose's arm channels held for ``n_frames`` frames, (n_frames, C)."""
    arm = np.asarray(neutral_pose, dtype=np.float64)[np.asarray(channel_index, dtype=int)]
    return np.repeat(arm[None, :], int(n_frames), axis=0)


def mismatched_start(n_source: int, length: int, *, exclude: list[tuple[int, int]],
                     rng: np.random.Generator | None = None) -> int:
    """First frame of a part of ``length`` frames of a source that overlaps no excluded range.

    Parameters
    ----------
    n_source : int, frames in the source recording
    length : int, frames wanted
    exclude : list of (start, stop), frame ranges (stop exclusive) the part must not touch,
        e.g. the held-out stretch the clip comes from
    rng : np.random.Generator, optional
        A uniformly random valid start; without it the earliest one (the choice made for the
        plain-numpy HFCRBM written before this package, docs/design.md: the first 20 s of
        the recording for the held-out last 20 s).

    Raises
    ------
    ValueError when no such part exists.
    """
    starts = np.arange(max(int(n_source) - int(length) + 1, 0))
    ok = np.ones(starts.size, dtype=bool)
    for a, b in exclude:
        ok &= (starts + length <= a) | (starts >= b)
    valid = starts[ok]
    if valid.size == 0:
        raise ValueError(f"no part of {length} frames in {n_source} frames avoids {exclude}")
    return int(valid[0] if rng is None else rng.choice(valid))


def _windows(track: np.ndarray, starts: np.ndarray, win: int) -> np.ndarray:
    """Flattened windows track[s : s + win] (edge frames repeated past the end), (len(starts), win * D)."""
    idx = np.minimum(starts[:, None] + np.arange(win)[None, :], track.shape[0] - 1)
    return track[idx].reshape(starts.size, -1)


def select_segments(query: np.ndarray, database: list[np.ndarray], *, fps: float,
                    window_s: float = SELECTION_WINDOW_S, hop_s: float = SELECTION_HOP_S,
                    crossfade_frames: int = CROSSFADE_FRAMES) -> np.ndarray:
    """For each hop of the query, the database window with the nearest prosody.

    Step c covers query frames [cH, cH + H) (H = round(hop_s · fps)); its query window is
    the prosody of frames [cH, cH + W) (W = round(window_s · fps), repeating the last frame
    past the end). Candidates are every window [j, j + W) of every database segment that
    leaves room for the H + crossfade frames to be copied; distance = Euclidean over the
    flattened (W, 2) normalised prosody windows.

    Parameters
    ----------
    query : np.ndarray [shape=(n, D)], normalised prosody of the new speech (pitch', intensity')
    database : list of np.ndarray [shape=(n_i, D)], prosody of each training segment

    Returns
    -------
    np.ndarray [shape=(n_steps, 2), int]: (segment index, start frame) per step
    """
    query = np.asarray(query, dtype=np.float64)
    win = max(1, int(round(window_s * fps)))
    hop = max(1, int(round(hop_s * fps)))
    need = max(win, hop + int(crossfade_frames))
    cand_seg, cand_start, cand_feat = [], [], []
    for i, seg in enumerate(database):
        seg = np.asarray(seg, dtype=np.float64)
        starts = np.arange(max(seg.shape[0] - need + 1, 0))
        if starts.size:
            cand_seg.append(np.full(starts.size, i))
            cand_start.append(starts)
            cand_feat.append(_windows(seg, starts, win))
    if not cand_feat:
        raise ValueError(f"no training segment is long enough ({need} frames) for segment selection")
    seg_ids, starts, feats = np.concatenate(cand_seg), np.concatenate(cand_start), np.concatenate(cand_feat)
    q = _windows(query, np.arange(0, query.shape[0], hop), win)                  # (S, W*D)
    d2 = (q ** 2).sum(1)[:, None] + (feats ** 2).sum(1)[None, :] - 2.0 * q @ feats.T
    best = np.argmin(d2, axis=1)
    return np.stack([seg_ids[best], starts[best]], axis=1)


def concatenate_segments(motions: list[np.ndarray], selection: np.ndarray, *, n_frames: int,
                         hop: int, crossfade_frames: int = CROSSFADE_FRAMES,
                         align: Callable[[np.ndarray, np.ndarray], np.ndarray] = whole_turns) -> np.ndarray:
    """Join the selected motion pieces with linear crossfades of their values.

    Step c writes motion[j : j + hop + X] of its segment at output frames [c·hop, c·hop + hop + X)
    (X = crossfade_frames); its first X frames are blended with the previous step's last X
    frames, weight of the new piece (k + 1) / (X + 1) for k = 0 … X − 1. Before blending, the
    new piece is rewritten by ``align(piece, previous_frame)`` to continue from the output so
    far: for Euler degrees (the default) each channel moves by whole turns, so unwrapped values
    never blend across a full turn; a corpus passes its codec's :meth:`ArmCodec.align`, which
    also handles exponential maps.

    Returns
    -------
    np.ndarray [shape=(n_frames, C)], in the motions' units
    """
    x = int(crossfade_frames)
    if x > hop:
        raise ValueError(f"crossfade_frames ({x}) must not exceed the hop ({hop} frames)")
    c_dim = np.asarray(motions[0]).shape[1]
    out = np.empty((len(selection) * hop + x, c_dim))
    alpha = (np.arange(1, x + 1) / (x + 1.0))[:, None]
    for c, (s, j) in enumerate(selection):      # sequential: each piece joins the previous one
        piece = np.asarray(motions[s], dtype=np.float64)[j: j + hop + x]
        o = c * hop
        if c == 0 or x == 0:
            out[o: o + hop + x] = piece
            continue
        prev = out[o: o + x]
        piece = align(piece, prev[0])
        out[o: o + x] = (1.0 - alpha) * prev + alpha * piece[:x]
        out[o + x: o + hop + x] = piece[x:]
    return out[:n_frames]


def segment_selection(query: np.ndarray, database_prosody: list[np.ndarray],
                      database_motion: list[np.ndarray], *, fps: float,
                      window_s: float = SELECTION_WINDOW_S, hop_s: float = SELECTION_HOP_S,
                      crossfade_frames: int = CROSSFADE_FRAMES,
                      align: Callable[[np.ndarray, np.ndarray], np.ndarray] = whole_turns) -> np.ndarray:
    """The segment-selection baseline: arm motion for new speech from nearest-prosody training windows.

    Parameters
    ----------
    query : np.ndarray [shape=(n, 2)], pitch' and intensity' of the new speech per frame
    database_prosody : list of np.ndarray [shape=(n_i, 2)], the same for each training segment
    database_motion : list of np.ndarray [shape=(n_i, C)], the training segments' arm channels
        (Euler degrees, or a corpus's features with that corpus's ``codec.align``)
    fps : float
    align : callable(piece, previous_frame) -> piece, see :func:`concatenate_segments`

    Returns
    -------
    np.ndarray [shape=(n, C)], in the motions' units — see :func:`select_segments`,
    :func:`concatenate_segments`
    """
    hop = max(1, int(round(hop_s * fps)))
    sel = select_segments(query, database_prosody, fps=fps, window_s=window_s, hop_s=hop_s,
                          crossfade_frames=crossfade_frames)
    return concatenate_segments(database_motion, sel, n_frames=np.asarray(query).shape[0], hop=hop,
                                crossfade_frames=crossfade_frames, align=align)
