"""On-disk format of the clip dataset D^a, shared by its writer and its reader, and the
demo-set provenance of a clip folder (`folder_demo_set`).

``<root>/manifest.json`` (format ``ag2jax-clips-v1``) lists the clips as
``{"id", "num_frames", "source"}`` plus ``resolution``, ``agent_removed``, ``removal`` and
``skipped`` (and, for demo clips, ``demo_set`` and ``families``: see `annotate_manifest`);
frame ``i`` of clip ``id`` is ``<root>/clips/<id>/`` + ``FRAME_NAME.format(i)``
(RGB PNG at ``resolution`` x ``resolution``).
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence

from ag2jax.io import atomic_write_text

MANIFEST_FORMAT = "ag2jax-clips-v1"
MANIFEST_NAME = "manifest.json"
FRAME_NAME = "{:06d}.png"
DEMO_MANIFEST_NAME = "demos.json"  # a demo folder's record (`ag2jax.data.demos`)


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


def annotate_manifest(root: str | pathlib.Path, fields: dict) -> dict:
    """Adds ``fields`` (e.g. the provenance of the clips: ``demo_set``, ``families``) to the
    valid ``root/manifest.json``, written atomically; returns the new manifest."""
    manifest = read_manifest(root) | dict(fields)
    atomic_write_text(pathlib.Path(root) / MANIFEST_NAME, json.dumps(manifest, indent=1))
    return manifest


def _folder_record(folder: pathlib.Path) -> dict | None:
    for name in (DEMO_MANIFEST_NAME, MANIFEST_NAME):
        if (folder / name).is_file():
            return json.loads((folder / name).read_text())
    return None


def folder_families(folder: str | pathlib.Path) -> list[str] | None:
    """The object families of a demo folder (``demos.json``) or demo clip dataset
    (``manifest.json``): recorded ('families'), else read off the clip ids ``<index>_<task>``;
    None without such a manifest or for clips that are not demos (e.g. EPIC-KITCHENS)."""
    from ag2jax.data import demo_tasks

    m = _folder_record(pathlib.Path(folder))
    if m is None or m.get("families") is not None:
        return None if m is None else list(m["families"])
    families = set()
    for c in m.get("clips", []):
        try:
            families.add(demo_tasks.lookup(str(c.get("id", "")).partition("_")[2]).family)
        except ValueError:  # not a demo clip: unknown provenance
            return None
    return sorted(families)


def refuse_other_demos(folder: str | pathlib.Path, exclude: Sequence[str], seed: int) -> None:
    """ValueError (one line) if the demo ``folder`` a chain would reuse holds clips of a family
    it leaves out (``exclude``), demos of another generator version (``DEMO_VERSION``) or demos
    sampled with another ``seed`` than it asks for."""
    left_in = set(folder_families(folder) or ()) & set(exclude)
    if left_in:
        raise ValueError(
            f"{folder} holds demos of {sorted(left_in)}, which this chain leaves out: choose "
            "another --out"
        )
    from ag2jax.data.demo_scenes import DEMO_VERSION

    m = _folder_record(pathlib.Path(folder)) or {}
    # a demo folder (demos.json) without a recorded version was made before versions: 1
    demos = (pathlib.Path(folder) / DEMO_MANIFEST_NAME).is_file()
    version = int(m.get("demo_version", 1)) if demos else None
    if version not in (None, DEMO_VERSION):
        raise ValueError(
            f"{folder} holds demos of generator version {version}, not "
            f"{DEMO_VERSION}: move it aside (its encoders keep their own record) or choose "
            "another --out"
        )
    if m.get("seed", seed) != seed:
        raise ValueError(
            f"{folder} holds demos of seed {m['seed']}, not {seed}: choose another --out (or "
            f"--seed {m['seed']})"
        )


def folder_demo_set(folder: str | pathlib.Path) -> str | None:
    """The demo set a stage folder holds: recorded ('demo_set'), else the set holding all of
    its :func:`folder_families`; None if unknown (no manifest, not demos, a mix)."""
    from ag2jax.data.demo_scenes import demo_set_of

    m = _folder_record(pathlib.Path(folder))
    if m is not None and m.get("demo_set"):
        return m["demo_set"]
    families = folder_families(folder)
    return None if families is None else demo_set_of(families)
