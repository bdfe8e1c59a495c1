"""How many BLAS threads the model's products get (docs/design "Speed").

Every product of the two layers is small: at the default sizes the largest are a (100, 300) x
(300, 200) mini-batch product in training and a (B, 1800) x (1800, 200) product per frame in
generation. Split over BLAS threads they finish no sooner, and once another process wants the
same cores the threads wait for each other at every product. So training and generation run
their products on one BLAS thread, set here with threadpoolctl for the span of the work (and
restored after it, so the caller's own numpy keeps its settings), and work that can run side
by side is spread over processes, one per core, instead (:mod:`gesturegen.generation.pool`).
One thread also makes a training run's numbers independent of the machine's core count:
OpenBLAS's threaded products round differently from its single-threaded ones.
"""

from __future__ import annotations

import functools

from threadpoolctl import ThreadpoolController

__all__ = ["BLAS_THREADS", "model_blas_threads", "prepare_blas_threads"]

# One thread per process: the model's products are too small to split (see above).
BLAS_THREADS = 1


@functools.cache
def _controller() -> ThreadpoolController:
    # inspecting the loaded BLAS libraries costs ~0.2 ms; a kept controller limits in ~7 us
    return ThreadpoolController()


def prepare_blas_threads() -> None:
    """Inspect the loaded BLAS libraries now (10-15 ms, once per process), so that the first
    :func:`model_blas_threads` of a caller that counts milliseconds (a live stream's first
    push) does not pay for it."""
    _controller()


def model_blas_threads():
    """A context manager: BLAS on ``BLAS_THREADS`` thread(s) inside, the previous limits after.

    >>> with model_blas_threads():          # doctest: +SKIP
    ...     model = train(corpus)
    """
    return _controller().limit(limits=BLAS_THREADS, user_api="blas")
