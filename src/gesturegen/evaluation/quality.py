"""Checks of a trained model: its quality on the held-out speech over several seeds, its
liveliness on its own training speech, and the bottom layer's one-step prediction.

For every held-out stretch of a corpus and every seed: the whole-stretch measures of
``gesturegen evaluate`` (:func:`gesturegen.evaluation.heldout.clip_metrics`: Pearson r of intensity against the
summed wrist speed at the best lag within ±0.5 s, summed-wrist-speed std, Hellinger distance
of the wrist-speed histogram to the original's), plus two checks of "lively but human":

* ``out_of_range_pct`` — share of generated arm values outside the training range of their
  channel, and ``max_excess_pct`` — the largest excursion beyond that range, in % of the
  channel's range (the bar: at most 10 %); channels are the model's arm features (Euler
  channels or per-joint exponential maps, :mod:`gesturegen.data.representation`), where a
  range is meaningful (an Euler angle is only defined up to whole turns); the same check
  of the real held-out motion is reported beside it;
* ``max_accel_ratio`` — the largest wrist acceleration of the generated motion over the
  training motion's largest at the same frame rate, the corpus's (same measure:
  :func:`gesturegen.generation.stages.smoothing.wrist_acceleration`; for the model's own corpus, the
  smoothing threshold); the bar: at most 1. A finite-difference acceleration grows with the
  frame rate (on ZEGGS 067 the person's largest at 30 fps is 1.5 times that at 15 fps), so a
  model's threshold from another rate says nothing of motion measured at this one;

and where the hands are: ``above_head_pct``, the share of frames with a wrist above the head
joint of the same body (the person's own; for generated motion, the neutral body's), beside
the person's on the same stretch (for a skeleton with a joint named ``Head``); and how the arms
behave in the stretch's pauses (as ``gesturegen evaluate-speech`` measures them: runs of at
least 0.3 s more than 20 dB under the speech level): ``pause_ratio``, the summed wrist speed
in pauses over that in speech, and ``pauses_to_rest_pct``, the share of the pauses longer
than 1.5 s in which the arms come to rest (:mod:`.behaviour`; NaN without such a pause); and
the distributions of the higher wrist's height and of the wrists' horizontal spread
(:func:`gesturegen.data.summary.wrist_spread`): their medians, ``height_median_cm`` and
``spread_median_cm``, and how far each is from the person's on the same stretch,
``height_w1_cm`` and ``spread_w1_cm``: the Wasserstein-1 (earth mover's) distance, in cm, the
mean distance a frame's value must move to turn one distribution into the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import wasserstein_distance

from ..data.summary import HEAD_JOINT, above_head_share, higher_wrist_height, wrist_spread
from ..defaults import GIBBS_STEPS
from ..generation.generate import generator_for
from ..generation.stages.frame_rate import at_frame_rate
from ..generation.stages.smoothing import wrist_acceleration
from ..models.crbm import history_windows
from ..models.ranges import range_features
from ..motion.kinematics import joint_positions
from ..motion.types import Motion
from . import behaviour as BH
from . import metrics as M
from .heldout import audio_span, clip_metrics, heldout_stretches, metric_bins, reference_histograms, style_options
from .speech_only import pause_frames

REFERENCE_CONDITIONS = ("original", "mismatched", "segment_selection")


def _row(res: dict) -> dict:
    return {"r": res["sync_r"], "lag_s": res["sync_lag_s"], "speed_std_cm_s": res["speed_std_cm_s"],
            "hellinger_speed": res["hellinger_speed"]}


def pause_behaviour(wrists: np.ndarray, pause: np.ndarray, *, fps: float, rest_height: float | None) -> dict:
    """``pause_ratio`` and ``pauses_to_rest_pct`` (module docstring) of wrist positions
    (F, 2, 3) over the pause frames ``pause`` (F,) of their speech."""
    n = min(wrists.shape[0], pause.size)
    share, _ = BH.pauses_coming_to_rest(wrists[:n], pause[:n], fps=fps, rest_height=rest_height)
    return {"pause_ratio": BH.pause_speed_ratio(wrists[:n], pause[:n], fps=fps),
            "pauses_to_rest_pct": 100 * share}


def hand_distributions(wrists: np.ndarray, person: np.ndarray) -> dict:
    """Medians of the higher wrist's height and the wrists' spread of wrist positions (F, 2, 3)
    and their Wasserstein-1 distances to those of ``person`` (F', 2, 3) (module docstring)."""
    height = higher_wrist_height(wrists)
    spread = wrist_spread(wrists)
    return {"height_median_cm": float(np.median(height)), "spread_median_cm": float(np.median(spread)),
            "height_w1_cm": float(wasserstein_distance(height, higher_wrist_height(person))),
            "spread_w1_cm": float(wasserstein_distance(spread, wrist_spread(person)))}


def _mean_of(values) -> float:
    """The mean of the finite values (NaN when none is)."""
    v = np.asarray(list(values), dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def holdout_quality(corpus, model, *, seeds=(0, 1, 2), gibbs_steps: int = GIBBS_STEPS, smooth: bool = True,
                    correlation="sample", stretches: list[dict] | None = None) -> dict:
    """Measure ``model`` on ``corpus``'s held-out speech for each seed, per held-out take.

    Each held-out take is generated in its own style (:func:`.heldout.style_options`) and
    measured against its own original: histogram bins set by that take's original motion,
    synchrony on its intensity clipped at its noise floor. ``stretches``: the held-out
    stretches (:func:`.heldout.heldout_stretches`) that
    :func:`gesturegen.evaluation.evaluate.evaluate` has
    already built for this corpus (speech, prosody, reference motions, and its own generation,
    which stands for the seed it was made with), so they are not built again.

    Returns
    -------
    dict with ``reference`` (per condition of :data:`REFERENCE_CONDITIONS`: r, lag, speed
    std, Hellinger, hand height and spread, ``pause_ratio`` and ``pauses_to_rest_pct``, averaged over
    held-out takes, the finite values only; and ``elsewhere``, the person elsewhere:
    ``median``, ``min`` and ``max`` rows of the same measures and of ``own_r``,
    ``own_pause_ratio`` and ``own_pauses_to_rest_pct``, and the number of ``windows``),
    ``seeds`` (one row per seed with the same numbers for the generated motion, averaged over
    takes, plus ``out_of_range_pct``, ``max_excess_pct``, ``max_accel_ratio`` over all of
    them) and ``takes`` (per held-out take: its ``recording``, ``style``, ``long_pauses``,
    ``reference`` and ``seeds`` rows of the same form).
    """
    if stretches is None:
        stretches, _ = heldout_stretches(corpus, None, seed=0, gibbs_steps=gibbs_steps, progress=False)
    held = _HeldOut.of(corpus, stretches)
    takes = [{"recording": st["recording"], "style": st.get("style"), "reference": {}, "seeds": []}
             for st in stretches]
    reference = _reference_rows(held, takes)
    _elsewhere_rows(held, takes, reference)
    _original_range(held, corpus.holdout_segments(), reference, takes)
    made = _Generator(model=model, generate=generator_for(model), skeleton=corpus.skeleton,
                      gibbs_steps=gibbs_steps, smooth=smooth, correlation=correlation)
    per_seed = [_seed_row(held, corpus, made, seed, takes) for seed in seeds]
    return {"reference": reference, "seeds": per_seed, "takes": takes, "gibbs_steps": int(gibbs_steps),
            "smooth": smooth if smooth == "paper" else bool(smooth),
            "correlation": correlation if isinstance(correlation, str) else float(correlation),
            "synchrony": "intensity clipped at each held-out take's noise floor (2nd percentile of its frames "
                         "above 0 dB) against the summed wrist speed, best lag within ±0.5 s"}


def _above_head(pos: np.ndarray, head: np.ndarray | None) -> dict:
    """``above_head_pct`` of wrist positions ``pos`` under ``head``; nothing without a head joint."""
    if head is None:                 # a skeleton without a joint of that name: not measured
        return {}
    return {"above_head_pct": 100 * above_head_share(pos, head[:pos.shape[0]])}


def _mean(rows: list[dict]) -> dict:
    """Per measure of the first row, the mean of its finite values over ``rows``."""
    return {name: _mean_of(r[name] for r in rows) for name in rows[0]}


@dataclass(frozen=True, eq=False)
class _HeldOut:
    """The held-out stretches and what measuring motion against them needs."""

    stretches: list[dict]
    kws: list[dict]                  # each take's own histogram bins (metric_bins)
    refs: list                       # each take's original's reference histograms
    pauses: list[np.ndarray]         # each take's pause frames
    bounds: tuple[np.ndarray, np.ndarray]    # the training range of the corpus's arm features
    fps: float
    rest_height: float | None

    @classmethod
    def of(cls, corpus, stretches: list[dict]) -> _HeldOut:
        """The bins, histograms and pauses of ``corpus``'s held-out ``stretches``."""
        fps = float(corpus.fps)
        kws = [metric_bins([st], fps) for st in stretches]              # each take's own bins
        refs = [reference_histograms(st["positions"]["original"], **kw) for st, kw in zip(stretches, kws)]
        bounds = training_range(corpus)
        pauses = [pause_frames(st["pitch_hz"], st["intensity_db"], fps=fps) for st in stretches]
        return cls(stretches=stretches, kws=kws, refs=refs, pauses=pauses, bounds=bounds, fps=fps,
                   rest_height=corpus.arm_space.rest_height)

    def measure(self, pos, k: int, n: int) -> dict:
        """The measures of wrist positions ``pos`` against the first ``n`` frames of take ``k``."""
        st, kw = self.stretches[k], self.kws[k]
        ref = self.refs[k] if n == st["n_frames"] else reference_histograms(st["positions"]["original"][:n], **kw)
        return dict(_row(clip_metrics(pos, ref, st["intensity_db"][:n], noise_floor_db=st["noise_floor_db"], **kw)),
                    **pause_behaviour(pos, self.pauses[k][:n], fps=self.fps, rest_height=self.rest_height),
                    **hand_distributions(pos, st["positions"]["original"][:n]))

    def measure_hands(self, pos, head, k: int, n: int) -> dict:
        """:meth:`measure`, and where the hands are against the head positions ``head``."""
        return dict(self.measure(pos, k, n), **_above_head(pos, head))

    def range_check(self, features: np.ndarray) -> dict:
        """How far arm ``features`` go outside the training range."""
        excess = range_excess(features, self.bounds)
        return {"out_of_range_pct": float(100 * np.mean(excess > 0)),
                "max_excess_pct": float(100 * max(excess.max(), 0.0))}


def _reference_rows(held: _HeldOut, takes: list[dict]) -> dict:
    """Each reference condition measured per take (into ``takes``) and averaged over the takes."""
    reference = {}
    for c in REFERENCE_CONDITIONS:
        rows = []
        for k, st in enumerate(held.stretches):
            if c in st["positions"]:
                rows.append(held.measure_hands(st["positions"][c], (st.get("head_positions") or {}).get(c),
                                               k, st["n_frames"]))
                takes[k]["reference"][c] = dict(rows[-1])
        if rows:
            reference[c] = _mean(rows)
    return reference


def _elsewhere_rows(held: _HeldOut, takes: list[dict], reference: dict) -> None:
    """Each take's long pauses and the person elsewhere on it; their summary over the takes when
    every take has one."""
    fps = held.fps
    for k, st in enumerate(held.stretches):
        takes[k]["long_pauses"] = len(BH.pause_runs(held.pauses[k], fps=fps, min_s=BH.LONG_PAUSE_S))
        found = _elsewhere_summary(st, lambda pos, head, k=k, n=st["n_frames"]: held.measure_hands(pos, head, k, n),
                                   fps, held.rest_height)
        if found:
            takes[k]["reference"]["elsewhere"] = found
    if takes and all("elsewhere" in t["reference"] for t in takes):
        found = [t["reference"]["elsewhere"] for t in takes]
        common = [name for name in found[0]["median"] if all(name in f["median"] for f in found)]
        reference["elsewhere"] = {part: _mean([{name: f[part][name] for name in common} for f in found])
                                  for part in ("median", "min", "max")}
        reference["elsewhere"].update(windows=int(sum(f["windows"] for f in found)), frames=found[0]["frames"])


def _original_range(held: _HeldOut, holdout: list, reference: dict, takes: list[dict]) -> None:
    """The real held-out motion against the same training range: how far people themselves go."""
    reference["original"].update(held.range_check(np.concatenate([s.motion for s in holdout])))
    for k, t in enumerate(takes):
        t["reference"]["original"].update(held.range_check(holdout[k].motion))


@dataclass(frozen=True, eq=False)
class _Generator:
    """How the motion of each seed is made: the model's generate with the settings measured."""

    model: object
    generate: object                 # generator_for(model)
    skeleton: object                 # the corpus's
    gibbs_steps: int
    smooth: object
    correlation: object

    def motion(self, st: dict, k: int, seed, fps: float) -> Motion:
        """Stretch ``k``'s motion for ``seed``: the one evaluate made with the same settings, else generated."""
        audio, sr = st["audio"]
        made = st.get("made")
        options, _ = style_options(self.model, st.get("style"))
        if (made is not None and made["seed"] == int(seed) + k and made["gibbs_steps"] == self.gibbs_steps
                and self.smooth is True and isinstance(self.correlation, (str, float))
                and made.get("correlation") == self.correlation and made.get("style") == options.get("style")):
            return Motion(self.skeleton, made["values"], 1.0 / fps)      # evaluate's own call, same settings
        gen = self.generate(audio, sr=sr, seed=int(seed) + k, gibbs_steps=self.gibbs_steps,
                            smooth=self.smooth, correlation=self.correlation, **options)
        if abs(gen.fps - fps) > 1e-6 * fps:
            gen = at_frame_rate(gen, fps)     # a model of another frame rate, as it writes here
        return gen


def _seed_row(held: _HeldOut, corpus, made: _Generator, seed, takes: list[dict]) -> dict:
    """One seed: every take's motion made and measured (into its take's ``seeds``), then averaged."""
    fps = held.fps
    # the range check is in the corpus's arm features (those of its training range), whatever the
    # model's own representation (a model measured beside another may use Euler channels)
    space = corpus.arm_space
    cols = np.asarray(space.channel_index)
    has_head = HEAD_JOINT in corpus.skeleton.names
    threshold = float(corpus.max_wrist_accel)       # the training motion's, at the rate measured here
    rows, arms_all, acc_max = [], [], 0.0
    for k, st in enumerate(held.stretches):
        gen = made.motion(st, k, seed, fps)
        n = min(gen.n_frames, st["n_frames"])
        pos = M.wrist_positions(gen, corpus.wrist_joints)[:n]
        head = joint_positions(corpus.skeleton, gen.values[:n], [HEAD_JOINT])[:, 0] if has_head else None
        rows.append(held.measure_hands(pos, head, k, n))
        arms = range_features(space.codec, gen.values[:n][:, cols], *held.bounds)     # as the range limit reads them
        arms_all.append(arms)
        acc = float(wrist_acceleration(pos, fps=fps).max())
        acc_max = max(acc_max, acc)
        takes[k]["seeds"].append(dict(rows[-1], seed=int(seed), **held.range_check(arms),
                                      max_accel_ratio=acc / threshold))
    row = _mean(rows)
    row.update(seed=int(seed), **held.range_check(np.concatenate(arms_all)),
               max_accel_ratio=acc_max / threshold)
    return row


def _elsewhere_summary(stretch: dict, measure, fps: float, rest_height: float | None) -> dict | None:
    """The person elsewhere (:mod:`.heldout`) measured against ``stretch``: every window by
    ``measure(wrist positions, head positions)``, and, where every window's own speech is
    known, against that speech (``own_r``, its synchrony; ``own_pause_ratio`` and
    ``own_pauses_to_rest_pct``, its pauses); then per measure the median, the lowest and the
    highest over the windows that have it. None when the stretch has no such window."""
    rows, own = [], []
    n = stretch["n_frames"]
    for source in stretch.get("elsewhere") or []:
        pos, head, db = source["positions"], source["head_positions"], source["intensity_db"]
        for s in source["starts"]:
            wrists = pos[s: s + n]
            rows.append(measure(wrists, None if head is None else head[s: s + n]))
            if db is not None:
                window, pitch = db[s: s + n], source["pitch_hz"][s: s + n]
                sync = M.lagged_correlation(M.noise_floor_clip(window, floor_db=M.noise_floor_db(window)),
                                            M.summed_wrist_speed(wrists, fps=fps), fps=fps)["r"]
                paused = pause_behaviour(wrists, pause_frames(pitch, window, fps=fps), fps=fps,
                                         rest_height=rest_height)
                own.append({"own_r": sync, "own_pause_ratio": paused["pause_ratio"],
                            "own_pauses_to_rest_pct": paused["pauses_to_rest_pct"]})
    if not rows:
        return None
    if own and len(own) == len(rows):      # every window's own speech
        rows = [dict(r, **o) for r, o in zip(rows, own)]
    names = [name for name in rows[0] if name != "lag_s"]
    out = {"windows": len(rows), "frames": n, "median": {}, "min": {}, "max": {}}
    for name in names:
        v = np.asarray([r[name] for r in rows], dtype=np.float64)
        v = v[np.isfinite(v)]
        if v.size:
            out["median"][name], out["min"][name], out["max"][name] = (
                float(np.median(v)), float(v.min()), float(v.max()))
    return out


def _quality_rows(reference: dict, seeds: list[dict], long_pauses: int | None = None) -> list[str]:
    lines = ["| motion | r (best lag) | lag s | wrist-speed std cm/s | Hellinger speed | outside range % "
             "| max excess % | max accel / threshold | hand above head % | higher wrist cm (distance) | "
             "wrist spread cm (distance) | pause / speech speed | "
             f"long pauses at rest %{'' if long_pauses is None else f' (of {long_pauses})'} |",
             "|" + " --- |" * 13]

    def num(r: dict, name: str, digits: int) -> str:
        v = r.get(name)
        return "" if v is None else "n/a" if not np.isfinite(v) else f"{v:.{digits}f}"

    def hands(r: dict, what: str) -> str:
        if f"{what}_median_cm" not in r:
            return ""
        w1 = r.get(f"{what}_w1_cm")
        return num(r, f"{what}_median_cm", 1) + ("" if w1 is None or w1 == 0 else f" ({w1:.1f})")

    def tail(r: dict) -> str:
        return (f"{num(r, 'above_head_pct', 1)} | {hands(r, 'height')} | {hands(r, 'spread')} | "
                f"{num(r, 'pause_ratio', 3)} | {num(r, 'pauses_to_rest_pct', 0)} |")

    for c, r in reference.items():
        if c == "elsewhere":
            continue
        rng = (f"{r['out_of_range_pct']:.1f} | {r['max_excess_pct']:.1f}" if "max_excess_pct" in r else " | ")
        lines.append(f"| {c} | {r['r']:.3f} | {r['lag_s']:+.2f} | {r['speed_std_cm_s']:.1f} | "
                     f"{r['hellinger_speed']:.3f} | {rng} | | {tail(r)}")
    if "elsewhere" in reference:
        e = reference["elsewhere"]
        lo, mid, hi = e["min"], e["median"], e["max"]

        def spread(name: str, digits: int) -> str:
            if name not in mid:
                return ""
            return f"{mid[name]:.{digits}f} ({lo[name]:.{digits}f} to {hi[name]:.{digits}f})"

        lines.append(f"| the person elsewhere, with this speech: median of {e['windows']} windows "
                     f"(lowest to highest) | {spread('r', 3)} | | {spread('speed_std_cm_s', 1)} | "
                     f"{spread('hellinger_speed', 3)} | | | | {spread('above_head_pct', 1)} | "
                     f"distance {spread('height_w1_cm', 1)} | distance {spread('spread_w1_cm', 1)} | "
                     f"{spread('pause_ratio', 3)} | |")
        if "own_r" in mid:
            lines.append(f"| the person elsewhere, with their own speech | {spread('own_r', 3)} | | | | | | | | | | "
                         f"{spread('own_pause_ratio', 3)} | {spread('own_pauses_to_rest_pct', 0)} |")
    for r in seeds:
        lines.append(f"| generated, seed {r['seed']} | {r['r']:.3f} | {r['lag_s']:+.2f} | {r['speed_std_cm_s']:.1f} | "
                     f"{r['hellinger_speed']:.3f} | {r['out_of_range_pct']:.1f} | {r['max_excess_pct']:.1f} | "
                     f"{r['max_accel_ratio']:.2f} | {tail(r)}")
    return lines


def format_quality(q: dict) -> str:
    """The quality dict as Markdown: one table per held-out take (and the mean over takes,
    when there are several)."""
    takes = q.get("takes") or []
    if len(takes) <= 1:
        return "\n".join(_quality_rows(q["reference"], q["seeds"], takes[0].get("long_pauses") if takes else None))
    parts = []
    for t in takes:
        parts.append(f"Held-out {t['recording']} (style {t['style']}):\n")
        parts.append("\n".join(_quality_rows(t["reference"], t["seeds"], t.get("long_pauses"))) + "\n")
    parts.append(f"Mean over the {len(takes)} held-out takes:\n")
    parts.append("\n".join(_quality_rows(q["reference"], q["seeds"])))
    return "\n".join(parts)


def training_range(corpus) -> tuple[np.ndarray, np.ndarray]:
    """The lowest and highest value of every arm feature over the corpus's training segments
    (:meth:`~gesturegen.data.corpus.Corpus.feature_range`)."""
    return corpus.feature_range()


def range_excess(features: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """How far each value lies beyond its feature's training range, as a share of the range
    (> 0 outside it, <= 0 inside) [shape of ``features``]."""
    lo, hi = bounds
    return np.maximum(lo - features, features - hi) / np.maximum(hi - lo, 1e-9)


def training_reference(corpus) -> dict:
    """What :func:`training_check` compares a model with, independent of the model: the speech
    of every training segment of a take with speech, its take's style, and the wrist
    positions of its real arm motion on the neutral body (as generation places the arms),
    with the speed-histogram bins they set, and the range of every arm feature over all
    training segments (``range``: lowest and highest)."""
    fps = float(corpus.fps)
    recs = {r.stem: r for r in corpus.recordings}
    cache, speech, real, styles = {}, [], [], []
    for seg in corpus.train_segments(paired=True):
        speech.append(audio_span(recs[seg.recording], seg.start_frame, seg.n_frames, fps, cache=cache))
        styles.append(recs[seg.recording].style)
        full = corpus.arm_space.merge(corpus.arm_degrees(seg.motion))
        real.append(M.wrist_positions(Motion(corpus.skeleton, full, 1.0 / fps), corpus.wrist_joints))
    edges = M.histogram_edges(np.concatenate([M.wrist_speed(p, fps=fps) for p in real]))
    return {"speech": speech, "styles": styles, "real_positions": real, "edges": edges,
            "range": training_range(corpus)}


def training_check(corpus, model, *, seed: int = 0, gibbs_steps: int = GIBBS_STEPS,
                   reference: dict | None = None) -> dict:
    """How human the model's motion is on its own training speech (no held-out data needed).

    For every training segment of a take with speech: generate for that segment's speech,
    in its take's style (seed ``seed + k``,
    smoothing on, correlation labels drawn uniformly from the training values — the default
    draw by prosody would find each segment's own correlations in the pool, which new
    speech never has) and compare with the segment's real arm motion on the neutral body (as
    generation places the arms): the ratio of summed-wrist-speed stds and the Hellinger
    distance of the wrist-speed histograms (30 bins to the real motion's 99.5th percentile),
    over all segments together. :func:`gesturegen.training.restarts.train_restarts` keeps the
    training seed with the smallest distance. ``reference``: :func:`training_reference` of the
    corpus, when several models are checked against it.

    Returns
    -------
    dict with ``speed_std_ratio``, ``hellinger_speed``, ``frames``, ``max_excess_pct``:
    how far the generated arm features go beyond their training range, in percent of it (as
    :func:`holdout_quality` measures it; 0 within the range), and ``summed_speeds``: per
    segment, the generated summed wrist speed over the frames compared, and ``values``: per
    segment, the generated full-skeleton channel values of those frames.
    """
    ref = training_reference(corpus) if reference is None else reference
    fps = float(corpus.fps)
    cols = np.asarray(corpus.arm_space.channel_index)
    excess = 0.0
    real, made, summed, values = [], [], [], []
    generate = generator_for(model)
    styles = ref.get("styles") or [None] * len(ref["speech"])
    for k, ((clip, sr), pos, style) in enumerate(zip(ref["speech"], ref["real_positions"], styles)):
        options, _ = style_options(model, style)
        gen = generate(clip, sr=sr, seed=int(seed) + k, gibbs_steps=gibbs_steps, correlation="random", **options)
        n = min(gen.n_frames, pos.shape[0])
        real.append(M.wrist_speed(pos[:n], fps=fps))
        made.append(M.wrist_speed(M.wrist_positions(gen, corpus.wrist_joints)[:n], fps=fps))
        summed.append(made[-1].sum(axis=1))
        values.append(gen.values[:n])
        arms = range_features(corpus.arm_space.codec, gen.values[:n][:, cols], *ref["range"])
        excess = max(excess, float(range_excess(arms, ref["range"]).max()))
    real, made = np.concatenate(real), np.concatenate(made)
    edges = ref["edges"]
    return {"speed_std_ratio": float(made.sum(axis=1).std() / max(real.sum(axis=1).std(), 1e-12)),
            "hellinger_speed": float(M.hellinger_distance(M.histogram(made, bin_edges=edges),
                                                          M.histogram(real, bin_edges=edges))),
            "frames": int(real.shape[0]), "max_excess_pct": 100 * max(excess, 0.0), "summed_speeds": summed,
            "values": values}


def one_step_prediction(corpus, model, *, steps: int = 30) -> dict:
    """Held-out one-step prediction error of the bottom CRBM against two references.

    On every held-out segment (normalised arm features, the model's statistics), each frame
    t >= n is predicted from frames t-n .. t-1 by: the CRBM (deterministic mean-field,
    ``steps`` alternations, :meth:`CRBM.predict`); "repeat the last frame"; and a linear
    autoregressive model of the same order n fitted by least squares (with a bias) on the
    training segments' windows. Errors are mean squared errors per channel in normalised
    units (1.0 = the training variance).

    Two more numbers say why a CRBM may lose out of sample: ``crbm_reconstruction``, the
    error of the CRBM's mean-field reconstruction of the true frame itself (hidden
    probabilities given the frame and its past, then the visible mean) — a floor for any
    prediction passing through the hidden units, large when the held-out poses lie outside
    what the training frames taught them — and ``train``, the same errors on the training
    windows (in-sample).
    """
    crbm = model.stack.crbm
    n = crbm.order

    def windows(segs):
        vs, ps = [], []
        for s in segs:
            if s.n_frames > n:
                v, p = history_windows(model.normalise(s.motion), n)
                vs.append(v)
                ps.append(p)
        return np.concatenate(vs), np.concatenate(ps)

    v_tr, p_tr = windows(corpus.train_segments())
    design = np.hstack([p_tr, np.ones((p_tr.shape[0], 1))])
    coef, *_ = np.linalg.lstsq(design, v_tr, rcond=None)

    def errors(v, past):
        p32 = past.astype(crbm.dtype)
        pred = crbm.predict(p32, steps=steps).astype(np.float64)
        recon = crbm.visible_mean(crbm.hidden_probs(v.astype(crbm.dtype), p32), p32).astype(np.float64)
        linear = np.hstack([past, np.ones((past.shape[0], 1))]) @ coef

        def mse(x):
            return float(np.mean((x - v) ** 2))

        return {"frames": int(v.shape[0]), "crbm": mse(pred), "repeat_last_frame": mse(past[:, -v.shape[1]:]),
                "linear_ar": mse(linear), "crbm_reconstruction": mse(recon)}

    out = errors(*windows(corpus.holdout_segments()))
    out.update(order=int(n), steps=int(steps), train=errors(v_tr, p_tr))
    return out


def format_one_step(one_step: dict) -> str:
    """The one-step errors as a Markdown table (held out and in-sample)."""
    lines = ["| frames | CRBM | repeat last frame | linear AR | CRBM reconstruction of the true frame |",
             "| --- | --- | --- | --- | --- |"]
    for name, r in (("held out", one_step), ("training (in-sample)", one_step["train"])):
        lines.append(f"| {name}, {r['frames']} | {r['crbm']:.4f} | {r['repeat_last_frame']:.4f} | "
                     f"{r['linear_ar']:.4f} | {r['crbm_reconstruction']:.4f} |")
    return "\n".join(lines)
