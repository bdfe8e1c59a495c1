"""The generation loop of the stack: B Gibbs chains advanced frame by frame.

This is the hot path of generation. The loop body allocates no arrays:
every product writes into a preallocated buffer (``np.dot(..., out=...)``), the histories
are ring buffers written twice (slot ``s`` and ``s + order``) so that the last ``order``
frames are always one contiguous view, precomputed once per ring slot, and everything that
depends only on the labels (features, factor gains, label-shifted biases) and the random
numbers are prepared for a chunk of frames at a time, outside the per-frame loop. With B
chains every matrix-vector product becomes a (B, .) x (., .) matrix-matrix product.

Per frame and chain the loop costs (multiply-adds): ``2 m V F + F (V + H)`` for the dynamic
biases, ``4 K V F`` for K Gibbs steps of the factored top layer (with ``V = H`` the paper's
300, F = 200), and ``(n C + H) C`` for the bottom layer's mean-field pass;
:func:`flops_per_frame` counts them.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from .threads import model_blas_threads, prepare_blas_threads

CHUNK_FRAMES = 64   # frames whose label terms and random numbers are prepared at once


def flops_per_frame(stack, *, gibbs_steps: int = 30) -> dict[str, int]:
    """Floating-point operations (2 per multiply-add) one generated frame of one chain needs."""
    c, f = stack.crbm, stack.fcrbm
    V, H, F, m = f.n_visible, f.n_hidden, f.factors, f.order
    C, n = c.n_visible, c.order
    dynamic = 2 * (m * V * F + F * V + m * V * F + F * H)
    gibbs = 2 * gibbs_steps * (V * F + F * H + H * F + F * V)
    bottom = 2 * (n * C * C + V * C)
    return {"dynamic": dynamic, "gibbs": gibbs, "bottom": bottom, "total": dynamic + gibbs + bottom}


def seed_state(stack, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bottom history (B, n, C) and top history (B, m, H) from seed frames (B, S, C)."""
    crbm, n, m = stack.crbm, stack.crbm.order, stack.fcrbm.order
    B, S, C = seed.shape
    need = n + m
    if S < need:
        seed = np.concatenate([np.repeat(seed[:, :1], need - S, axis=1), seed], axis=1)
    seed = seed[:, -need:]                                               # (B, n+m, C)
    win = np.moveaxis(np.lib.stride_tricks.sliding_window_view(seed, n + 1, axis=1), -1, 2)   # (B, m, n+1, C)
    past = win[:, :, :n].reshape(B * m, n * C).astype(crbm.dtype)
    h = crbm.hidden_probs(win[:, :, n].reshape(B * m, C).astype(crbm.dtype), past)
    return seed[:, m:], h.reshape(B, m, crbm.n_hidden)


class ChainParams:
    """The stack's parameters as the loop reads them: in ``dtype``, contiguous, the transposed
    ones copied once. :func:`run_chains` makes them on every call unless given them; a
    :class:`ChainRunner` makes them once. They are a copy: parameters changed afterwards
    (training) need new ones."""

    def __init__(self, stack, dtype):
        dt = self.dtype = np.dtype(dtype)

        def cast(a):
            return np.ascontiguousarray(a, dtype=dt)

        cp, fp = stack.crbm.params, stack.fcrbm.params
        self.A_b, self.WT_b, self.a_b = cast(cp["A"]), cast(cp["W"].T), cast(cp["a"])
        self.D, self.d = cast(fp["D"]), cast(fp["d"])
        self.Wz, self.Az, self.Bz, self.Qv, self.Qh = (cast(fp[k]) for k in ("Wz", "Az", "Bz", "Qv", "Qh"))
        self.a_t, self.b_t = cast(fp["a"]), cast(fp["b"])
        self.Ap, self.Bp = cast(fp["Ap"]), cast(fp["Bp"])
        self.AvT, self.BhT = cast(fp["Av"].T), cast(fp["Bh"].T)
        self.Wv, self.WvT, self.Wh, self.WhT = cast(fp["Wv"]), cast(fp["Wv"].T), cast(fp["Wh"]), cast(fp["Wh"].T)


