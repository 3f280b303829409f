"""Still frames: a reward frame equal to the env's previous one is not embedded again.

With the agent hidden, an env's reward frame changes only when its object moves (or the agent
shows, for the baselines that see it). For env i at control step t, with frame x_t (uint8) and
S_{t-1} the similarity of the frame x_{t-1} before it::

    S_t = S_{t-1}                    if x_t == x_{t-1} (every pixel, every channel)
          -||f(x_t) - z_g||_2        otherwise

This is the S_t of embedding every frame, as f is a function of its input (up to the float
noise of another batch composition, the same noise as between two fused programs). Under the
training wrapper's vmap over N envs, the changed frames are gathered to the front and embedded
in chunks of c = ceil(N / K) frames, ceil(n_changed / c) of them (a while loop), so the
encoder's cost falls with the share of still frames; when every frame changed, it is K calls
of c frames instead of one of N. Without vmap (one env) it is a ``lax.cond``. The reward's
``info['frame']`` holds x_{t-1}; the wrapper's auto-reset and the NaN guard swap it together
with ``info['similarity']`` for the start state's, so the pair always belongs together.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax.custom_batching import custom_vmap

Embed = Callable[[Any, jax.Array], jax.Array]  # (variables, uint8 [B, H, W, 3]) -> z [B, K]
# K of TrainConfig.still_frame_chunks = None: 0, every frame embedded, until the shortcut is
# measured faster on the GPU (on the 'cpu' profile it is slower where objects move: README)
DEFAULT_CHUNKS = 0


def chunks_for(value: int | None) -> int:
    """K of ``TrainConfig.still_frame_chunks`` (None: :data:`DEFAULT_CHUNKS`; 0: off). None
    stays what a run's config records, so a later default does not make its cells another
    config (`ag2jax.eval.cells`: a field at None matches one a cell lacks)."""
    return DEFAULT_CHUNKS if value is None else value


def distance_similarity(z: jax.Array, z_goal: jax.Array) -> jax.Array:
    """S = -||z - z_g||_2 over the last axis."""
    d = z.astype(jnp.float32) - z_goal.astype(jnp.float32)
    return -jnp.sqrt(jnp.sum(jnp.square(d), axis=-1))


def reused_similarity(embed: Embed, chunks: int) -> Callable[..., tuple[jax.Array, jax.Array]]:
    """``f(frame, prev_frame, prev_s, variables, z_goal) -> (S, embedded)`` for one env (vmap
    it over envs): S as in the module docstring, ``embedded`` whether this frame was embedded
    (it differs from ``prev_frame``). ``chunks``: K >= 1."""
    if not isinstance(chunks, int) or chunks < 1:
        raise ValueError(f"still-frame chunks must be an int >= 1, got {chunks!r}")

    def embed_one(frame, variables, z_goal):
        return distance_similarity(embed(variables, frame[None])[0], z_goal)

    @custom_vmap
    def f(frame, prev, prev_s, variables, z_goal):
        same = jnp.all(frame == prev)
        s = jax.lax.cond(
            same, lambda: prev_s.astype(jnp.float32), lambda: embed_one(frame, variables, z_goal)
        )
        return s, ~same

    @f.def_vmap
    def rule(n, in_batched, frame, prev, prev_s, variables, z_goal):
        fb, pb, sb, vb, zb = in_batched
        frame, prev, prev_s = (
            x if b else jnp.broadcast_to(x, (n,) + x.shape)
            for x, b in ((frame, fb), (prev, pb), (prev_s, sb))
        )
        changed = jnp.any(jnp.reshape(frame != prev, (n, -1)), axis=1)
        if any(jax.tree.leaves(vb)):  # an encoder per env: nothing shared to chunk
            axes = jax.tree.map(lambda b: 0 if b else None, vb)
            s = jax.vmap(embed_one, in_axes=(0, axes, 0 if zb else None))(frame, variables, z_goal)
            return (jnp.where(changed, s, prev_s.astype(jnp.float32)), changed), (True, True)
        c = math.ceil(n / chunks)
        count = jnp.sum(changed)
        order = jnp.argsort(~changed, stable=True)  # the changed envs first, in env order
        order = jnp.concatenate([order, jnp.zeros((c * chunks - n,), order.dtype)])

        def body(carry):
            i, s = carry
            idx = jax.lax.dynamic_slice(order, (i * c,), (c,))
            s_chunk = distance_similarity(
                embed(variables, frame[idx]), z_goal[idx] if zb else z_goal
            )
            valid = i * c + jnp.arange(c) < count
            return i + 1, s.at[jnp.where(valid, idx, n)].set(s_chunk, mode="drop")

        start = (jnp.zeros((), jnp.int32), prev_s.astype(jnp.float32))
        _, s = jax.lax.while_loop(lambda carry: carry[0] * c < count, body, start)
        return (s, changed), (True, True)

    return f
