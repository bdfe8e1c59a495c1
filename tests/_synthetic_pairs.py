"""A tiny synthetic speech + motion pair (skeleton with two arms, tone bursts while the
arms are raised), shared by the corpus-preparation and generation tests."""

from __future__ import annotations

import numpy as np
import soundfile as sf

SRC_FPS = 60.0
DURATION_S = 12.0
SR = 16000
ROT = "Zrotation Yrotation Xrotation"
# (name, parent, offset); arms hang down at rest: hand at y = 90, shoulder at y = 140
JOINTS = [
    ("Hips", None, (0, 100, 0)), ("Spine", "Hips", (0, 10, 0)),
    ("RightShoulder", "Spine", (-5, 30, 0)), ("RightArm", "RightShoulder", (-10, 0, 0)),
    ("RightForeArm", "RightArm", (0, -25, 0)), ("RightHand", "RightForeArm", (0, -25, 0)),
    ("LeftShoulder", "Spine", (5, 30, 0)), ("LeftArm", "LeftShoulder", (10, 0, 0)),
    ("LeftForeArm", "LeftArm", (0, -25, 0)), ("LeftHand", "LeftForeArm", (0, -25, 0)),
    ("Head", "Spine", (0, 40, 0)),
]
N_CHANNELS = 6 + 3 * (len(JOINTS) - 1)
# gesture stretches (s): raised arm; the 1-s one is too short to keep
GESTURES = [(1.0, 4.5), (6.0, 7.0), (8.0, 11.0)]


def _col(joint: str, channel: str) -> int:
    """File column of a joint's rotation channel (the root has 3 position channels first)."""
    i = [j[0] for j in JOINTS].index(joint)
    return (3 if i == 0 else 6 + 3 * (i - 1)) + ROT.split().index(channel)


def _bvh_text(values: np.ndarray, fps: float) -> str:
    lines = ["HIERARCHY"]
    children = {j[0]: [c[0] for c in JOINTS if c[1] == j[0]] for j in JOINTS}

    def emit(name, d):
        off = dict((j[0], j[2]) for j in JOINTS)[name]
        ind = "\t" * d
        lines.append(f"{ind}{'ROOT' if d == 0 else 'JOINT'} {name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET {off[0]:.4f} {off[1]:.4f} {off[2]:.4f}")
        lines.append(f"{ind}\tCHANNELS " + ("6 Xposition Yposition Zposition " if d == 0 else "3 ") + ROT)
        if children[name]:
            for c in children[name]:
                emit(c, d + 1)
        else:
            lines.append(f"{ind}\tEnd Site\n{ind}\t{{\n{ind}\t\tOFFSET 0 -5 0\n{ind}\t}}")
        lines.append(f"{ind}}}")

    emit("Hips", 0)
    lines += ["MOTION", f"Frames: {values.shape[0]}", f"Frame Time: {1.0 / fps:.7f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in values]
    return "\n".join(lines) + "\n"


def _raise_profile(t: np.ndarray, spans) -> np.ndarray:
    """0 at rest, 1 during a gesture, with 0.25 s raised-cosine ramps."""
    out = np.zeros_like(t)
    ramp = 0.25
    for a, b in spans:
        up = np.clip((t - a) / ramp, 0, 1)
        down = np.clip((b - t) / ramp, 0, 1)
        out = np.maximum(out, 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down)))
    return out


