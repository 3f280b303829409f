"""Retargeting proxy skills to the Franka Panda: colliders, grasps, IK, replay, CLI, FrankaEnv."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from proxy_cpu import cpu_trajectory, object_pose_fk
from scipy.spatial.transform import Rotation

from ag2jax import envs, tasks
from ag2jax.retarget import grasp as G
from ag2jax.retarget import hand as H
from ag2jax.retarget import ik as IK
from ag2jax.retarget import retarget as RT
from ag2jax.retarget.placement import ready_hand
from ag2jax.retarget.replay import replay
from ag2jax.retarget.retime import retiming
from ag2jax.retarget.trajectory import ProxyTrajectory, expert_trajectory
from ag2jax.scenes import panda as R

_PRIMS = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
}


@pytest.fixture(scope="module")
def drawer_model():
    t = tasks.get("pull_drawer")
    pl = RT.choose_placement(t.name)
    return t, RT.scene_model(t.name, pl)


def _robot_geoms(m):
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{R.PREFIX}panda0_link0")
    return [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == root]


def test_colliders_are_primitives_and_meshes_visual_only():
    t = tasks.get("pull_drawer")
    m = R.robot_scene_spec(t, R.placement_for(t), visual_meshes=True).compile()
    geoms = _robot_geoms(m)
    meshes = [g for g in geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    colliders = [g for g in geoms if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert len(meshes) >= 10, "visual meshes missing"
    assert all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 for g in meshes)
    assert colliders and all(m.geom_type[g] in _PRIMS for g in colliders)
    # every link with a collision mesh got fitted primitives (link0..link7)
    bodies = {
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
        for g in geoms
        if m.geom_type[g] in _PRIMS
    }
    assert {f"{R.PREFIX}panda0_link{i}" for i in range(8)} <= bodies
    # robot colliders only touch the handle
    handle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")
    others = [g for g in range(m.ngeom) if g not in geoms and g != handle]
    assert not any(
        m.geom_contype[g] & m.geom_conaffinity[o] or m.geom_contype[o] & m.geom_conaffinity[g]
        for g in colliders
        for o in others
    )


def test_fit_primitive_capsule_and_errors():
    v = np.random.default_rng(0).uniform([-0.05, -0.05, -0.2], [0.05, 0.05, 0.2], (200, 3))
    kind, fromto, r = R.fit_primitive(v)
    assert kind == "capsule" and abs(fromto[5] - fromto[2]) > 0.2 and 0.04 < r[0] < 0.06
    with pytest.raises(ValueError, match="vertices"):
        R.fit_primitive(np.zeros((2, 3)))


def test_grasp_from_handle_geometry(drawer_model):
    t, m = drawer_model
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, t)
    mujoco.mj_kinematics(m, d)
    c, rot, half = G.handle_box(m, d)
    g = G.parallel_grasp(c, rot, half, np.eye(3))
    np.testing.assert_allclose(g.normal, [0, -1, 0], atol=1e-9)  # drawer front faces -y
    np.testing.assert_allclose(g.rot[:, 2], [0, 1, 0], atol=1e-9)  # approach into the handle
    assert abs(g.rot[2, 1]) == pytest.approx(1.0)  # close across the bar (z)
    assert g.width == pytest.approx(0.024)
    np.testing.assert_allclose(g.rot.T @ g.rot, np.eye(3), atol=1e-9)
    assert np.linalg.det(g.rot) == pytest.approx(1.0)
    with pytest.raises(G.GraspInfeasible, match="handle"):
        G.parallel_grasp(c, rot, np.array([0.09, 0.05, 0.06]), np.eye(3))


@pytest.mark.parametrize("kind", ["cylinder", "capsule"])
def test_round_bar_is_grasped_across_its_diameter(kind):
    """A bar of radius 2 cm, half-length 15 cm, its axis tilted 30 degrees about world y and
    spun about itself: the jaw closes across the diameter (4 cm), perpendicular to the axis,
    and the outward normal is the bar's side facing the front direction (+x, as the hinge
    cabinet's), whatever the spin; the half-sizes are the bounding box's."""
    spec = mujoco.MjSpec()
    tilt = Rotation.from_euler("y", 30, degrees=True) * Rotation.from_euler("z", 70, degrees=True)
    q = tilt.as_quat()  # x y z w
    spec.worldbody.add_geom(
        name="handle",
        type=getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}"),
        size=[0.02, 0.15, 0],
        pos=[0.1, 0.2, 0.3],
        quat=[q[3], q[0], q[1], q[2]],
    )
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    front = np.array([1.0, 0.0, 0.0])
    c, rot, half = G.handle_box(m, d, "handle", front)
    axis = tilt.apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(c, [0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(rot[:, 2], axis, atol=1e-9)
    want_n = front - (front @ axis) * axis
    np.testing.assert_allclose(G.outward_normal(rot, front)[0], want_n / np.linalg.norm(want_n))
    np.testing.assert_allclose(half, [0.02, 0.02, 0.17 if kind == "capsule" else 0.15])
    g = G.parallel_grasp(c, rot, half, np.eye(3), front=front)
    assert g.width == pytest.approx(0.04)
    assert abs(g.rot[:, 1] @ axis) < 1e-9 and abs(g.rot[:, 2] @ axis) < 1e-9  # across the bar
    with pytest.raises(ValueError, match="axis is the front direction"):
        G.handle_box(m, d, "handle", axis)
    with pytest.raises(ValueError, match="no such geom"):
        G.handle_box(m, d, "knob", front)


def test_free_body_is_grasped_from_above_with_the_fingertips_clear_of_the_table():
    """pick_up_cube: the default grasps a free body from above at its centre, raised so the
    fingertips (``hand.fingertip_depth`` beyond the grasp site) end TIP_CLEARANCE above the
    cube's bottom, i.e. above the table; the imitation plan's option keeps the front face."""
    t = tasks.get("pick_up_cube")
    assert RT.from_above(t, RT.RetargetConfig()) and not RT.from_above(
        tasks.get("open_door"), RT.RetargetConfig()
    )
    pl = RT.choose_placement(t, from_above=True)
    m = RT.scene_model(t, pl)
    _, T0 = ready_hand(m, t)
    g = RT.grasp_at(t, m, t.init, 0, T0[:3, :3], 0.08, from_above=True)
    np.testing.assert_allclose(g.normal, [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(g.rot[:, 2], [0, 0, -1], atol=1e-9)  # approach straight down
    bottom = t.init[2] - 0.02  # the 4 cm cube rests on the table
    tips = g.pos[2] - H.fingertip_depth()
    assert tips == pytest.approx(bottom + H.TIP_CLEARANCE) and g.width == pytest.approx(0.04)
    np.testing.assert_allclose(g.pos[:2], t.init[:2], atol=1e-9)
    front = RT.grasp_at(t, m, t.init, 0, T0[:3, :3], 0.08)  # the option: the task's front
    np.testing.assert_allclose(front.normal, t.front, atol=1e-9)
    assert 0.03 < H.fingertip_depth() < 0.05


def test_a_long_free_body_is_held_from_above_near_where_the_proxy_held_it():
    """insert_peg: the proxy pushes the peg's tail (attach face -x); the grasp from above
    slides along the 20 cm peg towards it until the fingers are SLIDE_MARGIN from its end
    (at the centre the hand met the hole's slab as the peg went in); a 4 cm cube has no
    room to slide, so its grasp stays at the centre."""
    t = tasks.get("insert_peg")
    m = RT.scene_model(t, RT.choose_placement(t, from_above=True))
    _, T0 = ready_hand(m, t)
    g = RT.grasp_at(t, m, t.init, 0, T0[:3, :3], 0.08, from_above=True)
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, t)
    mujoco.mj_kinematics(m, d)
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")
    axis, centre = d.geom_xmat[gid].reshape(3, 3)[:, 0], d.geom_xpos[gid]
    half = m.geom_size[gid][0]
    along = float((g.pos - centre) @ axis)
    assert along == pytest.approx(-(half - H.finger_half_width() - H.SLIDE_MARGIN), abs=1e-6)
    assert abs(float(g.rot[:, 0] @ axis)) == pytest.approx(1.0, abs=1e-9)  # across the fingers
    assert 0.015 < H.finger_half_width() < 0.03
    cube = tasks.get("pick_up_cube")
    mc = RT.scene_model(cube, RT.choose_placement(cube, from_above=True))
    _, Tc = ready_hand(mc, cube)
    for face in range(3):
        gc = RT.grasp_at(cube, mc, cube.init, face, Tc[:3, :3], 0.08, from_above=True)
        np.testing.assert_allclose(gc.pos[:2], cube.init[:2], atol=1e-9)


def test_ik_reaches_reachable_poses_and_reports_unreachable(drawer_model):
    t, m = drawer_model
    ix = R.robot_index(m)
    d = mujoco.MjData(m)
    q0 = R.ready_qpos(m, t)
    rng = np.random.default_rng(1)
    targets = []
    for _ in range(6):  # poses reachable by construction: FK of perturbed ready poses
        d.qpos[:] = q0
        d.qpos[ix.arm_qadr] += rng.uniform(-0.5, 0.5, 7)
        mujoco.mj_kinematics(m, d)
        targets.append(
            IK.pose(d.site_xmat[ix.grasp_site].reshape(3, 3), d.site_xpos[ix.grasp_site])
        )
    solver = IK.FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS)
    res = solver.solve_trajectory(q0, np.stack(targets))
    assert res.ok, [str(f) for f in res.failures]
    assert res.pos_residual.max() <= 0.005 and res.rot_residual.max() <= 0.05
    # verify independently by FK of the returned joints
    for q, T in zip(res.q, targets):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        assert np.linalg.norm(d.site_xpos[ix.grasp_site] - T[:3, 3]) <= 0.005
    far = targets[0].copy()
    far[:3, 3] += [0.0, 0.0, 2.0]  # 2 m above: out of the Panda's reach
    res = solver.solve_trajectory(q0, np.stack([targets[0], far]))
    assert [f.step for f in res.failures] == [1]
    assert res.failures[0].pos_residual > 0.5
    with pytest.raises(IK.IKError, match="unreachable"):
        solver.solve_trajectory(q0, np.stack([far]), strict=True)
    with pytest.raises(ValueError, match="4, 4"):
        solver.solve_trajectory(q0, np.zeros((2, 3, 3)))


def test_ik_stops_once_an_out_of_reach_target_stalls(drawer_model):
    """Targets following an object thrown out of reach (H200 Table I, pick_up_cube: 200 IK
    iterations on each of 200+ such targets, 146 s of planning): each stops within
    ``stall_iters`` of its last improvement, far below ``max_iters``, is still reported, and
    ends as close as the full 200 iterations get it (within 1 mm)."""
    t, m = drawer_model
    ix = R.robot_index(m)
    d = mujoco.MjData(m)
    q0 = R.ready_qpos(m, t)
    d.qpos[:] = q0
    mujoco.mj_kinematics(m, d)
    start = IK.pose(d.site_xmat[ix.grasp_site].reshape(3, 3), d.site_xpos[ix.grasp_site])
    away = []
    for k in range(10):
        T = start.copy()
        T[:3, 3] += [0.0, 0.1 * k, 1.0 + 0.2 * k]  # up and away, 1-2.8 m over the hand
        away.append(T)
    cfg = IK.IKConfig()
    stalled = IK.FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS, cfg).solve_trajectory(q0, np.stack(away))
    full_cfg = dataclasses.replace(cfg, stall_iters=cfg.max_iters + 1)
    full = IK.FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS, full_cfg).solve_trajectory(q0, np.stack(away))
    assert [f.step for f in stalled.failures] == list(range(10))
    assert full.iterations.min() == cfg.max_iters - 1  # the full descent never converges
    assert stalled.iterations.max() < cfg.max_iters // 2, stalled.iterations
    assert np.abs(stalled.pos_residual - full.pos_residual).max() < 1e-3


def test_ik_posture_pull_does_not_make_a_reachable_target_unreachable(drawer_model):
    """The posture task (a pull towards the start configuration) can balance the frame task a
    few mm short of a target the arm reaches (here 5.7 mm at posture cost 0.1): such a near
    miss (within twice the bound) is solved again by the frame task alone, so 'unreachable'
    means the arm cannot get within the bound, not the regulariser."""
    t, m = drawer_model
    ix = R.robot_index(m)
    d = mujoco.MjData(m)
    q0 = R.ready_qpos(m, t)
    d.qpos[:] = q0
    d.qpos[ix.arm_qadr] += [0.6, -0.4, 0.5, 0.5, -0.6, 0.4, 0.3]  # reachable by construction
    mujoco.mj_kinematics(m, d)
    T = IK.pose(d.site_xmat[ix.grasp_site].reshape(3, 3), d.site_xpos[ix.grasp_site])
    pulled = IK.FrankaIK(m, R.GRASP_SITE, R.ARM_JOINTS, IK.IKConfig(posture_cost=0.1))
    res = pulled.solve_trajectory(q0, T[None])
    assert res.ok, [str(f) for f in res.failures]
    d.qpos[:] = res.q[0]
    mujoco.mj_kinematics(m, d)
    assert np.linalg.norm(d.site_xpos[ix.grasp_site] - T[:3, 3]) <= 0.005


@pytest.fixture(scope="module")
def expert_trajs():
    """pull_drawer recorded on the MJX env (``expert_trajectory``: the recording is tested
    here); open_door from the MuJoCo-C replay of the same env step (tests/proxy_cpu.py: no
    second MJX compile)."""
    return {
        "pull_drawer": expert_trajectory("pull_drawer"),
        "open_door": cpu_trajectory(envs.make("open_door")),
    }


@pytest.fixture(scope="module")
def retargeted(expert_trajs):
    """name -> (the default retarget of the expert, its friction replay), made once."""
    cache = {}

    def get(name):
        if name not in cache:
            p = RT.retarget(expert_trajs[name])
            cache[name] = (p, replay(p))
        return cache[name]

    return get


def test_cpu_replay_trajectory_is_the_mjx_recording(expert_trajs):
    """open_door's trajectory above comes from the MuJoCo-C replay; on pull_drawer the replay's
    trajectory is the MJX env's recording: the same rows, attach step and index, success."""
    rec = expert_trajs["pull_drawer"]
    cpu = cpu_trajectory(envs.make("pull_drawer"))
    assert cpu.task == rec.task and cpu.control_dt == rec.control_dt
    assert cpu.switch_step == rec.switch_step and cpu.proxy_success
    for f in dataclasses.fields(ProxyTrajectory)[2:]:
        np.testing.assert_allclose(getattr(cpu, f.name), getattr(rec, f.name), atol=1e-3)
    # the recorded body pose is the kinematics of the row's qpos (not one substep behind it)
    env = envs.make("pull_drawer")
    q = np.repeat(env.tm.qpos0[None], len(rec.object_qpos), axis=0)
    q[:, env.tm.object_qadr] = rec.object_qpos[:, 0]
    fk = object_pose_fk(env.mj_model, env.tm.object_body, q)
    assert np.ptp(rec.object_pos[:, 1]) > 0.1  # the drawer moved
    np.testing.assert_allclose(rec.object_pos, fk[:, :3], atol=2e-5)
    np.testing.assert_allclose(rec.object_quat, fk[:, 3:], atol=2e-5)


@pytest.mark.parametrize("name", ["pull_drawer", "open_door"])
def test_scripted_proxy_retargets_and_robot_succeeds(expert_trajs, retargeted, name):
    """The scripted expert's skill on the Panda, scored as the paper counts it: friction grasp
    (each finger presses with the Hand's rated 70 N, ``panda.GRIP_FORCE``; the kitchen model's
    6 N slipped here), the proxy's own time within the time limit, no arm-scene contact, no
    unreachable target. The labelled weld option succeeds too."""
    traj = expert_trajs[name]
    assert traj.proxy_success and traj.switch_step is not None
    p, r = retargeted(name)
    assert p.ik.ok, [str(f) for f in p.ik.failures]
    assert p.joints.shape == (len(p.targets), 9)
    assert len(p.targets) * p.dt <= p.time_limit  # the plan fits the scaled episode time
    assert r.grasped, f"{name}: grasp site {r.grasp_error:.3f} m from the grasp at closure"
    assert r.collision is None and r.unreachable == 0
    assert r.success and r.task_success, f"{name}: robot failed, object {r.object_state[-1]}"
    # before the grasp closes the object has not moved: the robot, not the script, moved it
    assert abs(r.object_state[p.weld_step] - tasks.get(name).init[0]) < 0.02
    assert replay(p, grasp_mode="weld").success


def test_a_plan_late_on_the_joint_speeds_gives_way_to_a_base_in_time():
    """open_hinge_cabinet's expert: the first reachable base's IK path (clear of the scene, no
    unreachable target since the near-miss re-solve) swings the wrist through 1.2-rad jumps,
    and retimed to the joint speeds it reaches the proxy's success after the time limit (the
    replay: band at 5.29 s of 5.00, a failure the 24-task table showed on 2026-12-24); the
    planner takes the next base instead, which succeeds in time."""
    from ag2jax.retarget.placement import reachable_placements
    from ag2jax.retarget.retime import retimed_seconds

    traj = cpu_trajectory(envs.make("open_hinge_cabinet"))
    task, cfg = RT.as_task(traj.task), RT.RetargetConfig()
    above = RT.from_above(task, cfg)
    first = next(reachable_placements(task, pregrasp=cfg.pregrasp, from_above=above))
    late = RT.solve(RT.plan(traj, cfg, first, task, above), cfg.ik)
    assert late.ik.ok
    assert retimed_seconds(late, RT._scored_steps(late, traj, cfg.time_scale)) > late.time_limit
    p = RT.retarget(traj, cfg)
    r = replay(p)
    assert p.placement != first and r.success and r.band_time <= p.time_limit
    assert (
        abs(retimed_seconds(late, len(late.joints)) - len(RT.retime_plan(late).joints) * late.dt)
        < 1e-9
    )


def test_a_button_is_pressed_with_the_closed_fingertips():
    """press_button's button (2.4 cm deep) is shallower than the fingers reach past the grasp
    site: an open hand straddling it put a finger into the panel behind. The robot presses:
    jaw closed all along, the fingertips on the button's face at the switch step, and the
    replay succeeds with no arm-scene contact."""
    p = RT.retarget(cpu_trajectory(envs.make("press_button")))
    assert H.presses(p.task) and not H.presses(tasks.get("pull_drawer"))
    assert np.all(p.gripper == 0.0) and p.grasp.width == 0.0
    m = RT.scene_model(p.task, p.placement)
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, p.task)
    mujoco.mj_kinematics(m, d)
    centre, n = G.handle_normal(m, d, "handle", np.asarray(p.task.front))
    face = float((p.grasp.pos - centre) @ n) - H.fingertip_depth()  # tips' depth off the centre
    half = m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")]
    assert 0 < face < float(np.max(half))  # between the centre and the front face
    r = replay(p)
    assert r.collision is None and r.unreachable == 0 and r.success


