"""``python -m ag2jax train``: goal-conditioned PPO on one task (see ``ag2jax.api.train``)."""

from __future__ import annotations

import argparse
import json

from ag2jax.tasks.config import CAMERA_NAMES

_RESUME_EXCLUSIVE = (
    "task",
    "camera",
    "seed",
    "reward",
    "num_envs",
    "steps",
    "encoder",
    "out",
    "profile",
    "set",
)


def add_subcommand(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "train",
        help="train PPO with the visual goal reward",
        description="Train PPO on a task with Ag2Manip's shaped visual reward. Defaults come from "
        "experiments/defaults.json (+ experiments/<task>.json). The CPU profile "
        "(default) is sized so `make train TASK=pull_drawer` finishes in <= 15 min on "
        "2 idle cores, default encoder pretraining included; --profile gpu uses 2048 envs.",
    )
    p.add_argument("--task", help="task name (see ag2jax.tasks.names())")
    p.add_argument(
        "--camera", choices=CAMERA_NAMES, default=None, help="task camera (default: front)"
    )
    p.add_argument("--seed", type=int, default=None)
    p.add_argument(
        "--reward",
        choices=("shaped", "similarity", "oracle"),
        default=None,
        help="shaped (default) | similarity (w/o reward shaping) | "
        "oracle (state-based; sanity checks only)",
    )
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--steps", type=int, default=None, help="total env steps")
    p.add_argument(
        "--encoder",
        default=None,
        help="encoder directory (default: pretrain the default one if absent)",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="RUN_DIR",
        help="continue a killed run from its newest checkpoint",
    )
    p.add_argument(
        "--profile",
        choices=("cpu", "gpu"),
        default=None,
        help="default hyper-parameter profile (cpu)",
    )
    p.add_argument(
        "--out", default=None, help="parent directory of run directories (default: runs)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any TrainConfig / PPO field (VALUE parsed as JSON, else a string), "
        "e.g. --set image_size=64 --set interact_radius=0.1; repeatable",
    )
    p.set_defaults(func=run)
    return p


def parse_sets(items: list[str]) -> dict:
    """``['a=1', 'b=fused']`` -> ``{'a': 1, 'b': 'fused'}`` (JSON values, bare strings allowed)."""
    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.strip()] = raw
    return out


def run(args: argparse.Namespace) -> int:
    from ag2jax import pipeline
    from ag2jax.api import train
    from ag2jax.config import load_config

    if args.resume:
        given = [k for k in _RESUME_EXCLUSIVE if getattr(args, k, None) not in (None, [])]
        if given:
            flags = ", ".join("--" + g.replace("_", "-") for g in given)
            print(f"note: --resume uses the run's stored config; ignoring {flags}")
        train(resume=args.resume)
        return 0
    if not args.task:
        raise ValueError("--task is required (or --resume RUN_DIR)")
    over = {
        "camera": args.camera,
        "seed": args.seed,
        "reward": args.reward,
        "num_envs": args.num_envs,
        "num_timesteps": args.steps,
        "encoder": args.encoder,
        "out_dir": args.out,
    }
    over = {**{k: v for k, v in over.items() if v is not None}, **parse_sets(args.set)}
    cfg = load_config(args.task, args.profile or "cpu", over)
    if cfg.profile == "cpu":
        print(
            "CPU profile: small smoke-scale run (16 envs, 32 px), sized for <= 15 min on 2 idle "
            "cores including the default encoder pretraining; use --profile gpu for paper-scale "
            "runs."
        )
    if cfg.reward != "oracle" and cfg.encoder is None:  # the chain's first stages, saying so
        cfg = cfg.replace(encoder=str(pipeline.default_encoder(cfg.profile)))
    train(cfg)
    return 0