def _motion_values(seed: int, *, duration_s=DURATION_S, fps=SRC_FPS, spans=GESTURES,
                   tail_s=0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * fps))) / fps
    v = np.zeros((t.size, N_CHANNELS))
    v[:, 0:3] = [1.0, 100.0, 2.0]                                # root translation constant
    lift = _raise_profile(t, spans)
    for joint, _, _ in JOINTS[2:10]:                             # every arm channel moves a little
        for ch in ROT.split():
            v[:, _col(joint, ch)] = 2 * np.sin(2 * np.pi * rng.uniform(0.3, 2) * t + rng.uniform(0, 6))
    wiggle = 8 * np.sin(2 * np.pi * 1.5 * t + rng.uniform(0, 6))
    v[:, _col("RightArm", "Zrotation")] = -(120 * lift + lift * wiggle)       # raise to the side
    v[:, _col("LeftArm", "Zrotation")] = 100 * lift + lift * wiggle
    v[:, _col("RightForeArm", "Xrotation")] = 20 * lift * np.sin(2 * np.pi * 2.0 * t)
    v[:, _col("LeftForeArm", "Yrotation")] = 10 * np.sin(2 * np.pi * 0.7 * t)
    v[:, _col("LeftHand", "Xrotation")] = 5 * lift
    # RightHand.Yrotation stays exactly 0 -> dropped; RightHand.Zrotation is tiny -> dropped
    v[:, _col("RightHand", "Yrotation")] = 0.0
    v[:, _col("RightHand", "Zrotation")] = 1e-8
    v[:, _col("Spine", "Xrotation")] = 3.0                       # non-arm, constant
    # LeftHand.Zrotation oscillates around 180: the file wraps it to (-180, 180]
    v[:, _col("LeftHand", "Zrotation")] = (175 + 12 * np.sin(2 * np.pi * 0.8 * t) + 180) % 360 - 180
    tail = t >= duration_s - tail_s                               # wild motion at the very end
    v[tail, 6:] += 60 * np.sin(2 * np.pi * 3 * t[tail])[:, None]
    return v


def _tone_bursts(spans, *, duration_s=DURATION_S, f0_hz=200.0) -> np.ndarray:
    t = np.arange(int(round(duration_s * SR))) / SR
    env = _raise_profile(t, spans)
    return (0.3 * env * np.sin(2 * np.pi * f0_hz * t)).astype(np.float32)


def _write_pair(folder, stem, *, seed=0, audio_s=DURATION_S, fps=SRC_FPS, suffix=".wav", tail_s=0.0):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{stem}.bvh").write_text(_bvh_text(_motion_values(seed, fps=fps, tail_s=tail_s), fps))
    spans = GESTURES + ([(audio_s - tail_s, audio_s)] if tail_s else [])
    sf.write(folder / f"{stem}{suffix}", _tone_bursts(spans, duration_s=audio_s), SR)
    return folder / f"{stem}.bvh"


SPEECH_TAKE, NEUTRAL_TAKE = "067_Speech_2_x_1_0", "001_Neutral_0_x_1_0"


def two_style_pairs(root):
    """Two synthetic takes named as ZEGGS names them, one per style, in ``root / "speech"``
    (Speech, seed 1) and ``root / "neutral"`` (Neutral, seed 2); returns ``root``."""
    _write_pair(root / "speech", SPEECH_TAKE, seed=1)
    _write_pair(root / "neutral", NEUTRAL_TAKE, seed=2)
    return root


def quiet_build(*args, **kw):
    """``build_corpus`` without progress bars or the warnings about skipped files."""
    import warnings

    from gesturegen.data.prepare import PrepareWarning, build_corpus

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PrepareWarning)
        return build_corpus(*args, progress=False, **kw)


def trained_pair_model(root):
    """A tiny model trained on two synthetic recordings (seeds 1 and 2) under ``root``, with a
    rest pose: ``(corpus, model)``, the model loaded from ``root / "model"`` (its ``folder``)."""
    import warnings

    from _models_synthetic import tiny_config

    from gesturegen.data.prepare import prepare
    from gesturegen.models import GestureModel, train

    _write_pair(root / "data", "take1", seed=1)
    _write_pair(root / "data", "take2", seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        corpus = prepare(root / "data", root / "corpus", progress=False)
    cfg = tiny_config(crbm__epochs=150, fcrbm__epochs=100, crbm__learning_rate=1e-2, fcrbm__learning_rate=1e-2)
    train(corpus, cfg, seed=0, progress=False).save(root / "model")
    model = GestureModel.load(root / "model")
    model.folder = root / "model"
    return corpus, model
