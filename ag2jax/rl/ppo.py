"""brax PPO glue: the policy/value network factory, checkpoint listing and loading, and
``run_ppo``, brax's own data-parallel ``ppo.train`` loop. ``ag2jax.train`` trains with
``ag2jax.rl.loop`` (the explicit-state trainer); ``run_ppo`` serves runs over several local
devices and the ``--impl brax`` comparison of ``benchmarks/train_throughput.py``.

``run_ppo`` calls ``brax.training.agents.ppo.train`` with :func:`wrap_for_training` and splits
training into ``cfg.num_epochs`` epochs; after each epoch brax's ``policy_params_fn`` hook
writes an orbax checkpoint ``checkpoints/<step:012d>/`` (brax's PPO checkpoint format: params
= (normalizer, policy, value) plus ``ppo_network_config.json``) and ``progress_fn`` gets

- ``episode/*``: means over the training episodes finished in the epoch (the reward actually
  optimised: ``episode/sum_reward``; ``episode/final_success``), from brax's training-metrics
  logger (one host callback per PPO update, none per env step);
- ``eval/*``: brax's evaluator on ``eval_env`` (``num_eval_envs`` stochastic-policy episodes,
  also before training). Success does not depend on the reward, so callers pass an env with
  the cheap oracle reward here to avoid compiling the renderer and encoder a second time; its
  ``eval/episode_reward`` is then the ORACLE return.

Resuming restores the params of the newest checkpoint (brax's ``restore_params``) and trains
the remaining epochs; the Adam moments and the env states start fresh (brax 0.14.2 does not
checkpoint them), so a resumed run is not bit-identical to an uninterrupted one but runs to
the same step count. Policy evaluation after training lives in ``ag2jax.eval.policy``.
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import jax
import numpy as np
from brax.training.agents.ppo import checkpoint as ppo_checkpoint
from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.ppo import train as ppo_train
from flax import linen as nn

from ag2jax.config import PPOConfig
from ag2jax.distributed import check_num_envs
from ag2jax.rl import compat
from ag2jax.rl.wrappers import wrap_for_training

if TYPE_CHECKING:
    from brax.envs.base import Env

_ACT = {"elu": nn.elu, "relu": nn.relu, "swish": nn.swish, "tanh": nn.tanh}
CKPT_DIR = "checkpoints"


def network_factory(cfg: PPOConfig) -> Callable[..., Any]:
    """MLP policy and value nets (``cfg.hidden_layers``, ``cfg.activation``) for brax PPO,
    the policy's last layer initialised times ``cfg.policy_init_scale``
    (:func:`scale_last_layer`); both PPO loops (``ag2jax.rl.trainer``, brax's ``ppo.train``)
    build their networks here."""
    hl = tuple(cfg.hidden_layers)
    make = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=hl,
        value_hidden_layer_sizes=hl,
        activation=_ACT[cfg.activation],
    )
    scale = float(cfg.policy_init_scale)
    if scale == 1.0:
        return make

    def factory(*args: Any, **kwargs: Any) -> ppo_networks.PPONetworks:
        nets = make(*args, **kwargs)
        policy = nets.policy_network
        init = functools.partial(_scaled_init, policy.init, scale)
        return nets.replace(policy_network=dataclasses.replace(policy, init=init))

    return factory


def _scaled_init(init: Callable[[Any], Any], scale: float, key: Any) -> Any:
    return scale_last_layer(init(key), scale)


def scale_last_layer(params: Any, scale: float) -> Any:
    """brax MLP params (``hidden_0`` ... ``hidden_L``) with the last layer times ``scale``.

    The tanh-normal policy's last layer gives the action mean and the std logits, so a small
    ``scale`` starts every seed at mean ~0 and std ~softplus(0): exploration is the policy's
    noise alone instead of a random, seed-dependent drift of the mean (the last policy layer
    initialised 100x smaller, as Andrychowicz et al. 2021, "What matters in on-policy RL",
    recommend). ``scale = 1`` leaves brax's init unchanged."""
    layers = params["params"]
    last = max(layers, key=lambda k: int(k.rsplit("_", 1)[-1]))
    scaled = jax.tree.map(lambda x: x * scale, layers[last])
    return {**params, "params": {**layers, last: scaled}}


def list_checkpoints(run_dir: str | pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    """(step, path) of the complete checkpoints of a run, oldest first."""
    root = pathlib.Path(run_dir) / CKPT_DIR
    out = []
    if root.is_dir():
        for p in root.iterdir():
            if p.is_dir() and p.name.isdigit() and (p / ppo_checkpoint._CONFIG_FNAME).is_file():
                out.append((int(p.name), p))
    return sorted(out)


def network_config(env: Env, cfg: PPOConfig) -> Any:
    """brax's ``ppo_network_config.json`` entry of a checkpoint of ``env`` and ``cfg``."""
    return ppo_checkpoint.network_config(
        observation_size=env.observation_size,
        action_size=env.action_size,
        normalize_observations=cfg.normalize_observations,
        network_factory=network_factory(cfg),
    )


def load_params(path: str | pathlib.Path) -> tuple[Any, Any, Any]:
    """(normalizer, policy, value) params of one checkpoint directory."""
    return tuple(ppo_checkpoint.load(str(path)))


def run_ppo(
    env: Env,
    cfg: PPOConfig,
    seed: int,
    run_dir: pathlib.Path,
    *,
    start_step: int = 0,
    restore_params: Any = None,
    on_eval: Callable[[int, dict], None] = lambda s, m: None,
    on_checkpoint: Callable[[int, pathlib.Path], None] = lambda s, p: None,
    run_evals: bool = True,
    eval_env: Env | None = None,
) -> tuple[Callable, Any]:
    """Trains from ``start_step`` to ``cfg.total_steps``; returns ``(make_policy, params)``.

    ``start_step`` must be a whole number of epochs (a checkpoint step). ``on_eval(step, m)``
    gets brax's metrics (``eval/episode_reward``, ``eval/episode_final_success``,
    ``training/sps``, ...) after every epoch (and at the start); ``on_checkpoint(step, path)``
    after every checkpoint. Steps are absolute (``start_step`` + brax's own counter).
    ``run_evals=False`` skips brax's evaluator (``on_eval`` then gets training metrics only).
    """
    compat.install()
    check_num_envs(cfg.num_envs, cfg.max_devices_per_host)  # data-parallel over all devices
    if start_step % cfg.steps_per_epoch:
        raise ValueError(
            f"start_step {start_step} is not a multiple of the epoch size {cfg.steps_per_epoch}"
        )
    done_epochs = start_step // cfg.steps_per_epoch
    epochs = cfg.num_epochs - done_epochs
    factory = network_factory(cfg)
    ckpt_root = pathlib.Path(run_dir).resolve() / CKPT_DIR  # orbax needs absolute paths
    net_cfg = network_config(env, cfg)

    def policy_params_fn(step, make_policy, params):
        if step == 0:
            return
        s = start_step + int(step)
        ppo_checkpoint.save(str(ckpt_root), s, params, net_cfg)
        on_checkpoint(s, ckpt_root / f"{s:012d}")

    pending: dict[str, float] = {}

    def progress_fn(step, metrics):
        m = {k: float(np.asarray(v)) for k, v in metrics.items()}
        if any(k.startswith("episode/") for k in m):  # training-episode logger: once per epoch
            pending.update(m)
            return
        on_eval(start_step + int(step), {**m, **pending})
        pending.clear()

    if epochs <= 0:  # nothing left to train (resuming a finished run)
        return make_policy_fn(env, cfg), restore_params
    make_policy, params, _ = ppo_train.train(
        environment=env,
        num_timesteps=epochs * cfg.steps_per_epoch,
        num_evals=epochs + 1,
        episode_length=env.episode_length,
        wrap_env_fn=wrap_for_training,
        num_envs=cfg.num_envs,
        unroll_length=cfg.unroll_length,
        batch_size=cfg.batch_size,
        num_minibatches=cfg.num_minibatches,
        num_updates_per_batch=cfg.num_updates_per_batch,
        learning_rate=cfg.learning_rate,
        entropy_cost=cfg.entropy_cost,
        discounting=cfg.discounting,
        gae_lambda=cfg.gae_lambda,
        clipping_epsilon=cfg.clipping_epsilon,
        reward_scaling=cfg.reward_scaling,
        normalize_observations=cfg.normalize_observations,
        max_grad_norm=cfg.max_grad_norm,
        network_factory=factory,
        seed=seed + 7919 * done_epochs,
        num_eval_envs=cfg.num_eval_envs,
        deterministic_eval=False,
        progress_fn=progress_fn,
        policy_params_fn=policy_params_fn,
        restore_params=restore_params,
        max_devices_per_host=cfg.max_devices_per_host,
        run_evals=run_evals,
        eval_env=eval_env,
        log_training_metrics=True,
        training_metrics_steps=cfg.steps_per_epoch,
    )
    return make_policy, params


def _normalizer():
    from brax.training.acme import running_statistics

    return running_statistics.normalize


def make_policy_fn(env: Env, cfg: PPOConfig) -> Callable:
    """``make_policy(params, deterministic)`` without training (for loading checkpoints)."""
    kw = {"preprocess_observations_fn": _normalizer()} if cfg.normalize_observations else {}
    net = network_factory(cfg)(env.observation_size, env.action_size, **kw)
    return ppo_networks.make_inference_fn(net)