def test_a_front_grasp_whose_path_hits_the_scene_is_planned_from_above():
    """turn_left_faucet's lever points at the robot with the spout 7 cm under it: from the
    front the palm hits the spout. The kinematic check of the planned path finds that contact
    (the replay hits it too), so the planner grasps the lever from above, and that succeeds."""
    from ag2jax.retarget.collide import path_contact

    traj = cpu_trajectory(envs.make("turn_left_faucet"))
    cfg = RT.RetargetConfig(above_fallback=False)
    front = RT.retarget(traj, dataclasses.replace(cfg, retime=False))
    m = RT.scene_model(front.task, front.placement)
    obj = RT._object_path(front, traj, cfg.time_scale)
    assert "spout" in path_contact(m, front.ik.q, front.gripper, obj, front.task.object_joint)
    assert "spout" in replay(RT.retarget(traj, cfg)).collision
    p = RT.retarget(traj)
    np.testing.assert_allclose(p.grasp.normal, H.UP, atol=1e-9)
    r = replay(p)
    assert r.collision is None and r.unreachable == 0 and r.success


def test_retimed_plan_keeps_the_path_within_the_joint_speed_limits(expert_trajs):
    """Retiming (the default) bounds every arm joint's step by its speed limit x dt, keeps
    every solved step (so the path, the closure and the end are the same) and the time limit."""
    p0 = RT.solve(RT.plan(expert_trajs["pull_drawer"]))
    p = RT.retime_plan(p0)
    ix = R.robot_index(RT.scene_model(p.task, p.placement))
    q, q0 = p.ik.q[:, ix.arm_qadr], p0.ik.q[:, ix.arm_qadr]
    assert np.all(np.abs(np.diff(q, axis=0)) <= R.JOINT_SPEED * p.dt + 1e-12)
    assert np.abs(np.diff(q0, axis=0)).max() > 2 * R.JOINT_SPEED.max() * p.dt  # it was faster
    kept = retiming(q0, R.JOINT_SPEED * p.dt).index
    assert np.all(np.diff(kept) >= 1) and kept[-1] == len(q) - 1
    np.testing.assert_allclose(q[kept], q0, atol=1e-12)
    np.testing.assert_allclose(p.targets[kept], p0.targets)
    assert p.weld_step == kept[p0.weld_step] and p.segment[p.weld_step] == RT.CLOSE
    assert (p.time_limit, p.dt) == (p0.time_limit, p0.dt)
    assert RT.RetargetConfig().retime


