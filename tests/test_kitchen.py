"""FrankaKitchen a-j on the real kitchen: the MJCF found by package path, the MjSpec edits for
MJX, Ag2Manip's numbers, the scripted expert (MuJoCo C per task, MJX once), goal images."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from proxy_cpu import check_goal_frames, expert_and_idle

from ag2jax import envs, tasks
from ag2jax.envs.expert import expert_action
from ag2jax.envs.rollout import rollout
from ag2jax.render.raycast import RenderConfig
from ag2jax.scenes.builder import AGENT_GROUP, COLLIDER_GROUP, PROXY_BIT
from ag2jax.tasks.model import compile_task, geom_box, goal_qpos

KITCHEN = sorted(n for n in tasks.names() if tasks.get(n).family == "kitchen")
# shared/facts/ag2manip_tasks.json: paper id -> (init, success test on the object state x)
FACTS = {
    "a_open_hingecabinet": (0.0, lambda q: q < -1.0),
    "b_open_microwave": (0.0, lambda q: abs(q + 0.7) < 0.1),
    "c_open_slidecabinet": (0.0, lambda q: abs(q - 0.44) < 0.04),
    "d_close_hingecabinet": (-1.0, lambda q: abs(q) < 0.1),
    "e_close_microwave": (-0.7, lambda q: abs(q) < 0.1),
    "f_close_slidecabinet": (0.44, lambda q: abs(q) < 0.04),
    "i_turnon_switch": (0.0, lambda q: abs(q + 0.7) < 0.2),
    "j_turnoff_switch": (-0.7, lambda q: abs(q) < 0.2),
}
KETTLE_START = (-0.169, -0.5, 1.6219)  # xyzw (0, 0, 0, 1): upright
KETTLE_GOALS = {"g_move_kettle": (-0.169, -0.2, 1.6219), "h_pickup_kettle": (-0.169, -0.5, 1.9)}
FRONT_CAMERAS = {  # ag2manip_cameras.txt, 'default'
    "a": (0.3, -1.1, 2.9),
    "b": (0.1, -1.0, 2.5),
    "c": (0.0, -1.1, 2.7),
    "g": (0.0, -0.9, 2.5),
    "h": (-0.2, -1.1, 2.1),
    "i": (-0.2, -0.6, 2.5),
}


def test_all_ten_kitchen_tasks_are_registered():
    assert sorted(tasks.get(n).paper_id[0] for n in KITCHEN) == list("abcdefghij")


def test_kitchen_is_found_without_importing_gymnasium():
    code = (
        "import sys; from ag2jax import tasks; from ag2jax.tasks.model import compile_task; "
        "compile_task(tasks.get('open_microwave')); "
        "assert not any(m.startswith(('gymnasium', 'gymnasium_robotics')) for m in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("name", KITCHEN)
def test_kitchen_scene_is_edited_for_mjx_and_follows_ag2manip(name):
    task = tasks.get(name)
    m, tm = compile_task(task)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(m.nbody)]
    assert not any("panda" in n or "robot" in n for n in names)  # the robot is gone
    assert m.njnt == 4 and m.nu == 3 and m.neq == 0  # the part's joint and the proxy's three
    proxy = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "proxy_sphere")
    colliding = np.nonzero((m.geom_contype | m.geom_conaffinity) > 0)[0]
    assert set(m.geom_group[colliding]) <= {COLLIDER_GROUP, AGENT_GROUP}
    assert not np.any(m.geom_type[colliding] == mujoco.mjtGeom.mjGEOM_CYLINDER)
    assert np.all(m.geom_conaffinity[colliding[colliding != proxy]] & PROXY_BIT)
    # only the task's part collides: few candidate pairs, all with the part's bodies
    pairs = [
        (i, j)
        for i in colliding
        for j in colliding
        if i < j
        and (m.geom_contype[i] & m.geom_conaffinity[j] or m.geom_contype[j] & m.geom_conaffinity[i])
        and m.body_weldid[m.geom_bodyid[i]] != m.body_weldid[m.geom_bodyid[j]]
    ]
    assert 0 < len(pairs) <= 40
    mjx.put_model(m, impl="jax")  # no collision pair MJX lacks
    # Ag2Manip's numbers
    x0 = tm.qpos0[tm.object_qadr : tm.object_qadr + task.state_size]
    if task.kind == "joint":
        init, ok = FACTS[task.paper_id]
        assert x0[0] == init and not ok(init) and ok(task.goal[0])
        for q in np.linspace(*m.jnt_range[tm.object_joint], 57):  # the band, over the range
            assert bool(task.success(jnp.array([q]))) == ok(q), (name, q)
        assert m.dof_damping[tm.object_dadr] == 1.0 and m.dof_frictionloss[tm.object_dadr] == 0.05
    else:
        assert np.allclose(x0, KETTLE_START + (1, 0, 0, 0))
        assert task.goal == KETTLE_GOALS[task.paper_id] and task.goal_quat == (1, 0, 0, 0)
        assert m.body_gravcomp[tm.object_body] == 0.0 and m.opt.gravity[2] < -9
        tipped = np.concatenate([task.goal, [np.cos(0.15), np.sin(0.15), 0, 0]])
        assert not bool(task.success(jnp.asarray(tipped)))  # on pose: a 0.3 rad tilt fails
    assert bool(task.success(jnp.asarray(goal_qpos(task, tm)[tm.object_qadr :][: len(x0)])))
    assert task.camera("front").pos == FRONT_CAMERAS.get(task.paper_id[0], task.camera("front").pos)
    # attach points on the handle, the handle on the part's front side, proxy out of reach
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")
    assert m.geom_bodyid[gid] == tm.object_body
    offset, half = geom_box(m, gid)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[gid])
    local = (tm.attach_local - m.geom_pos[gid]) @ rot.reshape(3, 3) - offset
    assert np.all(np.abs(local) <= half + 1e-9)
    d = mujoco.MjData(m)
    d.qpos[:] = tm.qpos0
    mujoco.mj_forward(m, d)
    if task.kind == "joint":
        out = d.geom_xpos[gid] - d.xanchor[tm.object_joint]
        assert out @ np.asarray(task.front) > 0.05, name
    world = d.xpos[tm.object_body] + tm.attach_local @ d.xmat[tm.object_body].reshape(3, 3).T
    assert np.linalg.norm(world - task.proxy_start, axis=1).min() > 0.2


@pytest.mark.parametrize("name", KITCHEN)
def test_expert_succeeds_and_idle_fails_on_cpu(name):
    env = envs.make(name)
    _, idle = expert_and_idle(env)  # asserts the expert succeeds, do-nothing does not
    # idle: the part stays where it starts (the kettle rests on the stove top)
    assert np.abs(idle["state"][-1][:3] - idle["state"][0][:3]).max() < 0.01


def test_kitchen_env_runs_on_mjx_with_contacts():
    """One MJX compile for the family: the kettle on the stove (gravity, real contacts); the
    MJX env's free-body check (tests/test_env.py runs a slide and a hinge on MJX)."""
    env = envs.make("move_kettle")

    def run(use_expert):
        s = env.reset(jax.random.PRNGKey(0))
        pol = lambda st: jnp.where(use_expert, expert_action(env, st), 0.0)  # noqa: E731
        s, tr = rollout(env, pol, s)
        x = env.object_state(s.pipeline_state)
        return s.info["success"], tr["metrics"]["phase"], tr["done"], s.info["truncation"], x

    out = jax.jit(jax.vmap(run))(jnp.array([True, False]))
    success, phase, done, trunc, x = map(np.asarray, out)
    assert success[0] == 1.0 and success[1] == 0.0
    assert phase[0].max() == 1.0 and phase[1].max() == 0.0
    assert np.abs(x[1, :3] - KETTLE_START).max() < 0.01  # idle: it stays on the stove
    # done only at the horizon, a truncation (bootstrap), not a failure
    assert done[:, :-1].sum() == 0 and np.all(done[:, -1] == 1.0) and np.all(trunc == 1.0)


