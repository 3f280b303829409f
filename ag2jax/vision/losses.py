"""Time-contrastive (TCN) and VIP objectives on frame embeddings, plus their index samplers.

Similarity throughout is the negative (non-squared) Euclidean distance
``S(a, b) = -||a - b||_2``, computed with a gradient-safe square root (identical vectors give
distance 0 and a zero, not NaN, gradient).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import logsumexp

_SQRT_EPS = 1e-12  # squared distances below this count as 0 (distance error <= 1e-6)


def safe_l2(x: jax.Array, axis: int = -1) -> jax.Array:
    """``||x||_2`` along ``axis``, with gradient 0 (not NaN) where ``x`` is (numerically) zero."""
    sq = jnp.sum(jnp.square(x), axis=axis)
    nonzero = sq > _SQRT_EPS
    return jnp.where(nonzero, jnp.sqrt(jnp.where(nonzero, sq, 1.0)), 0.0)


def similarity(a: jax.Array, b: jax.Array) -> jax.Array:
    """``S(a, b) = -||a - b||_2`` over the last axis (broadcasting the leading ones)."""
    return -safe_l2(a - b)


def regularizer(z: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(L1, L2) = (mean ||z||_1, mean ||z||_2)`` over all embeddings (last axis = features)."""
    z = z.reshape(-1, z.shape[-1])
    return jnp.mean(jnp.sum(jnp.abs(z), axis=-1)), jnp.mean(safe_l2(z))


def _check_lengths(lengths: jax.Array, minimum: int) -> jax.Array:
    """``lengths`` as int32 [B]; when concrete (not traced), also checks every entry is
    ``>= minimum``."""
    try:
        host = np.asarray(lengths)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        host = None
    if host is not None:
        if host.ndim != 1:
            raise ValueError(f"lengths must be 1-D [num_clips], got shape {host.shape}")
        if host.size and int(host.min()) < minimum:
            raise ValueError(
                f"every clip needs >= {minimum} frames, got lengths with minimum {int(host.min())}"
            )
    lengths = jnp.asarray(lengths, jnp.int32)
    if lengths.ndim != 1:
        raise ValueError(f"lengths must be 1-D [num_clips], got shape {tuple(lengths.shape)}")
    return lengths


def _check_neg(neg_idx: jax.Array, batch: int) -> None:
    if neg_idx.ndim != 2 or neg_idx.shape[0] != batch or neg_idx.shape[1] < 1:
        raise ValueError(
            f"neg_idx must have shape [B={batch}, num_negatives>=1], got {tuple(neg_idx.shape)}"
        )


