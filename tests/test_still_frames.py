"""Still frames (`ag2jax.rl.still_frames`): a frame equal to the env's previous one keeps its
similarity; only the changed ones reach the encoder, in chunks; the reward is the same."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ag2jax.rl.still_frames import distance_similarity, reused_similarity

N, H = 10, 4


def _counting_embed(calls: list):
    """A linear 'encoder' that records the batch size of every call it gets."""

    def embed(v, x):
        jax.debug.callback(lambda b: calls.append(b.shape[0]), x[:, 0, 0, 0])
        return jnp.reshape(x, (x.shape[0], -1)).astype(jnp.float32) @ v["w"]

    return embed


def _frames(seed: int = 0):
    rng = np.random.default_rng(seed)
    prev = rng.integers(0, 255, (N, H, H, 3), dtype=np.uint8)
    w = {"w": jnp.asarray(rng.normal(size=(H * H * 3, 5)), jnp.float32)}
    z_goal = jnp.asarray(rng.normal(size=5), jnp.float32)
    return rng, prev, w, z_goal


def _true_s(frames, w, z_goal):
    z = jnp.reshape(jnp.asarray(frames), (len(frames), -1)).astype(jnp.float32) @ w["w"]
    return distance_similarity(z, z_goal)


@pytest.mark.parametrize("changed", [[1, 5, 8], [], list(range(N))])
def test_only_changed_frames_are_embedded_in_chunks(changed):
    rng, prev, w, z_goal = _frames()
    frame = prev.copy()
    for i in changed:  # one pixel of one channel is enough to count as changed
        frame[i, rng.integers(H), rng.integers(H), 1] ^= 1
    calls: list = []
    f = reused_similarity(_counting_embed(calls), chunks=5)  # 10 envs: chunks of 2
    run = jax.jit(jax.vmap(f, in_axes=(0, 0, 0, None, None)))
    s, embedded = run(frame, prev, _true_s(prev, w, z_goal), w, z_goal)
    jax.effects_barrier()
    np.testing.assert_allclose(s, _true_s(frame, w, z_goal), rtol=1e-5)
    assert np.flatnonzero(np.asarray(embedded)).tolist() == changed
    assert calls == [2] * -(-len(changed) // 2)  # ceil(changed / 2) chunk calls, none if still


def test_a_still_frame_keeps_the_stored_similarity_not_the_encoders():
    """The stored S is what a still frame gets (so the encoder's output cannot leak in), the
    changed ones get the encoder's; per-env goals and one env (no vmap: a cond) too."""
    rng, prev, w, z_goal = _frames(1)
    frame = prev.copy()
    frame[3, 0, 0, 0] ^= 7
    stored = jnp.full((N,), -123.0)
    f = reused_similarity(_counting_embed([]), chunks=3)
    goals = jnp.asarray(rng.normal(size=(N, 5)), jnp.float32)
    s, _ = jax.jit(jax.vmap(f, in_axes=(0, 0, 0, None, 0)))(frame, prev, stored, w, goals)
    true = np.asarray(_true_s(frame, w, goals))
    assert np.allclose(np.delete(np.asarray(s), 3), -123.0)
    np.testing.assert_allclose(float(s[3]), true[3], rtol=1e-5)
    # runs of one program (an outer vmap over runs: goals per run) keep the rule per run
    frames2, prev2 = np.stack([frame, prev]), np.stack([prev, prev])
    stored2 = jnp.stack([_true_s(prev, w, goals[0]), _true_s(prev, w, goals[1])])
    inner = jax.vmap(f, in_axes=(0, 0, 0, None, None))
    s2, e2 = jax.jit(jax.vmap(inner, in_axes=(0, 0, 0, None, 0)))(
        frames2, prev2, stored2, w, goals[:2]
    )
    np.testing.assert_allclose(s2[0], _true_s(frame, w, goals[0]), rtol=1e-5)
    np.testing.assert_allclose(s2[1], stored2[1], rtol=1e-6)
    assert np.flatnonzero(np.asarray(e2[0])).tolist() == [3] and not np.asarray(e2[1]).any()
    one = jax.jit(f)
    assert float(one(frame[0], prev[0], stored[0], w, z_goal)[0]) == -123.0
    s3, e3 = one(frame[3], prev[3], stored[3], w, z_goal)
    np.testing.assert_allclose(float(s3), float(_true_s(frame[3:4], w, z_goal)[0]), rtol=1e-5)
    assert bool(e3)
    with pytest.raises(ValueError, match=">= 1"):
        reused_similarity(_counting_embed([]), chunks=0)


def test_the_env_reward_is_the_same_with_still_frames_skipped(tmp_path):
    """pull_drawer, 4 envs through the training wrapper: two follow the scripted expert (the
    drawer moves), two do nothing (their frames stay still). The similarity with still frames
    skipped (2 chunks) is that of embedding every frame, to float noise far below what the
    drawer's motion changes; the idle envs' frames are never embedded after the start, the
    expert's are while the drawer moves."""
    from ag2jax.api import build_env
    from ag2jax.config import load_config
    from ag2jax.envs.expert import expert_action
    from ag2jax.rl.wrappers import AutoResetTrainingWrapper
    from ag2jax.vision.encoder_artifact import load_encoder, save_encoder
    from ag2jax.vision.infer_check import randomize_batch_norm
    from ag2jax.vision.resnet import EncoderConfig, init_encoder

    ecfg = EncoderConfig(depth=18, embed_dim=16, dtype="float32")  # sensitive: BN redrawn
    v = randomize_batch_norm(init_encoder(ecfg, jax.random.PRNGKey(0), 32), ecfg, None, seed=1)
    save_encoder(tmp_path / "enc", v, ecfg)
    encoder = load_encoder(tmp_path / "enc")
    goal = np.random.default_rng(0).integers(0, 255, (32, 32, 3), dtype=np.uint8)
    over = {"encoder": str(tmp_path / "enc"), "image_size": 32, "num_envs": 4}
    moving = jnp.asarray([1.0, 0.0, 1.0, 0.0])[:, None]
    out = {}
    for k in (0, 2):
        cfg = load_config("pull_drawer", "cpu", {**over, "still_frame_chunks": k})
        env = build_env(cfg, encoder, goal)
        wrapped = AutoResetTrainingWrapper(env)

        def body(s, _, env=env, wrapped=wrapped):
            a = jax.vmap(lambda st: expert_action(env, st))(s) * moving
            s = wrapped.step(s, a)
            return s, (s.info["similarity"], s.metrics.get("embedded_per_step", jnp.zeros(4)))

        s0 = wrapped.reset(jax.random.split(jax.random.PRNGKey(0), 4))
        out[k] = jax.jit(lambda s, body=body: jax.lax.scan(body, s, None, length=40)[1])(s0)
    (s_all, _), (s_still, embedded) = (jax.tree.map(np.asarray, out[k]) for k in (0, 2))
    motion = np.abs(s_all[:, [0, 2]] - s_all[0, [0, 2]]).max()
    assert np.abs(s_still - s_all).max() <= 1e-3 * motion
    assert embedded[:, [1, 3]].sum() == 0  # the idle envs' drawers never moved
    assert embedded[:, [0, 2]].sum() >= 4  # the expert's did


def test_the_embedded_share_is_a_metrics_column():
    import math

    from ag2jax.rl.still_frames import chunks_for
    from ag2jax.runs import CSV_FIELDS, metrics_row

    row = metrics_row(10, {"episode/embedded_per_step": 0.25, "training/sps": 5.0}, 1.0, 75)
    assert row["embedded"] == 0.25 and "embedded" in CSV_FIELDS and row["sps"] == 5.0
    assert math.isnan(metrics_row(10, {}, 1.0, 75)["embedded"])  # every frame embedded
    assert chunks_for(None) == 0 and chunks_for(8) == 8  # off unless asked for, for now
