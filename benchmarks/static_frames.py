"""How much of the pretraining clips is still once the agent is removed, and what
`ag2jax.data.static_trim` keeps of them.

    python benchmarks/static_frames.py --out benchmarks/results/<card>_<date>/static_frames

Renders ``--clips`` demo clips (``make-demos --hidden-copy``: each also without the hand) at
the gpu profile's size, removes the agent as the pretraining does (rendered masks, default
dilation and inpainting), and per clip compares the object's true motion, frames
``[round(u_g (T-1)), round(u_m (T-1))]`` from the clip's timing (grasp end u_g, move end u_m),
with the span :func:`~ag2jax.data.static_trim.moving_span` keeps, on the agent-removed frames
and on the hand-free render. Per family: the still fraction (frames outside the motion), the
kept fraction, the share of the motion's frames kept (``motion kept``) and the share of the kept
frames that are still (``still kept``), and the ``peak change``: the share of the frame's
pixels that change in the clip's largest step, and the ``total change``, from its first frame
to its last (how visible the object's motion is, per frame and in all). Also: the
share of TCN triplets (i < j < k uniform, as `ag2jax.vision.losses.sample_frame_indices`)
whose three frames all lie in still parts, before and after trimming. Writes
``static_frames.{md,csv,json}``. With ``--expert-frames DIR`` (a Table II frames cache) it
reports instead the peak and total change of the benchmark's own expert trajectories
(``expert_frames.{md,csv,json}``), the scale the demo families are compared with.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile

import numpy as np

from ag2jax.data import demos, static_trim
from ag2jax.data.dataset import load_clip_dataset
from ag2jax.data.preprocess import preprocess
from ag2jax.eval import bench
from ag2jax.io import markdown_table


def still_triplets(still: np.ndarray, rng: np.random.Generator, n: int = 2000) -> float:
    """Share of uniform i < j < k triplets of a clip whose frames are all ``still``."""
    t = len(still)
    idx = np.sort(np.stack([rng.choice(t, 3, replace=False) for _ in range(n)]), axis=1)
    return float(still[idx].all(axis=1).mean())


def expert_visibility(cache: pathlib.Path) -> list[dict]:
    """Per task of a Table II frames cache (`ag2jax.eval.progress.cached_expert_frames`'s
    ``<task>-r<res>-n<n>-s<stride>.npz``): the same peak and total change over its expert
    trajectories (agent hidden), as the reference for the demo families'."""
    rows = []
    for path in sorted(cache.glob("*-r*-n*-s*.npz")):
        z = np.load(path)
        trajs = [z[k] for k in z.files if k.startswith("traj")]
        rows.append(
            {
                "task": path.name.split("-r")[0],
                "suite": str(z["suite"]),
                "peak_change": float(np.mean([static_trim.step_changes(t).max() for t in trajs])),
                "total_change": float(
                    np.mean([static_trim.step_changes(t[[0, -1]])[0] for t in trajs])
                ),
            }
        )
    if not rows:
        raise SystemExit(f"no Table II frames (<task>-r*-n*-s*.npz) in {cache}")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--clips", type=int, default=36, help="demo clips (cycling over the families)")
    p.add_argument("--frames", type=int, default=48)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--cameras", default="wide", help="the demo camera distribution (wide, near)")
    p.add_argument("--families", default=",".join(demos.DEFAULT_FAMILIES), help="demo families")
    p.add_argument(
        "--expert-frames",
        default=None,
        metavar="DIR",
        help="instead: the same changes of the benchmark's expert trajectories in this Table II "
        "frames cache (progress_consistency.py --frames-cache)",
    )
    p.add_argument("--out", required=True, metavar="DIR")
    a = p.parse_args(argv)
    if a.expert_frames:
        rows = expert_visibility(pathlib.Path(a.expert_frames))
        keys = ("task", "suite", "peak_change", "total_change")
        md = markdown_table(
            keys, [[r["task"], r["suite"], *(f"{r[k]:.4f}" for k in keys[2:])] for r in rows]
        )
        bench.write_table(pathlib.Path(a.out) / "expert_frames", rows, markdown=md)
        print(md)
        return 0
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        families = tuple(f for f in a.families.split(",") if f)
        size = dict(clips=a.clips, frames=a.frames, resolution=a.resolution, seed=a.seed)
        man = demos.make_demos(
            tmp / "demos",
            "gpu",
            **size,
            workers=a.workers,
            hidden_copy=True,
            cameras=a.cameras,
            families=families,
            log=None,
        )
        kw = dict(resolution=a.resolution, max_frames=a.frames, workers=a.workers)
        preprocess(
            str(tmp / "demos" / "videos"), str(tmp / "demos" / "masks"), str(tmp / "removed"), **kw
        )
        preprocess(str(tmp / "demos" / "hidden"), None, str(tmp / "hidden"), **kw)
        sets = {name: load_clip_dataset(tmp / name) for name in ("removed", "hidden")}
        rows = []
        for c in man["clips"]:
            t = a.frames
            g, m = round(c["timing"][1] * (t - 1)), round(c["timing"][2] * (t - 1))
            motion = np.zeros(t, bool)
            motion[g : m + 1] = True
            row = {"clip": c["id"], "family": c["family"], "still": float(1 - motion.mean())}
            for name in ("removed", "hidden"):
                ds = sets[name]
                frames = ds.frames(ds.clip_ids.index(c["id"]), np.arange(t))
                s, e = static_trim.moving_span(frames)
                kept = np.zeros(t, bool)
                kept[s:e] = True
                row[f"{name}_kept"] = float(kept.mean())
                row[f"{name}_motion_kept"] = float((kept & motion).sum() / motion.sum())
                row[f"{name}_still_kept"] = float((kept & ~motion).sum() / kept.sum())
                row[f"{name}_still_triplets_after"] = still_triplets(~motion[s:e], rng)
                row[f"{name}_peak_change"] = float(static_trim.step_changes(frames).max())
                row[f"{name}_total_change"] = float(static_trim.step_changes(frames[[0, -1]])[0])
            row["still_triplets_before"] = still_triplets(~motion, rng)
            rows.append(row)
    fams = list(dict.fromkeys(r["family"] for r in rows))
    keys = [k for k in rows[0] if k not in ("clip", "family")]
    summary = [
        {"family": f, **{k: float(np.mean([r[k] for r in rows if r["family"] == f])) for k in keys}}
        for f in fams
    ]
    summary.append({"family": "all", **{k: float(np.mean([r[k] for r in rows])) for k in keys}})
    md = markdown_table(
        ["family", *keys], [[r["family"], *(f"{r[k]:.3f}" for k in keys)] for r in summary]
    )
    out = pathlib.Path(a.out)
    bench.write_table(
        out / "static_frames", summary, markdown=md, meta={"args": vars(a), "clips": rows}
    )
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
