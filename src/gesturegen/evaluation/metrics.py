"""Objective gesture metrics on wrist trajectories (physical units, fps always explicit).

Every function takes world positions of the wrists, ``positions`` of shape ``(F, 3)`` (one
joint) or ``(F, J, 3)`` (J joints, e.g. right and left wrist), in the file's length unit.
The names say ``cm`` because the project's data (ZEGGS) is in centimetres; for a skeleton in
metres multiply by 100 first. Positions come from :meth:`gesturegen.motion.types.Motion.world_positions`
(see :func:`wrist_positions`).

Derivatives are those of :mod:`gesturegen.motion.trajectory`: central differences
(``numpy.gradient``, one-sided at the two ends), so every derived signal has one value per
motion frame k, at t = k / fps, aligned with the prosody tracks. A motion with constant
velocity has zero acceleration and jerk exactly (up to rounding).

References
----------
* GENEA numerical evaluations: Kucherenko et al., "A large, crowdsourced evaluation of gesture
  generation systems on common data: the GENEA Challenge 2020" (IUI 2021) and Kucherenko
  et al., "The GENEA Challenge 2023" (ICMI 2023): average jerk and acceleration of joints,
  Hellinger distance between histograms of joint speed, Fréchet distances of motion features.
* BEAT beat-consistency score: Liu et al., "BEAT: A Large-Scale Semantic and Emotional
  Multi-Modal Dataset for Conversational Gestures Synthesis" (ECCV 2022), following the
  beat-alignment score of Li et al., "AI Choreographer" (ICCV 2021).
* Fréchet distance between Gaussians: Dowson & Landau (1982); as used for the FID
  (Heusel et al. 2017) and the Fréchet gesture distance (Yoon et al. 2020).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import linalg, signal

from ..motion import trajectory
from ..motion.kinematics import joint_positions

SYNC_MAX_LAG_S = 0.5          # synchrony searches lags in [-0.5, +0.5] s (docs/design, "Evaluation")
# Synchrony's intensity is clipped at the recording's noise floor: this percentile of its
# non-silent frames (docs/design, "Evaluation"), so that silence does not make r a silence detector.
NOISE_FLOOR_PERCENTILE = 2.0
# Praat's intensity is floored at 0 dB (digital silence is -300 dB there); frames at the floor are silent.
SILENCE_DB = 0.0
BEAT_SIGMA_S = 0.3            # σ of BEAT's released evaluation code (PantoMatrix "alignment(0.3, ...)")
MOTION_BEAT_PROMINENCE_CM_S = 5.0   # a wrist-speed minimum must dip this far to count as a beat
PROSODY_PEAK_PROMINENCE_DB = 3.0    # an intensity maximum must stand this far out to count as a peak
HIST_N_BINS = 30
HIST_UPPER_QUANTILE = 0.995   # last bin edge = this quantile of the reference; larger values go in the last bin
KINETIC_WINDOW_S = 1.0
KINETIC_HOP_S = 0.5


# ---------------------------------------------------------------------- kinematics
# The derivatives of a trajectory are defined once, in gesturegen.motion.trajectory (central
# differences, one value per frame); here they carry the evaluation's names.
wrist_speed = trajectory.speed
wrist_acceleration = trajectory.acceleration
wrist_jerk = trajectory.jerk


def wrist_positions(motion, wrist_joints) -> np.ndarray:
    """World positions of the named joints of a Motion (forward kinematics of their chains only).

    Parameters
    ----------
    motion : gesturegen.motion.types.Motion
    wrist_joints : sequence of str
        Joint names, e.g. ``corpus.wrist_joints`` (``("RightHand", "LeftHand")`` for ZEGGS).

    Returns
    -------
    np.ndarray [shape=(F, len(wrist_joints), 3)], file units
    """
    return joint_positions(motion.skeleton, motion.values, list(wrist_joints))


def summed_wrist_speed(positions: np.ndarray, *, fps: float) -> np.ndarray:
    """Sum over the joints of their speed, (F,), cm/s.

    The "summed wrist speed" that synchrony is measured against, as it was for the
    plain-numpy HFCRBM written before this package (docs/design.md).
    """
    speed = wrist_speed(positions, fps=fps)
    return speed if speed.ndim == 1 else speed.sum(axis=1)


def mean_acceleration(positions: np.ndarray, *, fps: float) -> float:
    """Average acceleration magnitude over frames and joints, cm/s² (GENEA numerical evaluation)."""
    return float(np.mean(wrist_acceleration(positions, fps=fps)))


def mean_jerk(positions: np.ndarray, *, fps: float) -> float:
    """Average jerk magnitude over frames and joints, cm/s³ (GENEA numerical evaluation).

    Zero for motion at constant velocity; large for jittery motion.
    """
    return float(np.mean(wrist_jerk(positions, fps=fps)))


# ---------------------------------------------------------------------- histograms
def histogram_edges(reference: np.ndarray, *, n_bins: int = HIST_N_BINS,
                    upper_quantile: float = HIST_UPPER_QUANTILE) -> np.ndarray:
    """Shared bin edges for speed or acceleration histograms, chosen from the reference (original).

    ``n_bins`` equal bins from 0 to the ``upper_quantile`` of the reference values; in
    :func:`histogram` values beyond the last edge are counted in the last bin, so no sample
    is dropped. Using one set of edges for every condition makes the histograms comparable.

    Returns
    -------
    np.ndarray [shape=(n_bins + 1,)], same unit as ``reference``
    """
    ref = np.asarray(reference, dtype=np.float64).ravel()
    ref = ref[np.isfinite(ref)]
    top = float(np.quantile(ref, upper_quantile)) if ref.size else 0.0
    if not top > 0.0:
        top = 1.0
    return np.linspace(0.0, top, int(n_bins) + 1)


def histogram(values: np.ndarray, *, bin_edges: np.ndarray) -> np.ndarray:
    """Normalised histogram (sums to 1) of non-negative values; beyond the last edge -> last bin."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    edges = np.asarray(bin_edges, dtype=np.float64)
    counts, _ = np.histogram(np.clip(v, edges[0], edges[-1]), bins=edges)
    total = counts.sum()
    return counts / total if total > 0 else np.full(counts.shape, 1.0 / counts.size)


