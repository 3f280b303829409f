"""One pretraining update, data parallel over a 1-D device mesh.

The state (encoder params, BatchNorm statistics, Adam state, step, negative-sampling key) is
replicated; the batch ``uint8 [B, F, R, R, 3]`` is sharded on the clip axis ``B``.  An update:

    neg_idx       ~ sample_negative_indices(state.rng)        # in-batch negatives [B, N]
    z, stats'     = embed_train(params, frames)                # BN statistics over the global batch
    L             = objective(cfg, z, neg_idx)                 # TCN or VIP + L1/L2 (losses.py)
    params'       = Adam(params, grad_params L)

GSPMD inserts the cross-device reductions of the BatchNorm statistics and of the gradient, so
the update is the same function of the global batch on any number of devices.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager
from typing import Any

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ag2jax.background import beside
from ag2jax.vision.losses import sample_negative_indices, tcn_loss, vip_loss
from ag2jax.vision.pretrain_config import (
    INIT_STREAM,
    NEGATIVE_STREAM,
    PretrainConfig,
    root_key,
)
from ag2jax.vision.resnet import build_encoder, embed_train

DATA_AXIS = "data"


@flax.struct.dataclass
class PretrainState:
    """Everything an update needs; a pytree, so it is jitted, sharded and checkpointed whole."""

    params: Any
    batch_stats: Any
    opt_state: Any
    step: jax.Array  # int32 scalar: number of updates applied
    rng: jax.Array  # uint32[2] key for the in-step negative sampling


TrainStep = Callable[
    [PretrainState, Mapping[str, jax.Array]], tuple[PretrainState, dict[str, jax.Array]]
]
TrainChunk = Callable[
    [PretrainState, jax.Array, jax.Array], tuple[PretrainState, dict[str, jax.Array]]
]


def make_mesh(devices: list[jax.Device] | None = None) -> Mesh:
    """1-D mesh (axis ``'data'``) over ``devices`` (default: all devices of all processes)."""
    return Mesh(np.asarray(devices if devices is not None else jax.devices()), (DATA_AXIS,))


def make_optimizer(cfg: PretrainConfig) -> optax.GradientTransformation:
    """Adam with the configured learning rate."""
    return optax.adam(cfg.lr)


def objective(
    cfg: PretrainConfig, z: jax.Array, neg_idx: jax.Array
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The configured loss on embeddings ``z`` [B, F, D] with negatives ``neg_idx`` [B, N]."""
    if cfg.loss == "tcn":
        return tcn_loss(
            z, neg_idx, lambda_tcn=cfg.lambda_tcn, lambda_l1=cfg.lambda_l1, lambda_l2=cfg.lambda_l2
        )
    return vip_loss(
        z,
        neg_idx,
        gamma=cfg.gamma,
        lambda_vip=cfg.lambda_vip,
        lambda_l1=cfg.lambda_l1,
        lambda_l2=cfg.lambda_l2,
    )


def batch_loss(
    variables: Mapping[str, Any], frames: jax.Array, neg_idx: jax.Array, cfg: PretrainConfig
) -> tuple[jax.Array, tuple[dict[str, jax.Array], Any]]:
    """Loss of uint8 ``frames`` [B, F, R, R, 3] with training-mode BN; returns
    ``(loss, (metrics, new_batch_stats))``."""
    b, f = frames.shape[:2]
    z, new_stats = embed_train(variables, frames.reshape(b * f, *frames.shape[2:]), cfg.encoder)
    loss, metrics = objective(cfg, z.reshape(b, f, -1), neg_idx)
    return loss, (metrics, new_stats)


def _init_state(cfg: PretrainConfig) -> PretrainState:
    """Encoder initialised from the init stream, fresh Adam state, step 0."""
    dummy = jnp.zeros((1, cfg.resolution, cfg.resolution, 3), jnp.uint8)
    variables = build_encoder(cfg.encoder).init(root_key(cfg.seed, INIT_STREAM), dummy, train=False)
    params = variables["params"]
    return PretrainState(
        params=params,
        batch_stats=variables["batch_stats"],
        opt_state=make_optimizer(cfg).init(params),
        step=jnp.zeros((), jnp.int32),
        rng=root_key(cfg.seed, NEGATIVE_STREAM),
    )


