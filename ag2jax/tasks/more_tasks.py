"""ManiSkill n-r and PartManip s, u, x on primitive scenes (:mod:`ag2jax.scenes.maniskill_objects`,
:mod:`ag2jax.scenes.partmanip_objects`).

Start, goal and success band of each task are Ag2Manip's (``shared/facts/ag2manip_tasks.json``),
its three cameras Ag2Manip's (``ag2manip_cameras.txt``: 'default' is our 'front'). The free
bodies (stack cube, mug, peg) succeed on position alone, as in its code; the peg starts turned
by its yaw 0.523 rad (``init_quat``). ``via`` points lead the scripted expert over the base cube
and in front of the hole (no part of the task). Proxy starts and workspaces are ours: 0.3-0.5 m
from the grasp geom, out of Ag2Manip's 0.2 m reach.
"""

from __future__ import annotations

import math

from ag2jax.scenes import maniskill_objects as M
from ag2jax.scenes import partmanip_objects as P
from ag2jax.tasks.config import AttachSpec, Camera, TaskConfig

_BAR = (AttachSpec("handle", "bar"),)


def _cams(front, left, right) -> tuple[Camera, Camera, Camera]:
    return (Camera("front", *front), Camera("left", *left), Camera("right", *right))


CAMS = {
    "StackCube": _cams(
        ((0.0, -0.3, 1.3), (0.0, 0.4, 1.3)),
        ((-0.2, -0.3, 1.3), (0.1, 0.4, 1.3)),
        ((0.2, -0.3, 1.3), (-0.1, 0.4, 1.3)),
    ),
    "PickupClutterycb": _cams(
        ((0.0, -0.5, 1.4), (0.0, 0.4, 1.3)),
        ((-0.4, -0.4, 1.4), (0.4, 0.4, 1.3)),
        ((0.3, -0.3, 1.4), (-0.4, 0.2, 1.3)),
    ),
    "InsertPeg": _cams(
        ((0.0, -0.4, 1.5), (0.0, 0.4, 1.2)),
        ((-0.4, -0.4, 1.5), (0.3, 0.4, 1.2)),
        ((0.4, -0.4, 1.5), (-0.3, 0.4, 1.2)),
    ),
    "TurnLeftfaucet": _cams(
        ((-0.3, -0.6, 1.5), (-0.3, 0.4, 1.0)),
        ((-0.5, -0.6, 1.5), (-0.1, 0.4, 1.0)),
        ((-0.1, -0.6, 1.5), (-0.5, 0.4, 1.0)),
    ),
    "TurnRightfaucet": _cams(
        ((0.3, -0.6, 1.5), (0.3, 0.4, 1.0)),
        ((0.1, -0.6, 1.5), (0.5, 0.4, 1.0)),
        ((0.5, -0.6, 1.5), (0.1, 0.4, 1.0)),
    ),
    "Dishwasher": _cams(  # OpenDishwasher == CloseDishwasher
        ((0.0, -1.0, 1.3), (0.0, 0.6, 0.8)),
        ((-0.4, -0.9, 1.2), (0.3, 0.6, 0.6)),
        ((0.4, -0.9, 1.2), (-0.3, 0.6, 0.6)),
    ),
    "LiftLid": _cams(
        ((0.0, -0.7, 1.2), (0.0, 0.7, 0.6)),
        ((-0.4, -0.7, 1.2), (0.3, 0.7, 0.6)),
        ((0.4, -0.7, 1.2), (-0.3, 0.7, 0.6)),
    ),
}

_CUBE_FACES = (AttachSpec("handle", "faces", faces=("+x", "-x", "-y", "+y", "+z")),)
_PEG = M.PegParams()
_PEG_GOAL = (0.04, -0.043, 1.308)
# the peg comes from 0.18 m back from the goal along the
# hole's axis (the box's local x, turned by its yaw)
_PEG_PRE = (
    _PEG_GOAL[0] - 0.18 * math.cos(_PEG.yaw),
    _PEG_GOAL[1] - 0.18 * math.sin(_PEG.yaw),
    _PEG_GOAL[2],
)
_TABLE_WS = ((-0.7, -0.8, 1.0), (0.6, 0.5, 1.8))

