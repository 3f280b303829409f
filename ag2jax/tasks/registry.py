"""The task registry: `get(name) -> TaskConfig`, `names()` (the benchmark's 24 tasks) and
`all_names()` (those plus the primitive stand-ins).

Every task mirrors one of Ag2Manip's (``shared/facts/ag2manip_tasks.json``): start/goal
states, success bands, 75 control steps at 60 Hz and the three camera poses per task (its
'default' camera is our 'front') are the public code's numbers. FrankaKitchen a-j run on the
real kitchen (:mod:`ag2jax.tasks.kitchen_tasks`); the ManiSkill and PartManip tasks on our
primitive scenes (k, l, m, t, v, w here; n-s, u, x in :mod:`ag2jax.tasks.more_tasks`). The
first primitive re-creations of four FrankaKitchen tasks stay registered as ``*_primitive``
stand-ins (suite 'primitive', not in `names()`): cheap CPU-test scenes and the in-domain demo
families ``slide_cabinet`` and ``switch``.
"""

from __future__ import annotations

import dataclasses

from ag2jax.scenes import objects as O
from ag2jax.tasks.config import AttachSpec, Camera, TaskConfig
from ag2jax.tasks.kitchen_tasks import KITCHEN_TASKS
from ag2jax.tasks.more_tasks import MORE_TASKS

_BAR = (AttachSpec("handle", "bar"),)


def _cams(front, left, right) -> tuple[Camera, Camera, Camera]:
    return (Camera("front", *front), Camera("left", *left), Camera("right", *right))


# Camera poses (pos, lookat) per Ag2Manip task class.
_CAMS = {
    "PullWooddrawer": _cams(
        ((0.0, -1.5, 1.7), (0.0, 0.0, 1.0)),
        ((-1.0, -1.2, 1.5), (0.0, 0.0, 1.2)),
        ((1.0, -1.2, 1.5), (0.0, 0.0, 1.2)),
    ),
    "OpenDoor": _cams(
        ((0.0, -1.0, 2.0), (0.0, 0.0, 1.5)),
        ((-0.4, -0.9, 2.0), (0.1, 0.0, 1.5)),
        ((0.4, -0.9, 2.0), (-0.1, 0.0, 1.5)),
    ),
    "OpenSlidecabinet": _cams(
        ((0.0, -1.1, 2.7), (0.0, 0.0, 2.0)),
        ((-0.5, -0.9, 2.7), (0.0, 0.0, 2.2)),
        ((0.5, -0.9, 2.7), (0.0, 0.0, 2.2)),
    ),
    "PickupCube": _cams(
        ((0.0, -0.3, 1.3), (0.0, 0.4, 1.3)),
        ((-0.2, -0.2, 1.3), (0.2, 0.2, 1.3)),
        ((0.2, -0.2, 1.3), (-0.2, 0.2, 1.3)),
    ),
    "TurnonSwitch": _cams(
        ((-0.2, -0.6, 2.5), (-0.2, 0.0, 2.0)),
        ((-0.4, -0.5, 2.5), (-0.2, 0.0, 2.0)),
        ((0.0, -0.5, 2.5), (-0.2, 0.0, 2.0)),
    ),
    "PressButton": _cams(
        ((0.0, -0.8, 1.2), (0.0, 0.6, 0.6)),
        ((-0.4, -0.8, 1.2), (0.3, 0.6, 0.6)),
        ((0.4, -0.8, 1.2), (-0.3, 0.6, 0.6)),
    ),
}


# Twins share camera poses in Ag2Manip's files (e.g. PushWooddrawer == PullWooddrawer).

_TASKS: dict[str, TaskConfig] = {}


def _register(task: TaskConfig) -> None:
    if task.name in _TASKS:
        raise ValueError(f"task {task.name!r} registered twice")
    _TASKS[task.name] = task


def _pair(
    open_task: TaskConfig, close_name: str, close_paper_id: str, close_start, close_description: str
) -> None:
    """Registers a task and its twin (start and goal swapped, its own proxy start)."""
    _register(dataclasses.replace(open_task, twin=close_name))
    _register(
        dataclasses.replace(
            open_task,
            name=close_name,
            paper_id=close_paper_id,
            init=open_task.goal,
            goal=open_task.init,
            proxy_start=close_start,
            twin=open_task.name,
            description=close_description,
        )
    )


_pair(
    TaskConfig(
        name="pull_drawer",
        suite="partmanip",
        paper_id="t_pull_drawer",
        family="drawer",
        params=O.DrawerParams(),
        kind="joint",
        init=(0.0,),
        goal=(0.4,),
        tol=0.05,
        attach=_BAR,
        cameras=_CAMS["PullWooddrawer"],
        proxy_start=(0.0, -0.6, 1.15),
        workspace=((-0.6, -1.3, 0.3), (0.6, 0.3, 1.6)),
        expert_force=30.0,
        description="Pull the middle drawer of a wooden chest out by 0.4 m.",
    ),
    "push_drawer",
    "v_push_drawer",
    (0.0, -1.0, 1.2),
    "Push the open middle drawer (0.4 m out) back in.",
)

