"""Agent masks of a folder of human videos, written as mask videos for ``preprocess --masks``.

    python -m ag2jax.data.mask_videos --videos DIR --out MASKS

For every video ``DIR/<stem>.<ext>`` (clip id = stem, as `VideoFolderReader` names it) each
frame's mask ``M_t = frame_mask(o_t)`` (default: MediaPipe hands + person,
:class:`ag2jax.data.human_masks.HumanMaskSource`) is written as ``MASKS/<stem>.mp4`` at the
video's native size and frame count, 255 = agent, which `FolderMaskSource` reads back (agent =
value > 127, robust to the codec's smearing). Existing mask videos are kept (skipped).

Where it runs: mediapipe 0.10.21 is the last release that ships its hand and person models in
the wheel, and it pins numpy < 2, which JAX cannot use. `make pretrain DATA=DIR` therefore runs
this module in a separate environment ``.venv-human`` (numpy, OpenCV, mediapipe and ag2jax
without its dependencies); this module imports no JAX.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from collections.abc import Callable

import cv2
import numpy as np

from ag2jax.data.files import list_videos

FrameMask = Callable[[np.ndarray], np.ndarray]  # uint8 RGB [H, W, 3] -> bool [H, W]


def mask_video(src: pathlib.Path, dst: pathlib.Path, frame_mask: FrameMask) -> int:
    """Writes the masks of every frame of ``src`` to ``dst`` (mp4, native size); returns the
    frame count. ValueError naming the file if it cannot be read."""
    cap = cv2.VideoCapture(str(src))
    if not cap.isOpened():
        raise ValueError(f"{src}: cannot open the video")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    tmp = dst.with_name(dst.stem + ".tmp.mp4")
    writer, n = None, 0
    try:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            m = np.asarray(frame_mask(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)), bool)
            if writer is None:
                h, w = m.shape
                writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            writer.write(np.repeat((m.astype(np.uint8) * 255)[..., None], 3, axis=-1))
            n += 1
    finally:
        cap.release()
        if writer is not None:
            writer.release()
    if n == 0:
        tmp.unlink(missing_ok=True)
        raise ValueError(f"{src}: no frame could be decoded")
    tmp.replace(dst)  # whole file or none: a killed run leaves no half mask video
    return n


def mask_folder(
    videos: str | pathlib.Path,
    out: str | pathlib.Path,
    frame_mask: FrameMask | None = None,
    log: Callable[[str], None] = print,
) -> list[pathlib.Path]:
    """Mask videos of every video in ``videos`` into ``out`` (see the module docstring);
    ``frame_mask`` None builds MediaPipe's. Returns the mask video paths."""
    videos, out = pathlib.Path(videos), pathlib.Path(out)
    paths = list_videos(videos)
    if not paths:
        raise FileNotFoundError(f"no videos found in {videos}")
    out.mkdir(parents=True, exist_ok=True)
    close = None
    if frame_mask is None:
        from ag2jax.data.human_masks import HumanMaskSource

        source = HumanMaskSource()
        frame_mask, close = source.frame_mask, source.close
    written = []
    try:
        for p in paths:
            dst = out / f"{p.stem}.mp4"
            if dst.is_file():
                log(f"[mask-videos] {dst} exists, kept")
            else:
                n = mask_video(p, dst, frame_mask)
                log(f"[mask-videos] {p.name}: {n} frames -> {dst}")
            written.append(dst)
    finally:
        if close is not None:
            close()
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", required=True, metavar="DIR", help="folder of videos")
    ap.add_argument("--out", required=True, metavar="DIR", help="folder of mask videos")
    a = ap.parse_args(argv)
    try:
        mask_folder(a.videos, a.out)
    except (FileNotFoundError, ValueError, ImportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
