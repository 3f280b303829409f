"""ManiSkill n-r and PartManip s, u, x: Ag2Manip's numbers, MJX-compatible scenes, the scripted
expert (MuJoCo C per task) and, for one family (the clutter: cylinders, hidden colliders, six
free bodies), goal images of the three cameras with the agent hidden."""

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from proxy_cpu import check_goal_frames, cpu_episode, expert_and_idle

from ag2jax import envs, tasks
from ag2jax.render.raycast import RenderConfig
from ag2jax.scenes.builder import AGENT_GROUP, COLLIDER_GROUP
from ag2jax.tasks.model import compile_task, goal_qpos

NEW = sorted(n for n in tasks.names() if tasks.get(n).paper_id[0] in "nopqrsux")
# shared/facts/ag2manip_tasks.json: paper id -> (init, goal, success test on the state x)
FACTS = {
    "n_stack_cube": (
        (-0.1, 0, 1.234),
        (0.1, 0, 1.284),
        lambda x: np.linalg.norm(x - (0.1, 0, 1.284)) < 0.05,
    ),
    "o_pickup_clutterycb": (
        (-0.2, -0.2, 1.249),
        (-0.2, -0.2, 1.4),
        lambda x: np.linalg.norm(x - (-0.2, -0.2, 1.4)) < 0.05,
    ),
    "p_insert_peg": (
        (-0.15, -0.1, 1.223),
        (0.04, -0.043, 1.308),
        lambda x: np.linalg.norm(x - (0.04, -0.043, 1.308)) < 0.05,
    ),
    "q_turn_leftfaucet": ((0.0,), (-1.0,), lambda q: abs(q[0] + 1.0) < 0.2),
    "r_turn_rightfaucet": ((0.0,), (1.0,), lambda q: abs(q[0] - 1.0) < 0.2),
    "s_turndown_dishwasher": ((0.0,), (1.0,), lambda q: abs(q[0] - 1.0) < 0.1),
    "u_turnup_dishwasher": ((1.0,), (0.0,), lambda q: abs(q[0]) < 0.1),
    "x_lift_lid": ((0.0,), (0.2,), lambda q: abs(q[0] - 0.2) < 0.03),
}
FRONT_CAMERAS = {  # ag2manip_cameras.txt, 'default'
    "n": (0.0, -0.3, 1.3),
    "o": (0.0, -0.5, 1.4),
    "p": (0.0, -0.4, 1.5),
    "q": (-0.3, -0.6, 1.5),
    "r": (0.3, -0.6, 1.5),
    "s": (0.0, -1.0, 1.3),
    "u": (0.0, -1.0, 1.3),
    "x": (0.0, -0.7, 1.2),
}
_CYL = mujoco.mjtGeom.mjGEOM_CYLINDER


def _body(m, name):
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)


def test_all_eight_are_registered():
    assert sorted(tasks.get(n).paper_id for n in NEW) == sorted(FACTS)


@pytest.mark.parametrize("name", NEW)
def test_scene_compiles_for_mjx_and_follows_ag2manip(name):
    task = tasks.get(name)
    m, tm = compile_task(task)
    mjx.put_model(m, impl="jax")  # no collision pair MJX lacks
    init, goal, ok = FACTS[task.paper_id]
    x0 = tm.qpos0[tm.object_qadr : tm.object_qadr + task.state_size]
    assert np.allclose(x0, init) and np.allclose(task.goal, goal)
    assert not ok(x0) and ok(np.asarray(goal))
    assert bool(task.success(jnp.asarray(goal_qpos(task, tm)[tm.object_qadr :][: len(x0)])))
    if task.kind == "joint":
        for q in np.linspace(*m.jnt_range[tm.object_joint], 41):  # the band, over the range
            assert bool(task.success(jnp.array([q]))) == ok([q]), (name, q)
        assert m.dof_damping[tm.object_dadr] == 1.0 and m.dof_frictionloss[tm.object_dadr] == 0.05
    else:  # succeeds on position alone
        assert task.goal_quat is None and task.state_size == 3
    assert task.camera("front").pos == FRONT_CAMERAS[task.paper_id[0]]
    # scene contacts (not the proxy's) never involve a cylinder; the agent is in its group
    scene = np.nonzero(m.geom_contype & 1)[0]
    assert not np.any(m.geom_type[scene] == _CYL)
    proxy = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "proxy_sphere")
    assert m.geom_group[proxy] == AGENT_GROUP
    # the proxy starts out of Ag2Manip's 0.2 m reach
    d = mujoco.MjData(m)
    d.qpos[:] = tm.qpos0
    mujoco.mj_forward(m, d)
    world = d.xpos[tm.object_body] + tm.attach_local @ d.xmat[tm.object_body].reshape(3, 3).T
    assert np.linalg.norm(world - task.proxy_start, axis=1).min() > 0.2


