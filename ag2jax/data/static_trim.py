"""Trimming the still frames off a clip dataset's clips: the part of each clip where the scene
changes (``python -m ag2jax.data.static_trim --data DIR --out DIR``).

Once the agent is removed, a demonstration is still before the object is touched and after it
is let go: frames that differ only by the removal's noise. A time-contrastive triplet drawn
there has no time signal; only its negatives from other clips (scene identity) are left to
learn. An annotated action segment (EPIC-KITCHENS' start / stop frames) is the part where the
object moves; this is the same cut found from the frames alone, for any clip dataset.

For frames ``x_0 .. x_{T-1}`` (uint8 [T, H, W, 3]) the change of step t is the share of pixels
that change by more than ``delta`` grey levels in some channel,
``d_t = mean_p 1[max_c |x_t - x_{t-1}| > delta]`` (t = 1 .. T-1): the removal's noise (a few
grey levels) does not count, an edge that moves does. With ``m = max_t d_t``, step t is
*moving* when ``d_t > rel m`` and ``m > floor``. The clip keeps frames
``[a - 1, b + 1)`` for the first and last moving steps a, b, widened symmetrically (inside the
clip) to at least ``min_frames``; a clip without a moving step (``m <= floor``) is kept whole.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import sys
import tempfile

import numpy as np

from ag2jax.data.dataset import load_clip_dataset
from ag2jax.data.manifest import FRAME_NAME, MANIFEST_NAME, read_manifest
from ag2jax.data.video_io import MIN_FRAMES
from ag2jax.io import atomic_write_text

DEFAULT_DELTA = 10  # grey levels a pixel must change by to count as changed
DEFAULT_REL = 0.1  # of the clip's largest step change
DEFAULT_FLOOR = 1e-3  # share of changed pixels below which a clip counts as still
MIN_KEPT = max(MIN_FRAMES, 8)  # frames a trimmed clip keeps at least


def step_changes(frames: np.ndarray, delta: float = DEFAULT_DELTA) -> np.ndarray:
    """``d_t`` (float [T-1]) of the module docstring."""
    x = np.asarray(frames, np.int16)
    return (np.abs(np.diff(x, axis=0)).max(axis=-1) > delta).mean(axis=(1, 2))


def moving_span(
    frames: np.ndarray,
    rel: float = DEFAULT_REL,
    floor: float = DEFAULT_FLOOR,
    min_frames: int = MIN_KEPT,
) -> tuple[int, int]:
    """``(start, stop)``: the frames ``frames[start:stop]`` a trimmed clip keeps (module
    docstring)."""
    n = len(frames)
    if n <= min_frames:
        return 0, n
    d = step_changes(frames)
    m = float(d.max())
    if m <= floor:
        return 0, n
    moving = np.flatnonzero(d > rel * m) + 1  # step t moves frame t-1 to frame t
    start, stop = int(moving[0]) - 1, int(moving[-1]) + 1
    while stop - start < min_frames:  # widen both ways, inside the clip
        start, stop = max(0, start - 1), min(n, stop + 1)
    return start, stop


def trim_dataset(
    data: str | pathlib.Path,
    out: str | pathlib.Path,
    rel: float = DEFAULT_REL,
    floor: float = DEFAULT_FLOOR,
) -> dict:
    """A copy of the clip dataset ``data`` in ``out`` (which must not exist or be empty), each
    clip cut to its :func:`moving_span`; the manifest keeps every entry of ``data``'s, records
    each clip's ``trim: [start, stop]`` of its original frames and the settings (``trim``).
    Returns the new manifest."""
    data, out = pathlib.Path(data), pathlib.Path(out)
    if not 0.0 < rel < 1.0 or floor < 0.0:
        raise ValueError(f"need 0 < rel < 1 and floor >= 0, got rel={rel}, floor={floor}")
    dataset = load_clip_dataset(data)
    manifest = dataset.manifest
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} is not empty: choose another --out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        clips = []
        for k, c in enumerate(manifest["clips"]):
            src = data / "clips" / c["id"]
            start, stop = moving_span(dataset.frames(k, np.arange(c["num_frames"])), rel, floor)
            dst = tmp / "clips" / c["id"]
            dst.mkdir(parents=True)
            for i in range(start, stop):
                shutil.copyfile(src / FRAME_NAME.format(i), dst / FRAME_NAME.format(i - start))
            clips.append({**c, "num_frames": stop - start, "trim": [start, stop]})
        new = {
            **manifest,
            "clips": clips,
            "trim": {"rel": rel, "floor": floor, "source": str(data)},
        }
        atomic_write_text(tmp / MANIFEST_NAME, json.dumps(new, indent=1))
        if out.exists():
            out.rmdir()
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return new


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--data", required=True, metavar="DIR", help="clip dataset (preprocess's output)"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="the trimmed copy (new folder)")
    p.add_argument(
        "--rel",
        type=float,
        default=DEFAULT_REL,
        help=f"moving threshold, of the largest step change (default {DEFAULT_REL})",
    )
    p.add_argument(
        "--floor",
        type=float,
        default=DEFAULT_FLOOR,
        help=f"share of changed pixels below which a clip is still (default {DEFAULT_FLOOR})",
    )
    a = p.parse_args(argv)
    try:
        new = trim_dataset(a.data, a.out, a.rel, a.floor)
    except (ValueError, FileExistsError, FileNotFoundError) as e:
        raise SystemExit(f"error: {e}") from None
    kept = sum(c["num_frames"] for c in new["clips"])
    total = sum(c["num_frames"] for c in read_manifest(a.data)["clips"])
    print(
        f"[static-trim] {len(new['clips'])} clips: kept {kept} of {total} frames "
        f"({kept / total:.2f}) -> {a.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
