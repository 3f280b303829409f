"""The simulated analogs of the paper's four real-robot tasks of Table III.

    PushDrawer    push_drawer    registry: push the open drawer (0.4 m out) back in
    CloseCabinet  close_door     registry: swing the open cabinet door (1 rad) shut
    PickBag       pick_up_cube   registry: lift the cube 0.166 m (no bag; a rigid cube)
    MoveBasket    carry_cube     NOT in the registry: pick_up_cube with its goal moved
                                 CARRY_OFFSET (0.2 m sideways, still 0.166 m up), so the cube
                                 must be carried, not only lifted; same success band (0.1 m)

The registry has no carried-object task yet (no basket, no kettle): ``carry_cube`` is the
closest one we can build from a registered task without editing the registry. A registered
task of another name (e.g. a kettle move) can be evaluated in its place with ``--tasks``.
"""

from __future__ import annotations

import dataclasses

from ag2jax import tasks as tasks_lib
from ag2jax.eval.paper import TABLE3_TASKS
from ag2jax.tasks.config import TaskConfig

CARRY_OFFSET = (0.2, 0.0, 0.0)
ANALOGS = dict(zip(TABLE3_TASKS, ("push_drawer", "close_door", "pick_up_cube", "carry_cube")))


def carry_cube() -> TaskConfig:
    """``pick_up_cube`` with its goal moved by :data:`CARRY_OFFSET` (module docstring)."""
    base = tasks_lib.get("pick_up_cube")
    goal = tuple(g + o for g, o in zip(base.goal, CARRY_OFFSET))
    return dataclasses.replace(
        base,
        name="carry_cube",
        paper_id="carry_cube",
        goal=goal,
        twin=None,
        description="Lift the cube and carry it 0.2 m sideways (pick_up_cube, goal moved).",
    )


def task_config(name: str) -> TaskConfig:
    """A registered task, or ``carry_cube`` (a ValueError naming the valid names otherwise)."""
    if name == "carry_cube":
        return carry_cube()
    if name not in tasks_lib.names():
        raise ValueError(
            f"unknown task {name!r}; valid: carry_cube, {', '.join(tasks_lib.names())}"
        )
    return tasks_lib.get(name)


def paper_task(name: str) -> str:
    """The paper's column a task stands for ('' for a task that is none of the analogs)."""
    return {v: k for k, v in ANALOGS.items()}.get(name, "")
