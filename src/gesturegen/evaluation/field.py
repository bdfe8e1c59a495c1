"""The held-out speech measured as the gesture-generation field measures it.

For every held-out take (a stretch of :mod:`.heldout`) and every condition ``gesturegen
evaluate`` compares — the person (original), generated in the take's style, mismatched, the
baselines — and for all held-out takes together, each against the original motion of the same
speech (docs/design.md, "Measured as the field measures"):

* ``fgd:NAME`` — the Fréchet gesture distance in the feature space of each encoder given
  (:mod:`.encoder`);
* ``fid_k``, ``fid_g`` — the Fréchet distances of AIST++'s kinetic and (arm) geometric
  features (:mod:`.aist`), z-scored by the training motion's windows;
* ``bc`` — EMAGE's beat consistency with the take's speech (:mod:`.beats`);
* ``div_fgd`` (in the first encoder's feature space), ``div_k`` (of the z-scored kinetic
  features) and ``l1_div`` (EMAGE's L1 diversity, cm) — diversity.

The distances compare windows of 2 s one frame apart; their intervals are percentile
bootstraps over blocks of the speech (a window's length each; the same blocks for both
motions, since a condition and the original cover the same speech), BC's over the onsets,
the diversities' over the same blocks. Beside them, two references of real motion:

* **the person elsewhere** — every window of the span's length, a second apart, in the
  person's other speech of the take's style (as the held-out checks cut them,
  :mod:`.heldout`), measured against the span as the generated motion is (BC with the span's
  speech, and ``bc_own`` with the window's own): their median, lowest and highest;
* **the noise floor** — the take's whole recording cut in two halves, the first measured
  against the second (BC and diversity: the mean of the halves, each with its own speech):
  what the measure gives between two stretches of the same person's real motion.

The arm positions are those of :class:`~.armbody.ArmBody` (the arms on the neutral body), so
``original`` and ``original_arms`` are the same motion here, and the latter is not repeated.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from . import aist as A
from . import beats as BT
from . import metrics as M
from . import stats as S
from .armbody import ArmBody
from .encoder import MotionEncoder
from .heldout import audio_span

__all__ = ["field_measures", "training_statistics", "MEASURES", "FIELD_N_BOOT"]

FIELD_N_BOOT = 200            # bootstrap resamples of the set-level distances
ELSEWHERE_MEASURES = ("fid_k", "fid_g", "bc", "bc_own", "div_fgd", "div_k", "l1_div")
MEASURES = ("fid_k", "fid_g", "bc", "div_fgd", "div_k", "l1_div")   # besides one fgd:NAME per encoder


def training_statistics(corpus, body: ArmBody) -> dict:
    """What every row is normalised by, from the corpus's training motion only: each arm
    joint's mean speed (BC's moving threshold), and the mean and std of the kinetic and
    geometric features of its windows (the z-scoring of FID_k, FID_g and the kinetic
    diversity), over all of it (``all``) and per style (``styles``: the training motion of
    that style's takes, motion-only takes among them)."""
    fps = float(corpus.fps)
    frame = A.body_frame(body)
    styles = {r.stem: r.style for r in corpus.recordings}
    parts, kin, geo, style_of = [], [], [], []
    for seg in corpus.train_segments():
        p = body.positions(corpus.arm_space.merge(corpus.arm_degrees(seg.motion)))
        parts.append(p)
        w = A.windows(p, fps=fps, hop_frames=2)
        if w.shape[0]:
            kin.append(A.kinetic_features(w, fps=fps))
            geo.append(A.geometric_features(w, fps=fps, frame=frame))
            style_of.append(np.full(w.shape[0], styles.get(seg.recording), dtype=object))
    kin, geo, style_of = np.concatenate(kin), np.concatenate(geo), np.concatenate(style_of)
    by_style = {}
    for style in sorted({s for s in style_of if s is not None}):
        sel = style_of == style
        if sel.sum() >= 2:
            by_style[style] = {"kinetic": A.feature_stats(kin[sel]), "geometric": A.feature_stats(geo[sel]),
                               "windows": int(sel.sum())}
    return {"mean_speed": BT.mean_joint_speed(parts, fps=fps), "frame": frame,
            "all": {"kinetic": A.feature_stats(kin), "geometric": A.feature_stats(geo), "windows": int(kin.shape[0])},
            "styles": by_style}


def _scales(stats: dict, style: str | None) -> dict:
    """The z-scoring of ``fid_k`` and ``fid_g``: the style's training statistics, else all of them."""
    s = stats["styles"].get(style) or stats["all"]
    return {"fid_k": s["kinetic"], "fid_g": s["geometric"]}


class _Set:
    """One motion's windows, one frame apart: their features (one ``fgd:NAME`` per encoder,
    ``fid_k`` and ``fid_g`` as computed, z-scored when compared), the block of speech each
    window starts in, and the positions themselves."""

    def __init__(self, values: np.ndarray, *, body: ArmBody, fps: float, encoders: Mapping[str, MotionEncoder],
                 frame: dict, window: int):
        self.positions = body.positions(values)
        wins = A.windows(self.positions, fps=fps, window_s=window / fps)
        self.n = int(wins.shape[0])
        self.block = np.arange(self.n) // window
        self.frame_block = np.arange(self.positions.shape[0]) // window
        self.feats = {f"fgd:{name}": (enc.encode(values) if self.n else np.zeros((0, enc.n_features)))
                      for name, enc in encoders.items()}
        if self.n:
            self.feats["fid_k"] = A.kinetic_features(wins, fps=fps)
            self.feats["fid_g"] = A.geometric_features(wins, fps=fps, frame=frame)
        else:
            self.feats["fid_k"] = self.feats["fid_g"] = np.zeros((0, 1))

    def z(self, scales: dict) -> _Set:
        """The same set with ``fid_k`` and ``fid_g`` z-scored by ``scales`` (:func:`_scales`)."""
        out = object.__new__(_Set)
        out.__dict__.update(self.__dict__)
        out.feats = {k: (v - scales[k][0]) / scales[k][1] if k in scales and v.shape[0] else v
                     for k, v in self.feats.items()}
        return out

    def part(self, start: int, stop: int, n_frames: int) -> dict:
        """The features of the windows inside frames [start, stop) (a window of the person
        elsewhere), the positions of those frames."""
        last = stop - (self.positions.shape[0] - self.n)       # windows start at most at stop - T
        return {"feats": {k: v[start: last] for k, v in self.feats.items()},
                "positions": self.positions[start: stop][:n_frames]}


def _groups(blocks: np.ndarray) -> list[np.ndarray]:
    """Indices of the items of every block, blocks in ascending order."""
    ids = np.unique(blocks)
    return [np.flatnonzero(blocks == b) for b in ids]


def _fd(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape[0] < 2 or b.shape[0] < 2:
        return float("nan")
    return M.frechet_distance(*M.gaussian_stats(a), *M.gaussian_stats(b))


def _boot_fd(a: np.ndarray, a_blocks: np.ndarray, b: np.ndarray, b_blocks: np.ndarray, *, n_boot: int,
             seed: int) -> dict:
    """The Fréchet distance of ``a`` to ``b`` with a percentile interval over blocks resampled
    together (block i of a with block i of b)."""
    ga, gb = _groups(a_blocks), _groups(b_blocks)
    nb = min(len(ga), len(gb))
    point = _fd(a, b)
    if nb < 2:
        return {"mean": point, "lo": float("nan"), "hi": float("nan"), "n": nb}

    def fn(idx):
        return _fd(a[np.concatenate([ga[i] for i in idx])], b[np.concatenate([gb[i] for i in idx])])

    out = S.bootstrap_ci_of(fn, nb, n_boot=n_boot, seed=seed)
    out["mean"] = point                   # all the windows, also those of a longer set's extra blocks
    return out


def _pairwise(f: np.ndarray) -> np.ndarray:
    sq = np.sum(f * f, axis=1)
    return np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2.0 * f @ f.T, 0.0))


