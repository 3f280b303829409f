"""Which files make up a clip: video and image extensions, natural ordering, folder checks."""

from __future__ import annotations

import pathlib
import re

VIDEO_EXTENSIONS: tuple[str, ...] = (".mp4", ".avi", ".mov", ".mkv")
IMAGE_EXTENSIONS: tuple[str, ...] = (".png", ".jpg", ".jpeg")


def natural_key(name: str) -> list[object]:
    """Sort key that orders embedded integers numerically: ``f2 < f10``."""
    return [int(tok) if tok.isdigit() else tok.lower() for tok in re.split(r"(\d+)", name)]


def list_videos(root: pathlib.Path) -> list[pathlib.Path]:
    """Video files directly inside ``root`` (VIDEO_EXTENSIONS, any case), natural order."""
    files = [p for p in root.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS]
    return sorted(files, key=lambda p: natural_key(p.name))


def list_images(folder: pathlib.Path) -> list[pathlib.Path]:
    """Image files directly inside ``folder`` (IMAGE_EXTENSIONS, any case), natural order."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS]
    return sorted(files, key=lambda p: natural_key(p.name))


def require_dir(path: pathlib.Path, what: str) -> None:
    """Raise unless ``path`` is an existing directory; ``what`` names it in the message."""
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {path}")
    if not path.is_dir():
        raise NotADirectoryError(f"{what} must be a directory, got a file: {path}")
