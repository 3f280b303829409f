"""Writer of the agent-agnostic clip dataset D^a (PNG frames + ``manifest.json``).

Every clip is checked (usable id, no duplicate, at least ``MIN_FRAMES`` frames), its agent is
removed with :func:`~ag2jax.data.agent_removal.remove_agent` and the masks of a mask source,
its frames are brought to the dataset resolution and written as PNG.  The dataset is built in a
temporary sibling folder that replaces the target only when complete, so an interrupted run
never leaves half a dataset; a folder that is not an ag2jax dataset is never replaced.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import json
import logging
import multiprocessing
import os
import pathlib
import shutil
import sys
import tempfile
from collections.abc import Iterable, Mapping

import numpy as np

from ag2jax.checks import is_positive_int
from ag2jax.data.agent_removal import AgentRemovalConfig, remove_agent
from ag2jax.data.decode import ClipReadError, to_square
from ag2jax.data.manifest import FRAME_NAME, MANIFEST_FORMAT, MANIFEST_NAME
from ag2jax.data.mask_sources import ArrayMaskSource, MaskSource
from ag2jax.data.video_io import MIN_FRAMES, Clip, SkippedClip
from ag2jax.io import atomic_write_text, write_png

log = logging.getLogger(__name__)


def _safe_clip_id(clip_id: str) -> str | None:
    """Reason why ``clip_id`` cannot be a directory name, or None if it can."""
    if (
        not clip_id
        or clip_id in (".", "..")
        or "/" in clip_id
        or "\\" in clip_id
        or "\0" in clip_id
    ):
        return f"clip id {clip_id!r} is not usable as a directory name"
    return None


def _check_target(out_dir: pathlib.Path, overwrite: bool) -> None:
    """Raise unless ``out_dir`` may receive the dataset: absent, empty, or holding an ag2jax
    dataset that ``overwrite`` allows to replace."""
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise NotADirectoryError(f"output path exists and is not a directory: {out_dir}")
    if not any(out_dir.iterdir()):
        return
    manifest = out_dir / MANIFEST_NAME
    if not manifest.is_file():
        raise FileExistsError(
            f"output directory {out_dir} is not empty and holds no "
            f"{MANIFEST_NAME}; refusing to replace data that is not an ag2jax "
            f"dataset; choose a new or empty directory"
        )
    try:
        fmt = json.loads(manifest.read_text()).get("format")
    except (ValueError, AttributeError):
        fmt = None
    if fmt != MANIFEST_FORMAT:
        raise FileExistsError(
            f"{manifest} exists but its format is {fmt!r}, not "
            f"{MANIFEST_FORMAT!r}; refusing to replace it"
        )
    if not overwrite:
        raise FileExistsError(
            f"output directory {out_dir} already holds a dataset ({MANIFEST_NAME});"
            f" pass overwrite=True (--overwrite) to replace it"
        )


def _swap_into_place(tmp: pathlib.Path, out_dir: pathlib.Path) -> None:
    """Move the finished ``tmp`` dataset to ``out_dir``, replacing an old one only at the end."""
    if out_dir.exists() and not any(out_dir.iterdir()):
        out_dir.rmdir()
    if not out_dir.exists():
        tmp.rename(out_dir)
        return
    old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
    out_dir.rename(old)
    try:
        tmp.rename(out_dir)
    except OSError:
        old.rename(out_dir)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _write_frames(folder: pathlib.Path, frames: np.ndarray) -> None:
    """``folder/000000.png ...``; a fresh folder (``mkdir`` fails on a clip id written twice)."""
    folder.mkdir(parents=True)
    for i, f in enumerate(frames):
        write_png(folder / FRAME_NAME.format(i), f, compression=3)


def _clip_problem(clip: Clip, seen: set[str]) -> str | None:
    """Why ``clip`` cannot be written (unusable or duplicate id, too short), or None."""
    if reason := _safe_clip_id(clip.clip_id):
        return reason
    if clip.clip_id in seen:
        return "duplicate clip id"
    if len(clip.frames) < MIN_FRAMES:
        return f"only {len(clip.frames)} frame(s); at least {MIN_FRAMES} are needed"
    return None


def _prepared_frames(
    clip: Clip, masks_source: MaskSource | None, removal: AgentRemovalConfig, resolution: int
) -> np.ndarray:
    """The frames to store: agent removed (unless no mask source), square at ``resolution``.

    Raises :class:`ClipReadError` when the clip's mask is unavailable.
    """
    frames = clip.frames
    if masks_source is not None:
        masks = masks_source(clip)
        frames = remove_agent(frames, masks, removal, clip_id=clip.clip_id)
    if frames.shape[1:3] != (resolution, resolution):
        frames = np.stack([to_square(f, resolution, clip.square) for f in frames])
    return frames


def _prepare_and_write(
    clip: Clip,
    masks_source: MaskSource | None,
    removal: AgentRemovalConfig,
    resolution: int,
    folder: pathlib.Path,
) -> int | ClipReadError:
    """One clip's agent removal and PNGs (a worker's job): its frame count, or why not."""
    try:
        frames = _prepared_frames(clip, masks_source, removal, resolution)
    except ClipReadError as e:
        return e
    _write_frames(folder, frames)
    return int(len(frames))


def _spawnable() -> bool:
    """Whether a spawned process can re-import this program's ``__main__`` (not so for a
    script read from stdin)."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    return getattr(main, "__spec__", None) is not None or path is None or os.path.isfile(path)


def _cpu_only() -> None:
    """A removal worker never takes the GPU (its work is numpy and OpenCV)."""
    os.environ["JAX_PLATFORMS"] = "cpu"
    if "jax" in sys.modules:  # imported with the spawned program's __main__
        sys.modules["jax"].config.update("jax_platforms", "cpu")


