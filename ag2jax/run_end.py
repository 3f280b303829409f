"""The end of a run, after training: evaluate the final policy, keep its video and proxy
episode (retargeted to the Panda for ``cfg.retarget``), write ``summary.json`` and return the
:class:`TrainResult` (``ag2jax.train`` and ``ag2jax.train_runs`` end here)."""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Callable
from typing import Any

import jax

from ag2jax import runs
from ag2jax.config import TrainConfig
from ag2jax.envs.base import TaskEnv
from ag2jax.eval.policy import compile_evaluation, evaluate, render_frames
from ag2jax.io import write_json, write_video
from ag2jax.render.raycast import RenderConfig
from ag2jax.rl import networks
from ag2jax.run_goal import Goal

Log = Callable[[str], None]


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """Final ``params`` = (normalizer, policy, value); ``metrics`` = one dict per evaluation."""

    params: Any
    metrics: list[dict[str, float]]
    success_rate: float
    run_dir: pathlib.Path
    summary: dict[str, Any]
    make_policy: Callable


def finish_run(
    cfg: TrainConfig,
    env: TaskEnv,
    eval_env: TaskEnv,
    make_policy: Callable,
    params: Any,
    run_dir: pathlib.Path,
    metrics: runs.MetricsLog,
    encoder_path: pathlib.Path | None,
    goal: Goal,
    log: Log,
    retarget_now: bool = True,
) -> TrainResult:
    """After training: closes the metrics log, evaluates, keeps the video and the proxy
    episode (retargets it for ``cfg.retarget``, or leaves that to :func:`retarget_later`
    without ``retarget_now``) and writes ``summary.json``."""
    metrics.close()
    summary, episode = evaluate_run(cfg, env, eval_env, make_policy, params, run_dir, log)
    summary["wall_s"] = metrics.wall_s
    summary["encoder"] = str(encoder_path.resolve()) if encoder_path else None
    summary["goal"] = goal.record["source"]
    record_proxy_episode(cfg, eval_env, episode, run_dir, summary, log, retarget_now)
    write_json(run_dir / "summary.json", summary)
    log(
        f"done: success rate {summary['success_rate']:.2f} over {summary['episodes']} "
        f"episodes (deterministic policy: {'success' if summary['success'] else 'failure'}); "
        f"{run_dir}"
    )
    return TrainResult(
        params=params,
        metrics=metrics.history,
        success_rate=summary["success_rate"],
        run_dir=run_dir,
        summary=summary,
        make_policy=make_policy,
    )


def video_config(cfg: TrainConfig) -> RenderConfig:
    """How the run's ``eval.mp4`` is rendered: ``cfg.video_size`` square, the agent shown."""
    return RenderConfig(cfg.video_size, cfg.video_size, show_agent=True)


def evaluate_run(
    cfg: TrainConfig,
    env: TaskEnv,
    eval_env: TaskEnv,
    make_policy: Callable,
    params: Any,
    run_dir: pathlib.Path,
    log: Log,
) -> tuple[dict[str, Any], Any]:
    """Evaluates the final policy, writes ``eval.mp4`` (a new name if one exists) and returns
    the summary's evaluation entries and the deterministic episode (stacked ``State``)."""
    log(f"evaluating {cfg.eval_episodes} episodes ...")
    ev, episode = evaluate(eval_env, make_policy, params, cfg.eval_episodes, seed=cfg.seed + 1)
    frames = render_frames(
        env, video_config(cfg), env.task.camera(cfg.camera), episode.pipeline_state
    )
    video = run_dir / "eval.mp4"
    if video.exists():
        video = run_dir / f"eval-{int(time.time())}.mp4"
    write_video(video, frames)
    return {
        "task": cfg.task.name,
        "suite": cfg.task.suite,
        "camera": cfg.camera,
        "seed": cfg.seed,
        "reward": cfg.reward,
        "steps": cfg.ppo.total_steps,
        **ev,
        "returns_are": "oracle reward (evaluation env)",
        "success": ev["deterministic_success"],
        "device": jax.devices()[0].device_kind,
        "run_dir": str(run_dir),
        "video": video.name,
        "agent": cfg.agent,
    }, episode


def record_proxy_episode(
    cfg: TrainConfig,
    eval_env: TaskEnv,
    episode: Any,
    run_dir: pathlib.Path,
    summary: dict[str, Any],
    log: Log,
    retarget_now: bool = True,
) -> None:
    """Keeps the deterministic proxy episode (so `ag2jax retarget RUN_DIR` works later) and,
    for ``cfg.retarget``, retargets it to the Panda (into ``summary['retarget']``): now, or
    without ``retarget_now`` marks it ``retarget_pending`` for :func:`retarget_later`."""
    if cfg.agent != "proxy":
        return
    from ag2jax.retarget.hooks import after_train
    from ag2jax.retarget.trajectory import trajectory_from_states

    traj = trajectory_from_states(eval_env, episode)
    now = cfg.retarget and retarget_now
    rt = after_train(run_dir, traj, retarget=now, log=log)
    summary["proxy_trajectory"] = "proxy_trajectory.npz"
    if now:
        summary["retarget"] = rt
    elif cfg.retarget:
        summary["retarget_pending"] = True


def retarget_later(summary: dict[str, Any], log: Log = print) -> dict[str, Any]:
    """The summary of a finished run whose retargeting is pending (``finish_run`` without
    ``retarget_now``), retargeted now and rewritten to its ``summary.json``; any other
    summary unchanged. Table I runs the retargeting of one run while the next one trains, in
    a child process (`ag2jax.retarget.apart`: it holds no lock of the training process)."""
    if not summary.get("retarget_pending"):
        return summary
    from ag2jax.retarget.apart import retarget_apart

    run_dir = pathlib.Path(summary["run_dir"])
    out = {k: v for k, v in summary.items() if k != "retarget_pending"}
    out["retarget"] = retarget_apart(run_dir, log=log)
    write_json(run_dir / "summary.json", out)
    return out


def compile_run_end(cfg: TrainConfig, env: Any, eval_env: Any, params: Any = None) -> None:
    """Compiles the end of a run of ``env`` (its final evaluation of ``eval_env`` and the
    video: `ag2jax.eval.policy.compile_evaluation`) for ``params``' shapes, by default those
    of the run's network (``networks.inference_params_shapes``: nothing runs). ``ag2jax.train``
    calls it on a thread while it trains. Nothing on several local devices (brax's trainer
    there brings its own policy function)."""
    from ag2jax.distributed import data_parallel_device_count

    if data_parallel_device_count(cfg.ppo.max_devices_per_host) > 1:
        return
    if params is None:
        params = networks.inference_params_shapes(env, cfg.ppo)
    compile_evaluation(
        eval_env,
        networks.make_policy(env, cfg.ppo),
        params,
        cfg.eval_episodes,
        env,
        video_config(cfg),
        env.task.camera(cfg.camera),
    )