def _boot_div(f: np.ndarray, blocks: np.ndarray, *, n_boot: int, seed: int) -> dict:
    """Mean pairwise distance of the feature vectors, with an interval over resampled blocks
    (pairs of a window with a copy of itself left out)."""
    if f.shape[0] < 2:
        return {"mean": float("nan"), "lo": float("nan"), "hi": float("nan"), "n": int(f.shape[0])}
    d = _pairwise(np.asarray(f, dtype=np.float64))
    groups = _groups(blocks)

    def mean_of(sel):
        sub = d[np.ix_(sel, sel)]
        other = sel[:, None] != sel[None, :]
        return float(sub[other].mean()) if other.any() else float("nan")

    out = S.bootstrap_ci_of(lambda idx: mean_of(np.concatenate([groups[i] for i in idx])), len(groups),
                            n_boot=n_boot, seed=seed)
    out["mean"] = BT.feature_diversity(f)
    return out


def _boot_l1(positions: list[np.ndarray], frame_blocks: list[np.ndarray], *, n_boot: int, seed: int) -> dict:
    """EMAGE's L1 diversity of one or more sequences, with an interval over resampled blocks
    of frames (blocks numbered across the sequences)."""
    flat = [(k, g) for k, fb in enumerate(frame_blocks) for g in _groups(fb)]

    def fn(idx):
        per = [[] for _ in positions]
        for i in idx:
            k, g = flat[i]
            per[k].append(g)
        return BT.l1_diversity([positions[k][np.concatenate(p)] for k, p in enumerate(per) if p])

    out = S.bootstrap_ci_of(fn, len(flat), n_boot=n_boot, seed=seed)
    out["mean"] = BT.l1_diversity(positions)
    return out


