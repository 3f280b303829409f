"""FrankaKitchen a-j on the real kitchen (:mod:`ag2jax.scenes.kitchen`).

Start, goal and success band of each task are Ag2Manip's (``shared/facts/ag2manip_tasks.json``),
its three cameras Ag2Manip's (``ag2manip_cameras.txt``: 'default' is our 'front'). The open
hinge cabinet succeeds on a one-sided band, q < -1.0 (``success_range`` (-1.7, -1.0): below
the joint's lower limit -1.57), its score clip(-q, 0, 1) (progress reaches 1 at the band's
edge); its goal state, which the goal images show, is -1.3 (inside the band). The kettle
tasks succeed on pose (position and quaternion within 0.1), with gravity and the oven top
under the kettle. Proxy starts and workspaces are ours (Ag2Manip's sphere URDF is not
released): 0.3-0.4 m from the handle in front of the part, out of Ag2Manip's 0.2 m reach.
"""

from __future__ import annotations

from ag2jax.scenes.kitchen import KitchenParams, kitchen_front
from ag2jax.tasks.config import AttachSpec, Camera, TaskConfig

_BAR = (AttachSpec("handle", "bar"),)
_KETTLE_START = (-0.169, -0.5, 1.6219)


def _cams(front, left, right) -> tuple[Camera, Camera, Camera]:
    return (Camera("front", *front), Camera("left", *left), Camera("right", *right))


CAMS = {
    "Hingecabinet": _cams(
        ((0.3, -1.1, 2.9), (-1.0, -1.1, 2.0)),
        ((0.1, -1.5, 2.8), (-1.0, -1.1, 2.1)),
        ((0.1, -0.7, 2.8), (-1.0, -1.1, 2.1)),
    ),
    "Microwave": _cams(
        ((0.1, -1.0, 2.5), (-0.8, -1.0, 2.0)),
        ((-0.1, -1.5, 2.4), (-0.6, -1.0, 2.2)),
        ((-0.1, -0.5, 2.4), (-0.6, -1.0, 2.2)),
    ),
    "Slidecabinet": _cams(
        ((0.0, -1.1, 2.7), (0.0, 0.0, 2.0)),
        ((-0.5, -0.9, 2.7), (0.0, 0.0, 2.2)),
        ((0.5, -0.9, 2.7), (0.0, 0.0, 2.2)),
    ),
    "MoveKettle": _cams(
        ((0.0, -0.9, 2.5), (0.0, 0.0, 1.8)),
        ((-0.3, -0.8, 2.4), (0.0, -0.2, 1.8)),
        ((0.3, -0.8, 2.4), (0.0, -0.2, 1.8)),
    ),
    "PickupKettle": _cams(
        ((-0.2, -1.1, 2.1), (-0.2, 0.0, 2.0)),
        ((-0.5, -1.0, 2.1), (-0.2, -0.5, 2.0)),
        ((0.1, -1.0, 2.1), (-0.2, -0.5, 2.0)),
    ),
    "Switch": _cams(
        ((-0.2, -0.6, 2.5), (-0.2, 0.0, 2.0)),
        ((-0.4, -0.5, 2.5), (-0.2, 0.0, 2.0)),
        ((0.0, -0.5, 2.5), (-0.2, 0.0, 2.0)),
    ),
}


def _joint(name, paper_id, part, init, goal, tol, cams, start, ws, force, twin, text, **kw):
    return TaskConfig(
        name=name,
        suite="frankakitchen",
        paper_id=paper_id,
        family="kitchen",
        params=KitchenParams(part=part),
        kind="joint",
        init=(init,),
        goal=(goal,),
        tol=tol,
        attach=_BAR,
        cameras=CAMS[cams],
        proxy_start=start,
        workspace=ws,
        expert_force=force,
        twin=twin,
        front=kitchen_front(part),
        description=text,
        **kw,
    )


_HINGE_WS = ((-0.9, -1.7, 2.2), (0.2, -0.6, 3.0))
_MICRO_WS = ((-0.9, -1.6, 1.9), (0.2, -0.4, 2.6))
_SLIDE_WS = ((-0.8, -0.8, 2.2), (0.8, 0.0, 3.0))
_SWITCH_WS = ((-0.7, -0.7, 1.9), (0.3, 0.0, 2.6))
_KETTLE_WS = ((-0.7, -1.2, 1.55), (0.4, 0.3, 2.4))

