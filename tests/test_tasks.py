"""Task registry, scene construction and attach-point derivation."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from ag2jax import tasks
from ag2jax.scenes.builder import AGENT_GROUP, PROXY_BIT
from ag2jax.tasks.model import compile_task, goal_qpos

# the primitive scenes (the first ten tasks; four of them now stand-ins of FrankaKitchen tasks)
FIRST_SET = {
    "pull_drawer",
    "push_drawer",
    "open_door",
    "close_door",
    "open_slide_cabinet_primitive",
    "close_slide_cabinet_primitive",
    "pick_up_cube",
    "turn_on_switch_primitive",
    "turn_off_switch_primitive",
    "press_button",
}
# paper ids of the benchmark's 24 tasks (FrankaKitchen a-j on the real kitchen; ManiSkill k-r
# and PartManip s-x on primitive scenes)
PAPER_IDS = set("abcdefghijklmnopqrstuvwx")
ALLOWED_GEOMS = {
    int(g)
    for g in (
        mujoco.mjtGeom.mjGEOM_PLANE,
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_SPHERE,
    )
}


def test_registry_lists_first_set_and_twins():
    assert FIRST_SET <= set(tasks.all_names())
    assert {tasks.get(n).paper_id[0] for n in tasks.names()} == PAPER_IDS
    assert len(tasks.names()) == len(PAPER_IDS)  # one task per paper id
    stand_ins = sorted(set(tasks.all_names()) - set(tasks.names()))
    assert stand_ins == sorted(n for n in FIRST_SET if n.endswith("_primitive"))
    assert all(tasks.get(n).suite == "primitive" for n in stand_ins)
    for name in tasks.all_names():
        t = tasks.get(name)
        assert t.episode_length == 75 and abs(t.control_dt - 1 / 60) < 1e-12 and t.substeps == 2
        if t.twin is not None:  # the twin starts where this task succeeds, and vice versa
            twin = tasks.get(t.twin)
            assert twin.twin == name
            # (Ag2Manip's close hinge cabinet starts on the open band's edge, q = -1.0)
            edge = t.success_range is not None and twin.init[0] in t.success_range
            assert bool(t.success(jnp.asarray(twin.init))) or edge, name


def test_unknown_task_and_camera_and_override_errors():
    with pytest.raises(ValueError, match="valid tasks: .*pull_drawer"):
        tasks.get("pull_drawr")
    with pytest.raises(ValueError, match=r"valid: \['front', 'left', 'right'\]"):
        tasks.get("pull_drawer").camera("top")
    with pytest.raises(ValueError, match="unknown TaskConfig field"):
        tasks.get("pull_drawer", tolerance=0.1)


def test_success_bands_and_progress_match_ag2manip():
    pull = tasks.get("pull_drawer")  # success |q - 0.4| < 0.05, score clip(q/0.4)
    assert bool(pull.success(jnp.array([0.36]))) and not bool(pull.success(jnp.array([0.34])))
    assert float(pull.progress(jnp.array([0.2]))) == pytest.approx(0.5)
    button = tasks.get("press_button")  # success 0 < q < 0.02, score clip(50 (0.01 + q))
    assert bool(button.success(jnp.array([0.005]))) and not bool(
        button.success(jnp.array([-0.001]))
    )
    assert float(button.progress(jnp.array([0.0]))) == pytest.approx(0.5)
    switch = tasks.get("turn_on_switch")  # success |q + 0.7| < 0.2, score clip(-q/0.7)
    assert bool(switch.success(jnp.array([-0.55]))) and not bool(switch.success(jnp.array([-0.45])))
    cube = tasks.get("pick_up_cube")  # success |p - g| < 0.1, score clip((0.166 - |p-g|)/0.166)
    p = jnp.array([0.0, 0.0, 1.234 + 0.083])
    assert float(cube.progress(p)) == pytest.approx(0.5, abs=1e-6)
    assert bool(cube.success(jnp.array([0.0, 0.05, 1.38])))
    assert not bool(cube.success(jnp.array([0.0, 0.0, 1.29])))


@pytest.mark.parametrize("name", sorted(FIRST_SET))
def test_scene_is_mjx_friendly_and_attach_points_come_from_the_handle(name):
    task = tasks.get(name)
    m, tm = compile_task(task)
    assert m.nmat >= 1
    assert {int(g) for g in np.unique(m.geom_type)} <= ALLOWED_GEOMS
    proxy = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "proxy_sphere")
    assert m.geom_size[proxy][0] == pytest.approx(0.02) and m.geom_group[proxy] == 5
    # the sphere collides with every scene geom and nothing else: one pair per scene geom
    assert m.geom_contype[proxy] == PROXY_BIT and m.geom_conaffinity[proxy] == 0
    scene = np.asarray(m.geom_group) != AGENT_GROUP
    assert np.all(np.asarray(m.geom_conaffinity)[scene] & PROXY_BIT)
    assert not np.any(np.asarray(m.geom_contype)[scene] & PROXY_BIT)
    # Attach points lie on/in the handle box (in its own frame, within its half-sizes).
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[gid])
    local = (tm.attach_local - m.geom_pos[gid]) @ rot.reshape(3, 3)
    assert np.all(np.abs(local) <= m.geom_size[gid] + 1e-9)
    # The proxy starts out of reach, even for Ag2Manip's 0.2 m radius.
    d = mujoco.MjData(m)
    d.qpos[:] = tm.qpos0
    mujoco.mj_forward(m, d)
    world = d.xpos[tm.object_body] + tm.attach_local @ d.xmat[tm.object_body].reshape(3, 3).T
    assert np.linalg.norm(world - task.proxy_start, axis=1).min() > 0.2
    # Start and goal states are inside the success band of exactly one of them.
    n = 1 if task.kind == "joint" else 3
    x0 = jnp.asarray(tm.qpos0[tm.object_qadr : tm.object_qadr + n])
    xg = jnp.asarray(goal_qpos(task, tm)[tm.object_qadr : tm.object_qadr + n])
    assert not bool(task.success(x0)) and bool(task.success(xg))


def test_no_gravity_parts_use_gravcomp():
    m, tm = compile_task(tasks.get("pick_up_cube"))
    assert m.body_gravcomp[tm.object_body] == 1.0
    m, tm = compile_task(tasks.get("open_door"))
    assert m.body_gravcomp[tm.object_body] == 1.0


def test_joint_properties_follow_ag2manip():
    m, tm = compile_task(tasks.get("pull_drawer"))
    assert m.dof_damping[tm.object_dadr] == 1.0 and m.dof_frictionloss[tm.object_dadr] == 0.5
    m, tm = compile_task(tasks.get("open_slide_cabinet"))
    assert m.dof_frictionloss[tm.object_dadr] == 0.05
    assert tuple(m.jnt_range[tm.object_joint]) == pytest.approx((0.0, 0.44))


def test_moved_bodies_weigh_2_kg_and_the_mass_benchmark_replaces_it():
    """pick_up_cube's cube and press_button's button weigh 2 kg (at 0.1 / 0.05 kg the force
    rule's 134 N floor threw them through their bands: an oracle-reward policy never made
    either); benchmarks/object_mass.py trains on a task with its object's mass replaced and
    refuses a task without one in one line naming the tasks that have one."""
    import scripts

    om = scripts.load("object_mass")

    for name in ("pick_up_cube", "press_button"):
        m, tm = compile_task(tasks.get(name))
        assert m.body_subtreemass[tm.object_body] == pytest.approx(2.0, rel=0.02)
        m, tm = compile_task(om.with_mass(name, 0.1))
        assert m.body_subtreemass[tm.object_body] == pytest.approx(0.1, rel=0.2)
    with pytest.raises(SystemExit, match=r"'open_microwave' has no object mass; choose from \["):
        om.with_mass("open_microwave", 2.0)