def hellinger_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Hellinger distance between two discrete distributions on the same bins.

    H(p, q) = sqrt(1 − Σ_i sqrt(p_i q_i)) after normalising both to sum 1; 0 for identical
    distributions, 1 for disjoint supports. Used on joint-speed histograms by the GENEA
    Challenge 2020 numerical evaluation (Kucherenko et al. 2021).
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    p, q = p / p.sum(), q / q.sum()
    bc = float(np.sum(np.sqrt(p * q)))
    gap = 1.0 - bc
    return 0.0 if gap < 1e-12 else float(np.sqrt(gap))   # below 1e-12 is rounding of identical histograms


# ---------------------------------------------------------------------- synchrony
def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson r of two equally long signals over the frames where both are finite.

    NaN when fewer than 3 such frames remain or either signal is constant there (no
    correlation is defined); :func:`lagged_correlation` reports that as r = 0.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if a.size < 3:
        return np.nan
    a = a - a.mean()
    b = b - b.mean()
    den = np.sqrt(np.dot(a, a) * np.dot(b, b))
    return float(np.dot(a, b) / den) if den > 1e-12 else np.nan


def noise_floor_db(intensity_db: np.ndarray, *, percentile: float = NOISE_FLOOR_PERCENTILE) -> float:
    """A recording's noise floor: the ``percentile`` of its non-silent intensity frames.

    Parameters
    ----------
    intensity_db : np.ndarray [shape=(F,)], dB
        Praat intensity as :func:`gesturegen.audio.prosody.extract_prosody` gives it (floored
        at 0 dB, where Praat writes -300 dB for digital silence).
    percentile : float, in [0, 100]

    Returns
    -------
    float, dB
        The percentile of the frames above ``SILENCE_DB``; ``SILENCE_DB`` when no frame is.
    """
    x = np.asarray(intensity_db, dtype=np.float64).ravel()
    loud = x[np.isfinite(x) & (x > SILENCE_DB)]
    return float(np.percentile(loud, percentile)) if loud.size else SILENCE_DB


