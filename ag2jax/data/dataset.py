"""Reader of the clip dataset written by :func:`ag2jax.data.dataset_writer.write_dataset`.

:class:`FrameDataset` implements the ``ClipDataset`` protocol used by pretraining::

    num_clips: int
    lengths: np.ndarray            # frames per clip, int64 [num_clips]
    clip_ids: list[str]
    frames(clip_index, frame_indices) -> uint8 [n, H, W, 3]

When all frames fit in ``max_memory_bytes`` (default: half the currently available RAM) they are
decoded once into a single uint8 array ``[sum(lengths), H, W, 3]`` addressed through per-clip
offsets (on ``workers`` threads: OpenCV decodes without the GIL); otherwise frames are decoded
from the PNG files on every request.  Either way every listed
frame file is checked to exist when the dataset is opened.
"""

from __future__ import annotations

import concurrent.futures
import os
import pathlib

import cv2
import numpy as np

from ag2jax.checks import is_positive_int
from ag2jax.data.manifest import FRAME_NAME, MANIFEST_NAME, read_manifest

_DEFAULT_MEMORY = 4 << 30


def available_memory_bytes() -> int:
    """Currently available physical memory (``sysconf``), or 4 GiB when it cannot be queried."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return _DEFAULT_MEMORY


class FrameDataset:
    """Frames of a clip dataset, in memory (``array`` + ``offsets``) or decoded lazily."""

    def __init__(
        self,
        root: str | pathlib.Path,
        resolution: int | None = None,
        *,
        max_memory_bytes: int | None = None,
        workers: int = 1,
    ):
        if not is_positive_int(workers):
            raise ValueError(f"workers must be a positive int, got {workers!r}")
        self.root = pathlib.Path(root)
        manifest = read_manifest(self.root)
        self.manifest = manifest
        self.stored_resolution = int(manifest["resolution"])
        self.resolution = int(resolution) if resolution is not None else self.stored_resolution
        if self.resolution < 1:
            raise ValueError(f"resolution must be a positive int, got {resolution}")
        self.agent_removed = bool(manifest.get("agent_removed", False))
        self.clip_ids: list[str] = [c["id"] for c in manifest["clips"]]
        self.lengths = np.array([c["num_frames"] for c in manifest["clips"]], np.int64)
        self.num_clips = len(self.clip_ids)
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)]).astype(np.int64)
        self._paths = [
            [self.root / "clips" / cid / FRAME_NAME.format(i) for i in range(n)]
            for cid, n in zip(self.clip_ids, self.lengths)
        ]
        for paths in self._paths:
            for p in paths:
                if not p.is_file():
                    raise FileNotFoundError(
                        f"frame file {p} listed in {self.root / MANIFEST_NAME} is missing"
                    )
        need = int(self.offsets[-1]) * self.resolution**2 * 3
        budget = available_memory_bytes() // 2 if max_memory_bytes is None else max_memory_bytes
        self.array: np.ndarray | None = None
        if need <= budget:
            self.array = np.empty(
                (int(self.offsets[-1]), self.resolution, self.resolution, 3), np.uint8
            )
            flat = [p for paths in self._paths for p in paths]

            def fill(i: int) -> None:
                self.array[i] = self._decode(flat[i])

            with concurrent.futures.ThreadPoolExecutor(workers) as pool:
                list(pool.map(fill, range(len(flat))))

    @property
    def in_memory(self) -> bool:
        return self.array is not None

    def _decode(self, path: pathlib.Path) -> np.ndarray:
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f"frame file {path} cannot be decoded")
        if img.shape[:2] != (self.stored_resolution,) * 2:
            raise ValueError(
                f"frame file {path} is {img.shape[1]}x{img.shape[0]} but the manifest "
                f"says resolution {self.stored_resolution}"
            )
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        if self.resolution != self.stored_resolution:
            img = cv2.resize(img, (self.resolution, self.resolution), interpolation=cv2.INTER_AREA)
        return img

    def frames(self, clip_index: int, frame_indices: np.ndarray) -> np.ndarray:
        """uint8 RGB frames ``[n, H, W, 3]`` of clip ``clip_index`` at ``frame_indices``."""
        if not 0 <= int(clip_index) < self.num_clips:
            raise IndexError(f"clip_index {clip_index} out of range [0, {self.num_clips})")
        idx = np.asarray(frame_indices, np.int64).reshape(-1)
        n = int(self.lengths[clip_index])
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise IndexError(
                f"frame indices {idx.min()}..{idx.max()} out of range [0, {n}) for "
                f"clip {self.clip_ids[clip_index]!r}"
            )
        if self.array is not None:
            return self.array[self.offsets[clip_index] + idx]
        paths = self._paths[clip_index]
        out = np.empty((idx.size, self.resolution, self.resolution, 3), np.uint8)
        for j, i in enumerate(idx):
            out[j] = self._decode(paths[i])
        return out

    def __len__(self) -> int:
        return self.num_clips

    def __repr__(self) -> str:
        return (
            f"FrameDataset({str(self.root)!r}, clips={self.num_clips}, "
            f"frames={int(self.offsets[-1])}, resolution={self.resolution}, "
            f"agent_removed={self.agent_removed}, in_memory={self.in_memory})"
        )


def load_clip_dataset(
    root: str | pathlib.Path,
    resolution: int | None = None,
    *,
    max_memory_bytes: int | None = None,
    workers: int = 1,
) -> FrameDataset:
    """Open the dataset in ``root`` (see :class:`FrameDataset`); resize frames with INTER_AREA to
    ``resolution`` x ``resolution`` if given; decode on ``workers`` threads."""
    return FrameDataset(root, resolution, max_memory_bytes=max_memory_bytes, workers=workers)