def run_chains(stack, seed: np.ndarray | None, labels: np.ndarray, **kwargs):
    """Generate (B, T, C) normalised frames; see :meth:`HFCRBM.generate` for the meaning.

    ``state=(bottom, top)``, the histories a previous call returned with ``return_state=True``
    (bottom frames (B, n, C) and top-layer visible vectors (B, m, V), oldest first), continues
    those chains instead of starting from ``seed`` (which may then be None); with
    ``return_state=True`` the result is ``(frames, state)``. Continuing is the same
    computation as one longer call; the random numbers are drawn per call, in chunks of
    ``CHUNK_FRAMES`` frames, so the draws match only when the calls split the frames alike
    (with ``init_noise=0``, whatever the split: then the only draws are the uniforms).
    ``draws="frame"`` draws them frame by frame instead (a frame's uniforms, then its noise),
    so that any split of the frames into calls draws the same numbers, the same as calls of one
    frame each (live generation, which advances by whatever frames a push makes ready).
    ``params``, a :class:`ChainParams` of this stack, saves preparing them on every call.

    BLAS runs single-threaded inside the loop (:mod:`.threads`): its products (B rows; at
    most m V x F = 1800 x 200 at the default sizes) are too small to split, and threads
    contending for them made batched chains slower than one after the other.
    """
    with model_blas_threads():
        return _run_chains(stack, seed, labels, **kwargs)


def _run_chains(stack, seed: np.ndarray | None, labels: np.ndarray, *, gibbs_steps: int,
                rngs: list[np.random.Generator], dtype: np.dtype, init_noise: float,
                mean_field_last: bool, state: tuple[np.ndarray, np.ndarray] | None = None,
                return_state: bool = False, params: ChainParams | None = None, draws: str = "chunk"):
    B, T, _ = labels.shape
    runner = ChainRunner(stack, seed, n_chains=B, gibbs_steps=gibbs_steps, rngs=rngs, dtype=dtype,
                         init_noise=init_noise, mean_field_last=mean_field_last, state=state, params=params,
                         draws=draws, chunk_frames=min(CHUNK_FRAMES, T) if T else 1)
    out = runner._advance(labels)              # run_chains has set the BLAS threads
    return (out, runner.state()) if return_state else out


