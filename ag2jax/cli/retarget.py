"""``python -m ag2jax retarget RUN_DIR``: retarget a run's proxy trajectory to the Panda.

Reads ``RUN_DIR/proxy_trajectory.npz``, writes ``RUN_DIR/retarget/joints.npz`` (joints [N, 9],
targets [N, 4, 4], gripper, segment, IK residuals), ``result.json`` (robot vs proxy success,
grasp, IK failures and times) and ``robot.mp4`` (ray-cast render, robot primitives visible).
Exit status 0 when the robot succeeds, 1 when it does not (`ag2jax.retarget.run`).
"""

from __future__ import annotations

import argparse

from ag2jax.retarget.trajectory import FILENAME


def _main(args: argparse.Namespace) -> int:
    from ag2jax.retarget.run import run_retarget

    res = run_retarget(args.run_dir, video=not args.no_video)
    return 0 if res["robot_success"] else 1


def add_subcommand(subparsers: argparse._SubParsersAction) -> None:
    """Registers ``retarget`` on the ``python -m ag2jax`` parser."""
    p = subparsers.add_parser(
        "retarget",
        help="retarget a run's proxy trajectory to a Franka Panda",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("run_dir", help=f"run directory holding {FILENAME}")
    p.add_argument("--no-video", action="store_true", help="skip robot.mp4")
    p.set_defaults(func=_main)
