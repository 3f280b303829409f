"""PPO from brax's parts with an explicit training state: ``init`` -> ``TrainState``, then
``epoch(state) -> (state, metrics)``, a pure function (jit it, vmap it over runs, cache it).

One PPO iteration is brax 0.14.2's ``ppo.train`` ``training_step`` on one device, step by
step and key by key (brax's ``TrainingState`` plus the env state and the PRNG key is
:class:`TrainState`): collect ``batch_size * num_minibatches / num_envs`` unrolls of
``unroll_length`` steps per env with the current policy (``acting.generate_unroll``), update
the observation normaliser (``running_statistics``), then ``num_updates_per_batch`` passes
over ``num_minibatches`` shuffled minibatches of brax's ``compute_ppo_loss`` (GAE inside),
each an optax step of ``clip_by_global_norm(max_grad_norm)`` + Adam. An epoch is
``cfg.updates_per_epoch`` iterations (``cfg.steps_per_epoch`` env steps), the same as one of
``ag2jax.rl.ppo.run_ppo``'s epochs. With the same seed, ``init`` builds brax's initial state
(params, normaliser, env state) and ``epoch`` uses brax's keys.

Unlike ``ppo.train``, nothing leaves the device inside an epoch (no host callback, so XLA's
persistent compilation cache can store the compiled epoch), the metrics come back as arrays
(``episode/*``: means over the training episodes that FINISHED in this epoch, NaN when none
did; ``training/*``: brax's loss metrics averaged over the epoch), and several runs (seeds)
share one program: ``jax.vmap(epoch)`` over :func:`stack`-ed states (:func:`jit_epoch` with
``runs=True``). Checkpoints (every field but the env state): ``ag2jax.rl.trainer_checkpoint``.

The reward's arrays are arguments of the compiled programs, not constants: ``init`` and
``epoch`` take the env's ``reward_inputs()`` = (per_run, shared) (a visual reward's camera
pose and goal embedding; its encoder weights) and bind them inside (``env.bind_reward``).
The shape-free PPO hyper-parameters (learning rate, entropy cost, discount, GAE lambda,
clipping, reward scaling) are an argument too (``ag2jax.rl.hyper``). So the program depends
only on ``env.structure()`` and ``hyper.program_config(cfg)``: one task's runs of any seed,
camera, goal or such hyper-parameters, with any encoder of one architecture, run one
executable (vmapped over runs: per-run inputs stacked, shared ones broadcast), and the
persistent compilation cache serves it to later processes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import flax
import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State
from brax.training import acting, types
from brax.training.acme import running_statistics, specs
from brax.training.agents.ppo import losses as ppo_losses
from brax.training.agents.ppo import networks as ppo_networks

from ag2jax.config import PPOConfig
from ag2jax.rl import hyper
from ag2jax.rl.episode_metrics import episode_means, episode_sums, training_means
from ag2jax.rl.networks import make_network, strip_weak_type
from ag2jax.rl.wrappers import AutoResetTrainingWrapper, wrap_for_training

Metrics = dict[str, jax.Array]
Inputs = tuple[dict, dict]  # a reward's (per_run, shared) arrays: ``env.reward_inputs()``
EpochFn = Callable[..., tuple["TrainState", Metrics]]
# what the unroll keeps of the wrapper's info (brax's extra_fields without bootstrap_on_timeout)
_EXTRA_FIELDS = ("truncation", "episode_metrics", "episode_done")


@flax.struct.dataclass
class TrainState:
    """Everything a PPO run carries from one epoch to the next (a pytree; stack it over runs).

    ``normalizer_params``, ``params``, ``optimizer_state`` and ``env_steps`` are brax's
    ``TrainingState``; ``env_state`` is the batched env (``AutoResetTrainingWrapper``'s state,
    ``None`` in a checkpoint); ``key`` is brax's host-side ``local_key``, split once per epoch.
    """

    normalizer_params: running_statistics.RunningStatisticsState
    params: ppo_losses.PPONetworkParams
    optimizer_state: optax.OptState
    env_state: State | None
    key: jax.Array
    env_steps: types.UInt64

    @property
    def inference_params(self) -> tuple[Any, Any, Any]:
        """(normalizer, policy, value): brax's params, for ``make_policy`` and checkpoints."""
        return (self.normalizer_params, self.params.policy, self.params.value)


def training_env(env: Env) -> AutoResetTrainingWrapper:
    """``env`` wrapped for training (vmapped, whole-state auto-reset), as ``run_ppo`` does."""
    if isinstance(env, AutoResetTrainingWrapper):
        return env
    return wrap_for_training(env, episode_length=env.episode_length)


def reward_inputs(env: Env) -> Inputs:
    """``env.reward_inputs()``; an env without reward inputs has none: ({}, {})."""
    return env.reward_inputs() if hasattr(env, "reward_inputs") else ({}, {})


