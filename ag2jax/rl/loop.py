"""One run's PPO training loop on one device, top to bottom, on ``ag2jax.rl.trainer``.

    state = init(env, seed)                  or the newest checkpoint's state (resume)
    on_eval(0, evaluate(state))              (new runs only)
    for each remaining epoch:
        state, m = epoch(state)              one compiled program, no host callback inside
        ev = evaluate(state)                 brax's Evaluator: num_eval_envs stochastic episodes
        save checkpoint(step, state, m, ev)  params (brax's format) + the whole TrainState
        on_eval(step, m | ev)

``m`` holds the trainer's ``episode/*`` (training episodes finished in the epoch: the reward
actually optimised, ``episode/sum_reward``) and ``training/*`` (losses, ``training/sps``);
``ev`` brax's ``eval/*`` keys on ``eval_env`` (means and stds over ``num_eval_envs``
stochastic-policy episodes, as brax's Evaluator; callers pass the task env with the cheap
oracle reward: success does not depend on the reward, so the renderer and encoder compile
once). The evaluation key of epoch e is ``fold_in(brax's eval key of the seed, e)``, so a
resumed run evaluates as an uninterrupted one.

Compiled programs are kept per ``(env.structure(), hyper.program_config(cfg))``: a later run
of the same task, agent, reward mode, image size and encoder architecture in this process
(any seed, camera, goal, encoder weights or shape-free PPO hyper-parameters: those are
arguments, ``ag2jax.rl.trainer``) reuses the executables of the first, and other processes
find them in the persistent cache.

A checkpoint ``checkpoints/<step:012d>/`` is brax's PPO checkpoint (normaliser, policy and
value params, ``ppo_network_config.json``: what evaluation, retargeting and the tables load),
and beside it ``<step:012d>.state.msgpack`` holds the rest of the state (Adam's moments, PRNG
key, env-step count) and the epoch's metrics (``ag2jax.rl.trainer_checkpoint``). Resuming
restores all of it, so a run resumed at an epoch that ends on an episode boundary reaches the
same parameters as an uninterrupted one; the metrics row of an epoch that was checkpointed but
not yet logged when the run stopped is logged from the checkpoint. A checkpoint without the
state file (runs of earlier versions) restores the params only, and the loop says so.

The trainer is single-device; a run over several local devices (``ppo.max_devices_per_host``
not 1 on a multi-GPU host) goes through brax's data-parallel ``ppo.train`` instead
(``ag2jax.rl.ppo.run_ppo``): ``train_run`` picks one or the other.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np
from brax.envs.base import Env
from brax.envs.wrappers.training import EvalWrapper
from brax.training import acting
from brax.training.agents.ppo import checkpoint as ppo_checkpoint

from ag2jax.config import PPOConfig
from ag2jax.distributed import data_parallel_device_count
from ag2jax.rl import compat, hyper, networks, trainer
from ag2jax.rl import trainer_checkpoint as tckpt
from ag2jax.rl.ppo import CKPT_DIR, list_checkpoints, load_params, network_config, run_ppo

STATE_SUFFIX = ".state.msgpack"
OnEval = Callable[[int, dict], None]
OnCheckpoint = Callable[[int, pathlib.Path], None]


def state_file(ckpt: pathlib.Path) -> pathlib.Path:
    """The TrainState file beside the brax checkpoint directory ``ckpt``."""
    return ckpt.with_name(ckpt.name + STATE_SUFFIX)


def eval_key(seed: int) -> jax.Array:
    """brax ``ppo.train``'s evaluator key for ``seed`` (one process)."""
    _, local_key = jax.random.split(jax.random.PRNGKey(seed))
    return jax.random.split(jax.random.fold_in(local_key, 0), 3)[2]


class Evaluator:
    """``evaluator(params, key) -> eval/* metrics``: ``cfg.num_eval_envs`` stochastic-policy
    episodes of ``eval_env`` from ``key`` (brax's ``EvalWrapper`` metrics: per-episode sums,
    ``*_per_step`` divided by the length), one jitted program."""

    def __init__(self, eval_env: Env, cfg: PPOConfig):
        wrapped = EvalWrapper(trainer.training_env(eval_env))
        policy = networks.make_policy(eval_env, cfg)
        n, length = cfg.num_eval_envs, eval_env.episode_length

        def run(params, key):
            first = wrapped.reset(jax.random.split(key, n))
            last, _ = acting.generate_unroll(
                wrapped, first, policy(params, deterministic=False), key, length
            )
            return last.info["eval_metrics"]

        self._run = jax.jit(run)

    def compile(self, params: Any, key: jax.Array) -> None:
        """Compiles the evaluation program for ``params``' shapes without running it."""
        self._run.lower(params, key).compile()

    def __call__(self, params: Any, key: jax.Array) -> dict[str, float]:
        em = jax.device_get(self._run(params, key))
        out = {}
        for name, v in em.episode_metrics.items():
            out[f"eval/episode_{name}"] = float(np.mean(v))
            out[f"eval/episode_{name}_std"] = float(np.std(v))
        out["eval/avg_episode_length"] = float(np.mean(em.episode_steps))
        return out


