"""The Franka Panda of gymnasium-robotics' FrankaKitchen assets, added to a task scene.

The MJCF (``kitchen_franka/franka_assets``, Apache-2.0) is loaded from the installed
``gymnasium_robotics`` package, never downloaded. Its mesh colliders are replaced by
primitives derived automatically from each mesh's vertices in the link frame:

    v_b = R_g v_m + p_g                        (mesh vertices in the body frame)
    lo, hi = min v_b, max v_b;  e = hi - lo;   a = argmax e
    capsule along axis a through the box centre, radius r = max(e_b, e_c) / 2 over the
    other two axes, segment half-length max(e_a / 2 - r, 0); a box (half e / 2) when the
    extents are nearly equal (max e / min e < BOX_RATIO).

Meshes stay visual only (contype = conaffinity = 0, group ``VISUAL_GROUP``) and are optional
(``visual_meshes=False`` gives the primitive-only model used by MJX and the ray renderer).
The finger servos press with the Hand's rated force (``GRIP_FORCE``, ``FINGER_KP``).
Colliders live in ``AGENT_GROUP`` so task cameras leave the robot out unless asked.
Contacts are minimal: only the hand and finger primitives (contype ``GRASP_BIT``) touch the
task's ``handle`` geom (conaffinity ``GRASP_BIT``).

Joint convention: the standard Panda ready pose (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4) in this
model's joint offsets (its link 6 / link 7 frames are rotated by pi/2 and pi/4) is
``READY_Q`` = (0, -pi/4, 0, -3pi/4, 0, 0, 0): hand pointing down, fingers closing along the
base y axis. A ``grasp`` site sits at the finger-pad centre: z = approach (out of the palm),
y = finger closing axis, x = y cross z.
"""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np

from ag2jax.scenes import builder as B
from ag2jax.scenes import objects as O
from ag2jax.tasks.config import TaskConfig

PREFIX = "robot/"
VISUAL_GROUP = 2
GRASP_BIT = 2
ARM_BIT = 8  # robot colliders vs the scene (``robot_scene_spec(arm_collides=True)``)
BOX_RATIO = 1.35
ARM_JOINTS = tuple(f"{PREFIX}robot:panda0_joint{i}" for i in range(1, 8))
FINGER_JOINTS = (f"{PREFIX}robot:panda0_finger_joint1", f"{PREFIX}robot:panda0_finger_joint2")
HAND_BODY = f"{PREFIX}panda0_link7"
GRASP_SITE = f"{PREFIX}grasp"
READY_Q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, 0.0, 0.0])
GRIPPER_MAX_WIDTH = 0.08  # m, both fingers at 0.04
GRASP_SITE_Z = 0.1654 + 0.058  # m in the link-7 frame: finger base + pad centre
# The kitchen model's joint damping (100 / 10) caps joint speed at forcerange / damping
# (0.87 / 1.2 rad/s) and makes the servos lag by ~0.5 rad; we use lighter values.
_ARM_DAMPING = {f"robot:panda0_joint{i}": (20.0 if i <= 4 else 3.0) for i in range(1, 8)}
HAND_BODIES = ("panda0_link7", "panda0_leftfinger", "panda0_rightfinger")
# The Franka Hand grasps with up to 70 N of continuous force, the model's finger forcerange. The
# kitchen model's finger kp 500 presses a 2.4 cm handle closed to width 0 with 500 x 0.012 = 6 N
# per finger, and the friction grasp slips. FINGER_KP reaches the 70 N limit once a finger is
# 1 cm from its target: F = min(FINGER_KP (q* - q), GRIP_FORCE).
GRIP_FORCE = 70.0  # N
FINGER_KP = GRIP_FORCE / 0.01
# Franka's joint speed limits (rad/s, datasheet): the retargeted path is retimed to them.
JOINT_SPEED = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
FINGER_ACTUATORS = ("r_gripper_finger_joint", "l_gripper_finger_joint")


def franka_asset_dir() -> str:
    """``.../gymnasium_robotics/envs/assets/kitchen_franka/franka_assets`` (must exist), found
    without importing the package (`ag2jax.scenes.kitchen.kitchen_asset_dir`)."""
    from ag2jax.scenes.kitchen import kitchen_asset_dir

    path = os.path.join(kitchen_asset_dir(), "franka_assets")
    if not os.path.isfile(os.path.join(path, "chain.xml")):
        raise FileNotFoundError(f"Franka MJCF not found at {path} (gymnasium-robotics 1.4.x)")
    return path


@dataclasses.dataclass(frozen=True)
class RobotPlacement:
    """Base pose of the robot: position (world) and yaw about z (rad); a pedestal below."""

    pos: tuple[float, float, float]
    yaw: float

    @property
    def quat(self) -> np.ndarray:
        return np.array([np.cos(self.yaw / 2), 0.0, 0.0, np.sin(self.yaw / 2)])


