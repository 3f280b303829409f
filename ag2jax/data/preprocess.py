"""``preprocess`` subcommand: demonstration videos -> agent-agnostic clip dataset D^a.

Pipeline: open the input with :func:`~ag2jax.data.video_io.open_clips` (videos folder, frame
folders, or EPIC-KITCHENS with ``--annotations``), subsample each clip to ``max_frames`` and resize
to ``resolution``; pick the mask source (``--masks DIR`` user masks matched by clip id, ``auto``
MediaPipe hands + person, ``none`` keep the agent: the agent-aware baseline); remove the agent and
write PNG clips + ``manifest.json`` with :func:`~ag2jax.data.agent_removal.write_dataset`.
The summary lists every clip written and every clip skipped, with its reason.
"""

from __future__ import annotations

import argparse
import pathlib
from dataclasses import dataclass

from ag2jax.data.agent_removal import (
    AgentRemovalConfig,
    FolderMaskSource,
    MaskSource,
    write_dataset,
)
from ag2jax.data.video_io import SQUARE_MODES, open_clips

MASK_CHOICES = "a mask directory, 'auto' (MediaPipe hands + person) or 'none' (keep the agent)"


@dataclass
class PreprocessSummary:
    out_dir: str
    reader: str
    resolution: int
    agent_removed: bool
    clips: list[dict]
    skipped: list[dict]

    @property
    def num_frames(self) -> int:
        return sum(c["num_frames"] for c in self.clips)

    def format(self) -> str:
        lines = [
            f"wrote {len(self.clips)} clip(s), {self.num_frames} frame(s) at "
            f"{self.resolution}x{self.resolution} to {self.out_dir} "
            f"(input: {self.reader}, agent_removed={self.agent_removed})"
        ]
        lines += [f"  + {c['id']}: {c['num_frames']} frames from {c['source']}" for c in self.clips]
        lines.append(f"skipped {len(self.skipped)} clip(s)" + (":" if self.skipped else ""))
        lines += [f"  - {s['id']} ({s['path']}): {s['reason']}" for s in self.skipped]
        return "\n".join(lines)


def make_mask_source(masks: str | None) -> MaskSource | None:
    """``None``/``'none'`` -> no removal; ``'auto'`` -> HumanMaskSource; else a mask folder."""
    if masks is None or masks.lower() == "none":
        return None
    if masks.lower() == "auto":
        from ag2jax.data.human_masks import HumanMaskSource  # optional extra

        return HumanMaskSource()
    if not pathlib.Path(masks).is_dir():
        raise FileNotFoundError(f"--masks {masks!r}: directory not found; expected {MASK_CHOICES}")
    return FolderMaskSource(masks)


def preprocess(
    videos: str,
    masks: str | None,
    out: str,
    resolution: int = 128,
    max_frames: int | None = 256,
    overwrite: bool = False,
    *,
    annotations: str | None = None,
    square: str = "crop",
    removal: AgentRemovalConfig | None = None,
) -> PreprocessSummary:
    """Build the clip dataset in ``out`` from ``videos`` (see the module docstring)."""
    reader = open_clips(
        videos, annotations=annotations, resolution=resolution, max_frames=max_frames, square=square
    )
    source = make_mask_source(masks)
    try:
        manifest = write_dataset(
            reader, source, out, resolution, removal=removal, overwrite=overwrite
        )
    finally:
        close = getattr(source, "close", None)
        if close is not None:
            close()
    return PreprocessSummary(
        str(out),
        type(reader).__name__,
        resolution,
        manifest["agent_removed"],
        manifest["clips"],
        manifest["skipped"],
    )


def add_subcommand(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``preprocess`` on an argparse sub-parser set; sets ``func(args) -> int``."""
    p = subparsers.add_parser(
        "preprocess",
        help="videos -> agent-agnostic clip dataset (PNG clips + manifest.json)",
        description=__doc__,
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
        "--masks", required=True, metavar="DIR|auto|none", help=f"agent masks: {MASK_CHOICES}"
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
    p.add_argument(
        "--dilate",
        type=float,
        default=AgentRemovalConfig.dilate_radius,
        help="mask dilation radius in px at 128 px, scaled with resolution (default 5)",
    )
    p.add_argument(
        "--window",
        type=int,
        default=AgentRemovalConfig.temporal_window,
        help="temporal-median half window in frames (default 15)",
    )
    p.add_argument(
        "--inpaint-radius",
        type=int,
        default=AgentRemovalConfig.inpaint_radius,
        help="cv2.inpaint Telea radius in px (default 3)",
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
        dilate_radius=args.dilate, temporal_window=args.window, inpaint_radius=args.inpaint_radius
    )
    summary = preprocess(
        args.videos,
        args.masks,
        args.out,
        args.resolution,
        args.max_frames,
        args.overwrite,
        annotations=args.annotations,
        square=args.square,
        removal=removal,
    )
    print(summary.format())
    return 0
