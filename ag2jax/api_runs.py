"""``ag2jax.train_runs(cfgs) -> [TrainResult]``: several new runs of one task in one program.

The runs may differ in seed, camera and goal (``goal_image`` / ``goal_state``); everything
else (task, agent, reward, image size, encoder, PPO settings, ...) must be equal, so that
every run's env has one ``structure()`` and one compiled, vmapped PPO epoch trains them all
(``ag2jax.rl.loop.train_runs``: the reward's camera pose and goal embedding are per-run
inputs, the encoder weights shared). Each run gets its own directory, exactly as
``ag2jax.train`` writes it (config, status, metrics, checkpoints of the single-run format,
evaluation, video, summary), so a run made here is resumed alone by ``train --resume``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import pathlib
from collections.abc import Callable, Sequence

from ag2jax import background, run_status, runs
from ag2jax.api import (
    build_env,
    build_eval_env,
    create_run_dir,
    load_run_encoder,
    log_run_header,
    save_goal,
)
from ag2jax.config import TrainConfig
from ag2jax.rl import loop
from ag2jax.run_end import Log, TrainResult, compile_run_end, finish_run
from ag2jax.run_goal import resolve_goal

# fields in which the runs of one program may differ
PER_RUN_FIELDS = ("seed", "camera", "goal_image", "goal_state", "run_name")


def shared_fields(cfg: TrainConfig) -> dict[str, object]:
    """The fields (all but :data:`PER_RUN_FIELDS`) that the runs of one program share."""
    return {
        f.name: getattr(cfg, f.name)
        for f in dataclasses.fields(TrainConfig)
        if f.name not in PER_RUN_FIELDS
    }


def check_batchable(cfgs: Sequence[TrainConfig]) -> None:
    """ValueError naming the first field (other than :data:`PER_RUN_FIELDS`) in which a
    config differs from the first one."""
    if not cfgs:
        raise ValueError("train_runs needs at least one TrainConfig")
    first = shared_fields(cfgs[0])
    for i, c in enumerate(cfgs[1:], 1):
        for name, value in shared_fields(c).items():
            if value != first[name]:
                raise ValueError(
                    f"train_runs: config {i} differs from config 0 in {name!r}; runs of one "
                    f"program may differ only in {', '.join(PER_RUN_FIELDS)}"
                )


def train_runs(
    cfgs: Sequence[TrainConfig],
    *,
    log: Log = print,
    on_start: Callable[[int, pathlib.Path], None] | None = None,
    retarget_now: bool = True,
) -> list[TrainResult]:
    """Trains the runs of ``cfgs`` together (one vmapped program) and evaluates each.
    ``on_start(i, run_dir)`` runs once run ``i``'s directory exists, before training;
    ``retarget_now`` as in ``ag2jax.train``."""
    check_batchable(cfgs)
    encoder, encoder_path = load_run_encoder(cfgs[0])
    goals = [resolve_goal(c, None, log) for c in cfgs]
    run_dirs = [create_run_dir(c, encoder, encoder_path, g) for c, g in zip(cfgs, goals)]
    if on_start:
        for i, d in enumerate(run_dirs):
            on_start(i, d)
    with contextlib.ExitStack() as stack:
        for d in run_dirs:
            stack.enter_context(run_status.RunStatus(d, 0))
        envs = [build_env(c, encoder, g.rgb) for c, g in zip(cfgs, goals)]
        eval_env = build_eval_env(cfgs[0])
        metrics = []
        for c, env, d, g in zip(cfgs, envs, run_dirs, goals):
            save_goal(d, env, c)
            log_run_header(c, d, g, log)
            metrics.append(runs.MetricsLog(d, c, env.episode_length, 0, log))
        log(f"training {len(cfgs)} runs in one vmapped program")
        # the runs' ends (evaluation, each camera's video) compile on a thread meanwhile
        with background.beside(lambda: [compile_run_end(*ce, eval_env) for ce in zip(cfgs, envs)]):
            make_policy, params = loop.train_runs(
                envs,
                cfgs[0].ppo,
                [c.seed for c in cfgs],
                run_dirs,
                eval_env=eval_env,
                on_evals=[m.on_eval for m in metrics],
            )
        return [
            finish_run(c, env, eval_env, make_policy, p, d, m, encoder_path, g, log, retarget_now)
            for c, env, p, d, m, g in zip(cfgs, envs, params, run_dirs, metrics, goals)
        ]