def test_free_bodies_gravity_and_start_poses():
    peg = tasks.get("insert_peg")  # two free bodies, both without gravity, turned by 0.523
    m, tm = compile_task(peg)
    yaw = (np.cos(0.523 / 2), 0, 0, np.sin(0.523 / 2))
    assert np.allclose(tm.qpos0[tm.object_qadr + 3 : tm.object_qadr + 7], yaw)
    box = _body(m, "hole_box")
    adr = m.jnt_qposadr[m.body_jntadr[box]]
    assert np.allclose(tm.qpos0[adr : adr + 7], (0.1, 0, 1.308, *yaw))
    assert m.body_gravcomp[box] == 1.0 and m.body_gravcomp[tm.object_body] == 1.0
    m, tm = compile_task(tasks.get("pick_up_clutter"))  # six free bodies with gravity
    free = [b for b in range(m.nbody) if m.body_jntnum[b] and m.jnt_type[m.body_jntadr[b]] == 0]
    assert len(free) == 6 and not np.any(m.body_gravcomp[free]) and m.opt.gravity[2] < -9
    with pytest.raises(ValueError, match="via are for free bodies"):
        dataclasses.replace(tasks.get("lift_lid"), via=((0.0, 0.0, 1.0),))
    m, tm = compile_task(tasks.get("stack_cube"))  # the base cube is fixed, where Ag2Manip has it
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "base_cube")
    assert m.geom_bodyid[gid] == 0 and np.allclose(m.geom_pos[gid], (0.1, 0, 1.234))


@pytest.mark.parametrize("name", NEW)
def test_expert_succeeds_and_idle_fails_on_cpu(name):
    env = envs.make(name)
    _, idle = expert_and_idle(env)  # asserts the expert succeeds, do-nothing does not
    # idle: the whole scene (the other free bodies too) rests where it starts
    rest = np.ones(env.mj_model.nq, bool)
    rest[env.tm.proxy_qadr : env.tm.proxy_qadr + 3] = False
    assert np.abs(idle["qpos"][-1] - idle["qpos"][0])[rest].max() < 0.005


def test_expert_really_inserts_the_peg():
    """The band is 5 cm around the goal: the expert's peg also ends inside the hole (hole
    frame: its axis through the hole's opening, its tip 3 cm or more in), the box pushed
    by at most 5 cm."""
    env = envs.make("insert_peg")
    m, tm = env.mj_model, env.tm
    d = mujoco.MjData(m)
    d.qpos[:] = cpu_episode(env, True)["qpos"][-1]
    mujoco.mj_forward(m, d)
    box = _body(m, "hole_box")
    local = d.xmat[box].reshape(3, 3).T @ (d.xpos[tm.object_body] - d.xpos[box])
    p = env.task.params
    assert abs(local[1]) < p.hole_half and abs(local[2]) < p.hole_half, local
    assert local[0] + p.peg_half[0] > -p.box_half[0] + 0.03  # its tip 3 cm or more inside
    assert np.linalg.norm(d.xpos[box] - (0.1, 0, 1.308)) < 0.05  # pushed, not knocked away


def test_goal_images_render_and_hide_the_agent():
    """The clutter (visual cylinders, hidden box colliders, six free bodies), three cameras,
    one compile: goal images differ from the start, and moving only the proxy changes no
    pixel."""
    env = envs.make("pick_up_clutter")
    m = env.mj_model
    assert np.any(m.geom_group == COLLIDER_GROUP) and np.any(m.geom_type == _CYL)
    r = env.renderer(RenderConfig(height=16, width=16))
    views = [r.view(c) for c in env.task.cameras]
    check_goal_frames(env, views)
