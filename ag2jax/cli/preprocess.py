"""``preprocess`` subcommand: the command line of :func:`ag2jax.data.preprocess.preprocess`."""

from __future__ import annotations

import argparse

from ag2jax import pipeline
from ag2jax.data import preprocess as pp
from ag2jax.data.agent_removal import AgentRemovalConfig
from ag2jax.data.decode import SQUARE_MODES

# (flag, type, AgentRemovalConfig field it sets, help)
_REMOVAL_FLAGS = (
    (
        "--dilate",
        float,
        "dilate_radius",
        "mask dilation radius in px at 128 px, scaled with resolution (default 5)",
    ),
    ("--window", int, "temporal_window", "temporal-median half window in frames (default 15)"),
    ("--inpaint-radius", int, "inpaint_radius", "cv2.inpaint Telea radius in px (default 3)"),
)


def add_subcommand(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``preprocess`` on an argparse sub-parser set; sets ``func(args) -> int``."""
    p = subparsers.add_parser(
        "preprocess",
        help="videos -> agent-agnostic clip dataset (PNG clips + manifest.json)",
        description=pp.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--videos",
        required=True,
        metavar="DIR",
        help="folder of videos, folder of frame folders, or EPIC root (with "
        "--annotations) / EPIC annotation CSV",
    )
    p.add_argument(
        "--masks", required=True, metavar="DIR|auto|none", help=f"agent masks: {pp.MASK_CHOICES}"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output dataset directory")
    p.add_argument("--resolution", type=int, default=128, help="square frame size (default 128)")
    p.add_argument(
        "--max-frames",
        type=int,
        default=256,
        help="uniformly subsample each clip to at most this many frames (default 256)",
    )
    p.add_argument(
        "--annotations",
        metavar="CSV",
        default=None,
        help="EPIC-KITCHENS annotation CSV (video_id, start_frame, stop_frame, ...)",
    )
    p.add_argument(
        "--square",
        choices=SQUARE_MODES,
        default="crop",
        help="centre-crop to square before resizing, or stretch (default crop)",
    )
    for flag, type_, field, text in _REMOVAL_FLAGS:
        p.add_argument(flag, type=type_, default=getattr(AgentRemovalConfig, field), help=text)
    p.add_argument(
        "--workers",
        type=int,
        default=pipeline.DEFAULT_WORKERS,
        help=f"remove the agent of this many clips at once, on threads (default "
        f"{pipeline.DEFAULT_WORKERS}; one with --masks auto)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing dataset in --out (never non-dataset content)",
    )
    p.set_defaults(func=run_from_args)
    return p


def run_from_args(args: argparse.Namespace) -> int:
    """Entry point of the ``preprocess`` subcommand; prints the summary, returns the exit code."""
    removal = AgentRemovalConfig(
        **{field: getattr(args, flag[2:].replace("-", "_")) for flag, _, field, _ in _REMOVAL_FLAGS}
    )
    summary = pp.preprocess(
        args.videos,
        args.masks,
        args.out,
        args.resolution,
        args.max_frames,
        args.overwrite,
        annotations=args.annotations,
        square=args.square,
        removal=removal,
        workers=args.workers,
    )
    print(summary.format())
    return 0