def _bc_scores(positions: np.ndarray, onsets: np.ndarray | None, *, fps: float, stats: dict) -> np.ndarray | None:
    if onsets is None:
        return None
    beats = BT.motion_beats_per_joint(positions, fps=fps, mean_speed=stats["mean_speed"])
    return BT.onset_scores(beats, onsets)


def _nan_ci() -> dict:
    return {"mean": float("nan"), "lo": float("nan"), "hi": float("nan"), "n": 0}


def _row(sets: list[_Set], refs: list[_Set], scores: list[np.ndarray | None], *, first_encoder: str | None,
         n_boot: int, seed: int) -> dict:
    """Every measure of a condition over one or more takes (``sets``, each against the original
    of the same take in ``refs``), with intervals."""
    offsets = np.cumsum([0] + [int(s.block.max()) + 1 if s.n else 0 for s in refs[:-1]])
    row = {}
    for name in sets[0].feats:
        a = np.concatenate([s.feats[name] for s in sets])
        b = np.concatenate([r.feats[name] for r in refs])
        ab = np.concatenate([s.block + o for s, o in zip(sets, offsets)])
        bb = np.concatenate([r.block + o for r, o in zip(refs, offsets)])
        row[name] = _boot_fd(a, ab, b, bb, n_boot=n_boot, seed=seed)
    blocks = np.concatenate([s.block + o for s, o in zip(sets, offsets)])
    if first_encoder is not None:
        row["div_fgd"] = _boot_div(np.concatenate([s.feats[f"fgd:{first_encoder}"] for s in sets]), blocks,
                                   n_boot=n_boot, seed=seed)
    row["div_k"] = _boot_div(np.concatenate([s.feats["fid_k"] for s in sets]), blocks, n_boot=n_boot, seed=seed)
    row["l1_div"] = _boot_l1([s.positions for s in sets], [s.frame_block for s in sets], n_boot=n_boot, seed=seed)
    have = [x for x in scores if x is not None]
    row["bc"] = (S.bootstrap_ci(np.concatenate(have), n_boot=n_boot, seed=seed) if have and len(have) == len(scores)
                 else _nan_ci())
    return row


def _summary(rows: list[dict]) -> dict:
    """Median, lowest and highest of every measure over the windows of the person elsewhere."""
    out = {"windows": len(rows), "median": {}, "min": {}, "max": {}}
    for name in rows[0] if rows else []:
        v = np.asarray([r[name] for r in rows], dtype=np.float64)
        v = v[np.isfinite(v)]
        if v.size:
            out["median"][name], out["min"][name], out["max"][name] = (float(np.median(v)), float(v.min()),
                                                                      float(v.max()))
    return out


