"""Speech files in, motion (and preview) files out, for many files at once, on this machine's cores.

A :class:`FileJob` is one input and its outputs. The jobs are batched as
:func:`gesturegen.generation.pool.plan_batches` plans them, and each batch is one task
(:func:`files_task`): Praat and labels, the batched chains, decoding, smoothing and the BVH
text, and the preview video when asked, all in the worker that runs it. A task writes
nothing: it returns each output's bytes, and the caller writes them, each to a temporary
name renamed into place (:func:`write_result`). So an output exists whole or not at all,
and a task that runs twice (a worker lost on a cluster, :mod:`.cluster`) still writes each
file once. A bad file fails alone, as a :class:`FileResult` with its error; the others of its
batch are computed exactly as without it.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .._atomic import atomic_open
from ..audio.load import AUDIO_SUFFIXES
from ..errors import ConfigError, GestureGenError
from ..motion.formats import motion_bytes
from .generate import generate_batch
from .options import GenerationOptions
from .pool import BATCH_SIZE, audio_seconds, map_batches, plan_batches

__all__ = ["AUDIO_SUFFIXES", "FileJob", "FileOptions", "FileResult", "files_task", "file_batches", "write_result",
           "generate_files", "read_manifest", "find_speech"]


@dataclass(frozen=True)
class FileJob:
    """One input and its outputs.

    ``speech``: the sound file's path, or its bytes (a cluster worker may not see the
    caller's files; ``name`` then says what it was, and its suffix the format). ``bvh``,
    ``video``: where the outputs go (``video`` None: no preview); ``bvh`` is the motion file,
    whose suffix picks its type (:mod:`gesturegen.motion.formats`).
    """

    name: str
    speech: str | os.PathLike | bytes
    bvh: Path
    video: Path | None = None
    seed: int | None = 0


@dataclass(frozen=True)
class FileOptions:
    """What every job of a run is made with: the checked ``generation`` options
    (:func:`~gesturegen.generation.options.generation_options`), ``render``, a function
    ``render(motion, speech_path, out_mp4)`` for the jobs that want a preview video, and
    ``retarget``, a :class:`gesturegen.motion.retarget.Retargeting` that puts every motion
    file on another skeleton (the preview stays on the model's)."""

    generation: GenerationOptions
    render: Callable | None = None
    retarget: object | None = None


@dataclass
class FileResult:
    """What a job gave: the outputs' bytes by path, or the error that stopped it."""

    job: FileJob
    outputs: dict = field(default_factory=dict)      # Path -> bytes
    error: GestureGenError | None = None
    n_frames: int = 0
    duration_s: float = 0.0
    fps: float = 0.0


def _speech_path(job: FileJob, scratch: Path) -> str | os.PathLike:
    if not isinstance(job.speech, bytes):
        return job.speech
    path = scratch / f"{len(os.listdir(scratch))}{Path(job.name).suffix}"
    path.write_bytes(job.speech)
    return path


def _named(exc: GestureGenError, job: FileJob, where) -> GestureGenError:
    """The error naming the job's input, not a scratch copy of it."""
    if exc.path is None or os.fspath(exc.path) == os.fspath(where):
        return type(exc)(job.name, exc.message)
    return exc


def files_task(model, jobs: Sequence[FileJob], options: FileOptions) -> list[FileResult]:
    """One batch of jobs: every output as bytes, or the job's error. Writes nothing."""
    render, retarget = options.render, options.retarget
    out = []
    with tempfile.TemporaryDirectory(prefix="gesturegen-") as tmp:
        paths = [_speech_path(j, Path(tmp)) for j in jobs]
        motions = generate_batch(model, paths, seeds=[j.seed for j in jobs], options=options.generation)
        for job, where, motion in zip(jobs, paths, motions):
            if isinstance(motion, GestureGenError):
                out.append(FileResult(job, error=_named(motion, job, where)))
                continue
            res = FileResult(job, n_frames=motion.n_frames, duration_s=motion.duration_s, fps=motion.fps)
            try:
                if job.video is not None:        # the video first: it is the step more likely to fail
                    if render is None:
                        raise ConfigError(job.video, "no renderer was given for preview videos")
                    video = Path(tmp) / "preview.mp4"
                    render(motion, where, video)
                    res.outputs[job.video] = video.read_bytes()
                    video.unlink()
                if retarget is None:                  # BVH, glTF or VRMA by the suffix
                    res.outputs[job.bvh] = motion_bytes(motion, job.bvh)
                else:
                    res.outputs[job.bvh] = retarget.motion_bytes(motion, job.bvh)
            except GestureGenError as exc:
                res = FileResult(job, error=_named(exc, job, where))
            out.append(res)
    return out


def file_batches(jobs: Sequence[FileJob], *, batch_size: int = BATCH_SIZE) -> list[list[FileJob]]:
    """The jobs in batches, as :func:`~gesturegen.generation.pool.plan_batches` plans them."""
    plan = plan_batches([audio_seconds(j.speech) for j in jobs], batch_size=batch_size)
    return [[jobs[i] for i in b] for b in plan]


def write_result(result: FileResult) -> None:
    """Write a result's outputs, each to a temporary name renamed into place."""
    for path, data in result.outputs.items():
        with atomic_open(path, "wb") as f:
            f.write(data)


def generate_files(model, jobs: Sequence[FileJob], *, options: FileOptions, batch_size: int = BATCH_SIZE,
                   workers: int | None = None,
                   on_result: Callable[[FileResult], None] | None = None) -> list[FileResult]:
    """Generate every job in batches over ``workers`` processes (default: one per core).

    Each result's outputs are written as its batch finishes (a failed job writes nothing),
    then it goes to ``on_result`` (a progress bar). Returns the results in job order.
    """
    batches = file_batches(jobs, batch_size=batch_size)

    def done(_i, results: list[FileResult]) -> None:
        for r in results:
            if r.error is None:
                write_result(r)
            if on_result is not None:
                on_result(r)

    results = map_batches(files_task, model, batches, options, workers=workers, on_done=done)
    return in_job_order(jobs, results)


def in_job_order(jobs: Sequence[FileJob], batch_results) -> list[FileResult]:
    """Results of batches back in the order of ``jobs`` (each job's BVH path is its key)."""
    index = {j.bvh: k for k, j in enumerate(jobs)}
    out: list = [None] * len(jobs)
    for rs in batch_results:
        for r in rs:
            out[index[r.job.bvh]] = r
    return out


def read_manifest(path: str | os.PathLike) -> list[Path]:
    """The speech files a manifest lists: one path per line, relative to the manifest's folder;
    blank lines and lines starting with ``#`` are skipped."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, f"cannot read the manifest ({exc})") from None
    files = []
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            p = Path(line)
            files.append(p if p.is_absolute() else path.parent / p)
    if not files:
        raise ConfigError(path, "the manifest lists no speech files (one path per line)")
    return files


def find_speech(inputs: Sequence[str | os.PathLike]) -> list[Path]:
    """The speech files of the inputs: files as they are, folders searched (recursively, sorted)
    for ``AUDIO_SUFFIXES``, and ``.txt`` manifests (:func:`read_manifest`)."""
    found: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            inside = sorted(q for q in p.rglob("*") if q.suffix.lower() in AUDIO_SUFFIXES and q.is_file())
            if not inside:
                raise ConfigError(p, f"the folder holds no speech files ({', '.join(AUDIO_SUFFIXES)})")
            found.extend(inside)
        elif p.suffix.lower() == ".txt":
            found.extend(read_manifest(p))
        else:
            found.append(p)
    return found