def test_the_lead_in_moves_the_joints_straight_to_the_first_exploration_pose():
    """The lead-in (ready pose -> first exploration target, no proxy counterpart) is a joint
    interpolation to that target solved from the ready pose, its targets the poses passed;
    turn_off_switch's Cartesian lead-in left 5 targets unreachable (5-13 mm) and failed the
    replay, the joint lead-in has none and the robot succeeds (from the placement the
    retargeting picks, the plan before its retiming)."""
    cfg = RT.RetargetConfig(retime=False)
    p = RT.retarget(cpu_trajectory(envs.make("turn_off_switch")), cfg)
    m = RT.scene_model(p.task, p.placement)
    q0, _ = ready_hand(m, p.task)
    n = int(np.sum(p.segment == RT.LEAD))
    a = np.arange(1, n + 1)[:, None] / n
    np.testing.assert_allclose(p.ik.q[:n], (1 - a) * q0 + a * p.ik.q[n - 1], atol=1e-12)
    d = mujoco.MjData(m)
    d.qpos[:] = p.ik.q[n // 2]
    mujoco.mj_kinematics(m, d)
    ix = R.robot_index(m)
    np.testing.assert_allclose(p.targets[n // 2][:3, 3], d.site_xpos[ix.grasp_site], atol=1e-12)
    assert p.ik.ok, [str(f) for f in p.ik.failures]
    assert replay(RT.retime_plan(p)).success


def test_the_face_grasped_is_the_one_that_faces_the_front_best_along_the_path():
    """A handle box turned 57 degrees about x (a door opened downwards): alone, its top face
    is the one most aligned with the front (33 degrees off); along the path back to the
    closed state the front face stays within 57 degrees, the top face ends 90 off."""
    front = np.array([0.0, -1.0, 0.0])
    rot = Rotation.from_euler("x", 1.0).as_matrix()  # +z (the top face) tips towards -y
    n, _ = G.outward_normal(rot, front)
    np.testing.assert_allclose(n, rot[:, 2], atol=1e-12)
    path = [Rotation.from_euler("x", a).as_matrix() for a in np.linspace(1.0, 0.0, 11)]
    fronts = np.stack([rot @ r.T @ front for r in path])
    n, i = G.outward_normal(rot, fronts)
    np.testing.assert_allclose(n, -rot[:, 1], atol=1e-12)  # the face that is -y when closed
    assert i == 1


def test_a_door_that_opens_downwards_is_retargeted_from_beside_its_path():
    """close_dishwasher's handle sweeps 58 cm towards the front and 34 cm up: no base in front
    of it reaches both ends (the base would stand where the handle starts, or out of reach of
    where it ends). The planner takes a placement beside the path, facing its middle, and grasps
    the door's front face (the face that faces the front at the closed end), and the friction
    replay succeeds with every target reachable and no arm-scene contact. A placement with
    side 0 is the one in front, facing -n."""
    t = tasks.get("close_dishwasher")
    front = R.placement_for(t, 0.55, 0.5)
    assert front == R.placement_for(t, 0.55, 0.5, side=0.0)
    np.testing.assert_allclose(front.yaw, np.pi / 2, atol=1e-9)  # facing +y, the door
    p = RT.retarget(cpu_trajectory(envs.make("close_dishwasher")))
    assert abs(p.placement.pos[0]) > 0.3  # beside the door (x), not in front of it
    m = RT.scene_model(p.task, p.placement)
    d = mujoco.MjData(m)
    d.qpos[:] = R.ready_qpos(m, p.task)
    H._set_object(m, d, t, np.asarray(t.goal))  # the door closed
    _, rot, _ = G.handle_box(m, d, "handle", np.asarray(t.front))
    door_front = G.outward_normal(rot, np.asarray(t.front))[0]
    closed = p.targets[np.flatnonzero(p.segment == RT.HOLD)[0]][:3, :3]
    np.testing.assert_allclose(closed[:, 2], -door_front, atol=0.05)  # approach into the face
    assert p.ik.ok, [str(f) for f in p.ik.failures]
    r = replay(p)
    assert r.collision is None and r.unreachable == 0 and r.success


def test_a_free_body_the_proxy_slid_is_carried_above_its_path():
    """move_kettle: the proxy's force at the centre of mass slides the kettle over the stove;
    the hand dragging it by the handle on top tipped it 50 degrees and left it 21 cm short.
    The interaction's targets are the recorded path raised by ``carry_lift`` (ramped in and
    out, back on the path at its end), and the friction replay succeeds upright."""
    traj = cpu_trajectory(envs.make("move_kettle"))
    cfg = RT.RetargetConfig()
    p = RT.retarget(traj, cfg)
    lifted = RT.plan(traj, cfg, p.placement, above=True)
    flat = RT.plan(traj, dataclasses.replace(cfg, carry_lift=0.0), p.placement, above=True)
    inter = np.flatnonzero(lifted.segment == RT.INTERACT)
    dz = lifted.targets[inter, 2, 3] - flat.targets[inter, 2, 3]
    np.testing.assert_allclose(dz.max(), cfg.carry_lift, atol=1e-12)
    assert dz[0] < cfg.carry_lift and abs(dz[-1]) < 1e-12 and np.all(dz >= 0)
    np.testing.assert_allclose(lifted.targets[inter][:, :2], flat.targets[inter][:, :2], atol=1e-12)
    r = replay(p)
    assert r.collision is None and r.unreachable == 0 and r.success
    w = r.object_state[-1][3]  # the kettle's quaternion (w, x, y, z): upright at the end
    assert 2 * np.degrees(np.arccos(min(1.0, abs(w)))) < 10
    with pytest.raises(ValueError, match="carry_lift"):
        RT.RetargetConfig(carry_lift=-0.01)


def test_retarget_table_counts_per_task_and_reports_when_the_band_was_reached():
    from ag2jax.eval import robot_table

    def row(task, robot, band):
        r = dict.fromkeys(robot_table.RETARGET_FIELDS, 0)
        r.update(task=task, run="r", proxy_success=1, robot_success=robot, robot_success_weld=1)
        return r | {"band_time_s": band, "time_limit_s": 5.0, "ik_seconds": 0.5, "error": ""}

    rows = [row("open_door", 1, 2.0), row("open_door", 0, 6.0), row("open_door", 0, None)]
    none = row("close_dishwasher", 0, None) | {"robot_success_weld": 0, "ik_seconds": 0}
    none |= {"time_limit_s": None, "error": "no reachable base placement"}
    md = robot_table.retarget_table([*rows, row("pull_drawer", 0, None), none])
    assert "| open_door | 3 | 3/3 | 1/3 | 3/3 | 0/3 | 0 | 4.00 (2/3 runs; 5.00) | 0.500 |" in md
    assert "| pull_drawer | 1 | 1/1 | 0/1 | 1/1 | 0/1 | 0 | never (0/1 runs; 5.00) |" in md
    want = "| close_dishwasher | 1 | 1/1 | 0/1 | 0/1 | 0/1 | 0 | never (0/1 runs; -) | 0.000 |"
    assert want + " no plan: no reachable base placement" in md


def test_arm_hitting_the_scene_fails_the_replay(expert_trajs):
    """The arm collides with the static scene: the expert's plan (slowed down, so the servos
    follow the targets) touches nothing; swept into the cabinet's upper front, the replay
    reports the contact and fails."""
    traj = expert_trajs["pull_drawer"]
    plan = RT.retarget(traj, RT.RetargetConfig(slowdown=4))
    m = RT.scene_model(plan.task, plan.placement)
    assert replay(plan).collision is None
    # the fixed upper drawer front (a world geom: geom_pos is its world position)
    front = m.geom_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "front_top")]
    low = dataclasses.replace(plan, ik=None, targets=plan.targets.copy())
    k = plan.weld_step // 2  # the first half of the approach: into the cabinet's upper front
    low.targets[:k, :3, 3] = front + [0.0, 0.02, 0.0]
    r = replay(RT.solve(low))
    assert r.collision is not None and "@ robot step" in r.collision
    assert not r.success


@pytest.mark.parametrize("name", ["pick_up_kettle", "pull_drawer"])
def test_the_object_is_never_the_static_scene(name):
    """Touching the manipulated object is the grasp, not a collision: none of the object
    body's geoms is static for the replay, also where they sit in frames (the kitchen's
    kettle), while the rest of the scene is."""
    from ag2jax.retarget.collide import geom_roles

    t = tasks.get(name)
    m = RT.scene_model(t, RT.choose_placement(t, from_above=RT.from_above(t, RT.RetargetConfig())))
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, t.object_body)
    robot, static = geom_roles(m)
    mine = np.asarray(m.geom_bodyid) == body
    assert mine.sum() >= 1 and not static[mine].any()
    assert static[~mine].any()  # the rest of the scene is


