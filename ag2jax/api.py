"""``ag2jax.train(cfg) -> TrainResult``: one goal-conditioned PPO run and all its artefacts.

``train`` reads top to bottom as the run's steps: resolve the config (or the stored one of a
run to resume) and the reward's goal (the task's, a user's image or a user's object state),
load the encoder, create the run directory, build the training env (with the reward) and the
evaluation env (oracle reward: success does not depend on it), train with PPO
(``ag2jax.rl.loop``: checkpoints hold the whole training state) while logging every epoch,
then evaluate, save the video and the proxy episode, and write
``summary.json``. From the run directory's creation on, ``status.json`` says whether the run
is running, complete, interrupted or failed (``ag2jax.run_status.RunStatus``). The run directory's
layout is in ``ag2jax.runs``. ``train`` never pretrains an encoder:
``ag2jax.pipeline.default_encoder`` does (the CLI calls it first).
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from ag2jax import background, run_status, runs
from ag2jax.config import TrainConfig, load_config
from ag2jax.envs.base import OracleReward, TaskEnv
from ag2jax.envs.franka import make_agent_env
from ag2jax.io import write_png
from ag2jax.render.goal import read_goal_image, render_goal
from ag2jax.render.raycast import RenderConfig
from ag2jax.rl import loop
from ag2jax.rl import ppo as ppo_lib
from ag2jax.rl.reward import make_reward
from ag2jax.rl.still_frames import chunks_for
from ag2jax.run_end import TrainResult, compile_run_end, finish_run
from ag2jax.run_goal import Goal, describe_goal, goal_state_reward, resolve_goal
from ag2jax.tasks.config import TaskConfig

Log = Callable[[str], None]


@dataclasses.dataclass(frozen=True)
class _Start:
    """Where a run starts: a new run (``run_dir`` None, step 0) or the checkpoint step to
    resume (``ag2jax.rl.loop`` restores its state)."""

    cfg: TrainConfig
    run_dir: pathlib.Path | None = None
    step: int = 0


def train(
    cfg: TrainConfig | TaskConfig | str | None = None,
    *,
    resume: str | pathlib.Path | None = None,
    log: Log = print,
    on_checkpoint: Callable[[int, pathlib.Path], None] | None = None,
    on_start: Callable[[pathlib.Path], None] | None = None,
    retarget_now: bool = True,
) -> TrainResult:
    """Trains PPO on ``cfg`` (a TrainConfig, or a task for its CPU defaults) and evaluates it.

    ``resume=RUN_DIR`` continues a run from its newest checkpoint with its stored config
    (``cfg`` must then be None). ``on_start(run_dir)`` runs once the run directory exists,
    ``on_checkpoint(step, path)`` after every checkpoint. ``retarget_now=False`` leaves the
    retargeting of ``cfg.retarget`` pending (`ag2jax.run_end.retarget_later` makes it).
    """
    start = resolve_start(cfg, resume, log)
    cfg = start.cfg
    goal = resolve_goal(cfg, start.run_dir, log)
    encoder, encoder_path = load_run_encoder(cfg)
    run_dir = start.run_dir or create_run_dir(cfg, encoder, encoder_path, goal)
    with run_status.RunStatus(run_dir, start.step):
        if on_start:
            on_start(run_dir)
        env = build_env(cfg, encoder, goal.rgb)
        eval_env = build_eval_env(cfg)
        save_goal(run_dir, env, cfg)

        log_run_header(cfg, run_dir, goal, log)
        metrics = runs.MetricsLog(run_dir, cfg, env.episode_length, start.step, log)
        # the run's end (final evaluation, video) compiles on a thread while it trains
        with background.beside(lambda: compile_run_end(cfg, env, eval_env)):
            make_policy, params = loop.train_run(
                env,
                cfg.ppo,
                cfg.seed,
                run_dir,
                eval_env=eval_env,
                start_step=start.step,
                on_eval=metrics.on_eval,
                on_checkpoint=on_checkpoint or (lambda s, p: None),
                log=log,
            )
        result = finish_run(
            cfg,
            env,
            eval_env,
            make_policy,
            params,
            run_dir,
            metrics,
            encoder_path,
            goal,
            log,
            retarget_now,
        )
    return result


# ----------------------------------------------------------------------------- the steps
def resolve_start(
    cfg: TrainConfig | TaskConfig | str | None, resume: str | pathlib.Path | None, log: Log
) -> _Start:
    """The config of a new run, or the stored config and newest checkpoint of ``resume``."""
    if resume is None:
        if cfg is None:
            raise ValueError("train() needs a TrainConfig (or a task name) or resume=RUN_DIR")
        return _Start(cfg if isinstance(cfg, TrainConfig) else load_config(cfg))
    if cfg is not None:
        raise ValueError("pass either a config or resume=RUN_DIR, not both")
    run_dir = pathlib.Path(resume).resolve()
    cfg = runs.read_run_config(run_dir, log)
    ckpts = ppo_lib.list_checkpoints(run_dir)
    status = run_status.check_resumable(run_dir, cfg, [s for s, _ in ckpts])
    step = ckpts[-1][0] if ckpts else 0
    before = ""
    if status and status["state"] in ("failed", "interrupted"):
        before = f"; the previous session was {status['state']}"
        before += f" ({status['error']})" if status.get("error") else ""
    log(f"resuming {run_dir} from step {step} ({len(ckpts)} checkpoint(s)){before}")
    return _Start(cfg, run_dir, step)


def load_run_encoder(cfg: TrainConfig) -> tuple[tuple[Any, Any] | None, pathlib.Path | None]:
    """((variables, EncoderConfig), path) of the run's encoder; (None, None) for 'oracle'.

    ``cfg.encoder`` None means the profile's default encoder, which must exist already
    (``ag2jax.pipeline.default_encoder`` builds it; ``python -m ag2jax pretrain`` too).
    """
    if cfg.reward == "oracle":
        return None, None
    from ag2jax.pipeline import default_paths, has_encoder
    from ag2jax.vision.encoder_artifact import load_encoder

    if cfg.encoder is not None:
        path = pathlib.Path(cfg.encoder)
        if not path.exists():
            raise FileNotFoundError(
                f"encoder path {path} does not exist (expected a directory written by "
                "ag2jax.vision.encoder_artifact.save_encoder; omit --encoder to use the default)"
            )
    else:
        path = default_paths(cfg.profile)["encoder"]
        if not has_encoder(path):
            raise FileNotFoundError(
                f"no default '{cfg.profile}' encoder at {path}: build it with "
                f"`python -m ag2jax pretrain --profile {cfg.profile}` (or "
                "ag2jax.pipeline.default_encoder), or pass an encoder directory"
            )
        from ag2jax.config import check_default_architecture
        from ag2jax.eval.encoders import check_default_encoder

        check_default_encoder(path, cfg.profile)
        check_default_architecture(path, cfg.profile)
    variables, enc_cfg = load_encoder(path)
    if cfg.encoder_dtype is not None:
        enc_cfg = dataclasses.replace(enc_cfg, dtype=cfg.encoder_dtype)
    return (variables, enc_cfg), path


def create_run_dir(
    cfg: TrainConfig,
    encoder: tuple[Any, Any] | None,
    encoder_path: pathlib.Path | None,
    goal: Goal | None = None,
) -> pathlib.Path:
    """A new run directory holding ``config.json`` (and ``goal.png`` for a user's image, so
    that a resumed run always finds the goal it trained on). ``goal``: :func:`resolve_goal`'s
    (resolved here when None)."""
    goal = goal or resolve_goal(cfg)
    run_dir = runs.new_run_dir(cfg)
    enc_cfg = encoder[1] if encoder else None
    device = jax.devices()[0].device_kind
    runs.write_run_config(run_dir, cfg, encoder_path, enc_cfg, device, goal.record)
    if goal.rgb is not None:
        write_png(run_dir / runs.GOAL_FILE, goal.rgb, overwrite=False)
    return run_dir


def _agent_env(cfg: TrainConfig, reward=None) -> TaskEnv:
    """The proxy env, or the Franka itself for the "w/o Act.Repr." ablation (``cfg.agent``)."""
    kw: dict[str, Any] = {"attach_hint": cfg.attach_hint}
    if cfg.interact_radius is not None and cfg.agent == "proxy":
        kw["interact_radius"] = float(cfg.interact_radius)
    if cfg.proxy_speed is not None and cfg.agent == "proxy":
        kw["max_speed"] = float(cfg.proxy_speed)
    if cfg.proxy_force is not None and cfg.agent == "proxy":
        kw["max_force"] = float(cfg.proxy_force)
    if cfg.end_lost_object and cfg.agent == "proxy":
        kw["end_lost_object"] = True
    return make_agent_env(cfg.task, cfg.agent, reward, **kw)


def build_env(
    cfg: TrainConfig, encoder: tuple[Any, Any] | None = None, goal_rgb: np.ndarray | None = None
) -> TaskEnv:
    """The training env with ``cfg.reward`` built in. The visual reward's goal image:
    ``goal_rgb`` (uint8 at ``cfg.image_size``), else ``cfg.goal_image`` read, else the task
    rendered with its object at ``cfg.goal_state``, else at the task's goal."""
    if goal_rgb is None and cfg.goal_image is not None:
        goal_rgb = read_goal_image(cfg.goal_image, cfg.image_size)[0]
    if goal_rgb is None and cfg.goal_state is not None:
        return _agent_env(cfg, goal_state_reward(cfg, encoder))
    reward = make_reward(
        cfg.reward,
        cfg.camera,
        encoder,
        cfg.image_size,
        cfg.alpha,
        goal_rgb,
        cfg.reward_sees_agent,
        cfg.encoder_impl,
        chunks_for(cfg.still_frame_chunks),
    )
    return _agent_env(cfg, reward)


