"""Batches of utterances over worker processes (docs/design "Speed").

Generating many utterances has two kinds of work: per-file stages (Praat, labels; decoding,
smoothing, the BVH text) and the frame-by-frame loop, whose chains batch into matrix
products. This module plans the batches and spreads them over processes:

- :func:`plan_batches` sorts the utterances by length and cuts them into batches of
  ``batch_size``, so that a batch pads little. The plan depends on the utterances alone,
  never on the number of processes: an utterance is batched with the same others whether
  the batches run here, in a pool of any size or on a cluster, and a batch gives the same
  numbers wherever it runs (on the same kind of CPU and libraries).
- :func:`map_batches` runs a batch task in a pool of worker processes, one per core, each on
  one BLAS thread (:mod:`gesturegen.models.threads`): whole batches side by side, never one
  small product split over threads that wait for each other.
- :func:`worker_pool` is such a pool for finer tasks (:mod:`.files` runs each file's stages
  before and after the chains as tasks of their own, so that every process has work even
  when the files make a single batch).

Each process gets the model and the options once, when it starts (:func:`_init_worker`): a
forked one inherits them, a spawned one unpickles them once; a task carries only its batch.
"""

from __future__ import annotations

import concurrent.futures as cf
import io
import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence

import numpy as np
import soundfile as sf

from ..errors import ConfigError
from ..models.threads import model_blas_threads

__all__ = ["BATCH_SIZE", "plan_batches", "map_batches", "worker_pool", "in_worker", "usable_cores", "audio_seconds",
           "check_count"]

# Chains per batch. Per chain a (16, .) x (., .) product takes about a third of a mat-vec's
# time; larger batches gain a little more per chain and, where a batch is one task
# (map_batches), leave cores idle on short lists (benchmarks/bench_batch.py). Many files
# keep every core busy whatever the batches (.files).
BATCH_SIZE = 16


def usable_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def check_count(value, name: str) -> int:
    """``value`` as a whole number >= 1 (ConfigError otherwise)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(name, f"must be a whole number >= 1, got {value!r}")
    return int(value)


def audio_seconds(audio, sr: int | None = None) -> float:
    """Length of speech in seconds: samples with ``sr``, a sound file's path or its bytes.

    0 when a file cannot be read (it is reported when it is generated).
    """
    try:
        if isinstance(audio, np.ndarray):
            return audio.shape[0] / float(sr or 1)
        info = sf.info(io.BytesIO(audio) if isinstance(audio, bytes) else os.fspath(audio))
        return info.frames / float(info.samplerate)
    except Exception:  # noqa: BLE001 - any unreadable file: its own generation says why
        return 0.0


def plan_batches(seconds: Sequence[float], *, batch_size: int = BATCH_SIZE) -> list[list[int]]:
    """Indices of the utterances, grouped into batches: shortest first, ``batch_size`` each.

    Parameters
    ----------
    seconds : sequence of float, s
        Each utterance's length (:func:`audio_seconds`); equal lengths keep their order.
    batch_size : int
        Utterances per batch; 1 gives one batch per utterance.
    """
    batch_size = check_count(batch_size, "batch_size")
    order = sorted(range(len(seconds)), key=lambda i: seconds[i])
    return [order[a:a + batch_size] for a in range(0, len(order), batch_size)]


_WORKER: dict = {}


def _init_worker(model, options) -> None:
    """A pool process: keep the model and the options, and one BLAS thread for all it runs."""
    _WORKER["model"], _WORKER["options"] = model, options
    _WORKER["blas"] = model_blas_threads()
    _WORKER["blas"].__enter__()        # for the life of the process


def in_worker(task: Callable, arg):
    """In a process of :func:`worker_pool`: ``task(model, arg, options)`` with the process's own
    model and options."""
    return task(_WORKER["model"], arg, _WORKER["options"])


def _context():
    # fork where the platform offers it safely: a worker starts at once, with the parent's
    # modules and model (a spawned one imports numpy, scipy and Praat again: a second or two
    # each); elsewhere (macOS, Windows) the platform's default, spawn
    fork = "fork" in multiprocessing.get_all_start_methods() and sys.platform.startswith("linux")
    return multiprocessing.get_context("fork" if fork else None)


def worker_pool(model, options, workers: int) -> cf.ProcessPoolExecutor:
    """``workers`` processes, each holding ``model`` and ``options`` from its start and running
    one BLAS thread; ``pool.submit(in_worker, task, arg)`` runs ``task(model, arg, options)``
    in one of them (``task`` a module-level function). Use it as a context manager."""
    return cf.ProcessPoolExecutor(max_workers=check_count(workers, "workers"), mp_context=_context(),
                                  initializer=_init_worker, initargs=(model, options))


def map_batches(task: Callable, model, batches: Sequence, options, *, workers: int | None = None,
                on_done: Callable[[int, object], None] | None = None) -> list:
    """``task(model, batch, options)`` for every batch; the results in batch order.

    Parameters
    ----------
    task : callable
        A module-level function (a worker process finds it by name).
    workers : int, optional
        Processes; default one per usable core. Never more than there are batches; 1 runs
        every batch in this process.
    on_done : callable(i, result), optional
        Called in this process as batch ``i`` finishes, in the order they finish.
    """
    n = len(batches)
    workers = min(usable_cores() if workers is None else check_count(workers, "workers"), n)
    results: list = [None] * n
    if workers <= 1:
        with model_blas_threads():
            for i, b in enumerate(batches):
                results[i] = task(model, b, options)
                if on_done is not None:
                    on_done(i, results[i])
        return results
    with worker_pool(model, options, workers) as pool:
        futures = {pool.submit(in_worker, task, b): i for i, b in enumerate(batches)}
        try:
            for fut in cf.as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                if on_done is not None:
                    on_done(i, results[i])
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return results
