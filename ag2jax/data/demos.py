"""The embedded demonstration dataset: hand-avatar clips (frames + agent masks) rendered by
:mod:`ag2jax.data.demo_render` from scenes sampled by :mod:`ag2jax.data.demo_scenes`.

Layout written by :func:`make_demos` (read by ``python -m ag2jax preprocess``)::

    OUT/videos/<clip_id>/00000.png ...   RGB frames with the hand visible (agent-aware copy)
    OUT/masks/<clip_id>/00000.png ...    0/255 agent masks, same names
    OUT/hidden/<clip_id>/00000.png ...   with ``hidden_copy``: the same frames rendered without
                                         the hand (its geoms transparent, casting no shadow):
                                         a perfect agent removal, the ablation's upper bound
    OUT/demos.json                       profile, demo set, families + every clip's parameters

The default families are the out-of-domain demo set (``demo_scenes.DEMO_SETS``): demo-only
objects and cameras, never the evaluated scenes; ``demo_scenes.EVALUATED_FAMILIES`` gives the
in-domain ablation.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import os
import pathlib
import shutil
import time
from collections.abc import Callable
from typing import Any

import jax
import mujoco
import numpy as np

from ag2jax.checks import is_positive_int
from ag2jax.config import DemoProfile, demo_profile
from ag2jax.data import avatar as A
from ag2jax.data import demo_cameras
from ag2jax.data import demo_scenes as S
from ag2jax.data.demo_render import build_variant, clip_inputs, make_clip_fn, same_structure
from ag2jax.data.manifest import DEMO_MANIFEST_NAME
from ag2jax.io import write_json, write_png
from ag2jax.tasks.model import build_spec

MANIFEST = DEMO_MANIFEST_NAME


def _prepare_out(out: pathlib.Path, overwrite: bool) -> None:
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise FileExistsError(f"{out} is not empty; pass --overwrite to replace a demo dataset")
        if not (out / MANIFEST).is_file():
            raise FileExistsError(
                f"{out} is not empty and holds no {MANIFEST}: refusing to delete "
                "non-demo content; choose another --out"
            )
        for sub in ("videos", "masks", "hidden"):
            shutil.rmtree(out / sub, ignore_errors=True)
        (out / MANIFEST).unlink()
    (out / "videos").mkdir(parents=True, exist_ok=True)
    (out / "masks").mkdir(parents=True, exist_ok=True)


def _jsonable(s: S.DemoSample) -> dict:
    d = dataclasses.asdict(s)
    d["params"] = dataclasses.asdict(s.params)
    return d


DEFAULT_FAMILIES = S.DEMO_SETS[S.DEFAULT_DEMO_SET]


def check_families(families: tuple[str, ...]) -> None:
    """ValueError (one line naming the valid ones) unless ``families`` are demo families."""
    bad = [f for f in families if f not in S.FAMILIES]
    if bad or not families:
        raise ValueError(f"unknown families {bad or '()'}; valid: {', '.join(S.FAMILIES)}")


def sample_demos(
    num_clips: int,
    seed: int,
    families: tuple[str, ...] = DEFAULT_FAMILIES,
    cameras: str = demo_cameras.DEFAULT_CAMERAS,
) -> list[S.DemoSample]:
    """``num_clips`` samples cycling through ``families`` (balanced), deterministic in ``seed``;
    demo-only families' cameras from the distribution ``cameras`` (`demo_cameras`)."""
    check_families(families)
    rng = np.random.default_rng(seed)
    mats = {}
    out = []
    for i in range(num_clips):
        fam = families[i % len(families)]
        if fam not in mats:  # palette of this family's scene + avatar (names and base colours)
            spec = build_spec(S.family_tasks(fam)[0])
            A.add_avatar(spec)
            m = spec.compile()
            mats[fam] = {
                mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, j): tuple(m.mat_rgba[j, :3])
                for j in range(m.nmat)
            }
        out.append(
            S.sample_demo(fam, rng, mats[fam], seed=int(rng.integers(2**31)), cameras=cameras)
        )
    return out


def _write_clip(
    out: pathlib.Path, cid: str, rgb: np.ndarray, mask: np.ndarray, hidden: np.ndarray | None
) -> None:
    """Frames ``OUT/videos/<cid>/00000.png ...``, masks ``OUT/masks/<cid>/...`` (0/255) and,
    unless ``hidden`` is None, the avatar-free frames ``OUT/hidden/<cid>/...``."""
    frames = {"videos": rgb, "masks": np.asarray(mask, np.uint8) * 255}
    if hidden is not None:
        frames["hidden"] = hidden
    for sub, arr in frames.items():
        (out / sub / cid).mkdir(parents=True)
        for t in range(len(arr)):
            write_png(out / sub / cid / f"{t:05d}.png", np.asarray(arr[t]))