def field_measures(corpus, stretches: list[dict], conditions, *, encoders: Mapping[str, MotionEncoder] | None = None,
                   seed: int = 0, n_boot: int = FIELD_N_BOOT, stats: dict | None = None) -> dict:
    """The field's measures of every condition on the held-out stretches (module docstring).

    Parameters
    ----------
    corpus : gesturegen.data.corpus.Corpus
    stretches : list of dict
        :func:`.heldout.heldout_stretches` (with ``values``, ``take_values`` and the person
        elsewhere's ``values``).
    conditions : sequence of str
        The conditions to measure, ``original`` among them.
    encoders : {name: MotionEncoder}, optional
        FGD is measured in each one's feature space; none: no FGD.
    seed : int
        Seeds the bootstrap.
    n_boot : int
    stats : dict, optional
        :func:`training_statistics` of the corpus, when the caller has it.

    Returns
    -------
    dict with ``takes`` (per held-out take: ``recording``, ``style``, ``generation_style``,
    ``onsets``, ``rows`` — condition -> measure -> {mean, lo, hi, n} —, ``elsewhere`` —
    ``windows`` and ``median`` / ``min`` / ``max`` per measure — and ``noise_floor`` — the
    halves' ``seconds`` and measure -> {mean, lo, hi, n}), ``pooled`` (``rows`` over all the
    takes together), ``measures`` (the column names) and ``notes``.
    """
    encoders = dict(encoders or {})
    fps = float(corpus.fps)
    body = ArmBody.from_arm_space(corpus.arm_space)
    for name, enc in encoders.items():
        if abs(enc.fps - fps) > 1e-6 * fps or enc.body.skeleton.channel_names != body.skeleton.channel_names:
            raise ModelError(name, f"the FGD encoder reads {enc.fps:g} fps motion of another skeleton than the "
                                   f"corpus's ({fps:g} fps); train one for this corpus (--train-encoder)")
    stats = training_statistics(corpus, body) if stats is None else stats
    shared = _Field(body=body, fps=fps, encoders=encoders, stats=stats, window=max(2, int(round(A.WINDOW_S * fps))),
                   first=next(iter(encoders), None), recs={r.stem: r for r in corpus.recordings},
                   onsets_ok=BT.librosa_available(), n_boot=n_boot, seed=seed)
    conds = [c for c in conditions if c != "original_arms"]
    notes = []
    if not shared.onsets_ok:
        notes.append("beat consistency not measured: librosa is not installed (pip install 'gesturegen[measures]')")
    if not encoders:
        notes.append("FGD not measured: no encoder (the model folder has no fgd_encoder/; "
                     "--train-encoder SEED trains one on the corpus's training motion)")
    takes, all_sets, all_scores = [], {c: [] for c in conds}, {c: [] for c in conds}
    for st in stretches:
        take, pooled_sets, scores = _take_measures(shared, st, conds)
        for c in conds:
            all_sets[c].append(pooled_sets[c])
            all_scores[c].append(scores[c])
        takes.append(take)
    pooled = {c: _row(all_sets[c], all_sets["original"], all_scores[c], first_encoder=shared.first, n_boot=n_boot,
                      seed=seed) for c in conds} if len(stretches) > 1 else None
    measures = [f"fgd:{name}" for name in encoders] + [m for m in MEASURES
                                                       if m != "div_fgd" or shared.first is not None]
    return {"takes": takes, "pooled": pooled, "conditions": conds, "measures": measures, "notes": notes,
            "window_s": shared.window / fps, "sigma_s": BT.BC_SIGMA_S, "n_boot": int(n_boot),
            "training_windows": stats["all"]["windows"],
            "z_scored_by": {st.get("style"): "the training windows of style " + str(st.get("style"))
                            if st.get("style") in stats["styles"] else "all the training windows" for st in stretches}}


@dataclass(frozen=True, eq=False)
class _Field:
    """What measuring every held-out take shares: the body, rate, encoders, training statistics,
    window, bootstrap settings and each take's audio onsets (found once)."""

    body: ArmBody
    fps: float
    encoders: dict[str, MotionEncoder]
    stats: dict                      # training_statistics
    window: int                      # frames
    first: str | None                # the first encoder's name
    recs: dict                       # stem -> Recording
    onsets_ok: bool                  # librosa is there to find onsets
    n_boot: int
    seed: int
    audio_cache: dict = field(default_factory=dict)
    take_onsets: dict = field(default_factory=dict)

    def onsets_of_take(self, stem: str) -> np.ndarray | None:
        """The audio onsets of the whole take ``stem`` (None without its audio or librosa)."""
        if not self.onsets_ok or stem not in self.recs or self.recs[stem].audio_path is None:
            return None
        if stem not in self.take_onsets:
            rec = self.recs[stem]
            samples, sr = audio_span(rec, 0, rec.n_frames, self.fps, cache=self.audio_cache)
            self.take_onsets[stem] = BT.audio_onsets(samples, sr=sr)
        return self.take_onsets[stem]

    def raw(self, values) -> _Set:
        """The measured set of motion ``values``, not yet z-scored."""
        return _Set(values, body=self.body, fps=self.fps, encoders=self.encoders, frame=self.stats["frame"],
                    window=self.window)

    def make(self, values, scales):
        """The set of ``values`` z-scored by ``scales``."""
        return self.raw(values).z(scales)


