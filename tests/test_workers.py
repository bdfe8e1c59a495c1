"""Many files over several processes with the shipped model: every output the same bytes with
one, two or three processes, for seeded random lists of speech (lengths, seeds, batch plans,
paths or bytes, a bad file among them); a single batch still keeps every process busy; and
one file per batch is exactly generate()."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from gesturegen.audio.load import load_audio
from gesturegen.generation import generate, generation_options
from gesturegen.generation.files import FileJob, FileOptions, file_batches, generate_files
from gesturegen.motion.bvh import format_bvh

HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"
GIBBS = 2                     # fewer Gibbs steps than the default: the same code paths, faster


@pytest.fixture(scope="module")
def hello():
    return load_audio(HELLO)


def _options(model, render=None):
    return FileOptions(generation_options(model, gibbs_steps=GIBBS), render=render)


def _pid_preview(_motion, _speech, out_mp4) -> None:
    """A stand-in renderer whose "video" is the id of the process that finished the file."""
    Path(out_mp4).write_bytes(str(os.getpid()).encode())


def _random_speech(rng: np.random.Generator, hello, folder: Path, n: int) -> list[Path]:
    """``n`` pieces of the example speech of random lengths (0.6-2.5 s) and starts."""
    x, sr = hello
    paths = []
    for k in range(n):
        length = int(rng.uniform(0.6, 2.5) * sr)
        start = int(rng.integers(0, x.shape[0] - length))
        paths.append(folder / f"piece{k:02d}.wav")
        sf.write(paths[-1], x[start:start + length], sr, subtype="PCM_16")
    return paths


def _outputs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("case", range(3))
def test_every_file_is_the_same_bytes_with_one_two_or_three_processes(shipped_model, hello, tmp_path, case):
    rng = np.random.default_rng(100 + case)
    n = int(rng.integers(3, 9))
    speech = tmp_path / "speech"
    speech.mkdir()
    paths = _random_speech(rng, hello, speech, n)
    broken = speech / "broken.wav"
    broken.write_text("not a sound file")
    paths.insert(int(rng.integers(0, n + 1)), broken)
    seeds = [int(s) for s in rng.integers(0, 1000, len(paths))]
    as_bytes = rng.random(len(paths)) < 0.3              # some jobs carry their speech's bytes
    batch_size = int(rng.integers(1, n + 2))              # from one file per batch to a single batch
    outs = {}
    for workers in (1, 2, 3):
        out = tmp_path / f"w{workers}"
        out.mkdir()
        jobs = [FileJob(p.name, p.read_bytes() if b else str(p), out / f"{p.stem}.bvh", None, s)
                for p, b, s in zip(paths, as_bytes, seeds)]
        results = generate_files(shipped_model, jobs, options=_options(shipped_model), batch_size=batch_size,
                                 workers=workers)
        assert [r.job for r in results] == jobs
        assert [r.error is not None for r in results] == [p == broken for p in paths]
        bad = results[paths.index(broken)].error
        assert bad.path == "broken.wav" and "not a readable audio file" in bad.message
        outs[workers] = _outputs(out)
        assert sorted(outs[workers]) == sorted(f"{p.stem}.bvh" for p in paths if p != broken)
    assert outs[1] == outs[2] == outs[3], f"case {case}: {n} files, batches of {batch_size}"


def test_one_file_per_batch_is_exactly_generate_in_any_process(shipped_model, hello, tmp_path):
    paths = _random_speech(np.random.default_rng(7), hello, tmp_path, 3)
    out = tmp_path / "out"
    out.mkdir()
    jobs = [FileJob(str(p), str(p), out / f"{p.stem}.bvh", None, s) for p, s in zip(paths, (5, 6, 7))]
    generate_files(shipped_model, jobs, options=_options(shipped_model), batch_size=1, workers=2)
    for job in jobs:
        alone = generate(shipped_model, job.speech, seed=job.seed, gibbs_steps=GIBBS)
        assert job.bvh.read_text() == format_bvh(alone)


def test_a_single_batch_keeps_every_process_busy(shipped_model, hello, tmp_path):
    paths = _random_speech(np.random.default_rng(3), hello, tmp_path, 16)
    out = tmp_path / "out"
    out.mkdir()
    jobs = [FileJob(str(p), str(p), out / f"{p.stem}.bvh", out / f"{p.stem}.mp4") for p in paths]
    assert len(file_batches(jobs, batch_size=16)) == 1
    results = generate_files(shipped_model, jobs, options=_options(shipped_model, render=_pid_preview),
                             batch_size=16, workers=2)
    assert all(r.error is None for r in results)
    finished_by = {int(j.video.read_bytes()) for j in jobs}
    assert len(finished_by) == 2 and os.getpid() not in finished_by      # both workers, not this process
    # and the motion is the one a single process gives
    one = tmp_path / "one"
    one.mkdir()
    generate_files(shipped_model, [FileJob(j.name, j.speech, one / j.bvh.name) for j in jobs],
                   options=_options(shipped_model), batch_size=16, workers=1)
    assert {p.name: p.read_bytes() for p in sorted(out.glob("*.bvh"))} == _outputs(one)
