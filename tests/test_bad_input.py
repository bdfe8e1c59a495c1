"""Bad input, tried systematically across every CLI command (one line, exit code 2, no output left behind).

A corpus of bad inputs is made here in tmp_path: truncated and garbled BVH, NaN and huge
values, wrong channel counts, 0-frame and 1-joint BVH, non-UTF-8 bytes; WAVs of 0 samples,
1 ms, a text file named .wav, NaN samples; model folders with missing or corrupt arrays and
an npz holding a pickle; corrupt corpora; unwritable output paths and existing outputs.
Every command that takes such an input must exit with code 2 and print exactly one line
``error: <file>: <what is wrong>`` naming the file, no traceback, create no output (and no
stray ``.part`` file) and leave an existing output untouched. Valid but unusual WAVs (pure
silence, 8-bit, 6 channels, 96 kHz) must generate a sane motion.

Commands run in-process through ``gesturegen.cli.main`` (fast); a few run as a real
subprocess of the installed ``gesturegen`` script to prove no traceback escapes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from _models_synthetic import tiny_config
from _synthetic_pairs import SR, _bvh_text, _motion_values, _tone_bursts, _write_pair
from conftest import bad_corpus_dirs, bad_model_dirs

from gesturegen.cli import main
from gesturegen.data.prepare import prepare
from gesturegen.models import GestureModel, train
from gesturegen.motion.bvh import read_bvh

GESTUREGEN = Path(sys.executable).with_name("gesturegen")


# ---------------------------------------------------------------------------- helpers
def cli(capsys, *argv) -> tuple[int, str, str]:
    """Run ``gesturegen ARGV`` in-process; (exit code, stdout, stderr)."""
    try:
        rc = main([os.fspath(a) for a in argv])
    except SystemExit as exc:          # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def listing(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes (what a failed command must not change)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


def assert_error(rc: int, err: str, *names) -> str:
    """Exit code 2 and exactly one stderr line ``error: ...`` naming one of ``names``."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, f"exit code {rc}, stderr:\n{err}"
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert lines[0].startswith("error: "), lines[0]
    assert any(os.fspath(n) in lines[0] or Path(n).name in lines[0] for n in names), \
        f"{lines[0]!r} names none of {names}"
    return lines[0]


def fails_cleanly(capsys, out_dir: Path, argv, *names) -> str:
    """Run the command; assert a clean one-line failure and ``out_dir`` unchanged."""
    before = listing(out_dir)
    rc, _, err = cli(capsys, *argv)
    line = assert_error(rc, err, *names)
    after = listing(out_dir)
    assert after == before, f"output folder changed: {sorted(set(after) ^ set(before))}"
    assert not [p for p in after if ".part" in p]
    return line


# ---------------------------------------------------------------------------- the bad-input corpus
GOOD_BVH_FRAMES = 60


def good_bvh_text() -> str:
    return _bvh_text(_motion_values(0, duration_s=GOOD_BVH_FRAMES / 60.0), 60.0)