def _take_measures(shared: _Field, st: dict, conds: list[str]) -> tuple[dict, dict, dict]:
    """One held-out take: its rows per condition, the person elsewhere and the noise floor;
    and, for pooling, every condition's set z-scored by all the training windows and its scores."""
    stats, fps, first = shared.stats, shared.fps, shared.first
    n = int(st["n_frames"])
    onsets = BT.audio_onsets(st["audio"][0], sr=st["audio"][1]) if shared.onsets_ok else None
    scales = _scales(stats, st.get("style"))
    raw = {c: shared.raw(st["values"][c]) for c in conds}
    sets = {c: raw[c].z(scales) for c in conds}
    scores = {c: _bc_scores(sets[c].positions, onsets, fps=fps, stats=stats) for c in conds}
    rows = {c: _row([sets[c]], [sets["original"]], [scores[c]], first_encoder=first, n_boot=shared.n_boot,
                    seed=shared.seed) for c in conds}
    pooled_sets = {c: raw[c].z(_scales(stats, None)) for c in conds}
    take = {"recording": st["recording"], "style": st.get("style"), "generation_style": st.get("generation_style"),
            "n_frames": n, "onsets": None if onsets is None else int(onsets.size), "rows": rows}
    take["elsewhere"] = _elsewhere(st, sets["original"], onsets, make=lambda v, sc=scales: shared.make(v, sc),
                                   onsets_of_take=shared.onsets_of_take, fps=fps, stats=stats, first=first, n=n)
    noise = _noise_floor(st, make=lambda v, sc=scales: shared.make(v, sc), onsets_of_take=shared.onsets_of_take,
                         fps=fps, stats=stats, first=first, n_boot=shared.n_boot, seed=shared.seed)
    if noise is not None:
        take["noise_floor"] = noise
    return take, pooled_sets, scores


def _elsewhere(st: dict, original: _Set, onsets, *, make, onsets_of_take, fps: float, stats: dict, first, n: int):
    """The person elsewhere measured against the stretch (module docstring), or None."""
    rows = []
    for source in st.get("elsewhere") or []:
        whole = make(source["values"])
        own_all = onsets_of_take(source["recording"]) if source.get("aligned") else None
        for s in source["starts"]:
            s = int(s)
            part = whole.part(s, s + n, n)
            r = {name: _fd(f, original.feats[name]) for name, f in part["feats"].items()}
            pos = part["positions"]
            sc = _bc_scores(pos, onsets, fps=fps, stats=stats)
            r["bc"] = float(sc.mean()) if sc is not None and sc.size else float("nan")
            if own_all is not None:
                t0 = s / fps
                own = own_all[(own_all >= t0) & (own_all < t0 + n / fps)] - t0
                sc = _bc_scores(pos, own, fps=fps, stats=stats)
                r["bc_own"] = float(sc.mean()) if sc.size else float("nan")
            if first is not None:
                r["div_fgd"] = BT.feature_diversity(part["feats"][f"fgd:{first}"])
            r["div_k"] = BT.feature_diversity(part["feats"]["fid_k"])
            r["l1_div"] = BT.l1_diversity(pos)
            rows.append(r)
    return _summary(rows) if rows else None


def _noise_floor(st: dict, *, make, onsets_of_take, fps: float, stats: dict, first, n_boot: int, seed: int):
    """The take's whole recording, first half against second half (module docstring), or None
    when the recording's motion does not line up with its speech."""
    values = st.get("take_values")
    if values is None or values.shape[0] < 4 * max(2, int(round(A.WINDOW_S * fps))):
        return None
    mid = values.shape[0] // 2
    a, b = make(values[:mid]), make(values[mid:])
    row = {name: _boot_fd(a.feats[name], a.block, b.feats[name], b.block, n_boot=n_boot, seed=seed)
           for name in a.feats}
    onsets = onsets_of_take(st["recording"])
    if onsets is not None:
        sa = _bc_scores(a.positions, onsets[onsets < mid / fps], fps=fps, stats=stats)
        sb = _bc_scores(b.positions, onsets[onsets >= mid / fps] - mid / fps, fps=fps, stats=stats)
        row["bc"] = S.bootstrap_ci(np.concatenate([sa, sb]), n_boot=n_boot, seed=seed)
    else:
        row["bc"] = _nan_ci()
    halves = [{"div_k": BT.feature_diversity(h.feats["fid_k"]), "l1_div": BT.l1_diversity(h.positions),
               **({"div_fgd": BT.feature_diversity(h.feats[f"fgd:{first}"])} if first is not None else {})}
              for h in (a, b)]
    for name in halves[0]:
        row[name] = {"mean": float(np.mean([h[name] for h in halves])), "lo": float("nan"), "hi": float("nan"),
                     "n": 2}
    return {"seconds": [mid / fps, (values.shape[0] - mid) / fps], "rows": row}
