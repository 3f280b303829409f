"""On-disk format of the clip dataset D^a, shared by its writer and its reader.

``<root>/manifest.json`` (format ``ag2jax-clips-v1``) lists the clips as
``{"id", "num_frames", "source"}`` plus ``resolution``, ``agent_removed``, ``removal`` and
``skipped``; frame ``i`` of clip ``id`` is ``<root>/clips/<id>/`` + ``FRAME_NAME.format(i)``
(RGB PNG at ``resolution`` x ``resolution``).
"""

from __future__ import annotations

import json
import pathlib

MANIFEST_FORMAT = "ag2jax-clips-v1"
MANIFEST_NAME = "manifest.json"
FRAME_NAME = "{:06d}.png"


def read_manifest(root: str | pathlib.Path) -> dict:
    """Load and validate ``root/manifest.json``; errors name the file and the problem."""
    root = pathlib.Path(root)
    path = root / MANIFEST_NAME
    if not root.is_dir():
        raise FileNotFoundError(f"clip dataset directory not found: {root}")
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: {root} is not an ag2jax clip dataset (write one "
            f"with `python -m ag2jax preprocess`)"
        )
    try:
        manifest = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path} is not valid JSON: {e}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        fmt = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise ValueError(f"{path} has format {fmt!r}; expected {MANIFEST_FORMAT!r}")
    for key in ("resolution", "clips"):
        if key not in manifest:
            raise ValueError(f"{path} lacks the {key!r} entry")
    for i, c in enumerate(manifest["clips"]):
        if (
            not isinstance(c, dict)
            or not isinstance(c.get("id"), str)
            or not isinstance(c.get("num_frames"), int)
            or c["num_frames"] < 1
        ):
            raise ValueError(
                f"{path}: clips[{i}] must be {{'id': str, 'num_frames': int >= 1, ...}}, got {c!r}"
            )
    return manifest
