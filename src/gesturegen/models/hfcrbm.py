"""The stack: the paper's modified HFCRBM, a CRBM under a label-gated FCRBM.

Chiu & Marsella section 3.3: the bottom CRBM (with its autoregressive links) learns motion
features; the top FCRBM, whose visible units are the CRBM's hidden probabilities, learns
their dynamics conditioned on the prosody labels. Frames here are z-scored arm channels
(normalised space); a frame ``t`` of the stack needs ``n`` bottom frames of history for the
bottom hidden vector and ``m`` hidden vectors of history for the top layer, so a sequence of
``T`` frames gives ``T - n - m`` top-layer training frames.
"""

from __future__ import annotations

import numpy as np

from ..defaults import GIBBS_STEPS
from .chains import run_chains, seed_state
from .crbm import CRBM, history_windows
from .fcrbm import FCRBM


class HFCRBM:
    """A trained (or initialised) CRBM + FCRBM pair.

    Parameters
    ----------
    crbm : CRBM
        Bottom layer, visible = arm channels (C).
    fcrbm : FCRBM
        Top layer, visible = the CRBM's hidden units.
    """

    def __init__(self, crbm: CRBM, fcrbm: FCRBM):
        if fcrbm.n_visible != crbm.n_hidden:
            raise ValueError(f"the FCRBM has {fcrbm.n_visible} visible units but the CRBM "
                             f"{crbm.n_hidden} hidden units")
        self.crbm = crbm
        self.fcrbm = fcrbm

    @property
    def n_channels(self) -> int:
        return self.crbm.n_visible

    @property
    def n_labels(self) -> int:
        return self.fcrbm.n_labels

    @property
    def context_frames(self) -> int:
        """Frames of history one generated frame depends on: ``n + m``."""
        return self.crbm.order + self.fcrbm.order

    # ------------------------------------------------------------------ sequences
    def hidden_probabilities(self, x: np.ndarray) -> np.ndarray:
        """Bottom hidden probabilities of frames ``n .. T-1`` of one sequence x (T, C) -> (T-n, H)."""
        v, past = history_windows(np.asarray(x, dtype=self.crbm.dtype), self.crbm.order)
        return self.crbm.hidden_probs(v, past)

    def top_windows(self, x: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Top-layer training frames of one sequence: ``(v, past, y)`` for frames ``n+m .. T-1``.

        Shapes ``(T-n-m, H)``, ``(T-n-m, m*H)``, ``(T-n-m, L)``.
        """
        h = self.hidden_probabilities(x)
        v, past = history_windows(h, self.fcrbm.order)
        y = np.asarray(labels, dtype=self.fcrbm.dtype)[self.context_frames:]
        return v, past, y

    def free_energy(self, x: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """Top-layer free energy of each frame ``n+m .. T-1`` of a sequence [shape=(T-n-m,)]."""
        v, past, y = self.top_windows(x, labels)
        return self.fcrbm.free_energy(v, self.fcrbm.context(past, y))

    def predict(self, history: np.ndarray, labels: np.ndarray, *, steps: int = 30,
                rng: np.random.Generator | None = None) -> np.ndarray:
        """One-step prediction of the next arm frame from ``n + m`` frames of history.

        Parameters
        ----------
        history : np.ndarray [shape=(N, n+m, C)], normalised
        labels : np.ndarray [shape=(N, L)]
            The label vector of the frame being predicted.
        steps, rng
            Gibbs steps of the top layer; mean-field (deterministic) when ``rng`` is None.

        Returns
        -------
        np.ndarray [shape=(N, C)]: the bottom layer's mean-field frame.
        """
        history = np.asarray(history, dtype=self.crbm.dtype)
        N = history.shape[0]
        # the bottom past and the bottom hidden vectors of the last m frames, as generation seeds them
        past_b, h = seed_state(self, history)
        v_top = self.fcrbm.predict(h.reshape(N, -1), np.asarray(labels, dtype=self.fcrbm.dtype), steps=steps, rng=rng)
        return self.crbm.visible_mean(v_top, past_b.reshape(N, -1))

    def generate(self, seed: np.ndarray, labels: np.ndarray, *, gibbs_steps: int = GIBBS_STEPS,
                 rng=None, dtype="float32", init_noise: float = 0.01,
                 mean_field_last: bool = False) -> np.ndarray:
        """Generate normalised arm frames for a label sequence, frame by frame.

        docs/design ("Generation"): per frame the top layer's visible starts at the previous
        frame's value plus Gaussian noise of std ``init_noise``, alternates hidden sampling
        and visible mean-field ``gibbs_steps`` times (the last hidden pass is a sample, as a
        plain-numpy HFCRBM written before this package found best, docs/design; or the
        probabilities when ``mean_field_last``), and ends on a visible mean-field pass; the
        CRBM maps that vector down in one mean-field pass, ``x_t = a + past A + W h`` (the
        bottom hidden units are never sampled).

        Parameters
        ----------
        seed : np.ndarray [shape=(S, C) or (B, S, C)], normalised
            Initial frames; the last ``n + m`` are used, fewer are left-padded by repeating
            the first one (a single neutral frame is enough).
        labels : np.ndarray [shape=(T, L) or (B, T, L)]
            The label vector of every frame to generate; ``B`` utterances of one length are
            generated together, their chains batched into matrix-matrix products.
        gibbs_steps : int
        rng : Generator, int, sequence of B Generators, or None
            Chain b uses ``rng[b]``; a single Generator (or seed) for ``B > 1`` is split with
            ``Generator.spawn(B)``. Batched output equals per-utterance output with the same
            per-chain generator up to floating-point rounding of the matrix products.
        dtype : "float32" or "float64"
            Arithmetic of the loop (float32 is about twice as fast).

        Returns
        -------
        np.ndarray [shape=(T, C) or (B, T, C)], float64, normalised arm frames.
        """
        labels = np.asarray(labels, dtype=np.float64)
        single = labels.ndim == 2
        labels3 = labels[None] if single else labels
        B = labels3.shape[0]
        seed = np.asarray(seed, dtype=np.float64)
        seed3 = np.broadcast_to(seed, (B,) + seed.shape) if seed.ndim == 2 else seed
        if isinstance(rng, (list, tuple)):
            rngs = list(rng)
        else:
            g = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
            rngs = [g] if B == 1 else g.spawn(B)
        if len(rngs) != B:
            raise ValueError(f"{len(rngs)} generators for {B} chains")
        out = run_chains(self, seed3, labels3, gibbs_steps=int(gibbs_steps), rngs=rngs,
                         dtype=np.dtype(dtype), init_noise=float(init_noise),
                         mean_field_last=bool(mean_field_last))
        return out[0] if single else out