_PROGRAMS: collections.OrderedDict = collections.OrderedDict()
_MAX_PROGRAMS = 4


def programs(env: Env, eval_env: Env, cfg: PPOConfig) -> tuple[Env, trainer.Epoch, Evaluator]:
    """(template env, jitted epoch, evaluator) for runs of ``env``'s structure and ``cfg``:
    the first run's, reused by later runs of equal ``structure()`` and
    ``hyper.program_config(cfg)`` (least recently used of the last few kept). The epoch
    takes the hyper-parameters as an argument: pass each run's ``hyper.values(cfg)``."""
    key = (_structure(env), _structure(eval_env), hyper.program_config(cfg))
    if key not in _PROGRAMS:
        _PROGRAMS[key] = (env, trainer.jit_epoch(env, cfg), Evaluator(eval_env, cfg))
        while len(_PROGRAMS) > _MAX_PROGRAMS:
            _PROGRAMS.popitem(last=False)
    _PROGRAMS.move_to_end(key)
    return _PROGRAMS[key]


def precompile(env: Env, eval_env: Env, cfg: PPOConfig, seed: int = 0) -> Any:
    """Compiles the programs `train_run` of ``env``'s structure runs (the initial state, by
    building it; the epoch and the evaluator, lowered from that state's shapes) without
    training: a later run of an env of equal ``structure()`` (the same task with another
    encoder of the architecture, camera, seed or goal) finds them in `programs` and in JAX's
    caches and compiles none of them. One process, one device (as `train_run`'s own loop).
    Returns the initial state's ``inference_params`` (the shapes of the run's final params)."""
    template, epoch, evaluate = programs(env, eval_env, cfg)
    inputs = trainer.reward_inputs(env)
    state = trainer.init(template, cfg, seed, inputs)
    epoch.compile(state, inputs, hyper.values(cfg))
    evaluate.compile(state.inference_params, jax.random.fold_in(eval_key(seed), 0))
    return state.inference_params


def _structure(env: Env) -> Any:
    return env.structure() if hasattr(env, "structure") else id(env)


def train_run(
    env: Env,
    cfg: PPOConfig,
    seed: int,
    run_dir: pathlib.Path,
    *,
    eval_env: Env,
    start_step: int = 0,
    on_eval: OnEval = lambda s, m: None,
    on_checkpoint: OnCheckpoint = lambda s, p: None,
    log: Callable[[str], None] = print,
) -> tuple[Callable, Any]:
    """Trains from the checkpoint at ``start_step`` (0: from scratch) to ``cfg.total_steps``;
    returns ``(make_policy, params)`` with brax's ``(normalizer, policy, value)`` params."""
    compat.install()
    if data_parallel_device_count(cfg.max_devices_per_host) > 1:
        log("several local devices: brax's data-parallel ppo.train (no optimizer-state resume)")
        params = _brax_params(run_dir, start_step)
        return run_ppo(
            env,
            cfg,
            seed,
            run_dir,
            start_step=start_step,
            restore_params=params,
            on_eval=on_eval,
            on_checkpoint=on_checkpoint,
            eval_env=eval_env,
        )
    if start_step % cfg.steps_per_epoch:
        raise ValueError(
            f"start_step {start_step} is not a multiple of the epoch size {cfg.steps_per_epoch}"
        )
    ckpt_root = pathlib.Path(run_dir).resolve() / CKPT_DIR  # orbax needs absolute paths
    template, epoch, evaluate = programs(env, eval_env, cfg)
    inputs = trainer.reward_inputs(env)
    state = trainer.init(template, cfg, seed, inputs)
    key = eval_key(seed)
    if start_step:
        state, logged = _restore(state, ckpt_root / f"{start_step:012d}", log)
        if logged is not None:
            on_eval(start_step, logged)  # the epoch checkpointed but not logged, if so
    else:
        on_eval(0, evaluate(state.inference_params, jax.random.fold_in(key, 0)))
    end = _EpochEnd(cfg, network_config(env, cfg), evaluate, on_checkpoint)
    for e in range(start_step // cfg.steps_per_epoch, cfg.num_epochs):
        t0 = time.perf_counter()
        state, m = epoch(state, inputs, hyper.values(cfg))
        m = {k: float(v) for k, v in jax.device_get(m).items()}
        m["training/sps"] = cfg.steps_per_epoch / (time.perf_counter() - t0)
        end(e, state, m, key, ckpt_root, on_eval)
    return networks.make_policy(env, cfg), state.inference_params


def train_runs(
    envs: Sequence[Env],
    cfg: PPOConfig,
    seeds: Sequence[int],
    run_dirs: Sequence[pathlib.Path],
    *,
    eval_env: Env,
    on_evals: Sequence[OnEval],
    on_checkpoint: OnCheckpoint = lambda s, p: None,
) -> tuple[Callable, list[Any]]:
    """Several new runs of one structure (e.g. a task's seeds x cameras) trained together in
    one vmapped program: per-run reward inputs stacked, the shared ones (encoder weights)
    taken from the first env. Each run gets its own checkpoints (the single-run format, so
    ``train --resume`` continues any of them alone) and ``on_evals[i]`` calls; evaluation runs
    per run. Returns ``(make_policy, [params of each run])``."""
    compat.install()
    n = len(envs)
    if not n == len(seeds) == len(run_dirs) == len(on_evals):
        raise ValueError("train_runs needs one seed, run directory and on_eval per env")
    template, _, evaluate = programs(envs[0], eval_env, cfg)
    for env in envs[1:]:
        if _structure(env) != _structure(envs[0]):
            raise ValueError("train_runs: every env must have the first one's structure()")
    own = [trainer.reward_inputs(e) for e in envs]
    inputs = (trainer.stack_inputs([per_run for per_run, _ in own]), own[0][1])
    epoch = _runs_program(template, hyper.program_config(cfg))
    state = trainer.init_runs(template, cfg, seeds, inputs)
    keys = [eval_key(s) for s in seeds]
    roots = [pathlib.Path(d).resolve() / CKPT_DIR for d in run_dirs]
    for i in range(n):
        params_i = trainer.unstack(state, i).inference_params
        on_evals[i](0, evaluate(params_i, jax.random.fold_in(keys[i], 0)))
    end = _EpochEnd(cfg, network_config(envs[0], cfg), evaluate, on_checkpoint)
    for e in range(cfg.num_epochs):
        t0 = time.perf_counter()
        state, m = epoch(state, inputs, hyper.values(cfg))
        m = jax.device_get(m)
        sps = n * cfg.steps_per_epoch / (time.perf_counter() - t0)
        for i in range(n):
            m_i = {k: float(v[i]) for k, v in m.items()}
            m_i["training/sps"] = sps  # env steps/s of all the program's runs together
            end(e, trainer.unstack(state, i), m_i, keys[i], roots[i], on_evals[i])
    params = [trainer.unstack(state, i).inference_params for i in range(n)]
    return networks.make_policy(envs[0], cfg), params


@functools.lru_cache(maxsize=2)
def _runs_program(template: Env, cfg: PPOConfig) -> trainer.Epoch:
    return trainer.jit_epoch(template, cfg, runs=True)


@dataclasses.dataclass(frozen=True)
class _EpochEnd:
    """After epoch ``e`` of one run: its evaluation (key ``fold_in(key, e + 1)``) joins the
    epoch's metrics, the checkpoint is written (the state file, then brax's params directory,
    which marks it complete), then ``on_checkpoint`` and ``on_eval`` are called."""

    cfg: PPOConfig
    net_cfg: Any
    evaluate: Evaluator
    on_checkpoint: OnCheckpoint

    def __call__(
        self,
        e: int,
        state: trainer.TrainState,
        m: dict[str, float],
        key: jax.Array,
        root: pathlib.Path,
        on_eval: OnEval,
    ) -> None:
        m.update(self.evaluate(state.inference_params, jax.random.fold_in(key, e + 1)))
        step = (e + 1) * self.cfg.steps_per_epoch
        path = root / f"{step:012d}"
        root.mkdir(parents=True, exist_ok=True)
        tckpt.save(state_file(path), state, self.cfg, metrics=m)
        ppo_checkpoint.save(str(root), step, state.inference_params, self.net_cfg)
        self.on_checkpoint(step, path)
        on_eval(step, m)


def _restore(
    template: trainer.TrainState, ckpt: pathlib.Path, log: Callable[[str], None]
) -> tuple[trainer.TrainState, dict | None]:
    """The state of checkpoint ``ckpt`` (env state: the template's fresh reset) and the
    epoch's stored metrics; params only (fresh Adam) for a checkpoint without a state file."""
    sf = state_file(ckpt)
    if sf.is_file():
        return tckpt.restore(sf, template), tckpt.read_meta(sf).get("metrics")
    log(f"{ckpt.name}: no {STATE_SUFFIX} (older run): params restored, Adam moments restart")
    normalizer, policy, value = load_params(ckpt)
    params = template.params.replace(policy=policy, value=value)
    return template.replace(normalizer_params=normalizer, params=params), None


def _brax_params(run_dir: pathlib.Path, start_step: int) -> Any:
    if not start_step:
        return None
    return load_params(dict(list_checkpoints(run_dir))[start_step])
