"""Benchmark: prosody of 60 s of 16 kHz speech, against a per-timestamp query loop.

Target: ``extract_prosody`` on 60 s of 16 kHz speech in under 0.5 s. The
comparison is the way older gesture code computes the same features: the same Praat
analyses, then one ``pitch.get_value_at_time(t)`` and one ``intensity.get_value(t)`` call per
frame time in a Python loop. Both are timed in the same run (best of ``repeats``) and
reported as a ratio; the two results are also compared, so the speed-up is for equal output.

Uses the first 60 s of the ZEGGS recording (in the data folder, ``$GESTUREGEN_DATA``) when it
is there, otherwise a seeded synthetic voiced signal.

    .venv/bin/python benchmarks/bench_prosody.py [--wav SPEECH.wav] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import parselmouth

from gesturegen._atomic import atomic_open
from gesturegen.audio.load import load_audio
from gesturegen.audio.prosody import ProsodyConfig, extract_prosody, sample_track
from gesturegen.defaults import data_dir

ZEGGS_WAV = data_dir() / "zeggs" / "067_Speech_2_x_1_0.wav"
LIMIT_S = 0.5


def _synthetic_speech(seconds: float, sr: int, seed: int = 0) -> np.ndarray:
    """Voiced pitch glides with harmonics, separated by pauses (about half voiced)."""
    rng = np.random.default_rng(seed)
    out, n_total = [], int(seconds * sr)
    while sum(len(p) for p in out) < n_total:
        n = int(rng.uniform(0.2, 0.6) * sr)
        f0 = np.linspace(rng.uniform(120, 250), rng.uniform(150, 320), n)
        phase = 2 * np.pi * np.cumsum(f0) / sr
        out.append(sum(0.2 / k * np.sin(k * phase) for k in (1, 2, 3, 4)))
        out.append(0.003 * rng.standard_normal(int(rng.uniform(0.1, 0.4) * sr)))
    return np.concatenate(out)[:n_total].astype(np.float32)


def _loop_prosody(samples: np.ndarray, sr: int, times: np.ndarray, config: ProsodyConfig,
                  step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The per-timestamp way: Praat analyses, then one query per frame time."""
    snd = parselmouth.Sound(samples.astype(np.float64), sampling_frequency=float(sr))
    pitch = snd.to_pitch(time_step=step_s, pitch_floor=config.pitch_floor_hz,
                         pitch_ceiling=config.pitch_ceiling_hz)
    intensity = snd.to_intensity(minimum_pitch=config.intensity_min_pitch_hz, time_step=step_s)
    f0 = np.empty(times.shape[0])
    db = np.empty(times.shape[0])
    for k, t in enumerate(times):
        f0[k] = pitch.get_value_at_time(t)
        db[k] = intensity.get_value(t, parselmouth.ValueInterpolation.LINEAR)
    return f0, db


def _sampling_only(samples: np.ndarray, sr: int, times: np.ndarray, config: ProsodyConfig,
                   step_s: float, repeats: int) -> tuple[float, float]:
    """Best times of the part that differs: vectorised sampling vs the query loop."""
    snd = parselmouth.Sound(samples.astype(np.float64), sampling_frequency=float(sr))
    pitch = snd.to_pitch(time_step=step_s, pitch_floor=config.pitch_floor_hz,
                         pitch_ceiling=config.pitch_ceiling_hz)
    intensity = snd.to_intensity(minimum_pitch=config.intensity_min_pitch_hz, time_step=step_s)

    def vectorised():
        f0 = pitch.selected_array["frequency"]
        sample_track(f0, x1_s=pitch.x1, dx_s=pitch.dx, times_s=times, defined=f0 > 0)
        sample_track(np.maximum(intensity.values[0], 0.0), x1_s=intensity.x1,
                     dx_s=intensity.dx, times_s=times, outside="edge")

    def loop():
        for t in times:
            pitch.get_value_at_time(t)
            intensity.get_value(t, parselmouth.ValueInterpolation.LINEAR)

    return _best_time(vectorised, repeats)[0], _best_time(loop, repeats)[0]