def bind(env: Env, inputs: Inputs) -> Env:
    """``env`` with its reward on ``inputs`` (``env.bind_reward``; envs without: unchanged)."""
    return env.bind_reward(*inputs) if hasattr(env, "bind_reward") else env


def stack_inputs(per_run: Sequence[dict]) -> dict:
    """Per-run reward inputs of several runs stacked on a leading run axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *per_run)


def init(env: Env, cfg: PPOConfig, seed: int, inputs: Inputs | None = None) -> TrainState:
    """The state before training: brax's ``ppo.train(seed=seed)`` initial state, key by key
    (one process, one device): params, an empty normaliser, fresh Adam, reset envs.
    ``inputs``: the reward's inputs (default: ``env``'s own)."""
    per_run, shared = inputs or reward_inputs(env)
    return _jit_init(env, hyper.program_config(cfg), runs=False)(jnp.int32(seed), per_run, shared)


def init_runs(
    env: Env, cfg: PPOConfig, seeds: Sequence[int], inputs: Inputs | None = None
) -> TrainState:
    """``init`` of every seed, stacked on a leading run axis (one vmapped program), for
    ``jit_epoch(..., runs=True)``. ``inputs``: per-run inputs stacked (:func:`stack_inputs`)
    and the shared ones (default: ``env``'s own for every run)."""
    seeds = jnp.asarray(seeds, jnp.int32)
    per_run, shared = inputs or _broadcast(reward_inputs(env), len(seeds))
    return _jit_init(env, hyper.program_config(cfg), runs=True)(seeds, per_run, shared)


@functools.lru_cache(maxsize=8)
def _jit_init(env: Env, cfg: PPOConfig, runs: bool) -> Callable[..., TrainState]:
    net = make_network(training_env(env), cfg)

    def init_one(seed: jax.Array, per_run: dict, shared: dict) -> TrainState:
        benv = training_env(bind(env, (per_run, shared)))
        global_key, local_key = jax.random.split(jax.random.PRNGKey(seed))
        local_key = jax.random.fold_in(local_key, 0)  # brax: jax.process_index()
        local_key, key_env, _ = jax.random.split(local_key, 3)  # the third: brax's eval key
        key_policy, key_value = jax.random.split(global_key)
        env_state = benv.reset(jax.random.split(key_env, cfg.num_envs))
        params = ppo_losses.PPONetworkParams(
            policy=net.policy_network.init(key_policy), value=net.value_network.init(key_value)
        )
        obs_spec = jax.tree.map(lambda x: specs.Array(x.shape[-1:], jnp.float32), env_state.obs)
        state = TrainState(
            normalizer_params=running_statistics.init_state(obs_spec),
            params=params,
            optimizer_state=hyper.make_optimizer(cfg).init(params),
            env_state=env_state,
            key=local_key,
            env_steps=types.UInt64(hi=0, lo=0),
        )
        return strip_weak_type(state)

    return jax.jit(jax.vmap(init_one, in_axes=(0, 0, None)) if runs else init_one)


def stack(states: Sequence[TrainState]) -> TrainState:
    """States (same config) stacked on a new leading run axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *states)


def unstack(state: TrainState, run: int) -> TrainState:
    """Run ``run`` of a stacked state."""
    return jax.tree.map(lambda x: x[run], state)


def make_epoch(env: Env, cfg: PPOConfig) -> EpochFn:
    """``epoch(state, per_run, shared, hp) -> (state, metrics)``: ``cfg.updates_per_epoch``
    PPO iterations on ``env`` with its reward bound to the given inputs, at the
    hyper-parameters ``hp`` (``ag2jax.rl.hyper.values``; ``cfg``'s own values of those fields
    are not read).

    Pure and un-jitted: :func:`jit_epoch` jits it (vmapped over runs: ``in_axes=(0, 0, None,
    None)``). ``metrics``: float32 scalars (per run under vmap).
    """
    net = make_network(training_env(env), cfg)
    make_policy = ppo_networks.make_inference_fn(net)
    unrolls = cfg.batch_size * cfg.num_minibatches // cfg.num_envs

    def minibatch_step(carry, data: types.Transition, normalizer_params, hp: hyper.Hyper):
        optimizer_state, params, key = carry
        key, key_loss = jax.random.split(key)
        (_, metrics), params, optimizer_state = hyper.ppo_update(net, cfg, hp)(
            params, normalizer_params, data, key_loss, optimizer_state=optimizer_state
        )
        metrics["learning_rate"] = hp["learning_rate"]
        return (optimizer_state, params, key), metrics

    def sgd_step(carry, _, data: types.Transition, normalizer_params, hp: hyper.Hyper):
        optimizer_state, params, key = carry
        key, key_perm, key_grad = jax.random.split(key, 3)

        def shuffle(x):  # the same permutation for every leaf, then num_minibatches slices
            x = jax.random.permutation(key_perm, x)
            return jnp.reshape(x, (cfg.num_minibatches, -1) + x.shape[1:])

        (optimizer_state, params, _), metrics = jax.lax.scan(
            functools.partial(minibatch_step, normalizer_params=normalizer_params, hp=hp),
            (optimizer_state, params, key_grad),
            jax.tree.map(shuffle, data),
            length=cfg.num_minibatches,
        )
        return (optimizer_state, params, key), metrics

    def training_step(carry, _, benv: Env, hp: hyper.Hyper):
        s, key = carry
        key_sgd, key_generate_unroll, new_key = jax.random.split(key, 3)
        policy = make_policy(s.inference_params)

        def unroll(c, _):
            env_state, k = c
            k, next_k = jax.random.split(k)
            env_state, data = acting.generate_unroll(
                benv, env_state, policy, k, cfg.unroll_length, extra_fields=_EXTRA_FIELDS
            )
            return (env_state, next_k), data

        (env_state, _), data = jax.lax.scan(
            unroll, (s.env_state, key_generate_unroll), (), length=unrolls
        )
        # [unrolls, T, envs, ...] -> [unrolls * envs, T, ...]: brax's leading (batch, time)
        data = jax.tree.map(lambda x: jnp.swapaxes(x, 1, 2), data)
        data = jax.tree.map(lambda x: jnp.reshape(x, (-1,) + x.shape[2:]), data)
        normalizer_params = running_statistics.update(s.normalizer_params, data.observation)
        (optimizer_state, params, _), loss_metrics = jax.lax.scan(
            functools.partial(sgd_step, data=data, normalizer_params=normalizer_params, hp=hp),
            (s.optimizer_state, s.params, key_sgd),
            (),
            length=cfg.num_updates_per_batch,
        )
        s = s.replace(
            normalizer_params=normalizer_params,
            params=params,
            optimizer_state=optimizer_state,
            env_state=env_state,
            env_steps=s.env_steps + cfg.steps_per_update,
        )
        return (s, new_key), (loss_metrics, episode_sums(data.extras["state_extras"]))

    def epoch(
        state: TrainState, per_run: dict, shared: dict, hp: hyper.Hyper
    ) -> tuple[TrainState, Metrics]:
        benv = training_env(bind(env, (per_run, shared)))
        epoch_key, next_key = jax.random.split(state.key)
        key = jax.random.split(epoch_key, 1)[0]  # brax: one key per local device
        (state, _), (loss_metrics, sums) = jax.lax.scan(
            functools.partial(training_step, benv=benv, hp=hp),
            (state, key),
            (),
            length=cfg.updates_per_epoch,
        )
        state = strip_weak_type(state.replace(key=next_key))
        return state, {**episode_means(sums), **training_means(loss_metrics)}

    return epoch


class Epoch:
    """:func:`make_epoch` jitted: ``epoch(state, inputs=None, hp=None) -> (state, metrics)``.

    ``inputs`` = (per_run, shared) reward inputs, default ``env``'s own (broadcast over the run
    axis for ``runs=True``, where per-run inputs are otherwise stacked); ``hp``: the
    hyper-parameters (``ag2jax.rl.hyper.values``), default ``cfg``'s (``self.hp``), shared by
    the runs of a vmapped epoch. ``compiled`` is the jitted function
    (``compiled._cache_size()`` counts its compilations).
    """

    def __init__(self, env: Env, cfg: PPOConfig, runs: bool, donate: bool):
        epoch = make_epoch(env, cfg)
        self.runs, self.own, self.hp = runs, reward_inputs(env), hyper.values(cfg)
        self.compiled = jax.jit(
            jax.vmap(epoch, in_axes=(0, 0, None, None)) if runs else epoch,
            donate_argnums=(0,) if donate else (),
        )

    def __call__(
        self, state: TrainState, inputs: Inputs | None = None, hp: hyper.Hyper | None = None
    ) -> tuple[TrainState, Metrics]:
        if inputs is None:
            inputs = _broadcast(self.own, state.key.shape[0]) if self.runs else self.own
        return self.compiled(state, *inputs, self.hp if hp is None else hp)

    def compile(self, state: TrainState, inputs: Inputs, hp: hyper.Hyper) -> None:
        """Compiles the epoch for these arguments' shapes without running it."""
        self.compiled.lower(state, *inputs, hp).compile()


def jit_epoch(env: Env, cfg: PPOConfig, *, runs: bool = False, donate: bool = False) -> Epoch:
    """The jitted epoch (:class:`Epoch`); ``runs=True``: vmapped over a leading run axis of
    the state (and of the metrics and per-run inputs). ``donate=True`` donates the input
    state (not on CPU: XLA warns)."""
    return Epoch(env, cfg, runs, donate)


# ------------------------------------------------------------------------------ helpers
def _broadcast(inputs: Inputs, runs: int) -> Inputs:
    per_run, shared = inputs
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (runs, *jnp.shape(x))), per_run), shared