def _compile_key(cfg: PretrainConfig, **fields: Any) -> PretrainConfig:
    """``cfg`` with the loop-only fields (and ``fields``) normalised: the key under which a
    compiled function is cached, so runs that differ only there share one compile."""
    return dataclasses.replace(cfg, num_steps=1, log_every=1, ckpt_every=1, **fields)


@functools.lru_cache(maxsize=8)
def _init_fn(cfg: PretrainConfig, devices: tuple[jax.Device, ...]) -> Callable[[], PretrainState]:
    repl = NamedSharding(make_mesh(list(devices)), PartitionSpec())
    return jax.jit(functools.partial(_init_state, cfg), out_shardings=repl)


def init_state(cfg: PretrainConfig, mesh: Mesh | None = None) -> PretrainState:
    """Fresh state (deterministic in ``cfg.seed``), replicated over ``mesh``."""
    mesh = mesh or make_mesh()
    return _init_fn(_compile_key(cfg), tuple(mesh.devices.flat))()


def abstract_state(cfg: PretrainConfig, mesh: Mesh) -> PretrainState:
    """Shapes/dtypes/shardings of the state, without computing it (used as the restore target)."""
    repl = NamedSharding(mesh, PartitionSpec())
    shapes = jax.eval_shape(functools.partial(_init_state, cfg))
    return jax.tree.map(lambda s: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=repl), shapes)


def _update(
    cfg: PretrainConfig, tx: optax.GradientTransformation, state: PretrainState, frames: jax.Array
) -> tuple[PretrainState, dict[str, jax.Array]]:
    """One update of ``state`` on the batch ``frames`` (the module docstring's four lines)."""
    rng, k_neg = jax.random.split(state.rng)
    neg_idx = sample_negative_indices(k_neg, frames.shape[0], cfg.num_negatives)

    def loss_fn(params):
        return batch_loss(
            {"params": params, "batch_stats": state.batch_stats}, frames, neg_idx, cfg
        )

    (loss, (metrics, new_stats)), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params)
    updates, opt_state = tx.update(grads, state.opt_state, state.params)
    new_state = PretrainState(
        params=optax.apply_updates(state.params, updates),
        batch_stats=new_stats,
        opt_state=opt_state,
        step=state.step + 1,
        rng=rng,
    )
    grad_norm = jnp.sqrt(sum(jnp.sum(jnp.square(g)) for g in jax.tree.leaves(grads)))
    return new_state, {"loss": loss, "grad_norm": grad_norm, **metrics}


@functools.lru_cache(maxsize=8)
def _train_step_fn(cfg: PretrainConfig, devices: tuple[jax.Device, ...]) -> TrainStep:
    mesh = make_mesh(list(devices))
    repl = NamedSharding(mesh, PartitionSpec())
    data = NamedSharding(mesh, PartitionSpec(DATA_AXIS))
    tx = make_optimizer(cfg)

    def step(
        state: PretrainState, batch: Mapping[str, jax.Array]
    ) -> tuple[PretrainState, dict[str, jax.Array]]:
        return _update(cfg, tx, state, batch["frames"])

    return jax.jit(step, in_shardings=(repl, data), out_shardings=(repl, repl), donate_argnums=(0,))