def _pool(workers: int, masks_source: MaskSource | None) -> concurrent.futures.Executor:
    """``workers`` processes for a ``process_safe`` mask source (agent removal is small numpy
    steps glued by Python: threads of one process queue on its interpreter lock, also behind
    any other thread of the process, such as a compile beside it), else threads (the same
    dataset either way)."""
    if workers > 1 and getattr(masks_source, "process_safe", False):
        if _spawnable():
            spawn = multiprocessing.get_context("spawn")  # no fork of a process that runs JAX
            return concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=spawn, initializer=_cpu_only
            )
        log.warning(
            "agent removal on %d threads: this program's __main__ cannot be spawned", workers
        )
    return concurrent.futures.ThreadPoolExecutor(max_workers=workers)


def _write_clips(
    clips: Iterable[Clip],
    masks_source: MaskSource | None,
    tmp: pathlib.Path,
    resolution: int,
    removal: AgentRemovalConfig,
    workers: int = 1,
) -> tuple[list[dict], list[SkippedClip]]:
    """Write every usable clip under ``tmp/clips``; returns (manifest entries, skipped clips).

    The clips are read in order here; their agent removal and PNG writing run on ``workers``
    processes (a ``process_safe`` mask source) or threads (one unless the mask source is
    ``thread_safe``), at most 2 x workers clips in flight, and are collected in input order,
    so the result does not depend on ``workers``.
    """
    entries: list[dict] = []
    skipped: list[SkippedClip] = []
    if masks_source is not None and not getattr(masks_source, "thread_safe", False):
        workers = 1

    def skip(clip: Clip, reason: str) -> None:
        skipped.append(SkippedClip(clip.clip_id, clip.source, reason))
        log.warning("skipping clip %r (%s): %s", clip.clip_id, clip.source, reason)

    seen: set[str] = set()
    pending: collections.deque = collections.deque()  # (clip, future | skip reason), in order

    def collect_one() -> None:
        clip, fut = pending.popleft()
        if isinstance(fut, str):
            skip(clip, fut)
            return
        n = fut.result()
        if isinstance(n, ClipReadError):
            skip(clip, f"agent mask unavailable: {n}")
            return
        seen.add(clip.clip_id)
        entries.append({"id": clip.clip_id, "num_frames": n, "source": clip.source})

    with _pool(workers, masks_source) as pool:
        for clip in clips:
            # a clip whose id is still in flight waits for it (it is a duplicate if that one
            # gets written, as in one-by-one order)
            while pending and any(c.clip_id == clip.clip_id for c, _ in pending):
                collect_one()
            bad = _clip_problem(clip, seen)
            job = (clip, masks_source, removal, resolution, tmp / "clips" / clip.clip_id)
            pending.append((clip, bad or pool.submit(_prepare_and_write, *job)))
            while len(pending) > 2 * workers:
                collect_one()
        while pending:
            collect_one()
    return entries, skipped


def write_dataset(
    clips: Iterable[Clip],
    masks_source: MaskSource | Mapping[str, np.ndarray] | None,
    out_dir: str | pathlib.Path,
    resolution: int,
    *,
    removal: AgentRemovalConfig | None = None,
    overwrite: bool = False,
    extra_skipped: Iterable[SkippedClip] = (),
    workers: int = 1,
) -> dict:
    """Write D^a: ``out_dir/clips/<clip_id>/000000.png ...`` and ``out_dir/manifest.json``.

    Each clip's agent is removed with ``masks_source`` (``None`` = keep the agent, manifest says
    ``agent_removed: false``), frames are brought to ``resolution`` x ``resolution`` (centre crop +
    INTER_AREA if the reader did not already), and stored as PNG.  Clips whose mask is unavailable
    or whose id is unusable/duplicated, and clips of fewer than ``MIN_FRAMES`` frames, are skipped
    and reported; the manifest's ``skipped`` lists those plus ``clips.skipped`` (the reader's
    skips, read after iteration) and ``extra_skipped``.  An ``out_dir`` holding an ag2jax dataset
    is replaced only with ``overwrite=True``; a non-empty ``out_dir`` without one is never
    touched.  ``workers`` threads remove the agent and write the clips (the same dataset
    whatever the number).  Returns the manifest dict.
    """
    out_dir = pathlib.Path(out_dir)
    if resolution < 1:
        raise ValueError(f"resolution must be a positive int, got {resolution}")
    if not is_positive_int(workers):
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    if isinstance(masks_source, Mapping):
        masks_source = ArrayMaskSource(masks_source)
    removal = removal or AgentRemovalConfig()
    _check_target(out_dir, overwrite)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        entries, skipped = _write_clips(clips, masks_source, tmp, resolution, removal, workers)
        all_skipped = [*getattr(clips, "skipped", []), *extra_skipped, *skipped]
        if not entries:
            details = "; ".join(f"{s.clip_id}: {s.reason}" for s in all_skipped)
            raise ValueError(
                f"no clips to write to {out_dir} ({len(all_skipped)} skipped: "
                f"{details or 'input was empty'})"
            )
        removed = masks_source is not None
        manifest = {
            "format": MANIFEST_FORMAT,
            "resolution": int(resolution),
            "agent_removed": removed,
            "removal": dataclasses.asdict(removal) if removed else None,
            "clips": entries,
            "skipped": [s.to_json() for s in all_skipped],
        }
        atomic_write_text(tmp / MANIFEST_NAME, json.dumps(manifest, indent=1))
        _check_target(out_dir, overwrite)  # nothing appeared meanwhile
        _swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest
