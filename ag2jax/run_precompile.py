"""A training run's programs compiled before its encoder exists.

`make train` on a bare machine first builds the profile's default encoder (demo videos, agent
removal, pretraining: `ag2jax.pipeline.default_encoder`), then trains. The run's compiled
programs (the initial state, the PPO epoch, the evaluator, and the run's end: its final
evaluation and video, `ag2jax.run_end.compile_run_end`) take the encoder's weights, the
goal embedding and the camera pose as inputs (`ag2jax.rl.reward.VisualReward.inputs`), so
they depend on the encoder only through its architecture: `precompile_run` compiles them with
a random-init encoder of the architecture the default encoder will have, on a thread while the
encoder is built (the train CLI passes it to `ag2jax.pipeline.default_encoder` as
``after_update_compile``: it compiles after the pretraining update, on the same thread, so the
two compiles never compete), and the run then finds them compiled (`ag2jax.rl.loop.precompile`).

`train --compile-process` compiles them in a child process instead (`start_compile_process`,
from the chain's start: beside the demos, not after the update's compile, and off this
process's interpreter lock), which writes them to JAX's persistent compilation cache; the
chain's thread then waits for the child and compiles them here, where each is read from that
cache (`compile_from_process`).
"""

from __future__ import annotations

import atexit
import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import tempfile
from collections.abc import Callable

import jax

from ag2jax.config import TrainConfig


def precompile_run(cfg: TrainConfig, own_encoder: bool = False, end: bool = True) -> None:
    """Compiles the programs ``ag2jax.train(cfg)`` runs, for the profile's default encoder
    architecture (``cfg.encoder_dtype`` applied, as the run applies it) with random weights,
    or with ``own_encoder`` for the run's own encoder (it must exist: Table I compiles its
    next task's run this way while the current one trains), and with ``end`` the run's end
    too (`ag2jax.run_end.compile_run_end`). Nothing for an 'oracle' run, a run with its own encoder
    unless ``own_encoder``, or several local devices (brax's data-parallel trainer runs
    there, compiled by brax)."""
    from ag2jax import api
    from ag2jax.config.load import demo_profile
    from ag2jax.distributed import data_parallel_device_count
    from ag2jax.rl import loop
    from ag2jax.run_end import compile_run_end
    from ag2jax.vision.resnet import init_encoder

    if cfg.reward == "oracle" or (cfg.encoder is not None and not own_encoder):
        return
    if data_parallel_device_count(cfg.ppo.max_devices_per_host) > 1:
        return
    if own_encoder:
        encoder, _ = api.load_run_encoder(cfg)
    else:
        enc_cfg = demo_profile(cfg.profile).encoder_config()
        if cfg.encoder_dtype is not None:
            enc_cfg = dataclasses.replace(enc_cfg, dtype=cfg.encoder_dtype)
        encoder = (init_encoder(enc_cfg, jax.random.PRNGKey(0), cfg.image_size), enc_cfg)
    goal = api.resolve_goal(cfg, None, log=lambda m: None)
    env, eval_env = api.build_env(cfg, encoder, goal.rgb), api.build_eval_env(cfg)
    params = loop.precompile(env, eval_env, cfg.ppo, cfg.seed)
    if end:
        compile_run_end(cfg, env, eval_env, params)


def start_compile_process(cfg: TrainConfig) -> Callable[[], None]:
    """Starts ``python -m ag2jax.run_precompile`` compiling ``precompile_run(cfg, end=False)``
    into JAX's persistent compilation cache (it must be configured, e.g. by
    ``JAX_COMPILATION_CACHE_DIR`` as ``make train`` sets it: a ValueError otherwise) and returns
    the job that waits for it and then compiles the same programs here, from that cache. The
    child allocates GPU memory only as it needs it; it is stopped if this process exits first."""
    from ag2jax.tasks.config import task_to_dict

    cache = jax.config.jax_compilation_cache_dir
    if not cache:
        raise ValueError(
            "--compile-process needs JAX's persistent compilation cache: set "
            "JAX_COMPILATION_CACHE_DIR (make train does), or leave --compile-process out"
        )
    fd, path = tempfile.mkstemp(prefix="ag2jax-precompile-", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump({**cfg.to_dict(), "_task": task_to_dict(cfg.task)}, f)
    env = {
        **os.environ,
        "JAX_COMPILATION_CACHE_DIR": str(cache),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
        "XLA_PYTHON_CLIENT_PREALLOCATE": "false",
    }
    child = subprocess.Popen([sys.executable, "-m", "ag2jax.run_precompile", path], env=env)
    atexit.register(child.kill)

    def compile_from_process() -> None:
        code = child.wait()
        pathlib.Path(path).unlink(missing_ok=True)
        if code:
            raise RuntimeError(f"the compile process of the run's programs exited with {code}")
        precompile_run(cfg, end=False)

    return compile_from_process


def _main(config_path: str) -> None:
    """The child of :func:`start_compile_process`: the run's programs of the stored config."""
    from ag2jax.tasks.config import task_from_dict

    d = json.loads(pathlib.Path(config_path).read_text())
    task = task_from_dict(d.pop("_task"), config_path)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    precompile_run(TrainConfig.from_dict({**d, "task": task}), end=False)


if __name__ == "__main__":
    _main(sys.argv[1])