def test_replay_without_interaction_fails(expert_trajs):
    """A proxy trajectory whose object never moves gives a robot that does not succeed."""
    traj = expert_trajs["pull_drawer"]
    k = traj.switch_step
    frozen = ProxyTrajectory(
        **{
            **traj.__dict__,
            "object_qpos": np.repeat(traj.object_qpos[:1], len(traj.phase), 0),
            "object_pos": np.repeat(traj.object_pos[:1], len(traj.phase), 0),
            "object_quat": np.repeat(traj.object_quat[:1], len(traj.phase), 0),
        }
    )
    assert frozen.switch_step == k
    r = replay(RT.retarget(frozen))
    assert r.grasped and not r.success


def test_trajectory_roundtrip_and_cli(expert_trajs, tmp_path):
    traj = expert_trajs["pull_drawer"]
    traj.save(tmp_path)
    back = ProxyTrajectory.load(tmp_path)
    assert back.task == "pull_drawer" and np.array_equal(back.proxy_pos, traj.proxy_pos)
    never = ProxyTrajectory(**{**traj.__dict__, "phase": np.zeros_like(traj.phase)})
    with pytest.raises(ValueError, match="never attaches"):
        RT.plan(never)
    from ag2jax.cli import main

    assert main(["retarget", str(tmp_path), "--no-video", "--slowdown", "4"]) == 0
    res = json.loads((tmp_path / "retarget" / "result.json").read_text())
    assert res["robot_success"] and res["proxy_success"] and res["unreachable"] == []
    assert res["slowdown"] == 4 and res["grasp_mode"] == "friction" and res["collision"] is None
    assert main(["retarget", str(tmp_path), "--no-video", "--slowdown", "0"]) == 2
    z = np.load(tmp_path / "retarget" / "joints.npz")
    assert z["joints"].shape[1] == 9
    assert main(["retarget", str(tmp_path / "missing")]) == 2