def noise_floor_clip(intensity_db: np.ndarray, *, floor_db: float | None = None,
                     percentile: float = NOISE_FLOOR_PERCENTILE) -> np.ndarray:
    """Intensity clipped from below at a noise floor (the input is not changed).

    Synchrony correlates intensity with wrist speed; with digital silence at 0 dB and speech
    at 40-80 dB, the silent frames alone make r large for any motion that is still in the
    pauses. Clipping at the floor of the recording's own non-silent frames keeps the pauses
    at the level of its quietest sound (docs/design, "Evaluation").

    Parameters
    ----------
    intensity_db : np.ndarray [shape=(F,)], dB
    floor_db : float, optional
        The floor; default :func:`noise_floor_db` of ``intensity_db`` itself. Pass the floor
        of a whole stretch to clip a part of it alike.
    percentile : float
        For the default floor.

    Returns
    -------
    np.ndarray [shape=(F,), float64]
    """
    x = np.asarray(intensity_db, dtype=np.float64)
    floor = noise_floor_db(x, percentile=percentile) if floor_db is None else float(floor_db)
    return np.maximum(x, floor)


def lagged_correlation(intensity_db: np.ndarray, speed: np.ndarray, *, fps: float,
                       max_lag_s: float = SYNC_MAX_LAG_S) -> dict:
    """Speech–motion synchrony: Pearson r of intensity against wrist speed at the best lag.

    r(L) = corr(intensity[t], speed[t + L]) over the frames where both exist, for every lag
    L = −M … M frames, M = round(max_lag_s · fps). **Sign: a positive lag means the motion
    comes after (lags) the speech** — if speed[t] = intensity[t − d] the best lag is +d/fps;
    a negative lag means the motion leads the speech. "Best" is the largest r (positive
    association: louder speech, faster hands). Frames where either signal is not finite are
    left out. A signal with no variance (e.g. the static pose) has no correlation: r = 0 and
    lag = NaN. The synchrony measure of ``docs/design`` ("Evaluation").

    Parameters
    ----------
    intensity_db : np.ndarray [shape=(F,)], dB, Praat intensity on the motion frame grid
    speed : np.ndarray [shape=(F,)], cm/s, e.g. :func:`summed_wrist_speed`
    fps : float
    max_lag_s : float, s

    Returns
    -------
    dict with ``r`` (best r), ``lag_s`` (its lag, s), ``r_at_zero`` (r at lag 0),
    ``lags_s`` (2M+1,) and ``r_per_lag`` (2M+1,)
    """
    x = np.asarray(intensity_db, dtype=np.float64)
    y = np.asarray(speed, dtype=np.float64)
    n = min(x.size, y.size)
    x, y = x[:n], y[:n]
    m = min(int(round(max_lag_s * fps)), max(n - 3, 0))
    lags = np.arange(-m, m + 1)
    # one small loop over 2M+1 lags; each Pearson is vectorised over frames
    r = np.array([pearson(x[max(0, -L): n - max(0, L)], y[max(0, L): n - max(0, -L)]) for L in lags])
    lags_s = lags / float(fps)
    if np.all(np.isnan(r)):
        return {"r": 0.0, "lag_s": float("nan"), "r_at_zero": 0.0, "lags_s": lags_s,
                "r_per_lag": np.zeros_like(r)}
    best = int(np.nanargmax(r))
    r0 = r[m]
    return {"r": float(r[best]), "lag_s": float(lags_s[best]),
            "r_at_zero": 0.0 if np.isnan(r0) else float(r0), "lags_s": lags_s, "r_per_lag": r}


