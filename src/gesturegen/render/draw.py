"""Stick figures in numpy: a front-view projection, a common layout and an anti-aliased
thick-line rasteriser.

Conventions
-----------
World space is the BVH's (Y up, file units). The camera is orthographic, placed on +Z and
looking along −Z: screen x = world X (to the right), screen y = world Y (up), Z is dropped.
A skeleton that faces +Z (ZEGGS does: its ``Left*`` joints lie at +X, its toes in front of
its ankles at +Z) is therefore seen from the front, its right hand on the viewer's left.

Pixel coordinates are continuous: pixel (row i, column j) has its centre at (x=j, y=i),
x to the right and y downwards.

Lines are drawn as capsules (all points within ``half_width`` of a segment) with one pixel
of linear anti-aliasing at the border: coverage = clip(half_width + 0.5 − distance, 0, 1).
Candidate pixels come from walking each segment one pixel at a time along its major axis
and trying a short run of pixels across it, so the cost grows with the drawn length, not
with the image size; the coverage of each candidate uses its exact distance to the segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PanelLayout", "layout_panels", "to_pixels", "segment_coverage", "disc_coverage",
           "figure_primitives"]

@dataclass(frozen=True)
class PanelLayout:
    """Where one motion's world X/Y land in the video frame.

    ``x_px = origin_x + (X − centre_x) · scale``, ``y_px = origin_y − (Y − centre_y) · scale``.
    """

    scale: float      # pixels per file unit (the same for every panel)
    centre_x: float   # world X drawn at the panel's horizontal centre, file units
    centre_y: float   # world Y drawn at the figure area's vertical centre, file units
    origin_x: float   # pixel x of the panel's horizontal centre
    origin_y: float   # pixel y of the figure area's vertical centre


def layout_panels(positions: list[np.ndarray], *, panel_size: tuple[int, int],
                  top_px: int = 0, margin: float = 0.08) -> list[PanelLayout]:
    """One common scale for all panels so that every figure fits its panel.

    Parameters
    ----------
    positions : list of np.ndarray [shape=(n_frames, n_joints, 3)], file units
        World joint positions of each motion over the frames that will be drawn.
    panel_size : (int, int)
        Width and height of one panel, pixels.
    top_px : int
        Pixels at the top of each panel kept free (for a title).
    margin : float
        Fraction of the figure area left empty on each side.

    Returns
    -------
    list of PanelLayout
        Each motion is centred horizontally on the middle of its own X extent (so a motion
        recorded off-centre still sits in its panel); all share the vertical centre of the
        joint Y extent over every motion, so figures stand on the same level at one size.
    """
    w, h = panel_size
    area_h = h - top_px
    x_lo = [float(p[..., 0].min()) for p in positions]
    x_hi = [float(p[..., 0].max()) for p in positions]
    y_lo = min(float(p[..., 1].min()) for p in positions)
    y_hi = max(float(p[..., 1].max()) for p in positions)
    width = max(max(hi - lo for lo, hi in zip(x_lo, x_hi)), 1e-9)
    height = max(y_hi - y_lo, 1e-9)
    usable = 1.0 - 2.0 * margin
    scale = min(w * usable / width, area_h * usable / height)
    centre_y = 0.5 * (y_lo + y_hi)
    return [PanelLayout(scale=scale, centre_x=0.5 * (lo + hi), centre_y=centre_y,
                        origin_x=(i + 0.5) * w - 0.5, origin_y=top_px + 0.5 * area_h - 0.5)
            for i, (lo, hi) in enumerate(zip(x_lo, x_hi))]


def to_pixels(positions: np.ndarray, layout: PanelLayout) -> np.ndarray:
    """Front-view projection of world positions to pixel coordinates.

    Parameters
    ----------
    positions : np.ndarray [shape=(..., 3)], file units
    layout : PanelLayout

    Returns
    -------
    np.ndarray [shape=(..., 2), float64]
        (x, y) in pixels, x to the right, y downwards.
    """
    x = layout.origin_x + (positions[..., 0] - layout.centre_x) * layout.scale
    y = layout.origin_y - (positions[..., 1] - layout.centre_y) * layout.scale
    return np.stack([x, y], axis=-1)


def segment_coverage(a: np.ndarray, b: np.ndarray, out: np.ndarray, *,
                     half_width_px: float) -> np.ndarray:
    """Add anti-aliased thick segments to a coverage image (maximum, in place).

    Parameters
    ----------
    a, b : np.ndarray [shape=(n_segments, 2)], pixels
        End points (x, y) of each segment; a zero-length segment draws a dot.
    out : np.ndarray [shape=(height, width), float32]
        Coverage in [0, 1]; each pixel becomes the maximum of its value and the new
        coverage. Parts outside the image are clipped.
    half_width_px : float
        Half the line width, pixels (> 0).

    Returns
    -------
    np.ndarray [shape=(m,), int64]
        Flat indices (row * width + column) of the pixels given coverage, with repeats.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    if a.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    height, width = out.shape
    d = b - a                                               # (S, 2)
    # Walk each segment one pixel at a time along its major axis (x when |dx| >= |dy|),
    # from half a line width + 1 before its first end to as far past its last, and try a
    # short run of pixels across it at every step.
    ax = (np.abs(d[:, 1]) > np.abs(d[:, 0])).astype(np.int64)   # major axis: 0 = x, 1 = y
    rows = np.arange(a.shape[0])
    a_major, a_minor = a[rows, ax], a[rows, 1 - ax]
    d_major, d_minor = d[rows, ax], d[rows, 1 - ax]
    slope = np.divide(d_minor, d_major, out=np.zeros_like(d_minor), where=d_major != 0)
    lo = np.minimum(a_major, a_major + d_major)
    hi = np.maximum(a_major, a_major + d_major)
    reach = half_width_px + 1.0
    first_step = np.floor(lo - reach).astype(np.int64)
    n = np.ceil(hi + reach).astype(np.int64) - first_step + 1     # steps per segment
    seg = np.repeat(rows, n)                                      # (N,)
    start = np.cumsum(n) - n
    major = (first_step[seg] + np.arange(seg.size) - start[seg]).astype(np.float64)
    # centre of the run: the segment's minor coordinate there (held at the ends, for the caps)
    minor = a_minor[seg] + (np.clip(major, lo[seg], hi[seg]) - a_major[seg]) * slope[seg]
    # |slope| <= 1, so pixels within half_width + 0.5 of the segment are within this many
    # pixels of the run's centre across the major axis.
    half_run = int(np.ceil((half_width_px + 0.5) * np.sqrt(2.0) + 0.5))
    run = np.arange(-half_run, half_run + 1)                      # (K,)
    q_minor = np.rint(minor)[:, None].astype(np.int64) + run[None, :]    # (N, K)
    q_major = np.broadcast_to(major.astype(np.int64)[:, None], q_minor.shape)
    is_y = ax[seg][:, None] == 1
    qx = np.where(is_y, q_minor, q_major)
    qy = np.where(is_y, q_major, q_minor)
    # exact distance from each candidate pixel centre to its segment
    ds = d[seg].astype(np.float32)                                # (N, 2)
    wx = (qx - a[seg, 0:1]).astype(np.float32)
    wy = (qy - a[seg, 1:2]).astype(np.float32)
    inv_len2 = (1.0 / np.maximum((ds * ds).sum(axis=1), 1e-12)).astype(np.float32)
    t = (wx * ds[:, 0:1] + wy * ds[:, 1:2]) * inv_len2[:, None]
    np.clip(t, 0.0, 1.0, out=t)
    wx -= t * ds[:, 0:1]
    wy -= t * ds[:, 1:2]
    cov = np.float32(half_width_px + 0.5) - np.sqrt(wx * wx + wy * wy)
    hit = (cov > 0) & (qx >= 0) & (qx < width) & (qy >= 0) & (qy < height)
    flat = qy[hit] * width + qx[hit]
    np.maximum.at(out.reshape(-1), flat, np.minimum(cov[hit], 1.0).astype(out.dtype))
    return flat