@pytest.mark.slow
def test_franka_env_jits_on_cpu_with_two_envs():
    from ag2jax.envs.franka import FrankaEnv

    env = FrankaEnv("pull_drawer")
    m = env.mj_model
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert all(m.geom_type[g] in _PRIMS for g in colliding) and m.nmesh == 0
    reset, step = jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))
    s = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    assert s.obs.shape == (2, env.observation_size)
    a = jnp.zeros((2, env.action_size)).at[1, 0].set(1.0)
    for _ in range(3):
        s = step(s, a)
    q = np.asarray(s.pipeline_state.qpos[:, env.ix.arm_qadr[0]])
    assert abs(q[0]) < 1e-3 and q[1] > 0.05  # joint 1 follows its delta target
    assert np.isfinite(np.asarray(s.obs)).all()
    assert set(s.info) >= {"step", "phase", "attach_idx", "success", "truncation"}
    assert set(s.metrics) == {"success", "progress", "phase", "nan_reset"}
    assert env.renderer().cfg.show_agent is False


@pytest.mark.parametrize(
    "name",
    ["open_slide_cabinet", "close_slide_cabinet", "open_hinge_cabinet", "close_hinge_cabinet"],
)
def test_franka_env_loads_a_cylinder_handle_the_pads_would_pair_with(name):
    """The kitchen cabinets' handles are colliding cylinders: against the Panda's box pads MJX
    has no collision function, so the native-Franka scene refused to load in MJX (w/o
    Act.Repr. could not run on 4 kitchen tasks). The handle keeps its look and mass and
    collides as a hidden capsule of its radius and length; the grasp width is its diameter."""
    from mujoco import mjx

    from ag2jax.envs.franka import FrankaEnv
    from ag2jax.scenes.builder import COLLIDER_GROUP

    env = FrankaEnv(name)
    m = env.mj_model
    mjx.put_model(m, impl="jax")
    h = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle")
    c = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "handle_capsule")
    assert m.geom_type[h] == mujoco.mjtGeom.mjGEOM_CYLINDER and c >= 0
    assert m.geom_contype[h] == m.geom_conaffinity[h] == 0 and m.geom_conaffinity[c] > 0
    assert m.geom_type[c] == mujoco.mjtGeom.mjGEOM_CAPSULE and m.geom_group[c] == COLLIDER_GROUP
    r, hh = m.geom_size[h][:2]
    assert np.allclose(m.geom_size[c][:2], [r, hh - r]) and m.geom_bodyid[c] == m.geom_bodyid[h]
    assert np.allclose(m.geom_pos[c], m.geom_pos[h]) and np.allclose(m.geom_quat[c], m.geom_quat[h])
    sc = RT.scene_model(name, RT.choose_placement(name))  # the C replay scene: no capsule added
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    assert np.isclose(
        m.body_mass[b], sc.body_mass[mujoco.mj_name2id(sc, mujoco.mjtObj.mjOBJ_BODY, "object")]
    )
    assert env._handle_width == pytest.approx(2 * r)


