"""``python -m ag2jax goal-images --task T --out DIR``: save the task's goal images."""

from __future__ import annotations

import argparse
import pathlib


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("goal-images", help="render a task's goal images (agent hidden) to PNG")
    p.add_argument("--task", required=True)
    p.add_argument("--out", required=True, help="directory; goal_<camera>.png is written there")
    p.add_argument("--cameras", default="front,left,right")
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ag2jax import envs
    from ag2jax.render.goal import save_goal_images
    from ag2jax.render.raycast import RenderConfig

    env = envs.make(args.task)
    cams = [c for c in args.cameras.split(",") if c]
    for c in cams:
        env.task.camera(c)  # validates the name before any rendering
    out = pathlib.Path(args.out) / env.task.name
    paths = save_goal_images(
        env, out, cams, RenderConfig(height=args.resolution, width=args.resolution), args.overwrite
    )
    for cam, path in paths.items():
        print(f"{cam}: {path}")
    return 0