def _best_time(fn, repeats: int) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def run(*, wav: str | Path | None = None, seconds: float = 60.0, fps: float = 30.0,
        repeats: int = 5) -> dict:
    """Time ``extract_prosody`` and the per-timestamp loop on the same audio.

    Returns
    -------
    dict
        JSON-ready: ``time_s`` (ours, best of ``repeats``), ``loop_time_s``, ``ratio``
        (loop / ours), ``sampling_s`` / ``loop_sampling_s`` / ``sampling_ratio`` (the part
        that differs: taking values at the frame times once Praat has analysed), ``limit_s``,
        ``ok``, the audio used, and how far the loop's values are from ours (``max_abs_diff_hz``
        over frames both call voiced, ``voicing_agree``).
    """
    wav = ZEGGS_WAV if wav is None and ZEGGS_WAV.exists() else wav
    if wav is not None:
        samples, sr = load_audio(wav)
        source = f"{Path(wav).name}, first {seconds:g} s"
        samples = samples[: int(seconds * sr)]
    else:
        sr = 16000
        samples = _synthetic_speech(seconds, sr)
        source = f"synthetic voiced signal, {seconds:g} s (ZEGGS WAV not found)"
    config = ProsodyConfig()
    ours_s, prosody = _best_time(lambda: extract_prosody(samples, sr=sr, fps=fps, config=config),
                                 repeats)
    loop_s, (f0, db) = _best_time(lambda: _loop_prosody(samples, sr, prosody.times, config,
                                                        1.0 / fps), repeats)
    sample_s, loop_sample_s = _sampling_only(samples, sr, prosody.times, config, 1.0 / fps,
                                             repeats)
    loop_voiced = ~np.isnan(f0)
    both = loop_voiced & prosody.voiced
    return {
        "benchmark": "prosody",
        "audio": source,
        "duration_s": samples.shape[0] / sr,
        "sr": int(sr),
        "fps": fps,
        "n_frames": prosody.n_frames,
        "repeats": repeats,
        "time_s": ours_s,
        "loop_time_s": loop_s,
        "ratio": loop_s / ours_s,
        "sampling_s": sample_s,
        "loop_sampling_s": loop_sample_s,
        "sampling_ratio": loop_sample_s / sample_s,
        "limit_s": LIMIT_S,
        "ok": ours_s < LIMIT_S,
        "voiced_fraction": float(prosody.voiced.mean()),
        "voicing_agree": float(np.mean(loop_voiced == prosody.voiced)),
        "max_abs_diff_hz": float(np.max(np.abs(f0[both] - prosody.pitch_hz[both]), initial=0.0)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wav", default=None, help="speech to use (default: ZEGGS, else synthetic)")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", metavar="OUT.json", default=None, help="also write the result")
    args = parser.parse_args(argv)
    r = run(wav=args.wav, seconds=args.seconds, fps=args.fps, repeats=args.repeats)
    print(f"prosody of {r['duration_s']:.1f} s at {r['sr']} Hz -> {r['n_frames']} frames "
          f"({r['audio']}), best of {r['repeats']}:")
    print(f"  extract_prosody (vectorised sampling) {r['time_s'] * 1e3:8.1f} ms   "
          f"limit {r['limit_s'] * 1e3:.0f} ms: {'ok' if r['ok'] else 'TOO SLOW'}")
    print(f"  per-timestamp get_value loop          {r['loop_time_s'] * 1e3:8.1f} ms   "
          f"ratio loop / ours = {r['ratio']:.2f}")
    print(f"  sampling at the frame times only:     {r['sampling_s'] * 1e3:8.2f} ms vectorised, "
          f"{r['loop_sampling_s'] * 1e3:.2f} ms loop, ratio {r['sampling_ratio']:.1f}")
    print(f"  same values: voicing agrees on {100 * r['voicing_agree']:.1f} % of frames, "
          f"max |pitch difference| {r['max_abs_diff_hz']:.2e} Hz")
    if args.json:
        with atomic_open(args.json) as f:
            json.dump(r, f, indent=2)
    return 0 if r["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