def _load_franka(timestep: float) -> mujoco.MjSpec:
    p = franka_asset_dir()
    xml = (
        f'<mujoco><include file="{p}/assets.xml"/><compiler meshdir="{p}/meshes"/>'
        f'<worldbody><include file="{p}/chain.xml"/></worldbody>'
        f'<include file="{p}/actuator.xml"/></mujoco>'
    )
    spec = mujoco.MjSpec.from_string(xml)
    spec.option.timestep = timestep
    spec.nuser_actuator = -1
    for a in spec.actuators:
        a.userdata = []
    return spec


def fit_primitive(verts: np.ndarray) -> tuple[str, np.ndarray, np.ndarray]:
    """``('capsule', fromto[6], radius)`` or ``('box', centre[3], half[3])`` for vertices [N, 3]."""
    if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 4:
        raise ValueError(f"fit_primitive: need [N>=4, 3] vertices, got {verts.shape}")
    lo, hi = verts.min(0), verts.max(0)
    e, c = hi - lo, (hi + lo) / 2
    if e.max() / max(e.min(), 1e-6) < BOX_RATIO:
        return "box", c, np.maximum(e / 2, 1e-3)
    a = int(np.argmax(e))
    r = max(float(np.max(np.delete(e, a))) / 2, 1e-3)
    h = max(e[a] / 2 - r, 1e-4)
    d = np.eye(3)[a] * h
    return "capsule", np.concatenate([c - d, c + d]), np.array([r])


def _mesh_primitives(spec: mujoco.MjSpec) -> dict[str, list[tuple]]:
    """Per body: primitives fitted to its collision meshes (group 3, contype 1), with masses."""
    m = spec.compile()
    out: dict[str, list[tuple]] = {}
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or m.geom_contype[g] == 0:
            continue
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.geom_quat[g])
        vb = v @ rot.reshape(3, 3).T + m.geom_pos[g]
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
        out.setdefault(body, []).append(fit_primitive(vb))
    return out


def franka_spec(timestep: float, visual_meshes: bool = True) -> mujoco.MjSpec:
    """The Panda alone (base ``panda0_link0`` at the origin), primitive colliders only."""
    spec = _load_franka(timestep)
    prims = _mesh_primitives(spec)
    for a in spec.actuators:
        if a.name in FINGER_ACTUATORS:
            a.gainprm[0], a.biasprm[1] = FINGER_KP, -FINGER_KP
            a.forcerange = [-GRIP_FORCE, GRIP_FORCE]
    for j in spec.joints:
        if j.name in _ARM_DAMPING:
            j.damping = [_ARM_DAMPING[j.name], 0.0, 0.0]
            j.armature = 0.1
    for mat in ("white", "dark"):
        spec.add_material(name=mat, rgba=list(B.PALETTE[mat]))
    for body in spec.bodies:
        if body.name == "world":
            continue
        body.gravcomp = 1.0  # ideal gravity compensation, as Franka's controller does
        hand = body.name in HAND_BODIES
        for g in list(body.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_MESH:
                if g.contype or not visual_meshes:
                    spec.delete(g)
                else:
                    g.group = VISUAL_GROUP
                    g.contype = g.conaffinity = 0
            else:  # the finger pads: primitives already
                g.group = B.AGENT_GROUP
                g.contype, g.conaffinity = GRASP_BIT, 0
                g.material = "dark"
        for i, (kind, a, b) in enumerate(prims.get(body.name, [])):
            if kind == "capsule":
                g = body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=list(a), size=[float(b[0]), 0, 0]
                )
            else:
                g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(a), size=list(b))
            g.name = f"{body.name}_col{i}"
            g.group = B.AGENT_GROUP
            g.contype, g.conaffinity = (GRASP_BIT, 0) if hand else (0, 0)
            g.material = "white"
            g.mass = 0.5
    used = {g.meshname for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)  # collision meshes (replaced) and, without visuals, all
    hand = spec.body("panda0_link7")
    hand.add_site(
        name="grasp",
        pos=[0, 0, GRASP_SITE_Z],
        quat=[np.cos(-np.pi / 8), 0, 0, np.sin(-np.pi / 8)],
        size=[0.01, 0, 0],
    )
    return spec


def placement_for(
    task: TaskConfig, reach: float = 0.55, drop: float = 0.4, side: float = 0.0
) -> RobotPlacement:
    """Base pose computed from the task's attach-point motion (not typed per task).

    With c0, c1 the main attach point at the task's init and goal states, n0, n1 the handle's
    outward normal there (`ag2jax.retarget.grasp.outward_normal`), m = (c0 + c1)/2,
    n = normalise(horizontal(n0 + n1)) and t = z x n:
    base_xy = m + reach * n + side * t, base_z = m_z - drop, facing m (for side = 0: facing -n).
    A side placement stands beside a handle whose path sweeps towards the front (a door that
    opens downwards), where no base in front reaches both ends.
    """
    from ag2jax.retarget.grasp import handle_frames_at

    (c0, n0), (c1, n1) = handle_frames_at(task, task.init), handle_frames_at(task, task.goal)
    n = n0 + n1
    n[2] = 0.0
    if np.linalg.norm(n) < 1e-6:
        raise ValueError(f"task {task.name!r}: handle normal is vertical; no base placement")
    n /= np.linalg.norm(n)
    mid = (c0 + c1) / 2
    base = mid + reach * n + side * np.array([-n[1], n[0], 0.0])
    base[2] = mid[2] - drop
    if base[2] < 0.0:
        raise ValueError(f"task {task.name!r}: base would be below the floor ({base[2]:.2f} m)")
    facing = mid - base if side else -n
    return RobotPlacement(tuple(float(x) for x in base), float(np.arctan2(facing[1], facing[0])))