def _render_clips(
    out: pathlib.Path,
    prof: DemoProfile,
    items: list[tuple[int, S.DemoSample]],
    log: Callable[[str], None] | None = None,
    total: int | None = None,
    t0: float | None = None,
    hidden_copy: bool = False,
) -> list[dict]:
    """Renders and writes the clips ``items`` ((index, sample) pairs); returns their records."""
    templates: dict[str, Any] = {}
    fns: dict[tuple[str, Any], Callable] = {}  # one compiled renderer per (family, model structure)
    records = []
    t0 = time.perf_counter() if t0 is None else t0
    for n, (i, s) in enumerate(items):
        v = build_variant(s)
        mx = same_structure(v.mx, templates.setdefault(s.family, v.mx))
        key = (s.family, jax.tree.structure(mx))
        if key not in fns:
            fns[key] = make_clip_fn(v, prof.resolution, prof.resolution, hidden=hidden_copy)
        rgb, mask, *rest = jax.device_get(fns[key](mx, clip_inputs(v, s, prof.frames)))
        cid = f"{i:04d}_{s.task}"
        _write_clip(out, cid, rgb, mask, rest[0] if hidden_copy else None)
        records.append({"id": cid, "mask_fraction": float(np.mean(mask)), **_jsonable(s)})
        if log and total and (n + 1) % max(1, total // 10) == 0:
            log(f"[make-demos] {n + 1}/{total} clips ({time.perf_counter() - t0:.0f}s)")
    return records


def _family_jobs(items: list[tuple[int, S.DemoSample]], workers: int) -> list[list]:
    """The clips split into ``min(workers, families)`` jobs, each holding whole families
    (so a worker compiles only its own families' renderers), balanced by clip count:
    families largest first, dealt round-robin."""
    groups: dict[str, list] = {}
    for it in items:
        groups.setdefault(it[1].family, []).append(it)
    jobs: list[list] = [[] for _ in range(min(workers, len(groups)))]
    for k, g in enumerate(sorted(groups.values(), key=len, reverse=True)):
        jobs[k % len(jobs)].extend(g)
    return jobs


def _render_parallel(
    out: pathlib.Path,
    prof: DemoProfile,
    jobs: list[list],
    log: Callable[[str], None] | None,
    t0: float,
    hidden_copy: bool = False,
) -> list[dict]:
    """:func:`_render_clips` of every job in its own spawned process (a fresh JAX each)."""
    ctx = multiprocessing.get_context("spawn")
    # workers inherit the environment: no GPU memory preallocation, so they can share a GPU
    old_env = os.environ.get("XLA_PYTHON_CLIENT_PREALLOCATE")
    os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    try:
        pool = concurrent.futures.ProcessPoolExecutor(len(jobs), mp_context=ctx)
        futs = [pool.submit(_render_clips, out, prof, job, hidden_copy=hidden_copy) for job in jobs]
    finally:
        if old_env is None:
            os.environ.pop("XLA_PYTHON_CLIENT_PREALLOCATE", None)
        else:
            os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = old_env
    records: list[dict] = []
    with pool:
        for f in concurrent.futures.as_completed(futs):
            records.extend(f.result())
            if log:
                elapsed = time.perf_counter() - t0
                log(f"[make-demos] {len(records)}/{prof.clips} clips ({elapsed:.0f}s)")
    return sorted(records, key=lambda r: r["id"])


def make_demos(
    out: str | pathlib.Path,
    profile: str = "cpu",
    clips: int | None = None,
    frames: int | None = None,
    resolution: int | None = None,
    seed: int = 0,
    overwrite: bool = False,
    families: tuple[str, ...] = DEFAULT_FAMILIES,
    log: Callable[[str], None] | None = print,
    workers: int = 1,
    hidden_copy: bool = False,
    cameras: str = demo_cameras.DEFAULT_CAMERAS,
) -> dict:
    """Renders and writes the demo dataset (layout in the module docstring); returns the manifest.

    ``families`` defaults to the out-of-domain demo set; the manifest records the demo set
    that holds them (``demo_set``: 'out_of_domain', 'in_domain', or null for a mix).
    ``workers > 1`` renders the families in that many spawned processes (each compiles only its
    own families' renderers; the output is the same as with one worker, clip for clip).
    ``hidden_copy`` also writes every clip rendered without the hand (``OUT/hidden``);
    ``cameras`` is the demo-only families' camera distribution (`demo_cameras`).
    """
    prof = demo_profile(profile, clips=clips, frames=frames, resolution=resolution)
    if prof.clips < 1 or prof.frames < 3 or prof.resolution < 8:
        raise ValueError(f"need clips >= 1, frames >= 3, resolution >= 8; got {prof}")
    if not is_positive_int(workers):
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    out = pathlib.Path(out)
    items = list(enumerate(sample_demos(prof.clips, seed, families, cameras)))  # checks first
    _prepare_out(out, overwrite)
    t0 = time.perf_counter()
    jobs = _family_jobs(items, workers)
    if len(jobs) == 1:
        records = _render_clips(out, prof, items, log, prof.clips, t0, hidden_copy)
    else:
        records = _render_parallel(out, prof, jobs, log, t0, hidden_copy)
    manifest = {
        "profile": profile,
        "config": dataclasses.asdict(prof),
        "seed": seed,
        "demo_set": S.demo_set_of(families),
        "demo_version": S.DEMO_VERSION,
        "families": list(families),
        "min_param_dist": S.MIN_PARAM_DIST,
        "min_camera_dist": S.MIN_CAMERA_DIST,
        "excluded_camera_radius": demo_cameras.EXCLUDED_CAMERA_RADIUS,
        "cameras": cameras,
        "hidden_copy": hidden_copy,
        "seconds": time.perf_counter() - t0,
        "clips": records,
    }
    write_json(out / MANIFEST, manifest, indent=1)
    if log:
        log(
            f"[make-demos] wrote {prof.clips} clips x {prof.frames} frames at {prof.resolution}px "
            f"to {out} in {manifest['seconds']:.0f}s"
        )
    return manifest
