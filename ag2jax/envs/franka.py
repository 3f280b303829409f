"""`FrankaEnv`: the native-action ablation ("w/o Act.Repr."), the Panda itself as the agent.

Same interface as `ag2jax.envs.ProxyEnv` (brax ``Env``: ``reset(rng)``, ``step(state, a)``,
``info``/``metrics`` keys, ``RewardFn`` hook, ``object_state``, ``attach_world``,
``proxy_pos`` (here: the grasp site), ``renderer``, ``state_at``, ``tm``), so the visual
reward and PPO run unchanged. One control step = ``substeps`` MJX steps. Actions in [-1, 1]:

- ``joint_delta`` (8): u <- clip(u + dq_max a[:7], ctrlrange) for the arm servos;
- ``ee_delta`` (4): dp = dp_max a[:3] for the grasp site, mapped to joints by damped
  least squares, dq = J^T (J J^T + lambda I)^-1 dp (J: site position Jacobian, arm dofs),
  u = clip(q + dq);
- the last entry sets the gripper: each finger's target (1 - a) / 2 * 0.04 m (a = 1: closed).

The robot is in ``AGENT_GROUP`` (hidden in reward renders). Contacts: only the fingers'
primitives (capsules and the base pad boxes) and the hand's against the ``handle`` (grasp by
friction; no weld). The pads sit 4 cm behind the grasp site, so with them alone
(``finger_capsules=False``) the fingers close on nothing at the site.
``info['phase']`` is 1 while the gripper is closed to less than the handle-sized width
within 3 cm of an attach point (for the oracle reward's reach term).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from ag2jax import tasks as tasks_lib
from ag2jax.envs.base import RewardBuilder, RewardFn, TaskEnv, start_data
from ag2jax.scenes import builder as B
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import TaskModel, compile_task

ACTIONS = ("joint_delta", "ee_delta")


@dataclasses.dataclass(frozen=True)
class FrankaEnvConfig:
    action: str = "joint_delta"
    max_joint_delta: float = 0.05  # rad per control step at |a| = 1
    max_ee_delta: float = 0.02  # m per control step at |a| = 1
    substeps: int = 4
    dls_damping: float = 1e-3
    placement: R.RobotPlacement | None = None  # None: searched (placement.choose_placement)
    attach_hint: bool = False  # privileged: grasp site -> nearest attach point in the obs
    finger_capsules: bool = True  # fingers' capsules collide too (False: only the base pads)

    def __post_init__(self):
        if self.action not in ACTIONS:
            raise ValueError(
                f"FrankaEnvConfig.action {self.action!r} unknown; valid: {list(ACTIONS)}"
            )
        if self.max_joint_delta <= 0 or self.max_ee_delta <= 0 or self.substeps < 1:
            raise ValueError("FrankaEnvConfig: deltas must be > 0 and substeps >= 1")


def franka_model(task: TaskConfig, cfg: FrankaEnvConfig) -> mujoco.MjModel:
    """The primitive-only robot scene for MJX (no weld; ``cfg.finger_capsules``: the fingers'
    capsules collide; a colliding cylinder collides as a capsule, `capsule_colliders`)."""
    from ag2jax.retarget.placement import choose_placement

    pl = cfg.placement or choose_placement(task.name)
    spec = R.robot_scene_spec(
        task, pl, visual_meshes=False, timestep=task.control_dt / cfg.substeps
    )
    spec.option.iterations, spec.option.ls_iterations = 4, 8
    for eq in list(spec.equalities):
        spec.delete(eq)
    for b in spec.bodies:
        if "finger" in b.name and not cfg.finger_capsules:
            for g in b.geoms:
                if g.type != mujoco.mjtGeom.mjGEOM_BOX:
                    g.contype = 0
    B.capsule_colliders(spec)  # a kitchen cabinet's cylinder handle against the pads
    return spec.compile()


class FrankaEnv(TaskEnv):
    def __init__(
        self,
        task: TaskConfig | str,
        config: FrankaEnvConfig = FrankaEnvConfig(),
        reward: RewardFn | RewardBuilder | None = None,
    ):
        self.task = tasks_lib.get(task) if isinstance(task, str) else task
        self.config = config
        m = franka_model(self.task, config)
        self.mj_model = m
        self.ix = R.robot_index(m)
        _, ptm = compile_task(self.task)
        jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, self.task.object_joint)
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.task.object_body)
        self.tm = TaskModel(
            proxy_qadr=-1,
            proxy_dadr=-1,
            object_body=body,
            object_qadr=int(m.jnt_qposadr[jnt]),
            object_dadr=int(m.jnt_dofadr[jnt]),
            object_joint=jnt,
            kind=self.task.kind,
            attach_local=ptm.attach_local,
            qpos0=R.ready_qpos(m, self.task),
        )
        self.mjx_model = mjx.put_model(m, impl="jax")
        ctrl0 = np.zeros(m.nu)
        ctrl0[self.ix.arm_act] = R.READY_Q
        ctrl0[self.ix.finger_act] = R.GRIPPER_MAX_WIDTH / 2
        self._data0 = start_data(m, self.tm.qpos0, ctrl0)
        self._attach_local = jnp.asarray(ptm.attach_local, jnp.float32)
        self._lo = jnp.asarray(m.actuator_ctrlrange[self.ix.arm_act, 0])
        self._hi = jnp.asarray(m.actuator_ctrlrange[self.ix.arm_act, 1])
        hid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, self.task.attach[0].geom)
        box = m.geom_type[hid] == mujoco.mjtGeom.mjGEOM_BOX  # else a round bar: its diameter
        self._handle_width = float(2 * np.min(m.geom_size[hid][: 3 if box else 1]))
        self._install_reward(reward)

    # ----------------------------------------------------------------- brax Env interface
    @property
    def observation_size(self) -> int:
        hint = 3 if self.config.attach_hint else 0
        return 19 + hint + (2 if self.task.kind == "joint" else 13)

    @property
    def action_size(self) -> int:
        return 8 if self.config.action == "joint_delta" else 4

    # ----------------------------------------------------------------- state helpers
    def proxy_pos(self, d: mjx.Data) -> jax.Array:
        """The agent's point: the grasp site (world)."""
        return d.site_xpos[self.ix.grasp_site]

    def _width(self, d):
        return d.qpos[self.ix.finger_qadr[0]] + d.qpos[self.ix.finger_qadr[1]]

    def observation(self, d: mjx.Data, info: dict[str, jax.Array]) -> jax.Array:
        ix = self.ix
        p = self.proxy_pos(d)
        hint = [self.nearest_attach(d) - p] if self.config.attach_hint else []
        return jnp.concatenate(
            [
                d.qpos[ix.arm_qadr],
                d.qvel[ix.arm_dadr],
                self._width(d)[None],
                p,
                *hint,
                self.object_obs(d),
                self.time_feature(info),
            ]
        ).astype(jnp.float32)

    def initial_info(self) -> dict[str, jax.Array]:
        zero = jnp.zeros((), jnp.float32)
        return {
            "step": jnp.zeros((), jnp.int32),
            "target": jnp.asarray(R.READY_Q, jnp.float32),
            "phase": zero,
            "attach_idx": jnp.zeros((), jnp.int32),
            "success": zero,
            "truncation": zero,
        }

    def _arm_target(self, d, info, a):
        if self.config.action == "joint_delta":
            return info["target"] + self.config.max_joint_delta * a[:7]
        dp = self.config.max_ee_delta * a[:3]
        jacp, _ = mjx.jac(self.mjx_model, d, self.proxy_pos(d), self.ix.hand_body)
        J = jacp[self.ix.arm_dadr].T  # [3, 7]
        lam = self.config.dls_damping
        dq = J.T @ jnp.linalg.solve(J @ J.T + lam * jnp.eye(3), dp)
        return d.qpos[self.ix.arm_qadr] + dq

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        d = state.pipeline_state
        a = jnp.clip(action, -1.0, 1.0)
        target = jnp.clip(self._arm_target(d, info, a), self._lo, self._hi).astype(jnp.float32)
        finger = (1.0 - a[-1]) / 2 * (R.GRIPPER_MAX_WIDTH / 2)
        ctrl = d.ctrl.at[self.ix.arm_act].set(target).at[self.ix.finger_act].set(finger)

        d = self._physics(d.replace(ctrl=ctrl), self.config.substeps)

        att = self.attach_world(d)
        dist = jnp.linalg.norm(att - self.proxy_pos(d)[None], axis=-1)
        idx = jnp.argmin(dist)
        phase = ((dist[idx] < 0.03) & (self._width(d) < self._handle_width + 0.004)).astype(
            jnp.float32
        )
        return self._finish(d, info, target=target, phase=phase, attach_idx=idx.astype(jnp.int32))


AGENTS = {"franka": "joint_delta", "franka_ee": "ee_delta"}


def make_agent_env(
    task: TaskConfig | str,
    agent: str = "proxy",
    reward: RewardFn | RewardBuilder | None = None,
    **config: object,
) -> TaskEnv:
    """``agent='proxy'``: ProxyEnv (``config``: ProxyEnvConfig fields); ``'franka'`` /
    ``'franka_ee'``: FrankaEnv with joint / end-effector delta actions."""
    if agent == "proxy":
        from ag2jax.envs.proxy_env import make

        return make(task, reward=reward, **config)
    if agent in AGENTS:
        return FrankaEnv(task, FrankaEnvConfig(action=AGENTS[agent], **config), reward)
    raise ValueError(f"unknown agent {agent!r}; valid: proxy, {', '.join(AGENTS)}")
