"""Self-fed histories for the top layer: training it on the past that generation will give it.

The FCRBM is trained on windows of real history (the CRBM's hidden probabilities of real
frames), but at generation every past frame is one it made itself. Small errors put it in
histories it never saw, and the measured result is motion that settles into a still pose or
loses the speech (``docs/model-selection.md``). The remedy here is the one of Venkatraman,
Hebert & Bagnell 2015, "Improving multi-step prediction of learned time series models"
(Data as Demonstrator), in the spirit of scheduled sampling (Bengio et al. 2015): replace
part of the training histories by the model's own multi-step predictions, and keep the real
next frame as the target, so the model learns to return from where its own errors lead.

:func:`self_fed_pasts` builds those histories for every training frame of every segment at
once. Depth ``K`` repeats "predict every frame from the previous sequence's windows" ``K``
times, starting from the real sequence: after one pass each frame is a one-step prediction
from real history, after ``K`` passes the most recent frame of every window has been fed
through the model ``K`` times, as ``K`` steps of generation would. Each prediction is the
generation loop's per-frame rule (:meth:`FCRBM.predict` with sampled hidden units,
``gibbs_steps`` alternations, a mean-field visible pass at the end); the first ``m`` frames
of a segment stay real (generation's seed) and no window crosses a segment.
"""

from __future__ import annotations

import numpy as np

from .crbm import history_windows
from .fcrbm import FCRBM


def self_fed_pasts(fcrbm: FCRBM, segments, *, depth: int, gibbs_steps: int,
                   rng: np.random.Generator | None) -> np.ndarray:
    """The top layer's training histories with their frames replaced by its own predictions.

    Parameters
    ----------
    fcrbm : FCRBM
    segments : sequence of (v, past, y)
        Per training segment, its top-layer training frames as :meth:`HFCRBM.top_windows`
        returns them: targets (N, V), real histories (N, m*V), labels (N, L).
    depth : int
        Passes of the model over the sequence (0 returns the real histories).
    gibbs_steps : int
        Gibbs alternations of each prediction (generation's ``gibbs_steps``).
    rng : Generator or None
        Draws the hidden samples; None predicts mean-field (deterministic).

    Returns
    -------
    np.ndarray [shape=(sum N, m*V)]: the histories, in the order of ``segments``' rows.
    """
    m, V = fcrbm.order, fcrbm.n_visible
    out = [np.empty((0, m * V), fcrbm.dtype)]
    for v, past, y in segments:
        if not len(v):
            continue                     # a segment without training frames has no history
        real = np.concatenate([past[0].reshape(m, V), v])   # the sequence the windows came from
        seq = real
        for _ in range(depth):
            pred = fcrbm.predict(history_windows(seq, m)[1], y, steps=gibbs_steps, rng=rng)
            seq = np.concatenate([real[:m], pred.astype(real.dtype, copy=False)])
        out.append(history_windows(seq, m)[1])
    return np.concatenate(out)
