"""``python -m ag2jax train``: goal-conditioned PPO on one task (see ``ag2jax.api.train``)."""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile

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
        help="hyper-parameter profile (default: gpu when JAX sees a GPU, else cpu)",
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
        "e.g. --set image_size=64 --set interact_radius=0.1; --set @FILE adds a settings "
        "file (experiments/ppo_code.json: the code's PPO); repeatable",
    )
    p.set_defaults(func=run)
    return p


def parse_sets(items: list[str]) -> dict:
    """``['a=1', 'b=fused']`` -> ``{'a': 1, 'b': 'fused'}`` (JSON values, bare strings allowed);
    an item ``@FILE`` adds the settings of a settings file (``config.read_settings``), later
    items win."""
    from ag2jax.config.load import read_settings

    out = {}
    for item in items:
        if item.startswith("@"):
            out.update(read_settings(item[1:]))
            continue
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.strip()] = raw
    return out


def auto_profile() -> tuple[str, str]:
    """('gpu' | 'cpu', why): the GPU profile when JAX's default backend is a GPU."""
    import jax

    backend = jax.default_backend()
    if backend == "gpu":
        return "gpu", f"JAX sees {jax.devices()[0].device_kind}"
    return "cpu", f"JAX's backend is {backend}, no GPU"


def check_writable(out_dir: str) -> None:
    """A ValueError naming ``out_dir`` unless a file can be created in it (before any compute)."""
    path = pathlib.Path(out_dir)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as e:
        raise ValueError(f"--out {path}: cannot write there ({e.strerror or e})") from None


class _Progress:
    """What a run has kept so far, for the message after an interruption or an OS error."""

    def __init__(self, run_dir: pathlib.Path | None = None):
        self.run_dir, self.step = run_dir, None

    def started(self, run_dir: pathlib.Path) -> None:
        self.run_dir = run_dir

    def checkpoint(self, step: int, path: pathlib.Path) -> None:
        self.step = step

    def kept(self) -> str:
        if self.run_dir is None:
            return "no run directory was created"
        if self.step is None:
            return f"no new checkpoint was written in {self.run_dir}"
        return (
            f"checkpoints up to step {self.step} are kept in {self.run_dir}; continue with: "
            f"python -m ag2jax train --resume {self.run_dir}"
        )


def _train_reporting(progress: _Progress, **kw) -> int:
    """``api.train(**kw)``; Ctrl-C or an OS error (disk full, ...) ends in one message that
    says what was kept and how to resume (exit 130 / 1)."""
    from ag2jax.api import train

    try:
        train(on_start=progress.started, on_checkpoint=progress.checkpoint, **kw)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {progress.kept()}", file=sys.stderr)
        return 130
    except (FileNotFoundError, FileExistsError):
        raise  # bad input (a missing encoder, a finished run): one line from the CLI, exit 2
    except OSError as e:
        print(f"error: {e}; {progress.kept()}", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    from ag2jax import pipeline
    from ag2jax.config import load_config

    if args.resume:
        given = [k for k in _RESUME_EXCLUSIVE if getattr(args, k, None) not in (None, [])]
        if given:
            flags = ", ".join("--" + g.replace("_", "-") for g in given)
            print(f"note: --resume uses the run's stored config; ignoring {flags}")
        run_dir = pathlib.Path(args.resume).resolve()
        return _train_reporting(_Progress(run_dir), resume=run_dir)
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
    profile = args.profile
    if profile is None:
        profile, why = auto_profile()
        print(f"profile {profile}: {why} (--profile / make PROFILE= overrides)")
    cfg = load_config(args.task, profile, over)
    check_writable(cfg.out_dir)
    if cfg.profile == "cpu":
        print(
            "CPU profile: small smoke-scale run (16 envs, 32 px), sized for <= 15 min on 2 idle "
            "cores including the default encoder pretraining; use --profile gpu for paper-scale "
            "runs."
        )
    if cfg.reward != "oracle" and cfg.encoder is None:  # the chain's first stages, saying so
        cfg = cfg.replace(encoder=str(pipeline.default_encoder(cfg.profile)))
    return _train_reporting(_Progress(), cfg=cfg)
