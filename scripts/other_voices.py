"""Measure a model on voices it did not learn from, on its held-out takes, and in silence.

    .venv/bin/python scripts/other_voices.py [--model MODEL_DIR] [--data DATA_DIR]
                                             [--seeds 0 1 2 3 4] [-o report.md]

Every figure at the model frame rate, five generation seeds, the default generation (the
prosody-matched correlation draw, retiming and rest, smoothing):

* **Other speakers** (BEAT2 ``2_scott_0_2_2``, ``2_scott_0_1_1``; ``examples/hello.wav``):
  synchrony r (Praat intensity clipped at the recording's noise floor against summed wrist
  speed, best lag within ±0.5 s) of the generated motion, against the same r for **mismatched
  real motion**: the ZEGGS person's motion of the held-out takes and their training parts,
  five stretches of the speech's length, the mean of their r. For ``2_scott_0_1_1`` the
  person's own motion exists as SMPL-X rotations without bone lengths: there r is taken on
  the summed **angular speed of the arm joints** (collars, shoulders, elbows, wrists; rad/s),
  scale-free, for the person and for the generated motion alike.
* **Pauses**: frames below 45 dB (the ZEGGS measure) and, for recordings with a noise floor,
  the relative pauses of ``gesturegen evaluate-speech`` (20 dB under the speech level, at
  least 0.3 s): wrist speed in pauses over that in speech, and the share of pauses longer
  than 1.5 s in which the arms come to rest (summed wrist speed under 20 cm/s later than 1 s
  in). On the held-out ZEGGS spans beside the person's own, there and in the same take before
  the span (the speech the model learned from).
* **Hand height and spread**: the share of frames with a wrist above the head joint, the
  median height of the higher wrist and the median horizontal distance of the wrists; on the
  held-out spans beside the person's, for the other speakers beside the model's training motion.
* **Silence**: 5 s of digital silence put into the BEAT2 speech at 30 s, and a file of 5 s of
  silence alone: the share of the frames from 1.5 s into the silence to 0.4 s before its end
  (when the arms leave rest for the next words) at rest, i.e. summed wrist speed under
  20 cm/s and the higher wrist under 115 cm.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SEEDS = (0, 1, 2, 3, 4)
HOLDOUT_S = 20.0
SILENCE_AT_S, SILENCE_S = 30.0, 5.0
REST_WITHIN_S, LEAVE_BEFORE_S = 1.5, 0.4
REST_HEIGHT_CM = 115.0
N_MISMATCHED = 5
# SMPL-X joint indices of the arms (DATA.md): left/right collar, shoulder, elbow, wrist
SMPLX_ARMS = (13, 14, 16, 17, 18, 19, 20, 21)


def _intensity(model, x, sr):
    from gesturegen.audio.prosody import extract_prosody
    from gesturegen.generation.generate import model_prosody_config

    p = extract_prosody(x, sr=sr, fps=model.fps, config=model_prosody_config(model))
    return p


def _r(intensity_db, speed, fps):
    from gesturegen.evaluation.metrics import lagged_correlation, noise_floor_clip

    n = min(len(intensity_db), len(speed))
    return lagged_correlation(noise_floor_clip(intensity_db[:n]), speed[:n], fps=fps)["r"]


def _wrists(model, motion):
    from gesturegen.motion.kinematics import joint_positions

    return joint_positions(motion.skeleton, motion.values, list(model.wrist_joints))


def _head(motion):
    from gesturegen.motion.kinematics import joint_positions

    return joint_positions(motion.skeleton, motion.values, ["Head"])[:, 0]


def _angular_speed_euler(motion, joints) -> np.ndarray:
    """Summed angular speed (rad/s) of the named joints' local rotations, from Euler channels."""
    from gesturegen.motion.rotations import euler_to_quaternion

    sk = motion.skeleton
    total = np.zeros(motion.n_frames - 1)
    for name in joints:
        j = sk.index(name)
        chans = sk.channels[j]
        cols = [sk.channel_offsets[j] + c for c, ch in enumerate(chans) if ch.endswith("rotation")]
        order = "".join(chans[c][0] for c, ch in enumerate(chans) if ch.endswith("rotation"))
        q = euler_to_quaternion(motion.values[:, cols], order)
        total += _quaternion_steps(q) * motion.fps
    return total