def tcn_loss(
    z: jax.Array,
    neg_idx: jax.Array,
    *,
    lambda_tcn: float = 1.0,
    lambda_l1: float = 1e-5,
    lambda_l2: float = 1e-5,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Time-contrastive loss of Ag2Manip (TCN with in-batch negatives) plus the L1/L2 regulariser.

    ``z``: float [B, 3, D], embeddings of frames ``i < j < k`` of each of ``B`` clips.
    ``neg_idx``: int [B, N], for every clip ``b`` the indices of ``N`` *other* clips of the batch
    (see :func:`sample_negative_indices`); negative ``l`` for an anchor is the embedding of the same
    frame role (i or k) in clip ``neg_idx[b, l]``.

    Forward direction (anchor i, positive j, hard negative k)::

        L_fwd = -log( e^S(zi,zj) / (e^S(zi,zj) + e^S(zi,zk) + sum_l e^S(zi, zi^(l))) )

    backward direction (anchor k, positive j, hard negative i)::

        L_bwd = -log( e^S(zk,zj) / (e^S(zk,zj) + e^S(zk,zi) + sum_l e^S(zk, zk^(l))) )

    each evaluated as ``logsumexp(all logits) - S(positive)`` for numerical stability, and
    ``L_tcn = mean_b (L_fwd + L_bwd) / 2``.  The regulariser over all 3B embeddings is
    ``L1 = mean ||z||_1``, ``L2 = mean ||z||_2`` and the total is
    ``lambda_tcn * L_tcn + lambda_l1 * L1 + lambda_l2 * L2``.  The defaults (1, 1e-5, 1e-5) are
    those of Ag2Manip's public code; the paper writes the regulariser as
    ``lambda (||z||_1 + ||z||_2)`` with a single ``lambda = 1``.

    Returns ``(total, metrics)`` with metrics ``l_tcn, l_fwd, l_bwd, l1, l2, l_reg`` where
    ``l_reg = L1 + L2`` (unweighted) and ``acc`` = fraction of anchors whose positive is their
    most similar candidate.
    """
    if z.ndim != 3 or z.shape[1] != 3:
        raise ValueError(
            f"tcn_loss expects z of shape [B, 3, D] (frames i<j<k per clip), got {tuple(z.shape)}"
        )
    _check_neg(neg_idx, z.shape[0])
    z = z.astype(jnp.float32)
    zi, zj, zk = z[:, 0], z[:, 1], z[:, 2]

    def direction(anchor: jax.Array, hard: jax.Array) -> tuple[jax.Array, jax.Array]:
        negs = anchor[neg_idx]  # [B, N, D]: same frame role in other clips
        logits = jnp.concatenate(
            [
                similarity(anchor, zj)[:, None],
                similarity(anchor, hard)[:, None],
                similarity(anchor[:, None], negs),
            ],
            axis=1,
        )  # [B, 2 + N]; column 0 is the positive
        loss = logsumexp(logits, axis=1) - logits[:, 0]
        return loss, (jnp.argmax(logits, axis=1) == 0).astype(jnp.float32)

    l_fwd, acc_fwd = direction(zi, zk)
    l_bwd, acc_bwd = direction(zk, zi)
    l_tcn = jnp.mean(0.5 * (l_fwd + l_bwd))
    l1, l2 = regularizer(z)
    total = lambda_tcn * l_tcn + lambda_l1 * l1 + lambda_l2 * l2
    metrics = {
        "l_tcn": l_tcn,
        "l_fwd": jnp.mean(l_fwd),
        "l_bwd": jnp.mean(l_bwd),
        "l1": l1,
        "l2": l2,
        "l_reg": l1 + l2,
        "acc": jnp.mean(0.5 * (acc_fwd + acc_bwd)),
    }
    return total, metrics


def vip_loss(
    z: jax.Array,
    neg_idx: jax.Array | None = None,
    *,
    gamma: float = 0.98,
    lambda_vip: float = 1.0,
    lambda_l1: float = 1e-5,
    lambda_l2: float = 1e-5,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Value-Implicit Pre-training objective (Ma et al. 2022, "VIP") with
    ``V(o; g) = S(phi(o), phi(g))``.

    ``z``: float [B, 4, D] = embeddings of ``(o_0, o_t, o_{t+1}, g)`` per clip: an initial frame,
    a frame and its successor, and the goal frame (see :func:`sample_vip_indices`).  With the
    reward ``r = -1`` for every non-goal transition (the sampler never picks ``o_t = g``)::

        L_vip = (1 - gamma) * mean_b[ -V(o_0; g) ]
                + log mean_{(o, o'; g)} exp( -(r + gamma * V(o'; g) - V(o; g)) )

    i.e. ``(1-gamma) E||phi(o_0)-phi(g)||
    + log E exp(1 + gamma ||phi(o')-phi(g)|| - ||phi(o)-phi(g)||)``,
    the sign convention of the authors' released implementation; the log-mean-exp is computed as
    ``logsumexp - log(n)``.  When ``neg_idx`` [B, N] is given, the pairs ``(o_t, o_{t+1})`` of the
    clips ``neg_idx[b]`` are added to the second expectation with clip ``b``'s goal (also ``r=-1``),
    as VIP does with its shuffled negatives.  Total = ``lambda_vip * L_vip + lambda_l1 * L1 +
    lambda_l2 * L2`` with the same L1/L2 regulariser as :func:`tcn_loss`.
    """
    if z.ndim != 3 or z.shape[1] != 4:
        raise ValueError(
            f"vip_loss expects z of shape [B, 4, D] (o_0, o_t, o_t+1, goal), got {tuple(z.shape)}"
        )
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"vip_loss gamma={gamma!r} must lie in (0, 1)")
    z = z.astype(jnp.float32)
    z0, zt, zt1, zg = z[:, 0], z[:, 1], z[:, 2], z[:, 3]
    reward = -1.0
    v0 = similarity(z0, zg)
    vt, vt1 = similarity(zt, zg), similarity(zt1, zg)
    if neg_idx is not None:
        _check_neg(neg_idx, z.shape[0])
        vt = jnp.concatenate([vt, similarity(zt[neg_idx], zg[:, None]).reshape(-1)])
        vt1 = jnp.concatenate([vt1, similarity(zt1[neg_idx], zg[:, None]).reshape(-1)])
    exponent = -(reward + gamma * vt1 - vt)
    l_vip = (1.0 - gamma) * jnp.mean(-v0) + logsumexp(exponent) - jnp.log(exponent.shape[0])
    l1, l2 = regularizer(z)
    total = lambda_vip * l_vip + lambda_l1 * l1 + lambda_l2 * l2
    return total, {"l_vip": l_vip, "l1": l1, "l2": l2, "l_reg": l1 + l2, "v0": jnp.mean(v0)}