_pair(
    TaskConfig(
        name="open_door",
        suite="maniskill",
        paper_id="k_open_door",
        family="door",
        params=O.DoorParams(),
        kind="joint",
        init=(0.0,),
        goal=(1.0,),
        tol=0.2,
        attach=_BAR,
        cameras=_CAMS["OpenDoor"],
        proxy_start=(0.0, -0.5, 1.6),
        workspace=((-0.9, -1.1, 0.9), (0.9, 0.4, 2.1)),
        expert_force=20.0,
        description="Swing the cabinet door open by 1 rad.",
    ),
    "close_door",
    "l_close_door",
    (0.3, -0.6, 1.6),
    "Swing the open cabinet door (1 rad) shut.",
)

_pair(
    TaskConfig(
        name="open_slide_cabinet_primitive",
        suite="primitive",
        paper_id="c_open_slidecabinet",
        family="slide_cabinet",
        params=O.SlideCabinetParams(),
        kind="joint",
        init=(0.0,),
        goal=(0.44,),
        tol=0.04,
        attach=_BAR,
        cameras=_CAMS["OpenSlidecabinet"],
        proxy_start=(0.3, -0.4, 2.3),
        workspace=((-0.9, -0.9, 1.6), (0.9, 0.1, 2.6)),
        expert_force=20.0,
        description="Slide the cabinet door 0.44 m to the left.",
    ),
    "close_slide_cabinet_primitive",
    "f_close_slidecabinet",
    (0.0, -0.4, 2.3),
    "Slide the open cabinet door back to the right.",
)

_pair(
    TaskConfig(
        name="turn_on_switch_primitive",
        suite="primitive",
        paper_id="i_turnon_switch",
        family="switch",
        params=O.SwitchParams(),
        kind="joint",
        init=(0.0,),
        goal=(-0.7,),
        tol=0.2,
        attach=_BAR,
        cameras=_CAMS["TurnonSwitch"],
        proxy_start=(-0.2, -0.3, 2.2),
        workspace=((-0.7, -0.7, 1.6), (0.3, 0.1, 2.5)),
        expert_force=60.0,
        description="Turn the light-switch lever by -0.7 rad.",
    ),
    "turn_off_switch_primitive",
    "j_turnoff_switch",
    (-0.2, -0.3, 2.2),
    "Turn the light-switch lever back to 0 rad.",
)

_register(
    TaskConfig(
        name="pick_up_cube",
        suite="maniskill",
        paper_id="m_pickup_cube",
        family="cube",
        params=O.CubeParams(),
        kind="free",
        init=(0.0, 0.0, 1.234),
        goal=(0.0, 0.0, 1.4),
        tol=0.1,
        attach=(AttachSpec("handle", "faces", faces=("+x", "-x", "-y", "+y", "+z")),),
        cameras=_CAMS["PickupCube"],
        proxy_start=(0.0, -0.3, 1.35),
        workspace=((-0.5, -0.6, 1.0), (0.5, 0.5, 1.8)),
        expert_force=2.0,
        description="Lift the cube 0.166 m off the table (gravity compensated, as in Ag2Manip).",
    )
)

_register(
    TaskConfig(
        name="press_button",
        suite="partmanip",
        paper_id="w_press_button",
        family="button",
        params=O.ButtonParams(),
        kind="joint",
        init=(-0.01,),
        goal=(0.01,),
        tol=0.01,
        attach=(AttachSpec("handle", "faces", faces=("-y",)),),
        cameras=_CAMS["PressButton"],
        proxy_start=(0.0, -0.4, 1.0),
        workspace=((-0.7, -0.9, 0.3), (0.7, 0.3, 1.4)),
        expert_force=5.0,
        description="Press the dishwasher button 2 cm in.",
    )
)


for _task in KITCHEN_TASKS + MORE_TASKS:
    _register(_task)


def names() -> list[str]:
    """Names of the benchmark's tasks (every suite but the primitive stand-ins), sorted."""
    return sorted(n for n, t in _TASKS.items() if t.suite != "primitive")


def all_names() -> list[str]:
    """Names of every registered task, the primitive stand-ins included, sorted."""
    return sorted(_TASKS)


def get(name: str, **overrides) -> TaskConfig:
    """The task called ``name``, optionally with fields replaced
    (``get('pull_drawer', tol=0.1)``)."""
    if name not in _TASKS:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(all_names())}")
    task = _TASKS[name]
    if overrides:
        valid = {f.name for f in dataclasses.fields(TaskConfig)}
        bad = sorted(set(overrides) - valid)
        if bad:
            raise ValueError(f"unknown TaskConfig field(s) {bad}; valid: {sorted(valid)}")
        task = dataclasses.replace(task, **overrides)
    return task