def _quaternion_steps(q: np.ndarray) -> np.ndarray:
    dot = np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(max=1.0)
    return 2.0 * np.arccos(dot)


def _angular_speed_axis_angle(aa: np.ndarray, fps: float) -> np.ndarray:
    """Summed angular speed (rad/s) of axis-angle rotations (F, J, 3)."""
    from gesturegen.motion.rotations import exp_map_to_quaternion

    q = exp_map_to_quaternion(aa)
    return np.sum([_quaternion_steps(q[:, j]) for j in range(q.shape[1])], axis=0) * fps


def _rest_frames(model, wrists, fps):
    from gesturegen.evaluation.behaviour import REST_SPEED_CM_S, summed_speed

    s = summed_speed(wrists, fps=fps)
    return (s < REST_SPEED_CM_S) & (wrists[:, :, 1].max(axis=1) < REST_HEIGHT_CM)


def _behaviour(model, motion, pros, fps, pause):
    from gesturegen.evaluation import behaviour as B

    w = _wrists(model, motion)
    n = min(w.shape[0], pause.size)
    w, pause = w[:n], pause[:n]
    share, count = B.pauses_coming_to_rest(w, pause, fps=fps)
    return {"pause_ratio": B.pause_speed_ratio(w, pause, fps=fps), "to_rest": share, "long_pauses": count,
            "above_head": B.above_head_share(w, _head(motion)[:n]),
            "height": float(np.median(w[:, :, 1].max(axis=1))), "spread": float(np.median(B.wrist_spread(w)))}


def _fmt(x, spec=".2f"):
    return "n/a" if x is None or not np.isfinite(x) else format(x, spec)


def _mean(rows, key):
    v = np.array([r[key] for r in rows], dtype=np.float64)
    return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")