def robot_scene_spec(
    task: TaskConfig,
    placement: RobotPlacement | None = None,
    visual_meshes: bool = True,
    timestep: float = 0.002,
    arm_collides: bool = False,
) -> mujoco.MjSpec:
    """Floor + the task's object family + the Panda on a pedestal (no proxy).

    The ``handle`` geom gets conaffinity ``GRASP_BIT`` so fingers and hand can touch it.
    ``arm_collides``: every robot collider also touches every static scene geom (contype /
    conaffinity ``ARM_BIT``; not the object body, touched through the grasp), so the arm is
    stopped by walls, carcasses and tables as a real arm is (the retargeting replay);
    otherwise nothing else of the robot collides (the MJX native-Franka env, where each
    pair costs every step). A weld ``grasp_weld`` (hand <->
    object, inactive) is available for `ag2jax.retarget.replay`.
    """
    placement = placement or placement_for(task)
    spec = B.new_spec(timestep, f"{task.name}_franka")
    spec.option.iterations = 50
    spec.option.ls_iterations = 20
    B.floor(spec)
    O.build_family(spec, task.family, task.params)
    handle = spec.geom("handle")
    if handle is None:
        raise ValueError(f"task {task.name!r}: the object family has no 'handle' geom")
    handle.conaffinity = handle.conaffinity | GRASP_BIT
    if arm_collides:  # the static scene; the object itself is touched through the grasp
        for g in spec.geoms:
            g.conaffinity = g.conaffinity | ARM_BIT
        # all of the object's geoms: a kitchen part's sit in frames (``body.geoms`` is empty)
        for g in spec.body(task.object_body).find_all(mujoco.mjtObj.mjOBJ_GEOM):
            g.conaffinity = g.conaffinity & ~ARM_BIT
    bx, by, bz = placement.pos
    ped = spec.worldbody.add_body(name="pedestal", pos=[bx, by, bz / 2])
    B.box(
        ped, "pedestal", (0, 0, 0), (0.12, 0.12, max(bz / 2, 0.01)), "dark", group=B.AGENT_GROUP
    )  # part of the agent: hidden from agent-agnostic renders
    frame = spec.worldbody.add_frame(pos=list(placement.pos), quat=list(placement.quat))
    frame.attach_body(franka_spec(timestep, visual_meshes).body("panda0_link0"), PREFIX, "")
    if arm_collides:
        for body in spec.bodies:
            for g in body.geoms if body.name.startswith(PREFIX) else ():
                if g.group == B.AGENT_GROUP:  # colliders (visual meshes are VISUAL_GROUP)
                    g.contype = g.contype | ARM_BIT
    spec.add_equality(
        name="grasp_weld",
        type=mujoco.mjtEq.mjEQ_WELD,
        name1=HAND_BODY,
        name2=task.object_body,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        active=False,
    )
    return spec


@dataclasses.dataclass(frozen=True)
class RobotIndex:
    """qpos / ctrl indices of the robot in a compiled robot scene."""

    arm_qadr: np.ndarray  # [7]
    arm_dadr: np.ndarray  # [7]
    finger_qadr: np.ndarray  # [2]
    arm_act: np.ndarray  # [7]
    finger_act: np.ndarray  # [2]
    grasp_site: int
    hand_body: int
    weld: int


def robot_index(m: mujoco.MjModel) -> RobotIndex:
    def jid(n):
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
        if i < 0:
            raise ValueError(f"joint {n!r} not in the model")
        return i

    arm = [jid(n) for n in ARM_JOINTS]
    fing = [jid(n) for n in FINGER_JOINTS]
    act_of = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)}
    return RobotIndex(
        arm_qadr=m.jnt_qposadr[arm].copy(),
        arm_dadr=m.jnt_dofadr[arm].copy(),
        finger_qadr=m.jnt_qposadr[fing].copy(),
        arm_act=np.array([act_of[j] for j in arm]),
        finger_act=np.array([act_of[j] for j in fing]),
        grasp_site=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRASP_SITE),
        hand_body=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HAND_BODY),
        weld=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "grasp_weld"),
    )


def ready_qpos(m: mujoco.MjModel, task: TaskConfig, width: float = GRIPPER_MAX_WIDTH) -> np.ndarray:
    """qpos0 with the arm in ``READY_Q``, gripper at ``width`` and the object at its init state."""
    ix = robot_index(m)
    q = m.qpos0.copy()
    q[ix.arm_qadr] = READY_Q
    q[ix.finger_qadr] = width / 2
    jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, task.object_joint)
    a = m.jnt_qposadr[jnt]
    if task.kind == "joint":
        q[a] = task.init[0]
    else:
        q[a : a + 3] = task.init
    return q
