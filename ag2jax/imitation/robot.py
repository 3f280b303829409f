"""The native Franka env as the imitation experiments see it: one robot camera, proprioception,
perturbed starts, batched steps.

* Env: ``FrankaEnv`` with joint-delta actions (8-D) on the task with ``episode_length`` set
  to the imitation horizon, its base at the placement the nominal plan was solved for (the
  fingers' capsules collide, as in every FrankaEnv).
* Camera: the task's ``front`` camera, rendered twice per step: ``visible`` (the robot drawn:
  the policy's frame) and ``removed`` (the robot left out, our analog of agent removal, for
  encoders pretrained on agent-removed frames). The goal image is the object at its goal with
  the robot left out (as every goal image of the project).
* Proprioception (18): arm joints q [7], the commanded joint targets u [7], the jaw width [1]
  and the grasp-site position [3]. The object's state is never part of it.
* Start: the arm at q_ready + dq_0 (per episode), targets and servos at the same pose.
* Batches: on CPU the N envs of a batch are stepped and observed one after another by one
  jitted single-env program, so one compilation serves every batch size: XLA's CPU code for
  the batched MJX step is far slower (measured, push_drawer, 3 envs, random actions: 6.8 ms
  per env-step one after another, 125 ms vmapped, 54 ms in a ``lax.map``; first call 45,
  66, 56 CPU-s). Elsewhere the batch is vmapped.
  :func:`robot_for` shares one robot (and its compilations) between a task's demonstrations
  and evaluations.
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
from ag2jax.render.raycast import RenderConfig
from ag2jax.scenes import panda as R
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import goal_qpos

CAMERA = "front"
PROPRIO_SIZE = 18


class ImitationRobot:
    """``FrankaEnv`` + the two renderers of the module docstring, for one task."""

    def __init__(
        self, task: TaskConfig, placement: R.RobotPlacement, horizon: int, image_size: int
    ):
        self.task = dataclasses.replace(task, episode_length=horizon)
        self.horizon = horizon
        cfg = FrankaEnvConfig("joint_delta", placement=placement)
        self.env = FrankaEnv(self.task, cfg)
        self.max_delta = self.env.config.max_joint_delta
        self.render_config = RenderConfig(image_size, image_size)
        self.visible = self.env.renderer(dataclasses.replace(self.render_config, show_agent=True))
        self.removed = self.env.renderer(self.render_config)
        self.camera = self.task.camera(CAMERA)

    @functools.cached_property
    def goal_rgb(self) -> np.ndarray:
        """uint8 [H, W, 3]: `render_goal`'s image (the object at its goal state, the robot
        left out, the same camera and RenderConfig), drawn by the observation's ``removed``
        renderer so that it needs no compiled program of its own (~5 s on CPU)."""
        d = self.env.state_at(goal_qpos(self.env.task, self.env.tm))
        s = self.starts(np.zeros((1, 7)))
        one = jax.tree.map(lambda x: np.asarray(x)[None], d)
        s = s.replace(pipeline_state=jax.device_put(one, self._sharding))
        return np.asarray(self.observe(s)[2][0])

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

    @functools.cached_property
    def _reset(self) -> State:
        return self.env.reset(jax.random.PRNGKey(0))

    @property
    def _sharding(self) -> jax.sharding.Sharding:
        return jax.tree.leaves(self._reset)[0].sharding

    def starts(self, dq0: np.ndarray) -> State:
        """Batched start states [N] with the arm at q_ready + dq0[i] (numpy [N, 7])."""
        env, ix = self.env, self.env.ix
        m = env.mj_model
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
        n = len(datas)
        # Stacked in numpy (eager jnp ops compile once per shape: ~3 s per batch size), then
        # put on the device at once, every leaf committed like the step's outputs (a mix of
        # committed and uncommitted leaves is another jit signature: measured, the first
        # step's output retraced and recompiled the vmapped step, ~40 s on CPU).
        d = jax.tree.map(lambda *x: np.stack([np.asarray(v) for v in x]), *datas)
        s = jax.tree.map(lambda x: np.broadcast_to(np.asarray(x), (n, *np.shape(x))), self._reset)
        s = s.replace(pipeline_state=d, info={**s.info, "target": np.stack(targets)})
        return jax.device_put(s, self._sharding)

    @functools.cached_property
    def step(self) -> Callable[[State, jax.Array], State]:
        """The batched env step ``(states [N], actions [N, 8]) -> states`` (module docstring)."""
        return _batched(self.env.step)

    @functools.cached_property
    def observe(self) -> Callable[[State], tuple[jax.Array, ...]]:
        """The batched observation ``states [N] -> (proprio [N, 18], visible frames,
        removed frames [N, H, W, 3])``."""

        def one(s: State) -> tuple[jax.Array, ...]:
            return (self.proprio(s.pipeline_state, s.info), *self.frames(s.pipeline_state))

        return _batched(one)


@functools.lru_cache(maxsize=4)
def robot_for(
    task: TaskConfig, placement: R.RobotPlacement, horizon: int, image_size: int
) -> ImitationRobot:
    """One shared :class:`ImitationRobot` per (task, placement, horizon, image size)."""
    return ImitationRobot(task, placement, horizon, image_size)


def _batched(fn: Callable) -> Callable:
    """``fn`` of one env over the leading axis of its arguments: vmapped, or on CPU one env
    after another through one jitted ``fn`` (module docstring)."""
    if jax.default_backend() != "cpu":
        return jax.jit(jax.vmap(fn))
    one = jax.jit(fn)
    take = jax.jit(lambda tree, i: jax.tree.map(lambda x: x[i], tree))
    stack = jax.jit(lambda *outs: jax.tree.map(lambda *x: jnp.stack(x), *outs))

    def run(*args):
        n = len(jax.tree.leaves(args[0])[0])
        return stack(*(one(*take(args, i)) for i in range(n)))

    return run


def _arm_joints(env: FrankaEnv) -> np.ndarray:
    """Joint ids of the 7 arm joints (in qpos order)."""
    m = env.mj_model
    return np.asarray([int(np.flatnonzero(m.jnt_qposadr == a)[0]) for a in env.ix.arm_qadr])
