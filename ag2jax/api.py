"""``ag2jax.train(cfg) -> TrainResult``: one goal-conditioned PPO run and all its artefacts.

A run directory (``<out_dir>/<task>-<camera>-s<seed>-<reward>``, suffixed ``-1``, ``-2``, ...
if taken; never overwritten) receives: ``config.json`` (resolved config), ``goal.png``,
``checkpoints/<step>/`` (orbax), ``metrics.csv`` + ``tb/`` (tensorboard), ``curve.png``
(reward and success vs env steps), ``eval.mp4`` (deterministic policy, proxy visible) and
``summary.json`` (success over the evaluation episodes).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import pathlib
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from ag2jax.envs import ProxyEnv, ProxyEnvConfig
from ag2jax.render.goal import render_goal, save_png
from ag2jax.render.raycast import RenderConfig
from ag2jax.rl import ppo as ppo_lib
from ag2jax.config import TrainConfig, load_config
from ag2jax.rl.reward import OracleReward, make_reward
from ag2jax.tasks.config import TaskConfig

# reward, train_success: training episodes (the reward being optimised); success, progress:
# brax evaluation episodes (stochastic policy) on the same task.
CSV_FIELDS = ("step", "reward", "train_success", "success", "progress", "sps", "elapsed_s")


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """Final ``params`` = (normalizer, policy, value); ``metrics`` = one dict per evaluation."""

    params: Any
    metrics: list[dict[str, float]]
    success_rate: float
    run_dir: pathlib.Path
    summary: dict[str, Any]
    make_policy: Callable


def _fmt(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return (
        f"{seconds // 3600}h{seconds // 60 % 60:02d}m"
        if seconds >= 3600
        else f"{seconds // 60}m{seconds % 60:02d}s"
    )


def new_run_dir(cfg: TrainConfig) -> pathlib.Path:
    """A fresh directory under ``cfg.out_dir`` (an existing one is never reused)."""
    base = cfg.run_name or f"{cfg.task.name}-{cfg.camera}-s{cfg.seed}-{cfg.reward}"
    root = pathlib.Path(cfg.out_dir).resolve()
    root.mkdir(parents=True, exist_ok=True)
    for i in range(10_000):
        p = root / (base if i == 0 else f"{base}-{i}")
        try:
            p.mkdir()
            return p
        except FileExistsError:
            continue
    raise FileExistsError(f"no free run directory name for {base!r} under {root}")


def resolve_encoder(cfg: TrainConfig, log: Callable[[str], None]):
    """(variables, EncoderConfig, path) for the visual rewards; (None, None, None) for oracle."""
    if cfg.reward == "oracle":
        return None, None, None
    from ag2jax.vision.resnet import load_encoder

    if cfg.encoder is not None:
        path = pathlib.Path(cfg.encoder)
        if not path.exists():
            raise FileNotFoundError(
                f"encoder path {path} does not exist (expected a directory written by "
                "ag2jax.vision.resnet.save_encoder; omit --encoder to use the default)"
            )
    else:
        from ag2jax.data import demos

        default = demos.default_paths(cfg.profile)["encoder"]
        if not (default / "encoder_config.json").is_file():
            log(
                f"No encoder at the default path {default}: running the default '{cfg.profile}' encoder "
                "pretraining first (demo videos -> agent removal -> TCN pretraining); pass --encoder to skip."
            )
        quiet = lambda msg: None if str(msg).startswith("[ag2jax] no encoder at") else log(msg)  # noqa: E731
        path = pathlib.Path(demos.ensure_default_encoder(None, profile=cfg.profile, log=quiet))
    variables, enc_cfg = load_encoder(path)
    if cfg.encoder_dtype is not None:
        enc_cfg = dataclasses.replace(enc_cfg, dtype=cfg.encoder_dtype)
    return variables, enc_cfg, path


def _agent_env(cfg: TrainConfig):
    """The proxy env, or the Franka itself for the "w/o Act.Repr." ablation (``cfg.agent``)."""
    if cfg.agent == "proxy":
        return ProxyEnv(cfg.task, ProxyEnvConfig(interact_radius=float(cfg.interact_radius)))
    from ag2jax.envs.franka import make_agent_env

    return make_agent_env(cfg.task, cfg.agent)


def build_eval_env(cfg: TrainConfig) -> ProxyEnv:
    """The task's env with the cheap ORACLE reward: for success evaluation only (success is
    reward-independent), so the renderer and encoder are compiled once, for training."""
    env = _agent_env(cfg)
    env.reward_fn = OracleReward()
    return env


def build_env(cfg: TrainConfig, encoder=None) -> tuple[ProxyEnv, np.ndarray]:
    """The training env with ``cfg.reward`` installed, and the goal image at ``cfg.image_size``."""
    env = _agent_env(cfg)
    rf, goal = make_reward(
        env, cfg.reward, cfg.camera, encoder, cfg.image_size, cfg.alpha, caster=cfg.render_caster
    )
    env.reward_fn = rf
    if goal is None:
        goal = render_goal(env, cfg.camera, RenderConfig(cfg.image_size, cfg.image_size))
    return env, goal


def _row(step: int, m: dict[str, float], elapsed: float, T: int) -> dict[str, float]:
    nan = float("nan")
    return {
        "step": step,
        "reward": m.get("episode/sum_reward", nan),
        "train_success": m.get("episode/final_success", nan),
        "success": m.get("eval/episode_final_success", nan),
        "progress": m.get("eval/episode_progress", float("nan")) / T,
        "sps": m.get("training/sps", float("nan")),
        "elapsed_s": elapsed,
    }


def _write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _read_csv(path: pathlib.Path, upto: int) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as f:
        return [
            {k: float(v) for k, v in r.items()}
            for r in csv.DictReader(f)
            if float(r["step"]) <= upto
        ]


def plot_curve(rows: list[dict], path: pathlib.Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.2))
    a.plot(steps, [r["reward"] for r in rows], marker="o")
    a.set(xlabel="env steps", ylabel="training episode reward", title=title)
    b.plot(steps, [r["success"] for r in rows], marker="o", color="tab:green", label="eval")
    b.plot(
        steps, [r["train_success"] for r in rows], marker=".", color="tab:gray", label="training"
    )
    b.set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_video(path: pathlib.Path, frames: np.ndarray, fps: int = 30) -> pathlib.Path:
    import cv2

    h, w = frames.shape[1:3]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not vw.isOpened():
        raise OSError(f"could not open {path} for writing (cv2 mp4v)")
    for f in frames:
        vw.write(cv2.cvtColor(np.asarray(f, np.uint8), cv2.COLOR_RGB2BGR))
    vw.release()
    return path


def train(
    cfg: TrainConfig | TaskConfig | str | None = None,
    *,
    resume: str | pathlib.Path | None = None,
    log: Callable[[str], None] = print,
    on_checkpoint: Callable[[int, pathlib.Path], None] | None = None,
) -> TrainResult:
    """Trains PPO on ``cfg`` (a TrainConfig, or a task for its CPU defaults) and evaluates it.

    ``resume=RUN_DIR`` continues a run from its newest checkpoint with its stored config
    (``cfg`` must then be None). ``on_checkpoint(step, path)`` runs after every checkpoint.
    """
    if resume is not None:
        if cfg is not None:
            raise ValueError("pass either a config or resume=RUN_DIR, not both")
        run_dir = pathlib.Path(resume).resolve()
        if not (run_dir / "config.json").is_file():
            raise FileNotFoundError(f"--resume {run_dir}: not a run directory (no config.json)")
        stored = json.loads((run_dir / "config.json").read_text())
        cfg = TrainConfig.from_dict(stored)
        ckpts = ppo_lib.list_checkpoints(run_dir)
        start_step, restore = (
            (ckpts[-1][0], ppo_lib.load_params(ckpts[-1][1])) if ckpts else (0, None)
        )
        if start_step >= cfg.ppo.total_steps and (run_dir / "summary.json").is_file():
            raise FileExistsError(
                f"--resume {run_dir}: the run is already complete (summary.json, "
                f"{start_step} steps); start a new run instead"
            )
        log(f"resuming {run_dir} from step {start_step} ({len(ckpts)} checkpoint(s))")
    else:
        if cfg is None:
            raise ValueError("train() needs a TrainConfig (or a task name) or resume=RUN_DIR")
        if not isinstance(cfg, TrainConfig):
            cfg = load_config(cfg)
        run_dir, start_step, restore = None, 0, None

    variables, enc_cfg, enc_path = resolve_encoder(cfg, log)
    if run_dir is None:
        run_dir = new_run_dir(cfg)
        stored = {
            **cfg.to_dict(),
            "encoder": str(enc_path) if enc_path else cfg.encoder,
            "_resolved": {
                "total_steps": cfg.ppo.total_steps,
                "steps_per_epoch": cfg.ppo.steps_per_epoch,
                "device": jax.devices()[0].device_kind,
                "encoder_config": dataclasses.asdict(enc_cfg) if enc_cfg else None,
            },
        }
        (run_dir / "config.json").write_text(json.dumps(stored, indent=2) + "\n")
    env, goal = build_env(cfg, (variables, enc_cfg) if variables is not None else None)
    eval_env = build_eval_env(cfg)
    if not (run_dir / "goal.png").exists():
        save_png(run_dir / "goal.png", goal)

    from tensorboardX import SummaryWriter

    tb = SummaryWriter(str(run_dir / "tb"))
    rows = _read_csv(run_dir / "metrics.csv", start_step)
    history: list[dict[str, float]] = []
    total = cfg.ppo.total_steps
    t0 = time.time()
    elapsed0 = rows[-1]["elapsed_s"] if rows else 0.0
    log(
        f"training {cfg.task.name} camera={cfg.camera} seed={cfg.seed} reward={cfg.reward} "
        f"({'ORACLE state-based reward: sanity check only' if cfg.reward == 'oracle' else 'visual reward'}) "
        f"envs={cfg.ppo.num_envs} steps={total} on {jax.devices()[0].device_kind} -> {run_dir}"
    )

    def on_eval(step: int, m: dict[str, float]) -> None:
        if rows and step <= rows[-1]["step"]:
            return  # the restored checkpoint's step is already logged
        el = time.time() - t0
        row = _row(step, m, elapsed0 + el, env.episode_length)
        rows.append(row)
        history.append({"step": step, **m})
        for k, v in m.items():
            tb.add_scalar(k, v, step)
        tb.flush()
        _write_csv(run_dir / "metrics.csv", rows)
        done = step - start_step
        eta = el / done * (total - step) if done > 0 else float("nan")
        log(
            f"[{step:>9d}/{total}] reward {row['reward']:8.3f}  success {row['success']:.2f} "
            f"(train {row['train_success']:.2f})  "
            f"{row['sps']:8.0f} steps/s  elapsed {_fmt(elapsed0 + el)}  "
            f"ETA {_fmt(eta) if done > 0 else '(compiling)'}"
        )

    make_policy, params = ppo_lib.run_ppo(
        env,
        cfg.ppo,
        cfg.seed,
        run_dir,
        start_step=start_step,
        restore_params=restore,
        on_eval=on_eval,
        on_checkpoint=on_checkpoint or (lambda s, p: None),
        eval_env=eval_env,
    )
    tb.close()
    plot_curve(rows, run_dir / "curve.png", f"{cfg.task.name} / {cfg.camera} / {cfg.reward}")

    log(f"evaluating {cfg.eval_episodes} episodes ...")
    ev, traj = ppo_lib.evaluate(eval_env, make_policy, params, cfg.eval_episodes, seed=cfg.seed + 1)
    renderer = env.renderer(RenderConfig(cfg.video_size, cfg.video_size, show_agent=True))
    frames = ppo_lib.render_frames(renderer, env.task.camera(cfg.camera), traj)
    video = run_dir / "eval.mp4"
    if video.exists():
        video = run_dir / f"eval-{int(time.time())}.mp4"
    write_video(video, frames)
    summary = {
        "task": cfg.task.name,
        "suite": cfg.task.suite,
        "camera": cfg.camera,
        "seed": cfg.seed,
        "reward": cfg.reward,
        "steps": total,
        **ev,
        "returns_are": "oracle reward (evaluation env)",
        "success": ev["deterministic_success"],
        "wall_s": elapsed0 + time.time() - t0,
        "device": jax.devices()[0].device_kind,
        "run_dir": str(run_dir),
        "video": video.name,
        "agent": cfg.agent,
    }
    if cfg.agent == "proxy":  # the proxy episode is kept so `ag2jax retarget RUN_DIR` works later
        from ag2jax.retarget.hooks import after_train

        rt = after_train(run_dir, eval_env, make_policy, params, retarget=cfg.retarget, log=log)
        summary["proxy_trajectory"] = "proxy_trajectory.npz"
        if cfg.retarget:
            summary["retarget"] = rt
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    log(
        f"done: success rate {ev['success_rate']:.2f} over {ev['episodes']} episodes "
        f"(deterministic policy: {'success' if ev['deterministic_success'] else 'failure'}); {run_dir}"
    )
    return TrainResult(
        params=params,
        metrics=history,
        success_rate=ev["success_rate"],
        run_dir=run_dir,
        summary=summary,
        make_policy=make_policy,
    )