KITCHEN_TASKS: tuple[TaskConfig, ...] = (
    _joint(
        "open_hinge_cabinet",
        "a_open_hingecabinet",
        "hinge_cabinet",
        0.0,
        -1.3,
        0.3,
        "Hingecabinet",
        (-0.2, -1.05, 2.6),
        _HINGE_WS,
        20.0,
        "close_hinge_cabinet",
        "Swing the left door of the wall cabinet open past 1 rad.",
        success_range=(-1.7, -1.0),
    ),
    _joint(
        "close_hinge_cabinet",
        "d_close_hingecabinet",
        "hinge_cabinet",
        -1.0,
        0.0,
        0.1,
        "Hingecabinet",
        (-0.05, -1.55, 2.6),
        _HINGE_WS,
        20.0,
        "open_hinge_cabinet",
        "Swing the open (1 rad) left cabinet door shut.",
    ),
    _joint(
        "open_microwave",
        "b_open_microwave",
        "microwave",
        0.0,
        -0.7,
        0.1,
        "Microwave",
        (-0.3, -0.8, 2.2),
        _MICRO_WS,
        20.0,
        "close_microwave",
        "Swing the microwave door open by 0.7 rad.",
    ),
    _joint(
        "close_microwave",
        "e_close_microwave",
        "microwave",
        -0.7,
        0.0,
        0.1,
        "Microwave",
        (-0.1, -1.1, 2.2),
        _MICRO_WS,
        20.0,
        "open_microwave",
        "Swing the open (0.7 rad) microwave door shut.",
    ),
    _joint(
        "open_slide_cabinet",
        "c_open_slidecabinet",
        "slide_cabinet",
        0.0,
        0.44,
        0.04,
        "Slidecabinet",
        (-0.3, -0.5, 2.45),
        _SLIDE_WS,
        20.0,
        "close_slide_cabinet",
        "Slide the wall cabinet's door 0.44 m to the right.",
    ),
    _joint(
        "close_slide_cabinet",
        "f_close_slidecabinet",
        "slide_cabinet",
        0.44,
        0.0,
        0.04,
        "Slidecabinet",
        (0.15, -0.5, 2.45),
        _SLIDE_WS,
        20.0,
        "open_slide_cabinet",
        "Slide the open cabinet door back to the left.",
    ),
    _joint(
        "turn_on_switch",
        "i_turnon_switch",
        "light_switch",
        0.0,
        -0.7,
        0.2,
        "Switch",
        (-0.2, -0.45, 2.2),
        _SWITCH_WS,
        10.0,
        "turn_off_switch",
        "Turn the hood's light switch by -0.7 rad.",
    ),
    _joint(
        "turn_off_switch",
        "j_turnoff_switch",
        "light_switch",
        -0.7,
        0.0,
        0.2,
        "Switch",
        (-0.2, -0.45, 2.2),
        _SWITCH_WS,
        10.0,
        "turn_on_switch",
        "Turn the hood's light switch back to 0 rad.",
    ),
)


def _kettle(name, paper_id, goal, cams, text) -> TaskConfig:
    return TaskConfig(
        name=name,
        suite="frankakitchen",
        paper_id=paper_id,
        family="kitchen",
        params=KitchenParams(part="kettle", kettle_pos=_KETTLE_START),
        kind="free",
        init=_KETTLE_START,
        goal=goal,
        tol=0.1,
        attach=_BAR,
        cameras=CAMS[cams],
        proxy_start=(-0.169, -0.85, 1.95),
        workspace=_KETTLE_WS,
        expert_force=15.0,
        front=kitchen_front("kettle"),
        goal_quat=(1.0, 0.0, 0.0, 0.0),
        description=text,
    )


KITCHEN_TASKS += (
    _kettle(
        "move_kettle",
        "g_move_kettle",
        (-0.169, -0.2, 1.6219),
        "MoveKettle",
        "Slide the kettle 0.3 m back across the stove top (gravity on, upright).",
    ),
    _kettle(
        "pick_up_kettle",
        "h_pickup_kettle",
        (-0.169, -0.5, 1.9),
        "PickupKettle",
        "Lift the kettle 0.28 m off the stove top (gravity on, upright).",
    ),
)