@functools.lru_cache(maxsize=8)
def _train_chunk_fn(cfg: PretrainConfig, devices: tuple[jax.Device, ...]) -> TrainChunk:
    mesh = make_mesh(list(devices))
    repl = NamedSharding(mesh, PartitionSpec())
    data = NamedSharding(mesh, PartitionSpec(None, DATA_AXIS))
    tx = make_optimizer(cfg)

    def chunk(
        state: PretrainState, frames: jax.Array, n: jax.Array
    ) -> tuple[PretrainState, dict[str, jax.Array]]:
        shapes = jax.eval_shape(lambda: _update(cfg, tx, state, frames[0])[1])
        zeros = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

        def body(carry, x):
            i, f = x
            carry = jax.lax.cond(i < n, lambda c: _update(cfg, tx, c[0], f), lambda c: c, carry)
            return carry, None

        steps = jnp.arange(frames.shape[0])
        return jax.lax.scan(body, (state, zeros), (steps, frames))[0]

    return jax.jit(
        chunk, in_shardings=(repl, data, repl), out_shardings=(repl, repl), donate_argnums=(0,)
    )


def make_train_step(cfg: PretrainConfig, mesh: Mesh | None = None) -> TrainStep:
    """Jitted ``train_step(state, batch) -> (state, metrics)``, where
    ``batch = {'frames': uint8 [B, F, R, R, 3]}``.

    Data parallel over ``mesh`` (default: all devices of the job): batch sharded on the clip axis,
    state replicated; the input state is donated.  ``B`` must be divisible by the device count.
    Compiled functions are cached per configuration.
    """
    mesh = mesh or make_mesh()
    return _train_step_fn(_compile_key(cfg, seed=0), tuple(mesh.devices.flat))  # seed: in state


def make_train_chunk(cfg: PretrainConfig, mesh: Mesh | None = None) -> TrainChunk:
    """Jitted ``train_chunk(state, frames, n) -> (state, metrics)``: the first ``n`` of the
    ``K = cfg.updates_per_call`` updates on ``frames`` uint8 [K, B, F, R, R, 3] (a
    ``lax.scan`` over ``make_train_step``'s update; batches ``n..K-1`` are padding, their
    updates skipped), returning the metrics of update ``n``.

    One device call per K updates: the host's work per update (and its exposure to other
    Python threads holding the interpreter lock, e.g. a compile beside the pretraining)
    shrinks K-fold; the updates are the same functions of the same batches. Sharding,
    donation and caching as ``make_train_step``.
    """
    mesh = mesh or make_mesh()
    return _train_chunk_fn(_compile_key(cfg, seed=0), tuple(mesh.devices.flat))


def chunk_frames_spec(cfg: PretrainConfig, mesh: Mesh) -> jax.ShapeDtypeStruct:
    """Shape, dtype and sharding of ``make_train_chunk``'s ``frames``."""
    shape = (cfg.updates_per_call, cfg.batch_clips, cfg.frames_per_clip)
    return jax.ShapeDtypeStruct(
        (*shape, cfg.resolution, cfg.resolution, 3),
        jnp.uint8,
        sharding=NamedSharding(mesh, PartitionSpec(None, DATA_AXIS)),
    )


def precompile_train_step(cfg: PretrainConfig, mesh: Mesh | None = None) -> None:
    """Compiles ``make_train_chunk(cfg, mesh)`` (what `ag2jax.vision.pretrain` runs) for
    ``cfg``'s chunk of batches (`chunk_frames_spec`) and the state's abstract shapes, without
    data or a state: the executable lands in JAX's caches (and the persistent one), so the
    run's first call only loads it. The default-encoder chain calls it on a thread while the
    demos render and the agent is removed. The state's initialisation (`init_state`, a program
    of its own) is compiled first, the same way."""
    mesh = mesh or make_mesh()
    _init_fn(_compile_key(cfg), tuple(mesh.devices.flat)).lower().compile()
    n = jax.ShapeDtypeStruct((), jnp.int32, sharding=NamedSharding(mesh, PartitionSpec()))
    chunk = make_train_chunk(cfg, mesh)
    chunk.lower(abstract_state(cfg, mesh), chunk_frames_spec(cfg, mesh), n).compile()


def precompiling(cfg: PretrainConfig, enabled: bool = True) -> AbstractContextManager[None]:
    """Runs `precompile_train_step` on a thread during the ``with`` body (if ``enabled``) and
    waits for it at the end (its error, if any, is raised there)."""
    return beside(functools.partial(precompile_train_step, cfg) if enabled else None)
