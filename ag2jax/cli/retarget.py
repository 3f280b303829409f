"""``python -m ag2jax retarget RUN_DIR``: retarget a run's proxy trajectory to the Panda.

Reads ``RUN_DIR/proxy_trajectory.npz``, writes ``RUN_DIR/retarget/joints.npz`` (joints [N, 9],
targets [N, 4, 4], gripper, segment, IK residuals), ``result.json`` (robot vs proxy success,
grasp, IK failures and times) and ``robot.mp4`` (ray-cast render, robot primitives visible).
Exit status 0 when the robot succeeds, 1 when it does not (`ag2jax.retarget.run`). The
default scores the robot as the paper counts it (friction grasp, the episode's time limit
scaled x4 for every task, the path retimed to the Panda's joint speed limits, a collision or
an unreachable target fails); ``--slowdown N``, ``--no-retime`` and ``--grasp weld`` are
labelled options, recorded in ``result.json``.
"""

from __future__ import annotations

import argparse
import sys

from ag2jax.retarget.trajectory import FILENAME


def _main(args: argparse.Namespace) -> int:
    from ag2jax.retarget.retarget import RetargetConfig
    from ag2jax.retarget.run import run_retarget

    try:
        cfg = RetargetConfig(slowdown=args.slowdown, retime=not args.no_retime)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    res = run_retarget(args.run_dir, video=not args.no_video, cfg=cfg, grasp_mode=args.grasp)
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
    p.add_argument(
        "--slowdown",
        type=int,
        default=1,
        help="replay the path N times slower, with an N times longer time limit (option)",
    )
    p.add_argument(
        "--no-retime",
        action="store_true",
        help="keep the proxy's timing instead of retiming to the Panda's joint speeds (option)",
    )
    p.add_argument(
        "--grasp",
        choices=("friction", "weld"),
        default="friction",
        help="'weld': hold the grasp by a weld at closure (option; default: friction)",
    )
    p.set_defaults(func=_main)
