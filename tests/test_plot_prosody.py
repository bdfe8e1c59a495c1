"""plot-prosody: a PNG of the right size that is not blank, wrist speed with a known answer."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf
from matplotlib.image import imread

from gesturegen import ConfigError, Motion, Skeleton
from gesturegen.cli import main
from gesturegen.motion.bvh import read_bvh, write_bvh
from gesturegen.render.plot import find_wrists, plot_hands, plot_prosody, wrist_speed_track

SR = 16000


def _speech_wav(path, rng: np.random.Generator, duration_s: float = 2.0):
    n = int(duration_s * SR)
    f0 = np.linspace(180.0, 260.0, n)
    x = 0.3 * np.sin(2 * np.pi * np.cumsum(f0) / SR) * (np.sin(np.pi * np.arange(n) / (0.5 * SR)) > 0)
    x = x + 0.01 * rng.standard_normal(n)
    sf.write(path, x, SR, subtype="PCM_16")
    return path


def _spinning_arms(*, radius_cm: float, deg_per_s: float, fps: float = 30.0,
                   n_frames: int = 60) -> Motion:
    """A root turning about Y at a constant rate, with both 'hands' at radius_cm from it."""
    skeleton = Skeleton(
        names=["Hips", "RightHand", "RightHandThumb1", "LeftHand"],     # depth-first, as BVH
        parents=np.array([-1, 0, 1, 0]),
        offsets=np.array([[0, 0, 0], [radius_cm, 0, 0], [3.0, 0, 0], [-radius_cm, 0, 0]], float),
        channels=[("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
                  ("Zrotation", "Yrotation", "Xrotation"), ("Zrotation", "Yrotation", "Xrotation"),
                  ("Zrotation", "Yrotation", "Xrotation")],
    )
    values = np.zeros((n_frames, skeleton.n_channels))
    values[:, 1] = 100.0                                        # root height, cm
    values[:, 4] = deg_per_s * np.arange(n_frames) / fps       # Yrotation of the root
    return Motion(skeleton, values, 1.0 / fps)


def _check_png(path, *, width_px: int, height_px: int):
    img = imread(path)
    assert img.shape[:2] == (height_px, width_px)
    gray = img[..., :3].mean(axis=-1)
    assert gray.std() > 0.05                       # not a blank canvas
    assert np.mean(gray < 0.9) > 0.01              # something is drawn on the white


def test_wrist_speed_known_answer():
    # Circular motion: speed = r * omega for each hand, summed over both.
    motion = _spinning_arms(radius_cm=50.0, deg_per_s=90.0)
    times, speed = wrist_speed_track(motion)
    assert find_wrists(motion.skeleton) == [1, 3]              # not the thumb
    np.testing.assert_allclose(times, np.arange(60) / 30.0)
    expected = 2 * 50.0 * np.deg2rad(90.0)
    # Central differences shorten the arc by sinc(dtheta): 0.04 % here; one-sided at the ends.
    np.testing.assert_allclose(speed, expected, rtol=0.003)


def test_wrist_pattern_errors():
    motion = _spinning_arms(radius_cm=10.0, deg_per_s=10.0)
    with pytest.raises(ConfigError, match="no joint name matches"):
        wrist_speed_track(motion, pattern="Wrist_.*")
    with pytest.raises(ConfigError, match="not a regular expression"):
        wrist_speed_track(motion, pattern="(")
    assert find_wrists(motion.skeleton, pattern="RightHand") == [1]


def test_plot_function_without_motion(tmp_path, rng):
    wav = _speech_wav(tmp_path / "speech.wav", rng)
    out = plot_prosody(wav, tmp_path / "p.png", width_px=800, height_px=500)
    _check_png(out, width_px=800, height_px=500)


def test_plot_function_with_motion_is_taller(tmp_path, rng):
    wav = _speech_wav(tmp_path / "speech.wav", rng)
    motion = _spinning_arms(radius_cm=40.0, deg_per_s=120.0)
    out = plot_prosody(wav, tmp_path / "pm.png", motion=motion)
    _check_png(out, width_px=1200, height_px=900)             # 3 panels of 300 px


def test_cli_writes_png(tmp_path, rng, capsys):
    wav = _speech_wav(tmp_path / "speech.wav", rng)
    out = tmp_path / "prosody.png"
    assert main(["plot-prosody", str(wav), "-o", str(out), "--width", "900"]) == 0
    _check_png(out, width_px=900, height_px=600)
    assert not [p for p in tmp_path.iterdir() if ".part" in p.name]   # no temporary left


def test_cli_with_bvh(tmp_path, rng):
    wav = _speech_wav(tmp_path / "speech.wav", rng)
    motion_path = tmp_path / "arms.bvh"
    write_bvh(motion_path, _spinning_arms(radius_cm=40.0, deg_per_s=120.0))
    out = tmp_path / "with_motion.png"
    assert main(["plot-prosody", str(wav), "--bvh", str(motion_path), "-o", str(out)]) == 0
    _check_png(out, width_px=1200, height_px=900)


@pytest.mark.parametrize("args,match", [
    (["-o", "{tmp}/p.jpg"], "only PNG"),
    (["-o", "{tmp}/p.png", "--wrist-pattern", "Nope", "--bvh", "{tmp}/arms.bvh"], "no joint name"),
    (["-o", "{tmp}/no_such_folder/p.png"], "does not exist"),
    (["-o", "{tmp}/p.png", "--pitch-floor", "700"], "above"),
])
def test_cli_errors_are_one_line_and_leave_no_output(tmp_path, rng, capsys, args, match):
    wav = _speech_wav(tmp_path / "speech.wav", rng)
    if "--bvh" in args:
            write_bvh(tmp_path / "arms.bvh", _spinning_arms(radius_cm=40.0, deg_per_s=120.0))
    argv = ["plot-prosody", str(wav)] + [a.format(tmp=tmp_path) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and match in err[0]
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "p.jpg").exists()


def test_failure_keeps_existing_output(tmp_path):
    short = tmp_path / "short.wav"
    sf.write(short, np.zeros(100), SR)                          # too short for Praat
    out = tmp_path / "prosody.png"
    out.write_bytes(b"old picture")
    assert main(["plot-prosody", str(short), "-o", str(out)]) == 2
    assert out.read_bytes() == b"old picture"


def test_real_zeggs_with_motion(tmp_path, zeggs_wav, zeggs_bvh):
    motion = read_bvh(zeggs_bvh)
    times, speed = wrist_speed_track(motion)                          # RightHand + LeftHand
    assert speed.shape == (2065,)
    # the original motion's summed wrist speed has a std of ~118 cm/s on the held-out 20 s
    # (docs/design.md); over the whole clip it must be of that order, and never negative.
    assert speed.min() >= 0 and 50 < speed.std() < 250
    out = plot_prosody(zeggs_wav, tmp_path / "zeggs.png", motion=motion)
    _check_png(out, width_px=1200, height_px=900)


def test_pauses_are_shaded(tmp_path, rng):
    wav = _speech_wav(tmp_path / "speech.wav", rng)
    motion = _spinning_arms(radius_cm=40.0, deg_per_s=120.0)
    plain = plot_prosody(wav, tmp_path / "plain.png", motion=motion)
    pauses = np.zeros(motion.n_frames, dtype=bool)
    pauses[20:40] = True                                      # a third of the time, in grey
    shaded = plot_prosody(wav, tmp_path / "shaded.png", motion=motion, pauses=pauses)
    _check_png(shaded, width_px=1200, height_px=900)
    grey = [np.mean(np.all(np.abs(imread(p)[..., :3] - 0.85) < 0.02, axis=-1)) for p in (plain, shaded)]
    assert grey[1] > grey[0] + 0.1                            # the grey band covers a share of the panels


def test_hands_plot(tmp_path, rng):
    runs = [(f"seed {k}", 100 + 10 * rng.standard_normal(300), 50 + 5 * rng.standard_normal(300), 0.01 * k)
            for k in range(3)]
    reference = {"percentiles": [5, 25, 50, 75, 95], "higher_wrist_height": [90, 95, 105, 115, 130],
                 "wrist_spread": [35, 42, 48, 58, 80], "above_head_share": 0.006}
    out = plot_hands(runs, tmp_path / "hands.png", reference=reference, rest_height=107.0, width_px=1000)
    _check_png(out, width_px=1000, height_px=450)
    with pytest.raises(ConfigError, match="at least one"):
        plot_hands([], tmp_path / "none.png")
    with pytest.raises(ConfigError, match="only PNG"):
        plot_hands(runs, tmp_path / "hands.jpg")
    assert not (tmp_path / "none.png").exists() and not (tmp_path / "hands.jpg").exists()