@pytest.mark.slow
def test_franka_env_grasps_and_opens_the_drawer_with_joint_delta_actions(retargeted):
    """The native-robot env ("w/o Act.Repr.") can do the task physically: the retargeted
    scripted plan, fed as joint-delta actions (every third plan step = one env step) through
    ``FrankaEnv``'s MJX step, closes the fingers on the handle (jaw at the handle's width, not
    shut) and pulls the drawer into its band by friction. With the finger-base pads alone
    (``finger_capsules=False``) the fingers close on nothing and the drawer stays shut."""
    from ag2jax.envs.franka import FrankaEnv, FrankaEnvConfig

    p, _ = retargeted("pull_drawer")
    task = tasks.get("pull_drawer")
    k = round(task.control_dt / p.dt)
    q = p.joints[::k]

    def drive(cfg):
        env = FrankaEnv(task, cfg)
        lo, hi, dmax = np.asarray(env._lo), np.asarray(env._hi), cfg.max_joint_delta
        tgt, acts = np.asarray(R.READY_Q, np.float64), []
        for qi in q[1:]:  # the env's own target update: u <- clip(u + dmax a)
            a = np.clip((qi[:7] - tgt) / dmax, -1, 1)
            tgt = np.clip(tgt + dmax * a, lo, hi)
            acts.append([*a, 1 - (qi[7] + qi[8]) / (R.GRIPPER_MAX_WIDTH / 2)])

        def body(s, a):
            s = env.step(s, a)
            return s, env._width(s.pipeline_state)

        acts = jnp.asarray(np.clip(np.asarray(acts, np.float32), -1, 1))
        s, width = jax.jit(lambda a: jax.lax.scan(body, env.reset(jax.random.PRNGKey(0)), a))(acts)
        return s, np.asarray(width), env._handle_width

    s, width, handle = drive(FrankaEnvConfig(placement=p.placement))
    assert float(s.metrics["success"]) == 1.0, "the native robot did not open the drawer"
    assert abs(width[-1] - handle) < 0.004, (width[-1], handle)  # closed on the handle
    s, width, _ = drive(FrankaEnvConfig(placement=p.placement, finger_capsules=False))
    assert float(s.metrics["success"]) == 0.0 and width[-1] < 0.005


