"""``make-demos`` and ``pretrain`` subcommands.

``make-demos``: render the embedded hand-avatar demonstration dataset (frames + masks, see
:mod:`ag2jax.data.demos`). ``pretrain``: the whole default-encoder chain
(:mod:`ag2jax.pipeline`), each stage skipped if its output exists: make-demos -> preprocess
(agent removal with the rendered masks) -> encoder pretraining
(:func:`ag2jax.vision.pretrain.pretrain`). Profiles: 'gpu' (ResNet50,
128 px, a few hundred clips) and 'cpu' (ResNet18, 32 px: a smoke-test encoder only).

Demo sets (``--demo-set``): 'out_of_domain' (default: demo-only household objects in sampled
rooms, cameras kept >= 0.25 m from every benchmark camera: the encoder never sees an evaluated
scene) and 'in_domain' (the six evaluated object families jittered around the benchmark: the
ablation "in-domain demos", its chain in folders suffixed -in-domain).
"""

from __future__ import annotations

import argparse
import pathlib

from ag2jax import pipeline
from ag2jax.config import PROFILES
from ag2jax.data import demo_cameras, demos


def add_subcommand(subparsers: argparse._SubParsersAction) -> None:
    """Register ``make-demos`` and ``pretrain``; each sets ``func(args) -> int``."""
    _add_make_demos(subparsers)
    _add_pretrain(subparsers)


def _parser(
    subparsers: argparse._SubParsersAction, name: str, text: str
) -> argparse.ArgumentParser:
    """Sub-parser ``name`` with help ``text``, described by this module's docstring."""
    fmt = argparse.RawDescriptionHelpFormatter
    return subparsers.add_parser(name, help=text, description=__doc__, formatter_class=fmt)


def _add_make_demos(subparsers: argparse._SubParsersAction) -> None:
    p = _parser(subparsers, "make-demos", "render the hand-avatar demo videos + masks")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (videos/, masks/)")
    p.add_argument(
        "--profile",
        choices=sorted(PROFILES),
        default="cpu",
        help="default sizes (default cpu)",
    )
    p.add_argument("--clips", type=int, default=None, help="number of clips (profile default)")
    p.add_argument("--frames", type=int, default=None, help="frames per clip (profile default)")
    p.add_argument("--resolution", type=int, default=None, help="square frame size in px")
    p.add_argument("--seed", type=int, default=0)
    _add_demo_set(p)
    p.add_argument(
        "--workers",
        type=int,
        default=pipeline.DEFAULT_WORKERS,
        help="render the object families in this many processes "
        f"(default {pipeline.DEFAULT_WORKERS})",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing demo dataset in --out (never other content)",
    )
    p.add_argument(
        "--cameras",
        choices=tuple(demo_cameras.CAMERA_DISTANCES),
        default=demo_cameras.DEFAULT_CAMERAS,
        help="the demo-only families' camera distance: wide 0.5-1.6 m (default) or near "
        "0.35-0.9 m (ablation)",
    )
    p.add_argument(
        "--hidden-copy",
        action="store_true",
        help="also write every clip rendered without the hand (hidden/): a perfect agent "
        "removal, for the ablation `preprocess --videos OUT/hidden --masks none`",
    )
    p.set_defaults(func=_make_demos)


def _add_demo_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--demo-set",
        choices=pipeline.DEMO_SETS,
        default=pipeline.DEFAULT_DEMO_SET,
        help="out_of_domain: demo-only objects and cameras (default); in_domain: the evaluated "
        "families (ablation)",
    )


