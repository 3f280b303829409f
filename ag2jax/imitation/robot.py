"""The native Franka env as the imitation experiments see it: one robot camera, proprioception,
perturbed starts, batched steps.

* Env: ``FrankaEnv`` with joint-delta actions (8-D) on the task with ``episode_length`` set
  to the imitation horizon, its base at the placement the nominal plan was solved for.
* Camera: the task's ``front`` camera, rendered twice per step: ``visible`` (the robot drawn:
  the policy's frame) and ``removed`` (the robot left out, our analog of agent removal, for
  encoders pretrained on agent-removed frames). The goal image is the object at its goal with
  the robot left out (as every goal image of the project).
* Proprioception (18): arm joints q [7], the commanded joint targets u [7], the jaw width [1]
  and the grasp-site position [3]. The object's state is never part of it.
* Start: the arm at q_ready + dq_0 (per episode), targets and servos at the same pose.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from ag2jax.envs.base import start_data
from ag2jax.envs.franka import FrankaEnv, FrankaEnvConfig
from ag2jax.render.goal import render_goal
from ag2jax.render.raycast import RenderConfig
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig

CAMERA = "front"
PROPRIO_SIZE = 18


class ImitationRobot:
    """``FrankaEnv`` + the two renderers of the module docstring, for one task."""

    def __init__(
        self, task: TaskConfig, placement: R.RobotPlacement, horizon: int, image_size: int
    ):
        self.task = dataclasses.replace(task, episode_length=horizon)
        self.horizon = horizon
        self.env = FrankaEnv(self.task, FrankaEnvConfig("joint_delta", placement=placement))
        self.max_delta = self.env.config.max_joint_delta
        rc = RenderConfig(image_size, image_size)
        self.visible = self.env.renderer(dataclasses.replace(rc, show_agent=True))
        self.removed = self.env.renderer(rc)
        self.camera = self.task.camera(CAMERA)
        self.goal_rgb = render_goal(self.env, CAMERA, rc)

    def proprio(self, d: mjx.Data, info: dict[str, jax.Array]) -> jax.Array:
        """[18] (module docstring) for one env."""
        ix = self.env.ix
        width = d.qpos[ix.finger_qadr[0]] + d.qpos[ix.finger_qadr[1]]
        return jnp.concatenate(
            [d.qpos[ix.arm_qadr], info["target"], width[None], self.env.proxy_pos(d)]
        ).astype(jnp.float32)

    def frames(self, d: mjx.Data) -> tuple[jax.Array, jax.Array]:
        """(visible, removed) uint8 [H, W, 3] frames of one env."""
        return (
            self.visible.render(d, self.camera).rgb,
            self.removed.render(d, self.camera).rgb,
        )

    def starts(self, dq0: np.ndarray) -> State:
        """Batched start states [N] with the arm at q_ready + dq0[i] (numpy [N, 7])."""
        env, ix = self.env, self.env.ix
        m = env.mj_model
        base = env.reset(jax.random.PRNGKey(0))
        lo, hi = m.jnt_range[_arm_joints(env)].T
        datas, targets = [], []
        for dq in np.atleast_2d(dq0):
            q = np.clip(R.READY_Q + dq, lo, hi)
            qpos = np.array(env.tm.qpos0)
            qpos[ix.arm_qadr] = q
            ctrl = np.asarray(env._data0.ctrl).copy()
            ctrl[ix.arm_act] = q
            datas.append(start_data(m, qpos, ctrl))
            targets.append(q.astype(np.float32))
        d = jax.tree.map(lambda *x: jnp.stack(x), *datas)
        n = len(datas)
        s = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), base)
        info = {**s.info, "target": jnp.asarray(np.stack(targets))}
        return s.replace(pipeline_state=d, info=info)

    @functools.cached_property
    def step(self) -> Callable[[State, jax.Array], State]:
        """The jitted batched env step ``(states [N], actions [N, 8]) -> states``."""
        return jax.jit(jax.vmap(self.env.step))

    @functools.cached_property
    def observe(self) -> Callable[[State], tuple[jax.Array, ...]]:
        """The jitted batched observation ``states [N] -> (proprio [N, 18], visible frames,
        removed frames [N, H, W, 3])``."""

        def one(d, info):
            return (self.proprio(d, info), *self.frames(d))

        return jax.jit(lambda s: jax.vmap(one)(s.pipeline_state, s.info))


def _arm_joints(env: FrankaEnv) -> np.ndarray:
    """Joint ids of the 7 arm joints (in qpos order)."""
    m = env.mj_model
    return np.asarray([int(np.flatnonzero(m.jnt_qposadr == a)[0]) for a in env.ix.arm_qadr])