def main(argv=None) -> int:
    import gesturegen as gg
    from gesturegen.audio.load import load_audio
    from gesturegen.data.resample import resample_motion
    from gesturegen.defaults import data_dir
    from gesturegen.evaluation.behaviour import PAUSE_DB
    from gesturegen.evaluation.speech_only import pause_frames
    from gesturegen.motion.bvh import read_bvh

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=None, help="model folder (default: the shipped model)")
    ap.add_argument("--data", type=Path, default=data_dir(),
                    help="the data folder (default: $GESTUREGEN_DATA, now %(default)s)")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("-o", "--output", type=Path, default=None, help="also write the report here")
    args = ap.parse_args(argv)
    model = gg.GestureModel.load(args.model or gg.default_model_path())
    fps = model.fps
    lines = [f"model: {args.model or 'shipped default'} ({fps:g} fps), seeds {args.seeds}", ""]

    def gen(x, sr, seed, style=None):
        style = style if style in model.styles else None      # a model of other styles: its default
        return gg.generate(model, x, sr=sr, seed=seed, fps=fps, style=style)

    # ZEGGS: the person's motion at the model rate, its held-out spans and its mismatched stretches
    zeggs = {"067": (args.data / "zeggs" / "067_Speech_2_x_1_0", "Speech"),
             "001": (args.data / "zeggs-more" / "001_Neutral_0_x_1_0", "Neutral")}
    person, held, before = {}, {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for take, (stem, style) in zeggs.items():
            m = resample_motion(read_bvh(stem.with_suffix(".bvh")), fps=fps)
            x, sr = load_audio(stem.with_suffix(".wav"))
            person[take] = m
            n_hold = int(round(HOLDOUT_S * fps))
            a = m.n_frames - n_hold
            held[take] = (m.with_values(m.values[a:]), x[int(round(a / fps * sr)):], sr, style)
            before[take] = (m.with_values(m.values[:a]), x[:int(round(a / fps * sr))], sr)

    def mismatched_r(pros, n):
        """Mean r of five stretches of the ZEGGS person's motion against this speech."""
        from gesturegen.evaluation.metrics import summed_wrist_speed

        rs = []
        for m in person.values():
            s = summed_wrist_speed(_wrists(model, m), fps=fps)
            for k in range(N_MISMATCHED):
                a = int(k * max(0, s.size - n) / max(1, N_MISMATCHED - 1))
                piece = s[a:a + n]
                if piece.size >= n // 2:
                    rs.append(_r(pros.intensity_db, piece, fps))
        return float(np.mean(rs))

    # -------------------------------------------------------------- other speakers
    lines += ["## Other speakers", "",
              "| speech | s | r generated, per seed | mean | r mismatched real motion | pause/speech speed "
              "(45 dB) | (relative pauses) | long pauses to rest | wrist above head | higher wrist cm | "
              "wrist spread cm |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    voices = [args.data / "beat2" / "2_scott_0_2_2.wav", args.data / "beat2" / "2_scott_0_1_1.wav",
              REPO / "examples" / "hello.wav"]
    from gesturegen.evaluation.metrics import summed_wrist_speed

    for path in voices:
        if not path.is_file():
            lines.append(f"| {path.name} | missing | | | | | | | | | |")
            continue
        x, sr = load_audio(path)
        pros = _intensity(model, x, sr)
        quiet45 = pros.intensity_db < PAUSE_DB
        rel = pause_frames(pros.pitch_hz, pros.intensity_db, fps=fps)
        rows, rels = [], []
        for seed in args.seeds:
            m = gen(x, sr, seed)
            w = _wrists(model, m)
            row = _behaviour(model, m, pros, fps, quiet45)
            row["r"] = _r(pros.intensity_db, summed_wrist_speed(w, fps=fps), fps)
            rows.append(row)
            rels.append(_behaviour(model, m, pros, fps, rel))
        mism = mismatched_r(pros, pros.n_frames)
        lines.append(f"| {path.name} | {x.size / sr:.1f} | {' / '.join(_fmt(r['r']) for r in rows)} | "
                     f"{_fmt(_mean(rows, 'r'))} | {_fmt(mism)} | {_fmt(_mean(rows, 'pause_ratio'))} | "
                     f"{_fmt(_mean(rels, 'pause_ratio'))} | {_fmt(100 * _mean(rels, 'to_rest'), '.0f')} % of "
                     f"{rels[0]['long_pauses']} | {_fmt(100 * _mean(rows, 'above_head'), '.1f')} % | "
                     f"{_fmt(_mean(rows, 'height'), '.0f')} | {_fmt(_mean(rows, 'spread'), '.0f')} |")
    ref, kept_from = model.motion_reference(model.default_style)    # the style the other voices are made in
    if ref:
        mid = ref["percentiles"].index(50)
        lines.append(f"| {kept_from} | | | | | | | | {100 * ref['above_head_share']:.1f} % | "
                     f"{ref['higher_wrist_height'][mid]:.0f} | {ref['wrist_spread'][mid]:.0f} |")

    # BEAT2 0_1_1: the person's own motion, on angular speed
    npz = args.data / "beat2" / "2_scott_0_1_1.npz"
    if npz.is_file():
        d = np.load(npz, allow_pickle=False)
        src_fps = float(d["mocap_frame_rate"])
        step = int(round(src_fps / fps))
        aa = d["poses"].reshape(d["poses"].shape[0], -1, 3)[::step][:, list(SMPLX_ARMS)]
        x, sr = load_audio(npz.with_suffix(".wav"))
        pros = _intensity(model, x, sr)
        own = _r(pros.intensity_db[1:], _angular_speed_axis_angle(aa, fps), fps)
        arms = ["RightShoulder", "RightArm", "RightForeArm", "RightHand",
                "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"]
        gen_r = [_r(pros.intensity_db[1:], _angular_speed_euler(gen(x, sr, s), arms), fps) for s in args.seeds]
        lines += ["", f"2_scott_0_1_1 on the arms' summed angular speed (rad/s; SMPL-X has no bone lengths "
                      f"here): the person r {own:.2f}; generated {' / '.join(_fmt(r) for r in gen_r)} "
                      f"(mean {np.mean(gen_r):.2f})."]

    # -------------------------------------------------------------- held-out ZEGGS spans
    lines += ["", "## Held-out ZEGGS spans (last 20 s), beside the person", "",
              "| take | motion | r | pause/speech speed (45 dB) | long pauses to rest | wrist above head | "
              "higher wrist cm | wrist spread cm |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for take, (m_real, x, sr, style) in held.items():
        pros = _intensity(model, x, sr)
        quiet = pros.intensity_db < PAUSE_DB
        real = _behaviour(model, m_real, pros, fps, quiet)
        real["r"] = _r(pros.intensity_db, summed_wrist_speed(_wrists(model, m_real), fps=fps), fps)
        rows = []
        for seed in args.seeds:
            m = gen(x, sr, seed, style=style)
            row = _behaviour(model, m, pros, fps, quiet)
            row["r"] = _r(pros.intensity_db, summed_wrist_speed(_wrists(model, m), fps=fps), fps)
            rows.append(row)
        # the same person before the held-out span (the speech the model learned from): how far
        # the span's own figures are from the take's
        m_before, x_before, sr_before = before[take]
        pros_before = _intensity(model, x_before, sr_before)
        usual = _behaviour(model, m_before, pros_before, fps, pros_before.intensity_db < PAUSE_DB)
        usual["r"] = _r(pros_before.intensity_db, summed_wrist_speed(_wrists(model, m_before), fps=fps), fps)
        lines.append(f"| {take} | the person, before the span ({m_before.n_frames / fps:.0f} s) | {_fmt(usual['r'])} | "
                     f"{_fmt(usual['pause_ratio'], '.3f')} | {_fmt(100 * usual['to_rest'], '.0f')} % of "
                     f"{usual['long_pauses']} | {_fmt(100 * usual['above_head'], '.1f')} % | "
                     f"{_fmt(usual['height'], '.0f')} | {_fmt(usual['spread'], '.0f')} |")
        # three decimals: the bar is within 25 % of the person's ratio, and 0.32 x 1.25 is 0.40
        lines.append(f"| {take} | the person | {_fmt(real['r'])} | {_fmt(real['pause_ratio'], '.3f')} | "
                     f"{_fmt(100 * real['to_rest'], '.0f')} % of {real['long_pauses']} | "
                     f"{_fmt(100 * real['above_head'], '.1f')} % | {_fmt(real['height'], '.0f')} | "
                     f"{_fmt(real['spread'], '.0f')} |")
        lines.append(f"| {take} | generated ({style}) | {' / '.join(_fmt(r['r']) for r in rows)} | "
                     f"{' / '.join(_fmt(r['pause_ratio'], '.3f') for r in rows)} | "
                     f"{' / '.join(_fmt(100 * r['to_rest'], '.0f') for r in rows)} % | "
                     f"{_fmt(100 * _mean(rows, 'above_head'), '.1f')} % | "
                     f"{' / '.join(_fmt(r['height'], '.0f') for r in rows)} | "
                     f"{' / '.join(_fmt(r['spread'], '.0f') for r in rows)} |")

    # -------------------------------------------------------------- silence
    lines += ["", "## Silence", ""]
    beat = args.data / "beat2" / "2_scott_0_2_2.wav"
    cases = []
    if beat.is_file():
        x, sr = load_audio(beat)
        at = int(SILENCE_AT_S * sr)
        cases.append(("5 s of silence inside BEAT2 2_scott_0_2_2 at 30 s",
                      np.concatenate([x[:at], np.zeros(int(SILENCE_S * sr), np.float32), x[at:]]), sr,
                      SILENCE_AT_S))
    cases.append(("a file of 5 s of silence", np.zeros(int(SILENCE_S * 16000), np.float32), 16000, 0.0))
    for name, x, sr, t0 in cases:
        shares, heights = [], []
        for seed in args.seeds:
            m = gen(x, sr, seed)
            w = _wrists(model, m)
            rest = _rest_frames(model, w, fps)
            a = int(round((t0 + REST_WITHIN_S) * fps))
            b = int(round((t0 + SILENCE_S - (LEAVE_BEFORE_S if t0 > 0 else 0.0)) * fps))
            shares.append(float(rest[a:b].mean()))
            heights.append(float(np.median(w[a:b, :, 1].max(axis=1))))
        lines.append(f"- {name}: frames at rest from 1.5 s in {' / '.join(f'{100 * s:.0f} %' for s in shares)} "
                     f"(per seed); median higher wrist {np.median(heights):.0f} cm")
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    if args.output is not None:
        args.output.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
