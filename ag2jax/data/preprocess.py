"""Demonstration videos -> agent-agnostic clip dataset D^a (``python -m ag2jax preprocess``).

Pipeline: open the input with :func:`~ag2jax.data.readers.open_clips` (videos folder, frame
folders, or EPIC-KITCHENS with ``--annotations``), subsample each clip to ``max_frames`` and resize
to ``resolution``; pick the mask source (``--masks DIR`` user masks matched by clip id, ``auto``
MediaPipe hands + person, ``none`` keep the agent: the agent-aware baseline); remove the agent and
write PNG clips + ``manifest.json`` with :func:`~ag2jax.data.dataset_writer.write_dataset`.
The summary lists every clip written and every clip skipped, with its reason.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

from ag2jax.data.agent_removal import AgentRemovalConfig
from ag2jax.data.dataset_writer import write_dataset
from ag2jax.data.human_masks import HumanMaskSource  # needs mediapipe only when constructed
from ag2jax.data.mask_sources import FolderMaskSource, MaskSource
from ag2jax.data.readers import open_clips

MASK_CHOICES = "a mask directory, 'auto' (MediaPipe hands + person) or 'none' (keep the agent)"


@dataclass
class PreprocessSummary:
    """What :func:`preprocess` wrote: the manifest's clips and skipped clips, and a summary."""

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
    workers: int = 1,
) -> PreprocessSummary:
    """Build the clip dataset in ``out`` from ``videos`` (see the module docstring), frame
    folders decoded on ``workers`` threads and the agent removed by ``workers`` workers
    (processes for a mask folder; `ag2jax.data.video_io.ClipReader`,
    `ag2jax.data.dataset_writer.write_dataset`)."""
    reader = open_clips(
        videos,
        annotations=annotations,
        resolution=resolution,
        max_frames=max_frames,
        square=square,
        workers=workers,
    )
    source = make_mask_source(masks)
    try:
        manifest = write_dataset(
            reader, source, out, resolution, removal=removal, overwrite=overwrite, workers=workers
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