def build_eval_env(cfg: TrainConfig) -> TaskEnv:
    """The task's env with the cheap oracle reward: for success evaluation only (success is
    reward-independent), so the renderer and encoder are compiled once, for training."""
    return _agent_env(cfg, OracleReward())


def goal_image(env: TaskEnv, cfg: TrainConfig) -> np.ndarray:
    """The goal image the run's reward uses (rendered at ``cfg.image_size`` for 'oracle')."""
    goal = getattr(env.reward_fn, "goal_rgb", None)
    if goal is None:
        goal = render_goal(env, cfg.camera, RenderConfig(cfg.image_size, cfg.image_size))
    return goal


def save_goal(run_dir: pathlib.Path, env: TaskEnv, cfg: TrainConfig) -> None:
    """``goal.png`` (kept as it is when resuming)."""
    if not (run_dir / runs.GOAL_FILE).exists():
        write_png(run_dir / runs.GOAL_FILE, goal_image(env, cfg), overwrite=False)


def log_run_header(cfg: TrainConfig, run_dir: pathlib.Path, goal: Goal, log: Log) -> None:
    """The run's first lines: task, camera, seed, reward, sizes, device, directory, goal."""
    kind = (
        "ORACLE state-based reward: sanity check only"
        if cfg.reward == "oracle"
        else "visual reward"
    )
    log(
        f"training {cfg.task.name} camera={cfg.camera} seed={cfg.seed} reward={cfg.reward} "
        f"({kind}) envs={cfg.ppo.num_envs} steps={cfg.ppo.total_steps} on "
        f"{jax.devices()[0].device_kind} -> {run_dir}"
    )
    if cfg.reward != "oracle":
        log(f"reward goal: {describe_goal(goal.record)}; success: the task's own success band")