# ---------------------------------------------------------------------- beats
def motion_beats(speed: np.ndarray, *, fps: float,
                 min_prominence_cm_s: float = MOTION_BEAT_PROMINENCE_CM_S) -> np.ndarray:
    """Times of motion beats: local minima of wrist speed (BEAT, Liu et al. 2022).

    A minimum counts when it dips at least ``min_prominence_cm_s`` below its surroundings
    (``scipy.signal.find_peaks`` prominence on −speed); BEAT uses ``argrelextrema`` with an
    order instead — a prominence is independent of the frame rate and ignores jitter.

    Returns
    -------
    np.ndarray [shape=(n_beats,)], s (frame k at t = k / fps)
    """
    s = np.asarray(speed, dtype=np.float64)
    idx, _ = signal.find_peaks(-s, prominence=min_prominence_cm_s)
    return idx / float(fps)


def prosody_peaks(intensity_db: np.ndarray, *, fps: float,
                  min_prominence_db: float = PROSODY_PEAK_PROMINENCE_DB) -> np.ndarray:
    """Times of prosodic peaks: local maxima of intensity (dB) with a minimal prominence, s.

    Syllable-nucleus-like loudness peaks stand for BEAT's audio onsets (BEAT detects onsets
    of the RMS envelope); non-finite frames are treated as silence (−inf never peaks).
    """
    x = np.asarray(intensity_db, dtype=np.float64)
    x = np.where(np.isfinite(x), x, np.nanmin(x[np.isfinite(x)]) if np.isfinite(x).any() else 0.0)
    idx, _ = signal.find_peaks(x, prominence=min_prominence_db)
    return idx / float(fps)


def beat_alignment(motion_beats_s: np.ndarray, prosody_peaks_s: np.ndarray, *,
                   sigma_s: float = BEAT_SIGMA_S, direction: str = "beat") -> float:
    """Beat-alignment score in [0, 1] with a Gaussian kernel of width σ.

    BEAT's beat consistency (Liu et al. 2022, as in its released code): for every prosodic
    peak a, the distance to the nearest motion beat, d_a; score = mean_a exp(−d_a² / 2σ²),
    σ = 0.3 s by default (the value of BEAT's evaluation code). ``direction="motion"`` is the
    AI-Choreographer direction (mean over motion beats of the distance to the nearest
    prosodic peak), ``"symmetric"`` the mean of both. 1 when every peak has a beat at the
    same time; 0 when there are no motion beats. NaN when there are no prosodic peaks.
    """
    m = np.asarray(motion_beats_s, dtype=np.float64).ravel()
    a = np.asarray(prosody_peaks_s, dtype=np.float64).ravel()

    def directed(targets: np.ndarray, refs: np.ndarray) -> float:
        if targets.size == 0:
            return float("nan")
        if refs.size == 0:
            return 0.0
        d = np.min(np.abs(targets[:, None] - refs[None, :]), axis=1)
        return float(np.mean(np.exp(-d ** 2 / (2.0 * sigma_s ** 2))))

    if direction == "beat":
        return directed(a, m)
    if direction == "motion":
        return directed(m, a) if m.size else 0.0
    if direction == "symmetric":
        return 0.5 * (directed(a, m) + (directed(m, a) if m.size else 0.0))
    raise ValueError(f"direction must be 'beat', 'motion' or 'symmetric', not {direction!r}")