MORE_TASKS: tuple[TaskConfig, ...] = (
    TaskConfig(
        name="stack_cube",
        suite="maniskill",
        paper_id="n_stack_cube",
        family="stack_cube",
        params=M.StackCubeParams(),
        kind="free",
        init=(-0.1, 0.0, 1.234),
        goal=(0.1, 0.0, 1.284),
        tol=0.05,
        attach=_CUBE_FACES,
        cameras=CAMS["StackCube"],
        proxy_start=(-0.1, -0.3, 1.35),
        workspace=_TABLE_WS,
        expert_force=20.0,
        via=((0.0, 0.0, 1.30),),
        description="Put the red cube on the green one (gravity compensated, as in Ag2Manip).",
    ),
    TaskConfig(
        name="pick_up_clutter",
        suite="maniskill",
        paper_id="o_pickup_clutterycb",
        family="clutter",
        params=M.ClutterParams(),
        kind="free",
        init=(-0.2, -0.2, 1.249),
        goal=(-0.2, -0.2, 1.4),
        tol=0.05,
        attach=_BAR,
        cameras=CAMS["PickupClutterycb"],
        proxy_start=(-0.2, -0.55, 1.4),
        workspace=_TABLE_WS,
        expert_force=20.0,
        description="Lift the mug 0.15 m out of a clutter of six objects (gravity on).",
    ),
    TaskConfig(
        name="insert_peg",
        suite="maniskill",
        paper_id="p_insert_peg",
        family="peg",
        params=_PEG,
        kind="free",
        init=_PEG.peg_pos,
        goal=_PEG_GOAL,
        tol=0.05,
        attach=(AttachSpec("handle", "faces", faces=("-x", "-y", "+y", "+z")),),
        cameras=CAMS["InsertPeg"],
        proxy_start=(-0.15, -0.45, 1.35),
        workspace=_TABLE_WS,
        expert_force=20.0,
        init_quat=M.yaw_quat(_PEG.yaw),
        via=(_PEG_PRE,),
        description="Push the peg half way into the hole of the box (both free, no gravity).",
    ),
    TaskConfig(
        name="turn_left_faucet",
        suite="maniskill",
        paper_id="q_turn_leftfaucet",
        family="faucet",
        params=M.FaucetParams(),
        kind="joint",
        init=(0.0,),
        goal=(-1.0,),
        tol=0.2,
        attach=_BAR,
        cameras=CAMS["TurnLeftfaucet"],
        proxy_start=(-0.3, -0.65, 1.5),
        workspace=((-0.8, -0.9, 1.1), (0.2, 0.2, 1.8)),
        expert_force=35.0,
        description="Turn the faucet's lever by -1 rad.",
    ),
    TaskConfig(
        name="turn_right_faucet",
        suite="maniskill",
        paper_id="r_turn_rightfaucet",
        family="faucet",
        params=M.FaucetParams(
            root=(0.3, -0.3, 1.32),
            column_radius=0.02,
            column_half_h=0.08,
            spout_length=0.11,
            lever_half=(0.01, 0.075, 0.008),
            metal_mat="white",
            lever_mat="blue",
        ),
        kind="joint",
        init=(0.0,),
        goal=(1.0,),
        tol=0.2,
        attach=_BAR,
        cameras=CAMS["TurnRightfaucet"],
        proxy_start=(0.3, -0.65, 1.45),
        workspace=((-0.2, -0.9, 1.1), (0.8, 0.2, 1.8)),
        expert_force=30.0,
        description="Turn the other faucet's lever by +1 rad.",
    ),
    TaskConfig(
        name="open_dishwasher",
        suite="partmanip",
        paper_id="s_turndown_dishwasher",
        family="dishwasher",
        params=P.DishwasherParams(),
        kind="joint",
        init=(0.0,),
        goal=(1.0,),
        tol=0.1,
        attach=_BAR,
        cameras=CAMS["Dishwasher"],
        proxy_start=(0.0, -0.4, 0.9),
        workspace=((-0.7, -1.0, 0.05), (0.7, 0.3, 1.4)),
        expert_force=20.0,
        twin="close_dishwasher",
        description="Turn the dishwasher door down by 1 rad.",
    ),
    TaskConfig(
        name="close_dishwasher",
        suite="partmanip",
        paper_id="u_turnup_dishwasher",
        family="dishwasher",
        params=P.DishwasherParams(),
        kind="joint",
        init=(1.0,),
        goal=(0.0,),
        tol=0.1,
        attach=_BAR,
        cameras=CAMS["Dishwasher"],
        proxy_start=(0.0, -0.95, 0.75),
        workspace=((-0.7, -1.0, 0.05), (0.7, 0.3, 1.4)),
        expert_force=20.0,
        twin="open_dishwasher",
        description="Turn the open (1 rad) dishwasher door back up.",
    ),
    TaskConfig(
        name="lift_lid",
        suite="partmanip",
        paper_id="x_lift_lid",
        family="pot",
        params=P.PotParams(),
        kind="joint",
        init=(0.0,),
        goal=(0.2,),
        tol=0.03,
        attach=_BAR,
        cameras=CAMS["LiftLid"],
        proxy_start=(0.0, -0.15, 0.9),
        workspace=((-0.6, -0.7, 0.3), (0.6, 0.6, 1.3)),
        expert_force=10.0,
        description="Lift the pot's lid 0.2 m (gravity compensated, as in Ag2Manip).",
    ),
)