def bad_bvhs(folder: Path) -> dict[str, Path]:
    """Malformed BVH files of every kind we know of; name -> path."""
    folder.mkdir(parents=True, exist_ok=True)
    text = good_bvh_text()
    head, motion = text.split("MOTION\n")
    rows = motion.splitlines()[2:]
    rng = np.random.default_rng(7)
    garbled = np.frombuffer(text.encode(), dtype=np.uint8).copy()
    pos = rng.choice(len(head), size=40, replace=False)
    garbled[pos] = rng.integers(33, 126, size=40, dtype=np.uint8)      # printable junk in the hierarchy

    def frames(rs, n=None, ft="0.0166667"):
        return head + f"MOTION\nFrames: {len(rs) if n is None else n}\nFrame Time: {ft}\n" + "\n".join(rs) + "\n"

    nan_rows = list(rows)
    nan_rows[5] = " ".join(["nan"] + nan_rows[5].split()[1:])
    inf_rows = list(rows)
    inf_rows[7] = " ".join(inf_rows[7].split()[:-1] + ["1e400"])
    short_row = list(rows)
    short_row[3] = " ".join(short_row[3].split()[:-2])
    long_row = list(rows)
    long_row[3] = long_row[3] + " 1.0 2.0"
    files = {
        "empty": b"",
        "truncated_motion": text[: len(head) + len(motion) // 2].encode(),
        "truncated_hierarchy": text[: len(head) // 3].encode(),
        "garbled": garbled.tobytes(),
        "nan_value": frames(nan_rows).encode(),
        "inf_value": frames(inf_rows).encode(),
        "row_too_short": frames(short_row).encode(),
        "row_too_long": frames(long_row).encode(),
        "frames_count_mismatch": frames(rows, n=len(rows) + 5).encode(),
        "zero_frame_time": frames(rows, ft="0").encode(),
        "zero_frames": frames([], n=0).encode(),
        "non_utf8": text.replace("RightArm", "Right\udcffArm", 1).encode("utf-8", "surrogateescape"),
        "binary": rng.integers(0, 256, 2000, dtype=np.uint8).tobytes(),
        "not_bvh_text": b"this is a text file, not motion capture\n",
    }
    out = {}
    for name, data in files.items():
        p = folder / f"{name}.bvh"
        p.write_bytes(data)
        out[name] = p
    return out


def one_joint_bvh(path: Path) -> Path:
    path.write_text("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition "
                    "Zrotation Yrotation Xrotation\n\tEnd Site\n\t{\n\t\tOFFSET 0 10 0\n\t}\n}\n"
                    "MOTION\nFrames: 3\nFrame Time: 0.0333333\n"
                    + "0 90 0 0 0 0\n0 90 0 5 0 0\n0 90 0 10 0 0\n")
    return path


def huge_bvh(path: Path) -> Path:
    """Finite but absurd values (1e300 translations): a valid file, usable bounds or an error."""
    text = good_bvh_text()
    head, motion = text.split("MOTION\n")
    rows = motion.splitlines()[2:]
    rows = [" ".join(["1e300"] + r.split()[1:]) for r in rows]
    path.write_text(head + f"MOTION\nFrames: {len(rows)}\nFrame Time: 0.0166667\n" + "\n".join(rows) + "\n")
    return path


def bad_wavs(folder: Path) -> dict[str, Path]:
    """Speech files that cannot be used; name -> path."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {"zero_samples": folder / "zero.wav", "one_ms": folder / "one_ms.wav",
           "text_named_wav": folder / "text.wav", "nan_samples": folder / "nan.wav",
           "empty_file": folder / "empty.wav", "truncated_header": folder / "trunc.wav"}
    sf.write(out["zero_samples"], np.zeros(0, np.float32), SR)
    sf.write(out["one_ms"], np.zeros(SR // 1000, np.float32) + 0.1, SR)
    out["text_named_wav"].write_text("hello, I am not audio\n")
    x = _tone_bursts([(0.2, 0.8)], duration_s=1.0)
    x[100] = np.nan
    sf.write(out["nan_samples"], x, SR, subtype="FLOAT")
    out["empty_file"].write_bytes(b"")
    sf.write(folder / "whole.wav", _tone_bursts([(0.2, 0.8)], duration_s=1.0), SR)
    out["truncated_header"].write_bytes((folder / "whole.wav").read_bytes()[:30])
    return out


def odd_wavs(folder: Path) -> dict[str, Path]:
    """Unusual but valid speech: silence, 8-bit, 6 channels, 96 kHz (2 s each)."""
    folder.mkdir(parents=True, exist_ok=True)
    tone = _tone_bursts([(0.3, 1.6)], duration_s=2.0)
    out = {"silence": folder / "silence.wav", "pcm_u8": folder / "u8.wav", "six_channels": folder / "six.wav",
           "96khz": folder / "hi.wav"}
    sf.write(out["silence"], np.zeros(2 * SR, np.float32), SR)
    sf.write(out["pcm_u8"], tone, SR, subtype="PCM_U8")
    sf.write(out["six_channels"], np.repeat(tone[:, None], 6, axis=1) * np.linspace(0.2, 1, 6), SR)
    t = np.arange(2 * 96000) / 96000
    sf.write(out["96khz"], (0.3 * np.sin(2 * np.pi * 180 * t) * (t > 0.3) * (t < 1.6)).astype(np.float32), 96000)
    return out


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A synthetic recording pair, its corpus (with a held-out tail), a tiny model, good inputs."""
    root = tmp_path_factory.mktemp("bad_input")
    _write_pair(root / "data", "take1", seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        corpus = prepare(root / "data", root / "corpus", holdout_s=4.0, progress=False)
    model = train(corpus, tiny_config(crbm__epochs=5, fcrbm__epochs=5), seed=0, progress=False)
    model.save(root / "model")
    speech = root / "speech.wav"
    sf.write(speech, _tone_bursts([(0.3, 1.2)], duration_s=1.5), SR)
    good_bvh = root / "good.bvh"
    good_bvh.write_text(good_bvh_text())
    return {"root": root, "corpus": root / "corpus", "model": root / "model", "speech": speech,
            "bvh": good_bvh, "data": root / "data",
            "bvhs": bad_bvhs(root / "bad_bvh"), "wavs": bad_wavs(root / "bad_wav"),
            "models": bad_model_dirs(root / "model", root / "bad_model"),
            "corpora": bad_corpus_dirs(root / "corpus", root / "bad_corpus")}


@pytest.fixture
def out(tmp_path) -> Path:
    d = tmp_path / "out"
    d.mkdir()
    return d


BAD_BVH = ["empty", "truncated_motion", "truncated_hierarchy", "garbled", "nan_value", "inf_value",
           "row_too_short", "row_too_long", "frames_count_mismatch", "zero_frame_time", "zero_frames",
           "non_utf8", "binary", "not_bvh_text"]
BAD_WAV = ["zero_samples", "one_ms", "text_named_wav", "nan_samples", "empty_file", "truncated_header"]
BAD_MODEL = ["missing_npz", "missing_json", "garbage_npz", "truncated_npz", "pickle_npz", "missing_array",
             "nan_array", "wrong_shape", "bad_json", "json_not_a_model", "json_missing_key", "is_a_file",
             "does_not_exist"]
BAD_CORPUS = ["missing_npz", "garbage_npz", "truncated_npz", "pickle_npz", "bad_json", "does_not_exist"]


# ---------------------------------------------------------------------------- BVH inputs
@pytest.mark.parametrize("kind", BAD_BVH)
def test_info_rejects_bad_bvh(world, capsys, out, kind):
    path = world["bvhs"][kind]
    fails_cleanly(capsys, out, ["info", path], path)


@pytest.mark.parametrize("kind", ["truncated_motion", "garbled", "nan_value", "row_too_short", "zero_frames",
                                  "non_utf8", "binary"])
def test_render_rejects_bad_bvh(world, capsys, out, kind):
    path = world["bvhs"][kind]
    fails_cleanly(capsys, out, ["render", world["bvh"], path, "-o", out / "v.mp4"], path)


@pytest.mark.parametrize("kind", ["truncated_motion", "garbled", "nan_value", "zero_frames", "non_utf8", "binary"])
def test_mirror_rejects_bad_bvh(world, capsys, out, kind):
    path = world["bvhs"][kind]
    fails_cleanly(capsys, out, ["mirror", path, "-o", out / "m.bvh"], path)


@pytest.mark.parametrize("kind", ["truncated_motion", "nan_value", "zero_frames", "non_utf8"])
def test_plot_prosody_rejects_bad_bvh(world, capsys, out, kind):
    path = world["bvhs"][kind]
    fails_cleanly(capsys, out, ["plot-prosody", world["speech"], "--bvh", path, "-o", out / "p.png"], path)


@pytest.mark.parametrize("kind", ["truncated_motion", "garbled", "nan_value", "zero_frames", "non_utf8"])
def test_generate_rejects_bad_initial_pose(world, capsys, out, kind):
    path = world["bvhs"][kind]
    fails_cleanly(capsys, out, ["generate", world["speech"], "--model", world["model"], "--quiet",
                                "--initial-pose", path, "-o", out / "g.bvh"], path)


def test_generate_rejects_initial_pose_of_another_skeleton(world, capsys, out, tmp_path):
    path = one_joint_bvh(tmp_path / "one.bvh")
    fails_cleanly(capsys, out, ["generate", world["speech"], "--model", world["model"], "--quiet",
                                "--initial-pose", path, "-o", out / "g.bvh"], path)


@pytest.mark.parametrize("kind", ["truncated_motion", "nan_value", "row_too_long", "zero_frames", "non_utf8",
                                  "binary"])
def test_prepare_rejects_bad_bvh_in_the_data(world, capsys, out, tmp_path, kind):
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(world["bvhs"][kind], data / "take.bvh")
    shutil.copy(world["data"] / "take1.wav", data / "take.wav")
    fails_cleanly(capsys, out, ["prepare", data, "-o", out / "corpus"], data / "take.bvh")


def test_one_joint_bvh_is_described_and_cannot_be_prepared(world, capsys, out, tmp_path):
    path = one_joint_bvh(tmp_path / "one.bvh")
    rc, text, err = cli(capsys, "info", path, "--json")
    assert rc == 0, err
    info = json.loads(text)
    assert (info["n_joints"], info["n_frames"]) == (1, 3)
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(path, data / "take.bvh")
    shutil.copy(world["data"] / "take1.wav", data / "take.wav")
    fails_cleanly(capsys, out, ["prepare", data, "-o", out / "corpus"], data, data / "take.bvh")


def test_huge_values_give_finite_results_or_a_clean_error(world, capsys, out, tmp_path):
    path = huge_bvh(tmp_path / "huge.bvh")
    rc, text, err = cli(capsys, "info", path, "--json")
    assert rc == 0 and err == "", err
    info = json.loads(text)
    assert np.all(np.isfinite(info["bbox_min"] + info["bbox_max"])) and info["bbox_min"][0] == 1e300
    # as a seed pose (absurd angles) and as a motion to draw: a sane result or one clean error
    for argv, result in ((["generate", world["speech"], "--model", world["model"], "--quiet",
                           "--initial-pose", path, "-o", out / "g.bvh"], out / "g.bvh"),
                         (["render", path, "-o", out / "v.mp4"], out / "v.mp4")):
        rc, _, err = cli(capsys, *argv)
        if rc == 0:
            assert result.stat().st_size > 0
            if result.suffix == ".bvh":
                assert np.all(np.isfinite(read_bvh(result).values))
        else:
            assert_error(rc, err, path)
            assert not result.exists()


# ---------------------------------------------------------------------------- WAV inputs
@pytest.mark.parametrize("kind", BAD_WAV)
def test_generate_rejects_bad_wav(world, capsys, out, kind):
    path = world["wavs"][kind]
    fails_cleanly(capsys, out, ["generate", path, "--model", world["model"], "--quiet", "-o", out / "g.bvh"], path)


@pytest.mark.parametrize("kind", BAD_WAV)
def test_plot_prosody_rejects_bad_wav(world, capsys, out, kind):
    path = world["wavs"][kind]
    fails_cleanly(capsys, out, ["plot-prosody", path, "-o", out / "p.png"], path)


@pytest.mark.parametrize("kind", ["zero_samples", "text_named_wav", "nan_samples"])
def test_render_rejects_bad_audio(world, capsys, out, kind):
    path = world["wavs"][kind]
    fails_cleanly(capsys, out, ["render", world["bvh"], "--audio", path, "-o", out / "v.mp4"], path)


@pytest.mark.parametrize("kind", ["zero_samples", "text_named_wav", "nan_samples"])
def test_prepare_rejects_bad_wav_in_the_data(world, capsys, out, tmp_path, kind):
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(world["data"] / "take1.bvh", data / "take.bvh")
    shutil.copy(world["wavs"][kind], data / "take.wav")
    fails_cleanly(capsys, out, ["prepare", data, "-o", out / "corpus"], data / "take.wav")


def test_generate_with_several_inputs_reports_the_bad_one_and_writes_the_others(world, capsys, out):
    bad = world["wavs"]["text_named_wav"]
    rc, stdout, err = cli(capsys, "generate", world["speech"], bad, "--model", world["model"], "--quiet",
                          "-o", out / "many")
    assert_error(rc, err, bad)                                  # one line, naming the bad file
    assert "1 failed" in stdout
    written = sorted(p.name for p in (out / "many").iterdir())
    assert written == [Path(world["speech"]).with_suffix(".bvh").name]    # the good one, whole; nothing else


@pytest.mark.parametrize("kind", ["silence", "pcm_u8", "six_channels", "96khz"])
def test_unusual_but_valid_wav_generates(world, capsys, out, tmp_path, kind):
    path = odd_wavs(tmp_path / "odd")[kind]
    target = out / "g.bvh"
    rc, _, err = cli(capsys, "generate", path, "--model", world["model"], "--quiet", "-o", target)
    assert rc == 0, err
    motion = read_bvh(target)
    model = GestureModel.load(world["model"])
    assert motion.n_frames == round(2.0 * model.fps)
    assert motion.skeleton.names == model.skeleton.names
    assert np.all(np.isfinite(motion.values))
    features = model.codec.encode(motion.values[:, model.channel_index])   # what the model generates
    lo, hi = model.mean - 6 * model.std - 1.0, model.mean + 6 * model.std + 1.0
    assert np.all((features >= lo) & (features <= hi)), "generated arm features far outside the training range"
    assert sorted(os.listdir(out)) == ["g.bvh"]


# ---------------------------------------------------------------------------- model folders
@pytest.mark.parametrize("kind", BAD_MODEL)
def test_generate_rejects_bad_model(world, capsys, out, kind):
    model, named = world["models"][kind]
    fails_cleanly(capsys, out, ["generate", world["speech"], "--model", model, "--quiet", "-o", out / "g.bvh"],
                  named)


@pytest.mark.parametrize("kind", ["missing_npz", "truncated_npz", "pickle_npz", "missing_array", "bad_json"])
def test_evaluate_rejects_bad_model(world, capsys, out, kind):
    model, named = world["models"][kind]
    fails_cleanly(capsys, out, ["evaluate", world["corpus"], "--model", model, "--clips", "2",
                                "-o", out / "report"], named)


@pytest.mark.parametrize("kind", ["missing_npz", "pickle_npz", "nan_array", "does_not_exist"])
def test_study_build_rejects_bad_model(world, capsys, out, kind):
    model, named = world["models"][kind]
    fails_cleanly(capsys, out, ["study", "build", world["corpus"], "--model", model, "--clips", "1",
                                "-o", out / "study"], named)


# ---------------------------------------------------------------------------- corpus folders
@pytest.mark.parametrize("kind", BAD_CORPUS)
def test_train_rejects_bad_corpus(world, capsys, out, kind):
    corpus, named = world["corpora"][kind]
    fails_cleanly(capsys, out, ["train", corpus, "--quiet", "-o", out / "model"], named)


@pytest.mark.parametrize("kind", BAD_CORPUS)
def test_evaluate_rejects_bad_corpus(world, capsys, out, kind):
    corpus, named = world["corpora"][kind]
    fails_cleanly(capsys, out, ["evaluate", corpus, "--baselines-only", "-o", out / "report"], named)


@pytest.mark.parametrize("kind", ["truncated_npz", "pickle_npz", "does_not_exist"])
def test_study_build_rejects_bad_corpus(world, capsys, out, kind):
    corpus, named = world["corpora"][kind]
    fails_cleanly(capsys, out, ["study", "build", corpus, "--model", world["model"], "-o", out / "study"], named)


def test_train_rejects_bad_config(world, capsys, out, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_bytes(b"[crbm\nn_hidden = \xff")
    fails_cleanly(capsys, out, ["train", world["corpus"], "--config", cfg, "--quiet", "-o", out / "m"], cfg)
    fails_cleanly(capsys, out, ["train", world["corpus"], "--set", "crbm.n_hidden=many", "--quiet",
                                "-o", out / "m"], "crbm.n_hidden")


@pytest.mark.parametrize("what", ["missing", "empty", "a_file"])
def test_prepare_rejects_bad_data_folder(capsys, out, tmp_path, what):
    data = tmp_path / "data"
    if what == "empty":
        data.mkdir()
    elif what == "a_file":
        data.write_text("x")
    fails_cleanly(capsys, out, ["prepare", data, "-o", out / "corpus"], data)


@pytest.mark.parametrize("what", ["bad_take_map", "take_map_not_toml", "motion_only_missing", "motion_only_not_bvh",
                                  "whole_takes_with_threshold", "holdout_motion_only", "unknown_holdout_file"])
def test_prepare_rejects_bad_take_options(world, capsys, out, tmp_path, what):
    data = world["data"]
    motion = tmp_path / "motion"
    motion.mkdir()
    shutil.copy(world["bvh"], motion / "mocap.bvh")
    args, culprit = {
        "bad_take_map": (["--takes", tmp_path / "t.toml"], tmp_path / "t.toml"),
        "take_map_not_toml": (["--takes", tmp_path / "t.txt"], tmp_path / "t.txt"),
        "motion_only_missing": (["--motion-only", tmp_path / "nowhere"], tmp_path / "nowhere"),
        "motion_only_not_bvh": (["--motion-only", tmp_path / "t.txt"], tmp_path / "t.txt"),
        "whole_takes_with_threshold": (["--whole-takes", "--threshold-cm", "100"], "--whole-takes"),
        "holdout_motion_only": (["--motion-only", motion, "--holdout-files", "mocap"], "mocap"),
        "unknown_holdout_file": (["--holdout-files", "nothing"], "nothing"),
    }[what]
    (tmp_path / "t.toml").write_text("[takes.take1]\nstyle = 3\n")
    (tmp_path / "t.txt").write_text("take1 = Calm\n")
    fails_cleanly(capsys, out, ["prepare", data, *args, "-o", out / "corpus"], culprit)


def test_generate_rejects_an_unknown_style(world, capsys, out):
    fails_cleanly(capsys, out, ["generate", world["speech"], "--model", world["model"], "--quiet",
                                "--style", "Foo", "-o", out / "g.bvh"], "--style")


# ---------------------------------------------------------------------------- study folders
def test_study_serve_export_analyze_reject_bad_folders(world, capsys, out, tmp_path):
    missing = tmp_path / "no_study"
    fails_cleanly(capsys, out, ["study", "serve", missing, "--port", "0"], missing)
    not_study = tmp_path / "not_study"
    not_study.mkdir()
    fails_cleanly(capsys, out, ["study", "serve", not_study, "--port", "0"], not_study)
    bad_manifest = tmp_path / "bad_manifest"
    bad_manifest.mkdir()
    (bad_manifest / "manifest.json").write_bytes(b"\xff\xfe{")
    line = fails_cleanly(capsys, out, ["study", "serve", bad_manifest, "--port", "0"], bad_manifest)
    assert "manifest" in line
    fails_cleanly(capsys, out, ["study", "export", missing, "-o", out / "a.csv"], missing)
    fails_cleanly(capsys, out, ["study", "analyze", missing, "-o", out / "report"], missing)
    garbage = tmp_path / "answers.csv"
    garbage.write_bytes(b"\x00\xff\xfe garbage,\n\x01")
    fails_cleanly(capsys, out, ["study", "analyze", garbage, "-o", out / "report"], garbage)


# ---------------------------------------------------------------------------- output paths
def _unwritable(tmp_path: Path, name: str) -> list[Path]:
    """Outputs that cannot be written: under a regular file, and in a missing folder."""
    blocker = tmp_path / "file.txt"
    blocker.write_text("I am a file")
    return [blocker / name, tmp_path / "missing_folder" / name]


def test_every_command_rejects_an_unwritable_output(world, capsys, tmp_path):
    for target in _unwritable(tmp_path, "x"):
        commands = [
            ["plot-prosody", world["speech"], "-o", target.with_suffix(".png")],
            ["render", world["bvh"], "-o", target.with_suffix(".mp4")],
            ["mirror", world["bvh"], "-o", target.with_suffix(".bvh")],
            ["prepare", world["data"], "-o", target],
            ["train", world["corpus"], "--quiet", "-o", target],
            ["generate", world["speech"], "--model", world["model"], "--quiet", "-o", target.with_suffix(".bvh")],
            ["evaluate", world["corpus"], "--baselines-only", "--clips", "2", "-o", target],
            ["study", "build", world["corpus"], "--model", world["model"], "--clips", "1", "-o", target],
            ["study", "analyze", tmp_path / "missing.csv", "-o", target],
        ]
        for argv in commands:
            before = listing(tmp_path)
            rc, _, err = cli(capsys, *argv)
            target_arg = argv[argv.index("--video") + 1] if "--video" in argv else argv[argv.index("-o") + 1]
            names = (target_arg, target_arg.parent) if argv[0] != "study" or argv[1] != "analyze" \
                else (tmp_path / "missing.csv", target_arg, target_arg.parent)
            assert_error(rc, err, *names)
            assert listing(tmp_path) == before, argv


def test_generate_with_an_unwritable_video_writes_no_bvh(world, capsys, tmp_path):
    target = _unwritable(tmp_path, "v.mp4")[0]
    before = listing(tmp_path)
    rc, _, err = cli(capsys, "generate", world["speech"], "--model", world["model"], "--quiet",
                     "-o", tmp_path / "ok.bvh", "--video", target)
    assert_error(rc, err, target, target.parent)
    assert listing(tmp_path) == before


def test_generate_with_several_inputs_and_a_bad_model_creates_no_folder(world, capsys, tmp_path):
    model, named = world["models"]["garbage_npz"]
    second = tmp_path / "second.wav"
    shutil.copy(world["speech"], second)
    before = listing(tmp_path)
    rc, _, err = cli(capsys, "generate", world["speech"], second, "--model", model, "--quiet",
                     "-o", tmp_path / "new_folder")
    assert_error(rc, err, named)
    assert listing(tmp_path) == before


def test_failed_generate_leaves_an_existing_output_untouched(world, capsys, out):
    target = out / "g.bvh"
    target.write_text("precious\n")
    mp4 = out / "g.mp4"
    mp4.write_bytes(b"old video")
    for argv in (["generate", world["wavs"]["text_named_wav"], "--model", world["model"]],
                 ["generate", world["speech"], "--model", world["models"]["pickle_npz"][0]],
                 ["generate", world["speech"], "--model", world["model"], "--initial-pose",
                  world["bvhs"]["nan_value"]]):
        fails_cleanly(capsys, out, [*argv, "--quiet", "-o", target, "--video"], *argv[1:])
    assert target.read_text() == "precious\n" and mp4.read_bytes() == b"old video"


def test_failed_commands_leave_existing_outputs_untouched(world, capsys, out):
    png, mp4, csv_report = out / "p.png", out / "v.mp4", out / "report"
    png.write_bytes(b"old png")
    mp4.write_bytes(b"old mp4")
    corpus_out = out / "corpus"
    shutil.copytree(world["corpus"], corpus_out)
    model_out = out / "model"
    shutil.copytree(world["model"], model_out)
    csv_report.mkdir()
    (csv_report / "report.md").write_text("old report")
    wav, bvh = world["wavs"]["text_named_wav"], world["bvhs"]["truncated_motion"]
    bad_data = out.parent / "bad_data"
    bad_data.mkdir()
    shutil.copy(bvh, bad_data / "take.bvh")
    shutil.copy(world["data"] / "take1.wav", bad_data / "take.wav")
    fails_cleanly(capsys, out, ["plot-prosody", wav, "-o", png], wav)
    fails_cleanly(capsys, out, ["render", bvh, "-o", mp4], bvh)
    fails_cleanly(capsys, out, ["prepare", bad_data, "-o", corpus_out], bad_data / "take.bvh")
    bad_corpus = world["corpora"]["pickle_npz"][1]
    fails_cleanly(capsys, out, ["train", world["corpora"]["pickle_npz"][0], "--quiet", "-o", model_out], bad_corpus)
    fails_cleanly(capsys, out, ["evaluate", world["corpus"], "--model", world["models"]["garbage_npz"][0],
                                "-o", csv_report], world["models"]["garbage_npz"][1])


def test_study_build_refuses_an_existing_folder(world, capsys, out):
    study = out / "study"
    study.mkdir()
    (study / "answers.sqlite").write_bytes(b"answers")
    fails_cleanly(capsys, out, ["study", "build", world["corpus"], "--model", world["model"], "-o", study], study)


# ---------------------------------------------------------------------------- arguments
@pytest.mark.parametrize("argv", [
    ["generate", "x.wav"],                                    # no -o
    ["generate", "x.wav", "-o", "y.bvh", "--seed", "abc"],
    ["generate", "x.wav", "-o", "y.bvh", "--correlation", "2.5"],
    ["render", "a.bvh", "-o", "v.mp4", "--size", "10x10"],
    ["study", "build", "c", "--model", "m", "-o", "s", "--clip-s", "7..2"],
    ["nonsense"],
    [],
])
def test_argument_errors_are_one_line(capsys, argv):
    rc, _, err = cli(capsys, *argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err


# ---------------------------------------------------------------------------- real subprocesses
@pytest.mark.skipif(not GESTUREGEN.exists(), reason="the gesturegen script is not installed beside python")
def test_no_traceback_escapes_the_installed_command(world, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    cases = [
        (["info", world["bvhs"]["binary"]], world["bvhs"]["binary"]),
        (["generate", world["wavs"]["text_named_wav"], "--model", world["model"], "-o", out / "g.bvh"],
         world["wavs"]["text_named_wav"]),
        (["generate", world["speech"], "--model", world["models"]["pickle_npz"][0], "-o", out / "g.bvh"],
         world["models"]["pickle_npz"][1]),
        (["train", world["corpora"]["truncated_npz"][0], "-o", out / "m"], world["corpora"]["truncated_npz"][1]),
        (["render", world["bvh"], "-o", tmp_path / "nowhere" / "v.mp4"], tmp_path / "nowhere"),
    ]
    for argv, named in cases:
        proc = subprocess.run([str(GESTUREGEN), *map(str, argv)], capture_output=True, text=True, timeout=120)
        assert_error(proc.returncode, proc.stderr, named)
        assert proc.stdout == ""
    assert os.listdir(out) == []
