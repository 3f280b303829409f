"""Time-contrastive / VIP losses and their index samplers (no network involved: fast)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ag2jax.vision.losses import (
    sample_frame_indices,
    sample_negative_indices,
    sample_vip_indices,
    similarity,
    tcn_loss,
    vip_loss,
)

# 3 clips x (frames i, j, k) x 2 dims, chosen by hand.
Z_TOY = np.array(
    [
        [[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]],
        [[0.0, 1.0], [0.0, 2.0], [2.0, 2.0]],
        [[-1.0, -1.0], [-1.0, 0.5], [1.0, 1.0]],
    ],
    np.float32,
)
NEG_TOY = np.array([[1, 2], [2, 0], [0, 1]], np.int32)


def _dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def _expected_tcn(z, neg, lambda_l1=1e-5, lambda_l2=1e-5):
    """Direct transcription of -log(e^S(a,p) / (e^S(a,p) + e^S(a,h) + sum_l e^S(a,n_l))),
    S = -L2."""
    total = 0.0
    for b in range(len(z)):
        zi, zj, zk = z[b]
        for anchor, hard, role in ((zi, zk, 0), (zk, zi, 2)):
            pos = math.exp(-_dist(anchor, zj))
            den = (
                pos
                + math.exp(-_dist(anchor, hard))
                + sum(math.exp(-_dist(anchor, z[n][role])) for n in neg[b])
            )
            total += -math.log(pos / den) / 2.0
    l_tcn = total / len(z)
    flat = z.reshape(-1, z.shape[-1])
    l1 = float(np.mean(np.abs(flat).sum(-1)))
    l2 = float(np.mean(np.sqrt((flat**2).sum(-1))))
    return l_tcn + lambda_l1 * l1 + lambda_l2 * l2, l_tcn, l1, l2


def test_tcn_matches_hand_computation():
    total, m = jax.jit(tcn_loss)(jnp.asarray(Z_TOY), jnp.asarray(NEG_TOY))
    want_total, want_tcn, want_l1, want_l2 = _expected_tcn(Z_TOY, NEG_TOY)
    np.testing.assert_allclose(float(m["l_tcn"]), want_tcn, rtol=1e-5)
    np.testing.assert_allclose(float(m["l1"]), want_l1, rtol=1e-6)
    np.testing.assert_allclose(float(m["l2"]), want_l2, rtol=1e-6)
    np.testing.assert_allclose(float(total), want_total, rtol=1e-5)
    # Heavier regulariser weights enter linearly.
    weighted = jax.jit(
        lambda z, n: tcn_loss(z, n, lambda_tcn=2.0, lambda_l1=0.5, lambda_l2=0.25)[0]
    )
    total2 = weighted(jnp.asarray(Z_TOY), jnp.asarray(NEG_TOY))
    np.testing.assert_allclose(
        float(total2), 2 * want_tcn + 0.5 * want_l1 + 0.25 * want_l2, rtol=1e-5
    )


def test_similarity_is_negative_unsquared_distance():
    np.testing.assert_allclose(
        float(similarity(jnp.array([0.0, 0.0]), jnp.array([3.0, 4.0]))), -5.0, rtol=1e-6
    )


def test_gradient_step_lowers_tcn_loss():
    loss_fn = jax.jit(lambda z: tcn_loss(z, jnp.asarray(NEG_TOY))[0])
    z = jnp.asarray(Z_TOY)
    before = float(loss_fn(z))
    after = float(loss_fn(z - 0.1 * jax.jit(jax.grad(loss_fn))(z)))
    assert after < before - 1e-3, (before, after)


def test_identical_embeddings_give_finite_gradients():
    z = jnp.ones((4, 3, 5))
    neg = sample_negative_indices(jax.random.PRNGKey(0), 4, 3)
    g = jax.jit(jax.grad(lambda z: tcn_loss(z, neg)[0]))(z)
    assert np.all(np.isfinite(np.asarray(g)))
    g = jax.jit(jax.grad(lambda z: vip_loss(z)[0]))(jnp.ones((4, 4, 5)))
    assert np.all(np.isfinite(np.asarray(g)))


def test_far_apart_embeddings_stay_finite():
    # Distances ~1e3 underflow a naive exp ratio to 0/0; log-sum-exp must stay finite.
    z = jnp.asarray(Z_TOY) * 1e3
    total, m = jax.jit(tcn_loss)(z, jnp.asarray(NEG_TOY))
    assert np.isfinite(float(total)) and float(m["l_tcn"]) >= 0.0


def test_tcn_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\[B, 3, D\]"):
        tcn_loss(jnp.zeros((3, 4, 2)), jnp.asarray(NEG_TOY))
    with pytest.raises(ValueError, match="neg_idx"):
        tcn_loss(jnp.asarray(Z_TOY), jnp.zeros((2, 2), jnp.int32))


def test_negatives_never_from_same_clip():
    batch, n = 6, 3
    keys = jax.random.split(jax.random.PRNGKey(1), 500)
    draws = jax.jit(jax.vmap(lambda k: sample_negative_indices(k, batch, n)))(keys)
    draws = np.asarray(draws)
    assert draws.shape == (500, batch, n)
    assert draws.min() >= 0 and draws.max() < batch
    own = np.arange(batch)[None, :, None]
    assert not np.any(draws == own), "a negative came from the anchor's own clip"
    assert all(len(set(row)) == n for row in draws.reshape(-1, n)), (
        "negatives within a row must be distinct"
    )
    assert len({tuple(map(tuple, d)) for d in draws}) > 100  # actually random
    assert set(np.unique(draws[:, 0])) == set(range(1, batch))  # every other clip gets used
    # Deterministic in the key.
    k = jax.random.PRNGKey(7)
    np.testing.assert_array_equal(
        sample_negative_indices(k, batch, n), sample_negative_indices(k, batch, n)
    )


def test_negative_sampler_needs_enough_clips():
    with pytest.raises(ValueError, match="num_negatives \\+ 1 = 4"):
        sample_negative_indices(jax.random.PRNGKey(0), 3, 3)
    assert sample_negative_indices(jax.random.PRNGKey(0), 4, 3).shape == (4, 3)


def test_frame_sampler_sorted_distinct_in_range():
    lengths = np.array([3, 4, 5, 17, 1000], np.int32)
    idx = jax.jit(jax.vmap(lambda k: sample_frame_indices(k, lengths)))(
        jax.random.split(jax.random.PRNGKey(2), 2000)
    )
    idx = np.asarray(idx)
    assert idx.shape == (2000, 5, 3) and idx.dtype == np.int32
    assert np.all(idx[..., 0] >= 0)
    assert np.all(idx[..., 0] < idx[..., 1]) and np.all(idx[..., 1] < idx[..., 2])
    assert np.all(idx[..., 2] < lengths[None, :])
    np.testing.assert_array_equal(idx[:, 0], np.tile([0, 1, 2], (2000, 1)))  # L=3 has one subset
    subsets = {tuple(t) for t in idx[:, 1]}
    assert subsets == {(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)}  # all subsets of 4 frames occur
    counts = np.bincount(idx[:, 3].ravel(), minlength=17)  # roughly uniform marginal coverage
    assert counts.min() > 0.5 * counts.mean()


def test_frame_sampler_rejects_short_clips():
    with pytest.raises(ValueError, match=">= 3 frames"):
        sample_frame_indices(jax.random.PRNGKey(0), np.array([5, 2]))


def test_vip_sampler_order():
    lengths = np.array([3, 4, 40], np.int32)
    keys = jax.random.split(jax.random.PRNGKey(3), 1000)
    idx = np.asarray(jax.jit(jax.vmap(lambda k: sample_vip_indices(k, lengths)))(keys))
    s, t, t1, g = np.moveaxis(idx, -1, 0)
    assert (
        np.all(s >= 0)
        and np.all(s <= t)
        and np.all(t1 == t + 1)
        and np.all(t1 <= g)
        and np.all(g < lengths)
    )
    assert np.all(s < g)


def _expected_vip(z, neg, gamma):
    """(1-gamma) * mean[||z0 - zg||] + log mean exp(1 + gamma ||z' - g|| - ||z - g||), r = -1."""
    d = lambda a, b: _dist(a, b)  # noqa: E731
    first = (1 - gamma) * np.mean([d(c[0], c[3]) for c in z])
    terms = [1 + gamma * d(c[2], c[3]) - d(c[1], c[3]) for c in z]
    if neg is not None:
        terms += [
            1 + gamma * d(z[n][2], z[b][3]) - d(z[n][1], z[b][3])
            for b in range(len(z))
            for n in neg[b]
        ]
    return first + math.log(np.mean([math.exp(x) for x in terms]))


def test_vip_matches_hand_computation():
    z = np.array(
        [
            [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [4.0, 0.0]],
            [[0.0, 3.0], [0.0, 2.0], [0.0, 1.5], [0.0, 0.0]],
        ],
        np.float32,
    )
    # Clip 0, by hand, gamma=0.5: ||z0-g||=4, exponent 1 + 0.5*2 - 3 = -1;
    # clip 1: 3 and 1 + 0.75 - 2 = -0.25.
    hand = 0.5 * (4 + 3) / 2 + math.log((math.exp(-1.0) + math.exp(-0.25)) / 2)
    total, m = jax.jit(lambda z: vip_loss(z, gamma=0.5, lambda_l1=0.0, lambda_l2=0.0))(
        jnp.asarray(z)
    )
    np.testing.assert_allclose(float(m["l_vip"]), hand, rtol=1e-5)
    np.testing.assert_allclose(float(total), hand, rtol=1e-5)
    neg = np.array([[1], [0]], np.int32)
    vip = jax.jit(vip_loss)
    _, m = vip(jnp.asarray(z), jnp.asarray(neg))  # default gamma = 0.98
    np.testing.assert_allclose(float(m["l_vip"]), _expected_vip(z, neg, 0.98), rtol=1e-5)
    total, _ = vip(jnp.asarray(z) * 1e3, jnp.asarray(neg))
    assert np.isfinite(float(total))
