"""``python -m ag2jax train``: goal-conditioned PPO on one task (see ``ag2jax.api.train``)."""

from __future__ import annotations

import argparse
import functools
import json
import math
import pathlib
import sys
import tempfile

from ag2jax.cli.ctrl_c import CtrlC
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
    "goal_image",
    "goal_state",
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
    p.add_argument(
        "--task",
        help="task name (see ag2jax.tasks.names()), or a task file PATH.json of your own "
        "(an MJCF scene and its task: experiments/README.md, 'Bring your own task')",
    )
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
        "--goal-image",
        default=None,
        metavar="PATH",
        help="your own goal: a PNG/JPG of the goal state seen from --camera (agent out of "
        "view). Read as RGB, resized to the run's image_size (INTER_AREA when shrinking, "
        "INTER_LINEAR when enlarging; a non-square image is stretched, saying so); a missing, "
        "empty, truncated or unreadable file stops here in one line. The reward's goal "
        "embedding comes from it; success is still evaluated on the task's own success band. "
        "Kept as RUN_DIR/goal.png (path and sha256 in config.json; --resume uses it)",
    )
    p.add_argument(
        "--goal-state",
        default=None,
        metavar="Q1,Q2,...",
        help="your own goal as an object state: the task rendered with its object there "
        "gives the reward's goal image (1 value, the joint position, for joint tasks; x,y,z "
        "for the cube), checked against the joint range / workspace. Success is still the "
        "task's band. Negative first value: --goal-state=-0.5",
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
    p.add_argument(
        "--no-precompile",
        action="store_true",
        help="while the default encoder is pretrained (first run on a machine), do not compile "
        "the run's programs beside it (`ag2jax.run_precompile`); they compile when the run starts",
    )
    p.add_argument(
        "--compile-process",
        action="store_true",
        help="compile those programs in a child process from the chain's start instead, "
        "through JAX's persistent compilation cache (`ag2jax.run_precompile`)",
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


def parse_goal_state(text: str) -> tuple[float, ...]:
    """``'0.3'`` -> ``(0.3,)``, ``'0,0,1.4'`` -> ``(0.0, 0.0, 1.4)`` (finite numbers only)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(
            f"--goal-state expects comma-separated numbers (e.g. 0.3, or 0,0,1.4), got {text!r}"
        )
    return values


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

    def kept(self, interrupted: bool) -> str:
        """What is kept and the command that continues (an interrupted run without a
        checkpoint restarts from step 0; a failed one cannot be resumed)."""
        from ag2jax.run_status import newest_checkpoint

        if self.run_dir is None:
            return "no run directory was created"
        step = self.step if self.step is not None else newest_checkpoint(self.run_dir)
        resume = f"python -m ag2jax train --resume {self.run_dir}"
        if step is not None:
            where = f"checkpoints up to step {step} are kept in {self.run_dir}"
            return f"{where}; continue with: {resume}"
        if interrupted:
            where = f"no checkpoint was written yet in {self.run_dir}"
            return f"{where}; restart it from step 0 with: {resume}"
        return (
            f"no checkpoint was written in {self.run_dir} (marked failed in its status.json); "
            "start a new run"
        )


def _train_reporting(progress: _Progress, **kw) -> int:
    """``api.train(**kw)``, then the end-of-run block (success, files, next commands); Ctrl-C
    or an OS error (disk full, ...) ends in one message that says what was kept and how to
    resume (exit 130 / 1)."""
    from ag2jax.api import train
    from ag2jax.run_status import format_run_summary

    def checkpoint(step: int, path: pathlib.Path) -> None:
        progress.checkpoint(step, path)
        ctrl_c.check()

    def log(msg: str) -> None:
        ctrl_c.check()
        print(msg)

    try:
        with CtrlC() as ctrl_c:
            result = train(on_start=progress.started, on_checkpoint=checkpoint, log=log, **kw)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {progress.kept(interrupted=True)}", file=sys.stderr)
        return 130
    except (FileNotFoundError, FileExistsError):
        raise  # bad input (a missing encoder, a finished run): one line from the CLI, exit 2
    except OSError as e:
        print(f"error: {e}; {progress.kept(interrupted=False)}", file=sys.stderr)
        return 1
    print(format_run_summary(result.run_dir, result.summary))
    return 0


def check_resume_task(run_dir: pathlib.Path, task_name: str) -> None:
    """A ValueError naming the differing fields unless ``--task task_name`` (given with
    ``--resume``) is the run's stored task."""
    from ag2jax import tasks
    from ag2jax.runs import check_same_task, read_run_config

    stored = read_run_config(run_dir, log=lambda m: None).task
    check_same_task(stored, tasks.get(task_name), f"--resume {run_dir} --task {task_name}")


def run(args: argparse.Namespace) -> int:
    from ag2jax import api, pipeline
    from ag2jax.config import load_config
    from ag2jax.run_precompile import precompile_run, start_compile_process

    if args.resume:
        run_dir = pathlib.Path(args.resume).resolve()
        if args.task:
            check_resume_task(run_dir, args.task)
        given = [k for k in _RESUME_EXCLUSIVE if getattr(args, k, None) not in (None, [])]
        if given:
            flags = ", ".join("--" + g.replace("_", "-") for g in given)
            print(f"note: --resume uses the run's stored config and goal; ignoring {flags}")
        return _train_reporting(_Progress(run_dir), resume=run_dir)
    if not args.task:
        raise ValueError("--task is required (or --resume RUN_DIR)")
    if args.no_precompile and args.compile_process:
        raise ValueError("--compile-process and --no-precompile exclude each other: pick one")
    over = {
        "camera": args.camera,
        "seed": args.seed,
        "reward": args.reward,
        "num_envs": args.num_envs,
        "num_timesteps": args.steps,
        "encoder": args.encoder,
        "out_dir": args.out,
        "goal_image": args.goal_image,
        "goal_state": None if args.goal_state is None else parse_goal_state(args.goal_state),
    }
    over = {**{k: v for k, v in over.items() if v is not None}, **parse_sets(args.set)}
    profile = args.profile
    if profile is None:
        profile, why = auto_profile()
        print(f"profile {profile}: {why} (--profile / make PROFILE= overrides)")
    cfg = load_config(args.task, profile, over)
    check_writable(cfg.out_dir)
    api.resolve_goal(cfg, log=lambda m: None)  # a bad goal image/state: fails before compute
    if cfg.profile == "cpu":
        print(
            f"CPU profile: {cfg.ppo.num_envs} envs, {cfg.image_size} px, a narrow ResNet18 "
            "reward encoder; sized for <= 15 min on 2 idle cores including the default "
            "encoder's pretraining; use --profile gpu for paper-scale runs (ResNet50, 128 px)."
        )
    if cfg.reward != "oracle" and cfg.encoder is None:  # the chain's first stages, saying so
        compile_run = functools.partial(precompile_run, cfg, end=False)  # the run compiles its end
        if args.no_precompile:
            compile_run = None
        elif args.compile_process and not pipeline.has_encoder(
            pipeline.default_paths(cfg.profile)["encoder"]
        ):
            compile_run = start_compile_process(cfg)
        enc = pipeline.default_encoder(cfg.profile, after=compile_run)
        cfg = cfg.replace(encoder=str(enc))
    return _train_reporting(_Progress(), cfg=cfg)
