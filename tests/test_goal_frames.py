"""Goal images of all 24 tasks: for every scene (tasks that share one model, e.g. open and
close of one door, are rendered in the same compile), the three cameras render the start and
the goal, and the agent-hidden frame is identical while only the proxy moves.

The goal must differ from the start in at least one camera. Per camera it need not at 16 px:
press_button's 2 cm button travel (shared/facts: init -0.01, success 0 < q < 0.02) changes 1-3
pixels of a 64 px frame and none in two of the three 16 px cameras. The microwave and the
clutter scenes are checked in tests/test_kitchen.py and tests/test_new_tasks.py (each with a
scene-specific check as well), so they are not compiled twice.
"""

from __future__ import annotations

import pytest
from proxy_cpu import check_goal_frames

from ag2jax import envs, tasks
from ag2jax.render.raycast import RenderConfig

CHECKED_ELSEWHERE = {"open_microwave", "pick_up_clutter"}


def _scenes() -> dict[str, list[str]]:
    """First task name -> the tasks of that scene (the same family and scene parameters)."""
    groups: dict[tuple, list[str]] = {}
    for n in tasks.names():
        t = tasks.get(n)
        groups.setdefault((t.family, repr(t.params)), []).append(n)
    return {g[0]: g for g in groups.values()}


SCENES = _scenes()


def test_every_task_is_in_exactly_one_scene():
    listed = [n for g in SCENES.values() for n in g]
    assert sorted(listed) == sorted(tasks.names()) and len(listed) == 24
    assert sum(any(n in CHECKED_ELSEWHERE for n in g) for g in SCENES.values()) == 2


@pytest.mark.slow
@pytest.mark.parametrize("first", [f for f, g in SCENES.items() if not set(g) & CHECKED_ELSEWHERE])
def test_goal_images_render_and_hide_the_agent(first):
    group = [envs.make(n) for n in SCENES[first]]
    env = group[0]
    r = env.renderer(RenderConfig(height=16, width=16))
    views = [r.view(c) for c in env.task.cameras]
    assert len(views) == 3
    changed = check_goal_frames(env, views, others=tuple(group[1:]), every_camera=False)
    assert changed.shape == (len(group), 3)