def sample_frame_indices(rng: jax.Array, lengths: jax.Array) -> jax.Array:
    """Three distinct sorted frame indices ``i < j < k`` in ``[0, L_b)`` per clip; int32 [B, 3].

    Uniform over the 3-subsets of each clip's frames: draw ``a ~ U[0, L)``, ``b ~ U[0, L-1)``,
    ``c ~ U[0, L-2)`` and map ``b``, ``c`` to the b-th / c-th element of ``[0, L)`` with the
    earlier draws removed (sampling without replacement), then sort.  Requires every ``L >= 3``
    (checked when ``lengths`` is concrete).
    """
    lengths = _check_lengths(lengths, 3)
    ka, kb, kc = jax.random.split(rng, 3)
    shape = lengths.shape
    a = jax.random.randint(ka, shape, 0, lengths)
    b = jax.random.randint(kb, shape, 0, lengths - 1)
    c = jax.random.randint(kc, shape, 0, lengths - 2)
    b = b + (b >= a)
    lo, hi = jnp.minimum(a, b), jnp.maximum(a, b)
    c = c + (c >= lo)
    c = c + (c >= hi)
    return jnp.sort(jnp.stack([a, b, c], axis=1), axis=1).astype(jnp.int32)


def sample_vip_indices(rng: jax.Array, lengths: jax.Array) -> jax.Array:
    """VIP frame indices ``(s, t, t+1, g)`` per clip; int32 [B, 4].

    ``s ~ U[0, L-2]`` (initial frame), ``g ~ U[s+1, L-1]`` (goal), ``t ~ U[s, g-1]``, so
    ``s <= t < t+1 <= g`` and the transition never starts at the goal (reward -1).
    """
    lengths = _check_lengths(lengths, 2)
    ks, kg, kt = jax.random.split(rng, 3)
    s = jax.random.randint(ks, lengths.shape, 0, lengths - 1)
    g = jax.random.randint(kg, lengths.shape, s + 1, lengths)
    t = jax.random.randint(kt, lengths.shape, s, g)
    return jnp.stack([s, t, t + 1, g], axis=1).astype(jnp.int32)


def sample_negative_indices(rng: jax.Array, batch_size: int, num_negatives: int) -> jax.Array:
    """For each clip ``b`` of a batch, ``num_negatives`` distinct indices of *other* clips;
    int32 [B, N].

    Row ``b`` is ``(b + o) mod B`` for ``N`` distinct offsets ``o`` drawn uniformly from
    ``1..B-1``, so it never contains ``b``.  Deterministic given ``rng``.  Needs
    ``batch_size >= num_negatives + 1``.
    """
    batch_size, num_negatives = int(batch_size), int(num_negatives)
    if num_negatives < 1:
        raise ValueError(f"num_negatives={num_negatives} must be >= 1")
    if batch_size < num_negatives + 1:
        raise ValueError(
            f"a batch of {batch_size} clips cannot supply {num_negatives} negatives "
            "from other clips; "
            f"need batch_size >= num_negatives + 1 = {num_negatives + 1}"
        )
    scores = jax.random.uniform(rng, (batch_size, batch_size - 1))
    offsets = jnp.argsort(scores, axis=1)[:, :num_negatives] + 1
    return ((jnp.arange(batch_size)[:, None] + offsets) % batch_size).astype(jnp.int32)