# ---------------------------------------------------------------------- kinetic features
def kinetic_features(positions: np.ndarray, *, fps: float, window_s: float = KINETIC_WINDOW_S,
                     hop_s: float = KINETIC_HOP_S) -> np.ndarray:
    """Per-window statistics of wrist kinetics: mean and std of speed, acceleration, jerk per joint.

    Windows of round(window_s · fps) frames every round(hop_s · fps) frames (a clip shorter
    than a window is one window). Features per window, in this order: for each joint j,
    [mean speed, std speed, mean accel, std accel, mean jerk, std jerk] (cm/s, cm/s², cm/s³).

    Returns
    -------
    np.ndarray [shape=(n_windows, 6 J)]
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim == 2:
        positions = positions[:, None, :]
    signals = np.stack([wrist_speed(positions, fps=fps), wrist_acceleration(positions, fps=fps),
                        wrist_jerk(positions, fps=fps)], axis=-1)   # (F, J, 3)
    n = signals.shape[0]
    win = max(1, min(int(round(window_s * fps)), n))
    hop = max(1, int(round(hop_s * fps)))
    windows = np.lib.stride_tricks.sliding_window_view(signals, win, axis=0)[::hop]  # (W, J, 3, win)
    feats = np.stack([windows.mean(axis=-1), windows.std(axis=-1)], axis=-1)          # (W, J, 3, 2)
    return feats.reshape(feats.shape[0], -1)


def gaussian_stats(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (D,) and covariance (D, D) of feature vectors (n, D), n >= 2."""
    f = np.asarray(features, dtype=np.float64)
    return f.mean(axis=0), np.atleast_2d(np.cov(f, rowvar=False))


def frechet_distance(mu1: np.ndarray, cov1: np.ndarray, mu2: np.ndarray, cov2: np.ndarray) -> float:
    """Fréchet (2-Wasserstein) distance² between Gaussians N(mu1, cov1) and N(mu2, cov2).

    d² = |mu1 − mu2|² + tr(cov1 + cov2 − 2 (cov1 cov2)^½) (Dowson & Landau 1982; the FID
    formula, Heusel et al. 2017). The matrix square root is ``scipy.linalg.sqrtm``; if it is
    not finite (singular product) a small ridge is added to both covariances. 0 for
    identical statistics; |Δmu|² for a pure shift of the mean.
    """
    mu1, mu2 = np.atleast_1d(mu1).astype(np.float64), np.atleast_1d(mu2).astype(np.float64)
    cov1, cov2 = np.atleast_2d(cov1).astype(np.float64), np.atleast_2d(cov2).astype(np.float64)
    diff = mu1 - mu2
    with warnings.catch_warnings():
        # a singular product (e.g. a still pose: zero covariance) is legitimate; checked below
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        covmean = linalg.sqrtm(cov1 @ cov2)
    if not np.all(np.isfinite(covmean)):
        ridge = 1e-6 * np.eye(cov1.shape[0])
        covmean = linalg.sqrtm((cov1 + ridge) @ (cov2 + ridge))
    covmean = np.real(covmean)
    d2 = float(diff @ diff + np.trace(cov1) + np.trace(cov2) - 2.0 * np.trace(covmean))
    return max(d2, 0.0)


def kinetic_frechet(features: np.ndarray, reference: np.ndarray) -> float:
    """Fréchet distance between two sets of kinetic feature vectors, in reference-std units.

    Both sets are z-scored with the reference's per-feature mean and std (so speed, cm/s,
    and jerk, cm/s³, weigh alike), then :func:`frechet_distance` of their Gaussians.
    ``features`` (n, D) and ``reference`` (m, D), n, m >= 2.
    """
    ref = np.asarray(reference, dtype=np.float64)
    mu, sd = ref.mean(axis=0), ref.std(axis=0)
    sd = np.where(sd > 1e-12, sd, 1.0)
    a = (np.asarray(features, dtype=np.float64) - mu) / sd
    b = (ref - mu) / sd
    return frechet_distance(*gaussian_stats(a), *gaussian_stats(b))


def diversity(clip_features: np.ndarray, *, scale: np.ndarray | None = None) -> float:
    """Mean pairwise Euclidean distance between clips' feature vectors (Bailando-style Div_k).

    ``clip_features`` (n_clips, D), e.g. each clip's mean :func:`kinetic_features`; divided by
    ``scale`` (D,) first when given (e.g. the original's per-feature std). NaN for < 2 clips.
    """
    f = np.asarray(clip_features, dtype=np.float64)
    if scale is not None:
        f = f / np.where(np.asarray(scale) > 1e-12, scale, 1.0)
    n = f.shape[0]
    if n < 2:
        return float("nan")
    d = np.linalg.norm(f[:, None, :] - f[None, :, :], axis=-1)
    return float(d[np.triu_indices(n, k=1)].mean())
