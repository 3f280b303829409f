"""Reader factory: which :class:`~ag2jax.data.video_io.ClipReader` reads a given input path.

Three on-disk layouts are understood (see :func:`detect_layout`):

``videos``  a folder of video files, one clip per file (:class:`VideoFolderReader`);
``frames``  a folder of frame folders, one clip per sub-folder (:class:`FrameFolderReader`);
``epic``    the EPIC-KITCHENS-100 layout, an annotation CSV of action segments
            (:class:`~ag2jax.data.epic.EpicReader`).

This module sits above both reader modules, so neither has to import the other.
"""

from __future__ import annotations

import pathlib
from typing import Literal

from ag2jax.data.epic import EpicReader
from ag2jax.data.files import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, list_images, list_videos
from ag2jax.data.video_io import ClipReader, FrameFolderReader, VideoFolderReader

Layout = Literal["videos", "frames", "epic"]


def detect_layout(path: str | pathlib.Path) -> Layout:
    """Classify ``path``: a ``.csv`` file -> ``'epic'``; a folder holding video files ->
    ``'videos'``; a folder whose sub-folders hold images -> ``'frames'``.  Anything else raises."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"input path not found: {path}")
    if path.is_file():
        if path.suffix.lower() == ".csv":
            return "epic"
        raise ValueError(
            f"cannot detect layout of file {path}: expected a .csv annotation file "
            f"(EPIC-KITCHENS) or a directory"
        )
    if list_videos(path):
        return "videos"
    if any(d.is_dir() and list_images(d) for d in path.iterdir()):
        return "frames"
    raise ValueError(
        f"cannot detect layout of {path}: expected video files ({', '.join(VIDEO_EXTENSIONS)}) "
        f"directly inside it ('videos'), sub-folders of images ({', '.join(IMAGE_EXTENSIONS)}) "
        f"('frames'), or an EPIC-KITCHENS annotation .csv ('epic', pass the CSV)"
    )


def open_clips(
    path: str | pathlib.Path,
    *,
    annotations: str | pathlib.Path | None = None,
    resolution: int | None = None,
    max_frames: int | None = None,
    square: str = "crop",
    workers: int = 1,
) -> ClipReader:
    """Build the reader for ``path``.  With ``annotations`` (or ``path`` being a CSV, whose folder
    is then the EPIC root) the EPIC reader is used; otherwise the layout is detected.
    ``workers``: decoding threads of the frame-folder reader (`ClipReader`)."""
    path = pathlib.Path(path)
    kw: dict = dict(resolution=resolution, max_frames=max_frames, square=square, workers=workers)
    if annotations is not None:
        return EpicReader(root=path, annotations=pathlib.Path(annotations), **kw)
    layout = detect_layout(path)
    if layout == "epic":
        return EpicReader(root=path.parent, annotations=path, **kw)
    if layout == "videos":
        return VideoFolderReader(root=path, **kw)
    return FrameFolderReader(root=path, **kw)
