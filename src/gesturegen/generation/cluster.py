"""File generation on a Dask cluster, for more speech than one machine's cores should take.

Dask distributed (docs/design "Speed", where the choice against Ray is argued) runs the
batches of :mod:`.files`, one task each, on the cluster's workers:

- the caller reads every speech file and sends its bytes with its batch, so workers need no
  shared file system; the model goes to the cluster once, as a task of its own that the
  batches depend on (recomputed from the caller's copy if every worker holding it is lost);
- a batch task returns its outputs' bytes, and the caller writes each file atomically as its
  batch arrives: a worker lost mid-batch has written nothing, the scheduler runs the batch
  again elsewhere, and every file is written once, whole;
- the batches are planned as on one machine (:func:`~gesturegen.generation.pool.plan_batches`),
  so on workers of the same CPU kind and package versions the files are byte-identical to
  ``gesturegen generate`` on one machine;
- a bad file is a failed result like any other; a batch whose workers kept dying (Dask's
  ``KilledWorker``) or that raised reports each of its files as failed, and the rest go on.

Point it at a running scheduler (``tcp://host:8786``) or pass a ``distributed.Client``.
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Callable, Sequence

from ..errors import ConfigError, GestureGenError
from ..models.threads import model_blas_threads
from .files import FileJob, FileOptions, FileResult, file_batches, files_task, in_job_order, write_result
from .pool import BATCH_SIZE

__all__ = ["generate_files_on_cluster", "INSTALL_HINT"]

# batches sent ahead of the results, at least (twice the cluster's threads when more)
MIN_IN_FLIGHT = 8
INSTALL_HINT = "pip install 'gesturegen[cluster]' (Dask distributed)"


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ConfigError("--cluster", f"needs Dask distributed, which is not installed: {INSTALL_HINT}") from None
    return distributed


def _hold(model):
    """The model, as the result of a task (so the scheduler can recompute it)."""
    return model


def _cluster_task(model, jobs: list[FileJob], options: FileOptions) -> list[FileResult]:
    """One batch on a worker: one BLAS thread for its span (a worker runs one task per thread)."""
    with model_blas_threads():
        return files_task(model, jobs, options)


def _with_bytes(job: FileJob) -> FileJob:
    if isinstance(job.speech, bytes):
        return job
    try:
        with open(job.speech, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise GestureGenError(job.speech, f"cannot read: {exc.strerror or exc}") from None
    return FileJob(job.name, data, job.bvh, job.video, job.seed)


def generate_files_on_cluster(model, jobs: Sequence[FileJob], *, address, options: FileOptions,
                              batch_size: int = BATCH_SIZE,
                              on_result: Callable[[FileResult], None] | None = None,
                              on_batch: Callable[[object], None] | None = None) -> list[FileResult]:
    """Generate every job on a Dask cluster and write the outputs here.

    Parameters
    ----------
    model : GestureModel
    jobs : sequence of FileJob
        Inputs (paths, read here, or bytes) and the local paths of their outputs.
    address : str or distributed.Client
        The scheduler's address, e.g. ``"tcp://10.0.0.5:8786"``, or a connected client.
    options : FileOptions
        As for :func:`~gesturegen.generation.files.files_task`.
    batch_size : int
        Utterances per task; the same plan as :func:`~gesturegen.generation.files.generate_files`.
    on_result : callable(FileResult), optional
        Called for each job as its batch's results arrive (after its files are written).
    on_batch : callable(client), optional
        Called after each batch arrives, with the client (for monitoring, or tests).

    Returns
    -------
    list of FileResult, in job order; a failed job has ``error`` set and wrote nothing.

    Raises
    ------
    ConfigError
        Dask distributed is not installed, or the scheduler cannot be reached.
    """
    distributed = _distributed()
    batches = file_batches(jobs, batch_size=batch_size)
    own = not isinstance(address, distributed.Client)
    try:
        client = distributed.Client(address, timeout="20s") if own else address
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(str(address), f"cannot reach the Dask scheduler ({exc}); start one with `dask "
                                        "scheduler` and workers with `dask worker ADDRESS --nthreads 1`") from None
    results: list[list[FileResult]] = []
    run = uuid.uuid4().hex[:12]
    with client if own else contextlib.nullcontext():
        held = client.submit(_hold, model, pure=False, key=f"gesturegen-model-{run}")
        # a bounded number of batches in flight: the caller holds the speech of those only
        in_flight = max(MIN_IN_FLIGHT, 2 * sum(client.nthreads().values()))
        queue = list(enumerate(batches))
        pending = distributed.as_completed()
        futures = {}

        def submit_next() -> None:
            i, b = queue.pop(0)
            b = [_with_bytes(j) for j in b]
            fut = client.submit(_cluster_task, held, b, options, pure=False, key=f"gesturegen-batch-{run}-{i}")
            futures[fut] = b
            pending.add(fut)

        while queue and len(futures) < in_flight:
            submit_next()
        for fut in pending:
            batch = futures.pop(fut)
            try:
                rs = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost or broken batch fails its files, not the run
                why = f"the cluster could not run its batch ({type(exc).__name__}: {str(exc).splitlines()[0][:200]})"
                rs = [FileResult(j, error=GestureGenError(j.name, why)) for j in batch]
            fut.release()
            if queue:
                submit_next()
            for r in rs:
                if r.error is None:
                    write_result(r)
                if on_result is not None:
                    on_result(r)
            results.append(rs)
            if on_batch is not None:
                on_batch(client)
        held.release()
    return in_job_order(jobs, results)