def test_after_train_hook_saves_trajectory_and_skips_unattached(tmp_path):
    """A policy that never attaches (do-nothing, on the MuJoCo-C replay of the env step): the
    trajectory is saved, retargeting reports why not."""
    from ag2jax.retarget.hooks import after_train

    idle = cpu_trajectory(envs.make("pull_drawer"), use_expert=False)
    assert len(idle.phase) == tasks.get("pull_drawer").episode_length + 1
    res = after_train(tmp_path, idle, retarget=True, video=False, log=lambda m: None)
    traj = ProxyTrajectory.load(tmp_path)
    assert np.array_equal(traj.proxy_pos, idle.proxy_pos)  # saved whole
    assert traj.switch_step is None and not traj.proxy_success
    assert res["robot_success"] is False and "never attaches" in res["error"]


def test_unreachable_targets_fail_the_replay():
    """A GPU-trained pull_drawer policy of an earlier proxy (seed 1; it reaches the handle in
    10 control steps; tests/data, written by `ag2jax train` on an H100), slowed down 4x, from
    a base 1.2 m in front of the drawer: the IK targets are beyond the Panda's reach, so that
    replay is a failure, as the paper counts it, and `retarget` picks a base that reaches all.
    (The planner's first base in front had 9 targets 5-6 mm off while the IK's posture pull
    held them: reached since the pose task alone solves such a target again.)"""
    import pathlib
    import shutil
    import tempfile

    src = pathlib.Path(__file__).parent / "data" / "pull_drawer_gpu_policy_s1.npz"
    with tempfile.TemporaryDirectory() as d:
        shutil.copy(src, pathlib.Path(d) / "proxy_trajectory.npz")
        traj = ProxyTrajectory.load(d)
    assert traj.proxy_success and traj.switch_step <= 12
    assert RT.RetargetConfig().slowdown == 1  # real time unless asked
    cfg = RT.RetargetConfig(slowdown=4)
    far = R.placement_for(RT.as_task(traj.task), reach=1.2, drop=0.4)
    p = RT.retime_plan(RT.solve(RT.plan(traj, cfg, far)))
    r = replay(p)
    assert r.unreachable == len(p.ik.failures) > 0 and not r.success
    p = RT.retarget(traj, cfg)
    assert p.placement != far and p.ik.ok and replay(p).success
    with pytest.raises(ValueError, match="slowdown"):
        RT.RetargetConfig(slowdown=0)


