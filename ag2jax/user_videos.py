"""The encoder chain on a user's own videos (EPIC-KITCHENS-100 or any folder of videos):

    videos (+ agent masks) -> preprocess (agent masked out and inpainted) -> pretrain

``make pretrain DATA=DIR`` computes the masks with MediaPipe first
(:mod:`ag2jax.data.mask_videos`, in its own environment) and then calls
:func:`pretrain_on_videos` with them. The run lives in ``<home>/pretrain-<profile>-data-<name>``
(``<name>`` = the videos folder's name): ``agent_removed/`` (or ``frames/`` with ``masks``
'none', the agent-aware baseline) and ``encoder/``, which records its demo set 'user_videos',
no benchmark family and the source folder (``ag2jax.eval.encoders``). Each stage is skipped
when its output exists.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable

from ag2jax.config import demo_profile
from ag2jax.pipeline import (
    DATASET_MANIFEST,
    DEFAULT_WORKERS,
    ag2jax_home,
    check_variant,
    has_encoder,
    pretrain_config,
)

DEMO_SET = "user_videos"


def user_run_dir(profile: str, videos: str | pathlib.Path, variant: str = "ours") -> pathlib.Path:
    """``<home>/pretrain-<profile>-data-<name>[-<variant>]`` of a videos folder."""
    name = pathlib.Path(videos).resolve().name
    suffix = "" if variant == "ours" else f"-{check_variant(variant)}"
    return ag2jax_home() / f"pretrain-{profile}-data-{name}{suffix}"


def pretrain_on_videos(
    profile: str,
    videos: str | pathlib.Path,
    masks: str,
    out: str | pathlib.Path | None = None,
    steps: int | None = None,
    resume: bool = True,
    max_seconds: float | None = None,
    variant: str = "ours",
    log: Callable[[str], None] = print,
    workers: int = DEFAULT_WORKERS,
) -> pathlib.Path:
    """The encoder pretrained on ``videos`` with the agent removed by ``masks`` (a mask folder,
    'auto' for MediaPipe in this environment, or 'none': agent kept, which the 'agent_aware'
    variant always uses) on ``workers`` threads, the update compiling meanwhile
    (`precompiling`, as in `ag2jax.pipeline.pretrain_encoder`); returns its directory."""
    from ag2jax.data.dataset import load_clip_dataset
    from ag2jax.data.preprocess import preprocess
    from ag2jax.eval.encoders import write_provenance
    from ag2jax.vision.pretrain import pretrain
    from ag2jax.vision.pretrain_step import precompiling

    masks = "none" if variant == "agent_aware" else masks
    run = pathlib.Path(out) if out else user_run_dir(profile, videos, variant)
    data = run / ("frames" if masks == "none" else "agent_removed")
    cfg = pretrain_config(profile, steps, variant)
    with precompiling(cfg, enabled=not has_encoder(run / "encoder")):
        if (data / DATASET_MANIFEST).is_file():
            log(f"[pipeline] dataset: {data} exists, skipped")
        else:
            prof = demo_profile(profile)
            log(f"[pipeline] {videos} -> {data} (masks: {masks})")
            s = preprocess(
                str(videos), masks, str(data), prof.resolution, prof.frames, workers=workers
            )
            log(s.format().splitlines()[0])
    dataset = load_clip_dataset(data, cfg.resolution, workers=workers)
    res = pretrain(cfg, dataset, run, resume, True, max_seconds)
    write_provenance(res.encoder_path, DEMO_SET, (), source=str(pathlib.Path(videos).resolve()))
    return res.encoder_path