class ChainRunner:
    """B chains of the stack that keep their buffers and histories from call to call.

    :func:`run_chains` makes one for each call. A caller that advances the same chains a few
    frames at a time (a live stream, a frame or two a push) keeps one instead, which saves
    preparing the buffers and the ring of histories on every call; the frames are the same,
    bit for bit, as those of :func:`run_chains` continued with ``state`` (the settings mean
    the same; with ``draws="chunk"`` the draws match only for the same split into calls).

    ``advance(labels)`` takes labels (B, T, L) and returns the next T frames (B, T, C);
    ``state()`` the histories, as :func:`run_chains` returns them.
    """

    def __init__(self, stack, seed: np.ndarray | None = None, *, n_chains: int, gibbs_steps: int,
                 rngs: list[np.random.Generator], dtype: np.dtype, init_noise: float, mean_field_last: bool,
                 state: tuple[np.ndarray, np.ndarray] | None = None, params: ChainParams | None = None,
                 draws: str = "chunk", chunk_frames: int = CHUNK_FRAMES):
        crbm, fcrbm = stack.crbm, stack.fcrbm
        B, n, m, K = int(n_chains), crbm.order, fcrbm.order, gibbs_steps
        C, V, H, F = crbm.n_visible, fcrbm.n_visible, fcrbm.n_hidden, fcrbm.factors
        Fe, L = fcrbm.features, fcrbm.n_labels
        if state is None and (seed.shape[0] != B or seed.shape[2] != C):
            raise ValueError(f"seed shape {seed.shape} does not fit {B} chains of {C} channels")
        if state is not None and (state[0].shape != (B, n, C) or state[1].shape != (B, m, V)):
            raise ValueError(f"state shapes {state[0].shape}, {state[1].shape} do not fit {B} chains "
                             f"(expected ({B}, {n}, {C}) and ({B}, {m}, {V}))")
        if K < 1:
            raise ValueError(f"gibbs_steps must be >= 1, got {K}")
        if draws not in ("chunk", "frame"):
            raise ValueError(f"draws must be 'chunk' or 'frame', got {draws!r}")
        dt = np.dtype(dtype)
        self.stack, self.n_chains, self.gibbs_steps, self.rngs = stack, B, K, rngs
        self.init_noise, self.mean_field_last, self.draws = init_noise, mean_field_last, draws
        self.params = params if params is not None and params.dtype == dt else ChainParams(stack, dt)
        self._dims = (B, n, m, K, C, L)             # what _advance and state() read
        self._dt = dt
        # ring buffers holding each frame twice, and one contiguous "last order frames" view per slot
        hist_b, hist_t = seed_state(stack, seed) if state is None else state
        self._ring_b = ring_b = np.empty((B, 2 * n, C), dt)
        self._ring_t = ring_t = np.empty((B, 2 * m, V), dt)
        ring_b[:, :n] = hist_b
        ring_b[:, n:] = hist_b
        ring_t[:, :m] = hist_t
        ring_t[:, m:] = hist_t
        self._past_b = [ring_b[:, s + 1:s + 1 + n].reshape(B, n * C) for s in range(n)]   # views, no copies
        self._past_t = [ring_t[:, s + 1:s + 1 + m].reshape(B, m * V) for s in range(m)]
        self._last_t = [ring_t[:, s] for s in range(m)]
        self._t = 0                          # frames made so far: the ring's position
        # per-chunk buffers: labels, features, gains, biases, random numbers
        c = self._chunk = max(1, int(chunk_frames))
        self._Yc = np.empty((c, B, L), dt)
        self._Zc = np.empty((c, B, Fe), dt)
        self._GW, self._GA, self._GB = (np.empty((c, B, F), dt) for _ in range(3))
        self._SA, self._SB = np.empty((c, B, V), dt), np.empty((c, B, H), dt)
        self._U = np.empty((B, c, K, H), dt)
        self._NZ = np.empty((B, c, V), dt)
        # per-frame buffers
        self._fa, self._fb, self._fv, self._fh = (np.empty((B, F), dt) for _ in range(4))
        self._ahat, self._vin, self._v = np.empty((B, V), dt), np.empty((B, V), dt), np.empty((B, V), dt)
        self._bhat, self._hp, self._hs = np.empty((B, H), dt), np.empty((B, H), dt), np.empty((B, H), dt)
        self._x, self._xw = np.empty((B, C), dt), np.empty((B, C), dt)
        prepare_blas_threads()                  # not on the first advance

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The histories (bottom frames (B, n, C), top visibles (B, m, V)), oldest first: copies."""
        _, n, m = self._dims[:3]
        # each frame sits in two slots, so the last `order` frames, oldest first, are one slice
        tb, tt = self._t % n, self._t % m
        return self._ring_b[:, tb:tb + n].copy(), self._ring_t[:, tt:tt + m].copy()

    def advance(self, labels: np.ndarray) -> np.ndarray:
        """The next T frames (B, T, C), float64, for labels (B, T, L) (BLAS as in :func:`run_chains`)."""
        with model_blas_threads():
            return self._advance(labels)

    def _advance(self, labels: np.ndarray) -> np.ndarray:
        B, n, m, K, C, L = self._dims
        if labels.ndim != 3 or labels.shape[0] != B:
            raise ValueError(f"labels of shape {labels.shape} do not fit {B} chains")
        T = labels.shape[1]
        if labels.shape[2] != L:
            raise ValueError(f"labels have {labels.shape[2]} columns, the model expects {L}")
        p, dt, rngs = self.params, self._dt, self.rngs
        init_noise, mean_field_last = self.init_noise, self.mean_field_last
        A_b, WT_b, a_b = p.A_b, p.WT_b, p.a_b                                  # (nC, C), (H_b, C), (C,)
        D, d, Wz, Az, Bz, Qv, Qh = p.D, p.d, p.Wz, p.Az, p.Bz, p.Qv, p.Qh
        a_t, b_t, Ap, Bp = p.a_t, p.b_t, p.Ap, p.Bp                             # Ap, Bp: (mV, F)
        AvT, BhT = p.AvT, p.BhT                                                 # (F, V), (F, H)
        Wv, WvT, Wh, WhT = p.Wv, p.WvT, p.Wh, p.WhT
        ring_b, ring_t, past_b, past_t, last_t = self._ring_b, self._ring_t, self._past_b, self._past_t, self._last_t
        Yc, Zc, GW, GA, GB, SA, SB, U, NZ = (self._Yc, self._Zc, self._GW, self._GA, self._GB, self._SA, self._SB,
                                             self._U, self._NZ)
        fa, fb, fv, fh, ahat, vin, v = self._fa, self._fb, self._fv, self._fh, self._ahat, self._vin, self._v
        bhat, hp, hs, x, xw = self._bhat, self._hp, self._hs, self._x, self._xw
        out = np.empty((B, T, C), dt)
        c, t0 = self._chunk, self._t

        for c0 in range(0, T, c):
            cj = min(c, T - c0)
            # label -> features -> factor gains and label-shifted biases, for the whole chunk
            np.copyto(Yc[:cj], labels[:, c0:c0 + cj].transpose(1, 0, 2), casting="unsafe")
            np.matmul(Yc[:cj], D, out=Zc[:cj])
            Zc[:cj] += d
            np.matmul(Zc[:cj], Wz, out=GW[:cj])
            np.matmul(Zc[:cj], Az, out=GA[:cj])
            np.matmul(Zc[:cj], Bz, out=GB[:cj])
            np.matmul(Zc[:cj], Qv, out=SA[:cj])
            SA[:cj] += a_t
            np.matmul(Zc[:cj], Qh, out=SB[:cj])
            SB[:cj] += b_t
            for b in range(B):                  # each chain draws from its own generator, in frame order
                if self.draws == "chunk":
                    rngs[b].random(dtype=dt, out=U[b, :cj])
                    if init_noise:
                        rngs[b].standard_normal(dtype=dt, out=NZ[b, :cj])
                    continue
                for j in range(cj):
                    rngs[b].random(dtype=dt, out=U[b, j])
                    if init_noise:
                        rngs[b].standard_normal(dtype=dt, out=NZ[b, j])
            if init_noise:
                NZ[:, :cj] *= init_noise

            for j in range(cj):
                t = t0 + c0 + j
                st, sb = (t - 1) % m, (t - 1) % n          # slots of frame t-1
                # dynamic biases from the top layer's past, gated by the labels
                np.dot(past_t[st], Ap, out=fa)
                fa *= GA[j]
                np.dot(fa, AvT, out=ahat)
                ahat += SA[j]
                np.dot(past_t[st], Bp, out=fb)
                fb *= GB[j]
                np.dot(fb, BhT, out=bhat)
                bhat += SB[j]
                g = GW[j]
                if init_noise:
                    np.add(last_t[st], NZ[:, j], out=v)
                else:
                    np.copyto(v, last_t[st])
                for k in range(K):
                    np.dot(v, Wv, out=fv)
                    fv *= g
                    np.dot(fv, WhT, out=hp)
                    hp += bhat
                    expit(hp, out=hp)
                    if mean_field_last and k == K - 1:
                        h = hp
                    else:
                        np.less(U[:, j, k], hp, out=hs)
                        h = hs
                    np.dot(h, Wh, out=fh)
                    fh *= g
                    np.dot(fh, WvT, out=vin)
                    vin += ahat
                    expit(vin, out=v)
                s = t % m
                ring_t[:, s] = v
                ring_t[:, s + m] = v
                # bottom layer, one mean-field pass: x = a + past A + W h
                np.dot(past_b[sb], A_b, out=x)
                np.dot(v, WT_b, out=xw)
                x += xw
                x += a_b
                s = t % n
                ring_b[:, s] = x
                ring_b[:, s + n] = x
                out[:, c0 + j] = x
        self._t = t0 + T
        return out.astype(np.float64, copy=False)
