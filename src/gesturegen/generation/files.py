"""Speech files in, motion (and preview) files out, for many files at once, on this machine's cores.

A :class:`FileJob` is one input and its outputs. The jobs are batched as
:func:`gesturegen.generation.pool.plan_batches` plans them. A batch's chains run together in
one process, in one set of matrix products; the bits of a file's frames depend on which
files share its batch and where it sits in it (the products' kernels round a row by its
place), so the plan depends on the files alone, never on the number of processes, and a file
gets the same bytes with any number of them.

On one process (and on a cluster, :mod:`.cluster`) each batch is one task
(:func:`files_task`): Praat and labels, the batched chains, decoding, smoothing and the BVH
text, and the preview video when asked. Over several processes (:func:`generate_files`) a
batch is three kinds of task, so that every process has work however few batches there are:
each file's stages before the chains (Praat, labels) as a task of its own, the batch's chains
as one task once all its files are prepared, and each file's stages after them (decoding,
pauses, smoothing, the motion file and the preview) as a task of its own. The chains see the
same inputs in the same order as in :func:`files_task`, so the bytes are the same.

A task writes nothing: it returns each output's bytes, and the caller writes them, each to
a temporary name renamed into place (:func:`write_result`). So an output exists whole or not
at all, and a task that runs twice (a worker lost on a cluster) still writes each file once.
A bad file fails alone, as a :class:`FileResult` with its error; the others of its batch are
computed exactly as without it.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import tempfile
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .._atomic import atomic_open
from ..audio.load import AUDIO_SUFFIXES
from ..errors import ConfigError, GestureGenError
from ..motion.formats import motion_bytes
from .generate import batch_chains, finish_frames, generate_batch, prepare_speech
from .options import GenerationOptions
from .pool import (
    BATCH_SIZE,
    audio_seconds,
    check_count,
    in_worker,
    map_batches,
    plan_batches,
    usable_cores,
    worker_pool,
)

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
            else:
                out.append(_outputs(job, motion, where, Path(tmp), render=render, retarget=retarget))
    return out


def _outputs(job: FileJob, motion, where, scratch: Path, *, render, retarget) -> FileResult:
    """A generated job's outputs as bytes (its preview rendered in ``scratch``), or its error."""
    res = FileResult(job, n_frames=motion.n_frames, duration_s=motion.duration_s, fps=motion.fps)
    try:
        if job.video is not None:        # the video first: it is the step more likely to fail
            if render is None:
                raise ConfigError(job.video, "no renderer was given for preview videos")
            video = scratch / "preview.mp4"
            render(motion, where, video)
            res.outputs[job.video] = video.read_bytes()
            video.unlink()
        if retarget is None:                  # BVH, glTF or VRMA by the suffix
            res.outputs[job.bvh] = motion_bytes(motion, job.bvh)
        else:
            res.outputs[job.bvh] = retarget.motion_bytes(motion, job.bvh)
    except GestureGenError as exc:
        res = FileResult(job, error=_named(exc, job, where))
    return res


# ---------------------------------------------------------------- three kinds of task
# Over several processes a batch is its files' preparations, its chains, and its files'
# finishing (module docstring). Each step below is what generate_batch (and so files_task)
# does at that point (its three steps), with the same inputs and the same checked options.

@contextlib.contextmanager
def _speech_file(job: FileJob):
    """The job's speech as a path: its own, or a scratch copy of its bytes."""
    if not isinstance(job.speech, bytes):
        yield job.speech
        return
    with tempfile.TemporaryDirectory(prefix="gesturegen-") as tmp:
        yield _speech_path(job, Path(tmp))


def _prepare_task(model, job: FileJob, options: FileOptions):
    """A file's stages before the chains (:func:`~.generate.prepare_speech`), or its error
    (named as :func:`files_task` names it)."""
    with _speech_file(job) as where:
        got = prepare_speech(model, where, seed=job.seed, options=options.generation)
        return _named(got, job, where) if isinstance(got, GestureGenError) else got


def _chains_task(model, prepared: list, options: FileOptions) -> list:
    """A batch's chains, together, as :func:`generate_batch` runs them
    (:func:`~.generate.batch_chains`): normalised frames (T_i, C) per file of ``prepared``
    (in the batch's order), None for a failed one."""
    return batch_chains(model, prepared, options.generation)