def _add_pretrain(subparsers: argparse._SubParsersAction) -> None:
    q = _parser(subparsers, "pretrain", "make-demos -> preprocess -> pretrain the encoder")
    q.add_argument("--profile", choices=sorted(PROFILES), default="gpu")
    q.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="run folder (default: $AG2JAX_HOME or ~/.cache/ag2jax, pretrain-<profile>, "
        "-in-domain for --demo-set in_domain)",
    )
    q.add_argument("--steps", type=int, default=None, help="pretraining updates (profile default)")
    q.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="continue an interrupted run in --out (default on)",
    )
    q.add_argument(
        "--seed", type=int, default=0, help="seed of the demo sampling and of the pretraining"
    )
    _add_demo_set(q)
    q.add_argument(
        "--variant",
        choices=pipeline.VARIANTS,
        default="ours",
        help="ours: agent removed + TCN (default); agent_aware: agent visible + TCN; "
        "vip: agent removed + VIP loss (run in pretrain-<profile>-<variant>)",
    )
    q.add_argument(
        "--workers",
        type=int,
        default=pipeline.DEFAULT_WORKERS,
        help=f"render the object families in this many processes and remove the agent on "
        f"as many worker processes (default {pipeline.DEFAULT_WORKERS})",
    )
    q.add_argument(
        "--exclude-families",
        default="",
        metavar="F,...",
        help="leave these object families of --demo-set out (leave-family-out; its own "
        "folders, suffixed -without-F)",
    )
    q.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="pretrain on your own videos in DIR instead of the demos (EPIC-KITCHENS-100 or "
        "any folder of videos; run in pretrain-<profile>-data-<name>); `make pretrain "
        "DATA=DIR` computes MediaPipe masks first",
    )
    q.add_argument(
        "--masks",
        default="auto",
        metavar="DIR|auto|none",
        help="with --data: agent mask folder (e.g. from python -m ag2jax.data.mask_videos), "
        "'auto' (MediaPipe in this environment) or 'none' (agent kept; default auto)",
    )
    q.add_argument(
        "--data-only",
        action="store_true",
        help="stop after make-demos and preprocess (prepare the dataset, no training)",
    )
    q.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="wall-clock budget of the pretraining updates; stops (checkpointed, "
        "resumable) when spent",
    )
    q.set_defaults(func=_pretrain)


def _make_demos(args: argparse.Namespace) -> int:
    demos.make_demos(
        args.out,
        args.profile,
        args.clips,
        args.frames,
        args.resolution,
        args.seed,
        args.overwrite,
        workers=args.workers,
        families=pipeline.demo_families((), args.demo_set),
        hidden_copy=args.hidden_copy,
        cameras=args.cameras,
    )
    return 0


def _pretrain(args: argparse.Namespace) -> int:
    if args.max_minutes is not None and not args.max_minutes > 0:
        raise SystemExit(f"--max-minutes must be > 0, got {args.max_minutes}")
    exclude = tuple(f for f in args.exclude_families.split(",") if f)
    if args.data:
        return _pretrain_videos(args, exclude)
    try:
        pipeline.demo_families(exclude, args.demo_set)
    except ValueError as e:
        raise SystemExit(f"--exclude-families: {e}") from None
    if args.data_only:
        data = pipeline.prepare_data(
            args.profile,
            args.out,
            args.seed,
            variant=args.variant,
            workers=args.workers,
            exclude=exclude,
            demo_set=args.demo_set,
        )
        print(f"dataset: {data}")
        return 0
    budget = None if args.max_minutes is None else 60.0 * args.max_minutes
    enc = pipeline.pretrain_encoder(
        args.profile,
        args.out,
        args.steps,
        args.resume,
        args.seed,
        variant=args.variant,
        max_seconds=budget,
        workers=args.workers,
        exclude=exclude,
        demo_set=args.demo_set,
    )
    print(f"encoder: {enc}")
    return 0


def _pretrain_videos(args: argparse.Namespace, exclude: tuple[str, ...]) -> int:
    """``pretrain --data DIR``: the chain of :mod:`ag2jax.user_videos`."""
    from ag2jax.user_videos import pretrain_on_videos

    if exclude or args.demo_set != pipeline.DEFAULT_DEMO_SET or args.data_only:
        raise SystemExit(
            "--data trains on your videos: --exclude-families, --demo-set and "
            "--data-only apply to the demos only"
        )
    if not pathlib.Path(args.data).is_dir():
        raise SystemExit(f"--data {args.data}: not a directory of videos")
    budget = None if args.max_minutes is None else 60.0 * args.max_minutes
    enc = pretrain_on_videos(
        args.profile,
        args.data,
        args.masks,
        args.out,
        args.steps,
        args.resume,
        budget,
        args.variant,
        workers=args.workers,
    )
    print(f"encoder: {enc}")
    return 0