def test_only_unreachable_targets_before_the_success_fail_the_replay(retargeted):
    """Like a collision, an unreachable target after the latched success does not count; one
    before it fails the replay."""
    p, r = retargeted("pull_drawer")
    assert r.success and r.band_time is not None
    k = int(round(r.band_time / p.dt)) - 1  # the step at which the object entered its band
    late = dataclasses.replace(p.ik, failures=[IK.UnreachableTarget(k + 5, 0.1, 0.0)])
    r_late = replay(dataclasses.replace(p, ik=late))
    assert r_late.success and r_late.unreachable == 0
    early = dataclasses.replace(p.ik, failures=[IK.UnreachableTarget(k - 5, 0.1, 0.0)])
    r_early = replay(dataclasses.replace(p, ik=early))
    assert not r_early.success and r_early.task_success and r_early.unreachable == 1


def test_retarget_modules_do_not_import_the_training_api():
    """ag2jax.api imports the retarget hooks; retargeting itself must not import ag2jax.api
    (it was a cycle: api -> retarget.hooks -> retarget.cli -> api)."""
    import subprocess
    import sys

    code = (
        "import sys, ag2jax.retarget.run, ag2jax.retarget.hooks, ag2jax.cli.retarget; "
        "sys.exit('ag2jax.api' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_robot_video_renders_a_scene_mjx_cannot_collide_and_keeps_the_replay_model(tmp_path):
    """turn_left_faucet's replay scene pairs a cylinder with a box, which MJX refuses in
    `put_model`: the robot video (kinematics only) renders it all the same, from a copy, so
    the cached replay model keeps its collision bits (the H200 table of 2026-12-24 died here
    on open_slide_cabinet)."""
    import types

    from mujoco import mjx

    from ag2jax.data.decode import read_video
    from ag2jax.retarget.run import render_video

    t = tasks.get("turn_left_faucet")
    pl = RT.choose_placement(t.name)
    m = RT.scene_model(t, pl)
    with pytest.raises(NotImplementedError, match="collisions not implemented"):
        mjx.put_model(m, impl="jax")
    bits = m.geom_contype.copy()
    q = R.ready_qpos(m, t)
    path = render_video(
        types.SimpleNamespace(task=t, placement=pl),
        np.stack([q, q]),
        tmp_path / "robot.mp4",
        camera="front",
        size=8,
    )
    assert read_video(path)[0].shape[:3] == (2, 8, 8)
    assert RT.scene_model(t, pl) is m and np.array_equal(m.geom_contype, bits) and bits.any()