def test_goal_images_render_and_hide_the_agent():
    """The microwave door (moving meshes, cast as hulls) in the static kitchen, three cameras
    (one family, one compile: every kitchen task's scene differs only in its moving part)."""
    env = envs.make("open_microwave")
    r = env.renderer(RenderConfig(height=16, width=16))
    views = [r.view(c) for c in env.task.cameras]
    assert all(v.num_static > 60 and v.num_moving >= 2 for v in views)  # meshes: static exact
    check_goal_frames(env, views, others=(envs.make("close_microwave"),))  # the same scene


def test_tasks_stored_before_the_new_fields_still_load():
    from ag2jax.tasks.config import ADDED_FIELDS, task_from_dict, task_to_dict

    for name in ("pull_drawer", "open_hinge_cabinet", "move_kettle"):
        d = task_to_dict(tasks.get(name))
        assert task_from_dict(d) == tasks.get(name)
    d = task_to_dict(tasks.get("pull_drawer"))
    for f in ADDED_FIELDS:
        del d[f]  # as written before the fields existed: their defaults rebuild the task
    assert task_from_dict(d) == tasks.get("pull_drawer")
    with pytest.raises(ValueError, match=r"missing field\(s\) \['tol'\]"):
        task_from_dict({k: v for k, v in d.items() if k != "tol"})