def disc_coverage(centres: np.ndarray, radii_px: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Add anti-aliased filled discs to a coverage image (maximum, in place).

    Parameters
    ----------
    centres : np.ndarray [shape=(n, 2)], pixels
    radii_px : np.ndarray [shape=(n,)], pixels
    out : np.ndarray [shape=(height, width), float32]

    Returns
    -------
    np.ndarray [shape=(m,), int64]
        Flat indices of the pixels each disc's bounding box covers.
    """
    height, width = out.shape
    touched = [np.zeros(0, dtype=np.int64)]
    for (cx, cy), rad in zip(np.asarray(centres, float).reshape(-1, 2), np.ravel(radii_px)):
        x0, x1 = max(int(np.floor(cx - rad - 1)), 0), min(int(np.ceil(cx + rad + 1)) + 1, width)
        y0, y1 = max(int(np.floor(cy - rad - 1)), 0), min(int(np.ceil(cy + rad + 1)) + 1, height)
        if x0 >= x1 or y0 >= y1:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        cov = np.clip(rad + 0.5 - np.hypot(xx - cx, yy - cy), 0.0, 1.0).astype(out.dtype)
        np.maximum(out[y0:y1, x0:x1], cov, out=out[y0:y1, x0:x1])
        touched.append((yy * width + xx).ravel())
    return np.concatenate(touched)


def figure_primitives(names: list[str], parents: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None]:
    """Which joint pairs a stick figure draws.

    Parameters
    ----------
    names : list of str
        Joint names.
    parents : np.ndarray [shape=(n_joints,), int]

    Returns
    -------
    child, parent : np.ndarray [shape=(n_bones,), int]
        One bone from every non-root joint to its parent.
    head : (int, int) or None
        (Head joint, its first child): the head is drawn as a disc on the middle of that
        bone, radius 0.75 of its length (ZEGGS: ``Head`` -> ``HeadEnd``, 11.7 cm); None
        when no joint is called "head" (any case) or it has no child joint.
    """
    parents = np.asarray(parents, dtype=int)
    child = np.flatnonzero(parents >= 0)
    head = None
    lower = [n.lower() for n in names]
    if "head" in lower:
        h = lower.index("head")
        kids = np.flatnonzero(parents == h)
        if kids.size:
            head = (h, int(kids[0]))
    return child, parents[child], head