def _finish_task(model, item: tuple, options: FileOptions) -> FileResult:
    """A file's stages after the chains, ``item = (job, prosody, frames)``: its outputs' bytes."""
    job, prosody, z = item
    motion = finish_frames(model, z, prosody, options.generation)
    with tempfile.TemporaryDirectory(prefix="gesturegen-") as tmp:
        where = job.speech if not isinstance(job.speech, bytes) or job.video is None else _speech_path(job, Path(tmp))
        return _outputs(job, motion, where, Path(tmp), render=options.render, retarget=options.retarget)


def _run_steps(model, batches: list[list[FileJob]], options: FileOptions, workers: int,
               on_result: Callable[[FileResult], None]) -> list[list[FileResult]]:
    """Every batch as its three kinds of task over ``workers`` processes; ``on_result`` as
    each file is finished. The next task for a free process: a batch's chains as soon as its
    files are prepared (they hold the batch's files back), else finishing when enough files
    wait for it (a bounded backlog) or nothing is left to prepare, else preparing the next file."""
    prepared = [[None] * len(b) for b in batches]
    missing = [len(b) for b in batches]
    results: list[list] = [[None] * len(b) for b in batches]
    to_prepare = deque((i, k) for i, b in enumerate(batches) for k in range(len(b)))
    to_chain: deque = deque()
    to_finish: deque = deque()
    backlog = 2 * max(len(b) for b in batches)

    def finished(i: int, k: int, res: FileResult) -> None:
        results[i][k] = res
        on_result(res)

    with worker_pool(model, options, workers) as pool:
        running: dict = {}

        def submit_next() -> bool:
            if to_chain:
                i = to_chain.popleft()
                fut = pool.submit(in_worker, _chains_task, prepared[i])
                what = ("chains", i, None)
            elif to_finish and (len(to_finish) >= backlog or not to_prepare):
                i, k, item = to_finish.popleft()
                fut, what = pool.submit(in_worker, _finish_task, item), ("finish", i, k)
            elif to_prepare:
                i, k = to_prepare.popleft()
                fut, what = pool.submit(in_worker, _prepare_task, batches[i][k]), ("prepare", i, k)
            else:
                return False
            running[fut] = what
            return True

        try:
            while True:
                while len(running) <= workers and submit_next():    # one ahead: no process waits on us
                    pass
                if not running:
                    break
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    kind, i, k = running.pop(fut)
                    value = fut.result()
                    if kind == "prepare":
                        prepared[i][k] = value
                        missing[i] -= 1
                        if missing[i] == 0:
                            if not all(isinstance(p, GestureGenError) for p in prepared[i]):
                                to_chain.append(i)
                            else:
                                for kk, err in enumerate(prepared[i]):
                                    finished(i, kk, FileResult(batches[i][kk], error=err))
                    elif kind == "chains":
                        for kk, (p, z) in enumerate(zip(prepared[i], value)):
                            if z is None:
                                finished(i, kk, FileResult(batches[i][kk], error=p))
                            else:
                                to_finish.append((i, kk, (batches[i][kk], p.prosody, z)))
                        prepared[i] = None
                    else:
                        finished(i, k, value)
        except BaseException:
            for fut in running:
                fut.cancel()
            raise
    return results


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
    """Generate every job in batches over ``workers`` processes (default: one per core, never
    more than there are jobs; 1: in this process, a batch at a time).

    Each result's outputs are written as it is finished (a failed job writes nothing), then it
    goes to ``on_result`` (a progress bar). Returns the results in job order. The bytes of
    every output are the same with any number of processes (module docstring).
    """
    batches = file_batches(jobs, batch_size=batch_size)
    workers = min(usable_cores() if workers is None else check_count(workers, "workers"), len(jobs))

    def done(r: FileResult) -> None:
        if r.error is None:
            write_result(r)
        if on_result is not None:
            on_result(r)

    if workers <= 1:
        def batch_done(_i, rs: list[FileResult]) -> None:
            for r in rs:
                done(r)

        results = map_batches(files_task, model, batches, options, workers=1, on_done=batch_done)
    else:
        results = _run_steps(model, batches, options, workers, done)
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
