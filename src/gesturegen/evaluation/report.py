"""The evaluation report: ``report.json`` (everything), ``report.md`` (tables) and PNG plots.

``report.json`` holds the result dict of :func:`gesturegen.evaluation.evaluate.evaluate`
with NaN written as ``null``:

* ``config`` — clip draw, seeds, metric constants, the shared histogram bin edges;
* ``conditions`` — the conditions evaluated, in table order;
* ``clips`` — per clip: held-out stretch, start (frames within the stretch, and seconds in
  the recording), length, the mismatched part's start frame in the source;
* ``per_clip`` — condition -> metric -> one value per clip;
* ``summary`` — condition -> metric -> {mean, lo, hi, n}: mean and percentile-bootstrap 95 %
  interval over clips;
* ``set_level`` — condition -> Fréchet kinetic distance to the original (with interval) and
  diversity;
* ``tests`` — "a_vs_b" -> metric -> paired t-test, Wilcoxon signed-rank, Cohen's d_z;
* ``whole`` — per held-out stretch (one per held-out take, with its style and noise floor),
  condition -> the metrics over the whole stretch (r at the best lag, wrist-speed std,
  Hellinger distance with the take's own histogram bins), with r per lag and the speed histogram;
* ``model_checks`` — for a trained model: :func:`.quality.holdout_quality` and
  :func:`.quality.one_step_prediction`;
* ``field`` — the field's measures (:func:`.field.field_measures`): per held-out take and
  over all of them, condition -> ``fgd:NAME`` (one per encoder), ``fid_k``, ``fid_g``, ``bc``,
  ``div_fgd``, ``div_k``, ``l1_div`` -> {mean, lo, hi, n}; the person elsewhere and the noise
  floor; ``encoders``: each encoder's SHA-256, seed and training.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from .._atomic import atomic_dir
from .quality import format_one_step, format_quality

LABELS = {"original": "original", "generated": "generated", "mismatched": "mismatched",
          "segment_selection": "segment selection", "neutral": "neutral pose",
          "original_arms": "original arms, neutral body"}
METRIC_LABELS = {
    "sync_r": "synchrony r (best lag)", "sync_lag_s": "best lag (s, + = motion after speech)",
    "beat_alignment": "beat alignment (BEAT, σ 0.3 s)", "speed_std_cm_s": "wrist-speed std (cm/s)",
    "mean_speed_cm_s": "mean wrist speed (cm/s)", "mean_accel_cm_s2": "mean acceleration (cm/s²)",
    "mean_jerk_cm_s3": "mean jerk (cm/s³)", "hellinger_speed": "Hellinger, speed hist. to original",
    "hellinger_accel": "Hellinger, accel. hist. to original",
}
PLOTS = ("distributions.png", "speed_histograms.png", "synchrony_lags.png")


# how the report names the smoothing of the model checks (quality dict "smooth")
SMOOTHING_NAMES = {True: "on", False: "off", "paper": "as the paper wrote it"}

def to_jsonable(x):
    """Arrays -> lists, numpy scalars -> Python, NaN/inf -> None (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _num(x, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    a = abs(x)
    if a != 0 and (a >= 1000 or a < 10 ** -digits):
        return f"{x:.3g}"
    return f"{x:.{digits}f}" if a < 10 else f"{x:.1f}"


def _ci(c: dict) -> str:
    """"mean [lo, hi]", or the mean alone when there is no interval (None or NaN bounds)."""
    lo, hi = c.get("lo"), c.get("hi")
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return _num(c.get("mean"))
    return f"{_num(c['mean'])} [{_num(lo)}, {_num(hi)}]"


def whole_table(result: dict) -> str:
    """Markdown table of the whole held-out stretches.

    Its measures are those first used on the plain-numpy HFCRBM written before this package
    to check the paper's claim (docs/design.md), so the two can be read side by side.
    """
    lines = []
    for w in result["whole"]:
        style = f", style {w['style']}" if w.get("style") else ""
        gen = (f", generated in {w['generation_style']}" if w.get("generation_style")
               and w["generation_style"] != w.get("style") else "")
        floor = f"; intensity clipped at {w['noise_floor_db']:.1f} dB" if w.get("noise_floor_db") is not None else ""
        lines.append(f"Held-out {w['recording']} from frame {w['start_frame']} ({w['seconds']:.1f} s{style}{gen}"
                     f"{floor}):\n")
        lines.append("| motion | r (best lag) | lag (s) | wrist-speed std (cm/s) | Hellinger speed | "
                     "Hellinger accel | mean accel (cm/s²) | mean jerk (cm/s³) | beat alignment |")
        lines.append("| --- " * 9 + "|")
        for c in result["conditions"]:
            m = w["conditions"][c]
            lines.append(f"| {LABELS[c]} | {_num(m['sync_r'])} | {_num(m['sync_lag_s'], 2)} | "
                         f"{_num(m['speed_std_cm_s'], 1)} | {_num(m['hellinger_speed'])} | "
                         f"{_num(m['hellinger_accel'])} | {_num(m['mean_accel_cm_s2'], 1)} | "
                         f"{_num(m['mean_jerk_cm_s3'], 1)} | {_num(m['beat_alignment'])} |")
        lines.append("")
    return "\n".join(lines)


def clip_table(result: dict) -> str:
    """Markdown table: metric rows, condition columns, mean [95 % bootstrap interval] over clips."""
    conds = result["conditions"]
    n = len(result["clips"])
    lines = [f"Over {n} clips of {result['config']['clip_s'][0]:g}–{result['config']['clip_s'][1]:g} s "
             "(mean [95 % bootstrap interval]):\n",
             "| metric | " + " | ".join(LABELS[c] for c in conds) + " |",
             "| --- " * (len(conds) + 1) + "|"]
    for m in METRIC_LABELS:
        lines.append(f"| {METRIC_LABELS[m]} | " + " | ".join(_ci(result["summary"][c][m]) for c in conds) + " |")
    sl = result["set_level"]
    lines.append("| Fréchet kinetic distance to original | " +
                 " | ".join(_ci(sl[c]["frechet_kinetic"]) for c in conds) + " |")
    lines.append("| diversity (mean pairwise, original-std units) | " +
                 " | ".join(_num(sl[c]["diversity"]) for c in conds) + " |")
    return "\n".join(lines) + "\n"


FIELD_LABELS = {"fid_k": "FID_k", "fid_g": "FID_g", "bc": "BC", "div_fgd": "diversity (FGD space)",
                "div_k": "Div_k", "l1_div": "L1 div (cm)"}


def _field_label(measure: str) -> str:
    return f"FGD ({measure[4:]})" if measure.startswith("fgd:") else FIELD_LABELS.get(measure, measure)


def _spread(summary: dict, name: str) -> str:
    """"median (lowest to highest)" of the person elsewhere, or "—"."""
    if not summary or name not in summary.get("median", {}):
        return "—"
    return f"{_num(summary['median'][name])} ({_num(summary['min'][name])} to {_num(summary['max'][name])})"


def field_table(result: dict) -> str:
    """Markdown tables of the field's measures (:mod:`.field`): per held-out take and over
    all of them, with today's r, wrist-speed std and Hellinger beside them."""
    f = result.get("field")
    if not f:
        return ""
    measures = f["measures"]
    head = ("| motion | " + " | ".join(_field_label(m) for m in measures)
            + " | r (best lag) | wrist-speed std (cm/s) | Hellinger speed |")
    rule = "| --- " * (len(measures) + 4) + "|"
    checks = ((result.get("model_checks") or {}).get("quality") or {}).get("takes") or []
    lines = []
    for k, t in enumerate(f["takes"]):
        style = f", style {t['style']}" if t.get("style") else ""
        onsets = f"; {t['onsets']} audio onsets" if t.get("onsets") is not None else ""
        lines += [f"Held-out {t['recording']} ({t['n_frames'] / result['config']['fps']:.1f} s{style}{onsets}), "
                  "each against the original motion of this speech:\n", head, rule]
        whole = result["whole"][k]["conditions"] if k < len(result.get("whole", [])) else {}
        for c, row in t["rows"].items():
            w = whole.get(c, {})
            name = LABELS[c] + (f" ({t['generation_style']})" if c == "generated" and t.get("generation_style") else "")
            lines.append(f"| {name} | " + " | ".join(_ci(row[m]) if m in row else "—" for m in measures)
                         + f" | {_num(w.get('sync_r'))} | {_num(w.get('speed_std_cm_s'), 1)} | "
                           f"{_num(w.get('hellinger_speed'))} |")
        e = t.get("elsewhere")
        if e:
            q = (checks[k]["reference"].get("elsewhere") if k < len(checks) else None) or {}
            lines.append(f"| the person elsewhere, with this speech: median of {e['windows']} windows (lowest to "
                         "highest) | " + " | ".join(_spread(e, m) for m in measures)
                         + f" | {_spread(q, 'r')} | {_spread(q, 'speed_std_cm_s')} | {_spread(q, 'hellinger_speed')} |")
            if "bc_own" in e.get("median", {}):
                lines.append("| the person elsewhere, with their own speech | "
                             + " | ".join(_spread(e, "bc_own") if m == "bc" else "" for m in measures)
                             + f" | {_spread(q, 'own_r')} | | |")
        nf = t.get("noise_floor")
        if nf:
            a, b = nf["seconds"]
            lines.append(f"| noise floor: the take's first {a:.1f} s against its last {b:.1f} s | "
                         + " | ".join(_ci(nf["rows"][m]) if m in nf["rows"] else "—" for m in measures) + " | | | |")
        lines.append("")
    if f.get("pooled"):
        lines += [f"All {len(f['takes'])} held-out takes together (FID_k, FID_g and Div_k z-scored by all the "
                  "training windows):\n", "| motion | " + " | ".join(_field_label(m) for m in measures) + " |",
                  "| --- " * (len(measures) + 1) + "|"]
        for c, row in f["pooled"].items():
            lines.append(f"| {LABELS[c]} | " + " | ".join(_ci(row[m]) if m in row else "—" for m in measures) + " |")
        lines.append("")
    encs = f.get("encoders") or {}
    if encs:
        lines.append("FGD encoders: " + "; ".join(
            f"{name}: SHA-256 {e['sha256'][:16]}…, seed {e['seed']}, {e['features']} features of "
            f"{e['window_s']:g} s windows, trained on {e['training_windows']} windows"
            + (f", saved in `{e['saved_as']}/`" if e.get("saved_as") else "") for name, e in encs.items()) + ".\n")
    for n in f.get("notes") or []:
        lines.append(f"- {n}")
    return "\n".join(lines) + "\n"


FIELD_DEFINITIONS = (
    "- The field's measures read the arm joints (shoulder, elbow, wrist of each side) with the arm channels on the "
    "neutral body, relative to the hips: the original and its arms on the neutral body are the same motion here. "
    "Windows of {window:g} s, one frame apart; intervals: percentile bootstrap ({n_boot} resamples) over blocks of "
    "the speech one window long, the same blocks for a motion and the original; BC's over the onsets.\n"
    "- FGD: Fréchet distance of the windows' features in an encoder trained on the corpus's training motion "
    "(a scikit-learn autoencoder of z-scored joint-position windows; its bottleneck is the feature).\n"
    "- FID_k / FID_g: Fréchet distances of AIST++'s kinetic features (per joint: mean horizontal and vertical "
    "squared speed, mean acceleration) and of 16 arm relations of its geometric features (shares of frames), "
    "z-scored by the training windows of the take's style.\n"
    "- BC: beat consistency as EMAGE's evaluation code: for each librosa onset of the speech, "
    "exp(−d²/2σ²) with d the distance to the nearest speed minimum of a joint (minima within ±0.23 s, where the "
    "joint moves at over 0.1 of its mean training speed), σ = {sigma:g} s, averaged over onsets and joints.\n"
    "- Diversity: mean distance between the windows' features in the first encoder's space; Div_k: the same of the "
    "z-scored kinetic features; L1 div: EMAGE's mean absolute deviation of the positions from the motion's mean "
    "pose, summed over coordinates (cm).\n"
    "- The person elsewhere: every window of the span's length, a second apart, in the person's other speech of the "
    "style, measured against the span as the generated motion is. Noise floor: the take's whole recording, first "
    "half against second half (diversities: the mean of the halves).\n")


def tests_table(result: dict) -> str:
    """Markdown table of the paired tests (a − b per clip)."""
    lines = ["| comparison | metric | mean a − b | p (paired t) | p (Wilcoxon) | Cohen's d_z |",
             "| --- | --- | --- | --- | --- | --- |"]
    for pair, per_metric in result["tests"].items():
        a, b = pair.split("_vs_")
        for m in ("sync_r", "beat_alignment", "hellinger_speed", "speed_std_cm_s", "mean_jerk_cm_s3"):
            t = per_metric[m]
            lines.append(f"| {LABELS[a]} vs {LABELS[b]} | {METRIC_LABELS[m]} | {_num(t['mean_diff'])} | "
                         f"{_num(t['p_t'], 4)} | {_num(t['p_wilcoxon'], 4)} | {_num(t['cohen_dz'], 2)} |")
    return "\n".join(lines) + "\n"


def format_table(result: dict) -> str:
    """The tables printed by ``gesturegen evaluate``."""
    text = whole_table(result) + "\n" + clip_table(result)
    if result.get("model_checks"):
        text += ("\n" + format_quality(result["model_checks"]["quality"]) + "\n\n"
                 + format_one_step(result["model_checks"]["one_step"]) + "\n")
    for name, q in (result.get("compare") or {}).items():
        text += f"\nBeside it, {name}:\n\n" + format_quality(q) + "\n"
    if result.get("field"):
        text += "\nMeasured as the field measures:\n\n" + field_table(result)
    return text


def markdown(result: dict) -> str:
    cfg = result["config"]
    parts = [
        "# gesturegen evaluation\n",
        f"Model: {cfg['model'] or 'none (baselines only)'}; {len(result['clips'])} clips of "
        f"{cfg['clip_s'][0]:g}–{cfg['clip_s'][1]:g} s, seed {cfg['seed']}, {cfg['fps']:g} fps, "
        f"wrists {', '.join(cfg['wrist_joints'])}, Gibbs steps {cfg['gibbs_steps']}, "
        f"correlation labels {cfg.get('correlation', 'sample')}.\n",
        "## Whole held-out speech\n", whole_table(result),
        "## Clips\n", clip_table(result),
        "## Paired tests\n", tests_table(result),
        "## Definitions\n",
        "- synchrony r: Pearson r of Praat intensity (dB) with the summed wrist speed, at the lag "
        f"within ±{cfg['sync_max_lag_s']:g} s that maximises r; a positive lag means the motion comes "
        "after the speech. The intensity is clipped at the held-out take's noise floor, the "
        f"{cfg.get('noise_floor_percentile', 2):g}th percentile of its frames above 0 dB (Praat floors digital "
        "silence at 0 dB), so that silent pauses do not make r a silence detector.\n"
        f"- beat alignment: BEAT's beat consistency (Liu et al. 2022), σ = {cfg['beat_sigma_s']:g} s; motion "
        f"beats = summed-wrist-speed minima with prominence ≥ {cfg['motion_beat_prominence_cm_s']:g} cm/s, "
        f"prosodic peaks = intensity maxima with prominence ≥ {cfg['prosody_peak_prominence_db']:g} dB.\n"
        "- Hellinger: distance of per-wrist speed (acceleration) histograms to the original's, 30 shared "
        "bins from 0 to the original's 99.5th percentile (GENEA 2020 numerical evaluation).\n"
        "- mean acceleration / jerk: averaged over frames and both wrists (GENEA); derivatives by "
        "central differences at the corpus fps.\n"
        f"- Fréchet kinetic distance: Fréchet distance between Gaussians of per-window "
        f"({cfg['kinetic_window_s']:g} s, hop {cfg['kinetic_hop_s']:g} s) means and stds of speed, "
        "acceleration and jerk per wrist, z-scored by the original's windows.\n"
        "- diversity: mean pairwise distance between clips' mean kinetic features, in units of the "
        "original's across-clip std.\n"
        "- Clips overlap within the held-out speech, so the intervals and p-values describe these "
        "clips, not independent recordings.\n",
    ]
    if result.get("model_checks"):
        checks = result["model_checks"]
        q = checks["quality"]
        parts += ["## Model checks\n",
                  f"Whole held-out speech, generated with seeds {', '.join(str(r['seed']) for r in q['seeds'])} "
                  f"(smoothing {SMOOTHING_NAMES.get(q['smooth'], 'on')}, {q['gibbs_steps']} Gibbs steps). "
                  "Outside range: share of arm feature values outside the training range of their channel; "
                  "max excess: the largest excursion beyond it, in % of that range; max accel: the largest "
                  "wrist acceleration over the training motion's largest at the same frame rate. Higher "
                  "wrist and wrist spread: the "
                  "medians of the higher wrist's height and of the wrists' horizontal distance, and in "
                  "brackets the Wasserstein-1 distance of each distribution to the original's (cm: the "
                  "mean distance a frame's value moves to turn one into the other).\n",
                  format_quality(q) + "\n",
                  "One-step prediction of the bottom CRBM (mean squared error per channel, normalised "
                  f"units, order {checks['one_step']['order']}): the CRBM's mean-field prediction against "
                  "repeating the last frame and a least-squares linear autoregressive model of the same "
                  "order; the last column is the CRBM's reconstruction of the true frame itself.\n",
                  format_one_step(checks["one_step"]) + "\n"]
    if result.get("field"):
        f = result["field"]
        parts += ["## Measured as the field measures\n", field_table(result),
                  FIELD_DEFINITIONS.format(window=f["window_s"], n_boot=f["n_boot"], sigma=f["sigma_s"])]
    for name, q in (result.get("compare") or {}).items():
        parts += [f"## Beside it: {name}\n",
                  "The same whole held-out speech and seeds, generated by this model (in each take's "
                  "style where it has it).\n", format_quality(q) + "\n"]
    if result.get("notes"):
        parts += ["## Notes\n", "".join(f"- {n}\n" for n in result["notes"])]
    parts += ["## Plots\n", "".join(f"- `{p}`\n" for p in PLOTS)]
    return "\n".join(parts)


def _plots(result: dict, folder) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = result["conditions"]
    names = [LABELS[c] for c in conds]
    metrics = list(METRIC_LABELS)
    fig, axes = plt.subplots(3, 3, figsize=(15, 12))
    for ax, m in zip(axes.ravel(), metrics):
        data = [np.asarray([v for v in result["per_clip"][c][m] if v is not None and np.isfinite(v)])
                for c in conds]
        ax.boxplot([d if d.size else np.array([np.nan]) for d in data], showmeans=True)
        ax.set_xticks(range(1, len(conds) + 1), names, rotation=30, ha="right", fontsize=8)
        ax.set_title(METRIC_LABELS[m], fontsize=10)
    fig.suptitle("Per-clip metrics by condition")
    fig.tight_layout()
    fig.savefig(folder / "distributions.png", dpi=80)
    plt.close(fig)

    w0 = result["whole"][0]
    edges = np.asarray(w0.get("speed_bin_edges_cm_s", result["config"]["speed_bin_edges_cm_s"]))
    centres = 0.5 * (edges[1:] + edges[:-1])
    for name, xlabel, ylabel, title, key_x, key_y in (
            ("speed_histograms.png", "wrist speed (cm/s; last bin open-ended)", "fraction of frames",
             f"Speed histograms, whole held-out {w0['recording']}", None, "_speed_hist"),
            ("synchrony_lags.png", "lag (s; + = motion after speech)",
             "Pearson r, intensity vs summed wrist speed", "Synchrony by lag", "_lags_s", "_r_per_lag")):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for c in conds:
            m = w0["conditions"][c]
            x = centres if key_x is None else np.asarray(m[key_x], dtype=float)
            y = np.asarray([np.nan if v is None else v for v in m[key_y]], dtype=float)
            ax.plot(x, y, marker="." if key_x is None else None, label=LABELS[c])
        if key_x is not None:
            ax.axvline(0.0, color="0.7", lw=0.8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(folder / name, dpi=80)
        plt.close(fig)


def write_report(result: dict, out_dir: str | os.PathLike, *, encoders: dict | None = None) -> None:
    """Write ``report.json``, ``report.md`` and the PNG plots into ``out_dir`` atomically
    (and ``encoders``, ``{folder name: MotionEncoder}``, as folders beside them)."""
    with atomic_dir(out_dir) as tmp:
        for name, enc in (encoders or {}).items():
            enc.save(tmp / name)
        (tmp / "report.json").write_text(json.dumps(to_jsonable(result), indent=1, allow_nan=False))
        (tmp / "report.md").write_text(markdown(to_jsonable(result)))
        _plots(to_jsonable(result), tmp)
