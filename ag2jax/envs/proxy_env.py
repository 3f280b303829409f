"""The proxy-agent environment (MJX): Ag2Manip's agent-agnostic action representation.

One control step (``control_dt`` = 1/60 s, ``substeps`` physics steps), action a in [-1, 1]^7
(clipped), as in Ag2Manip's code:

- exploration (phase 0): the PD target moves, ``target <- clip(target + v dt a[0:3], workspace)``;
  the sphere follows through its position servos and collides with the scene (it stops at a
  closed door and can push things). If the sphere ends the step within ``interact_radius``
  of one of the object's attach points, it attaches to the nearest one (phase 1, for the
  rest of the episode).
- interaction (phase 1): the action is a force on the attached body at its centre of mass
  (``xfrc_applied``), ``F = f_max sigmoid(a[6]) a[3:6] / |a[3:6]|``: one rule for every task
  (``f_max`` = ``max_force``). The sphere is parked ``PARK_HEIGHT`` above the workspace, out
  of the scene (Ag2Manip's code moves it away the same way), so it never touches the object
  it pushes; ``info['target']`` is then the attach point.

State is a Brax ``State``; ``info`` holds ``step``, ``target``, ``phase``, ``attach_idx``,
``success`` (latched), ``truncation`` (1 at the horizon or after a NaN reset) and the reward
function's own entries. Observation (float32), in order, as Ag2Manip's code gives it
(positions and velocities of the proxy and the object, the attached flag, the step counter):

    proxy position (3), proxy velocity (3), [nearest attach point - proxy (3), only with
    ``attach_hint``], phase (1), object state: joint q, q_dot (2) | free body position (3),
    quaternion (4), linear and angular velocity (6), time t/T in [0, 1] (1).

``attach_hint=True`` adds the vector to the nearest attach point: privileged (neither the
paper nor its code gives it), a labelled option only.

``end_lost_object=True`` ends the episode (a termination, not a truncation) once a free
object's position leaves the proxy's workspace grown by ``LOST_MARGIN`` on every side: one
rule for every free-body task, a labelled option (not in the code as released). Why: a
visual reward of image distance scores an object thrown out of view above the object at its
start (its start blob is gone from the difference), and the code's push of at least 134 N
throws a free body at 1.1-2.5 m/s per control step.

A NaN in the physics resets that env to its start state (reward 0, done, counted in
``metrics['nan_reset']``) so it never spreads through the batch.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx

from ag2jax import tasks as tasks_lib
from ag2jax.envs.base import RewardBuilder, RewardFn, TaskEnv, start_data
from ag2jax.tasks.config import TaskConfig
from ag2jax.tasks.model import ProxyGains, compile_task

PARK_HEIGHT = 5.0  # m above the workspace top: where the sphere waits while attached
LOST_MARGIN = 0.3  # m beyond the workspace at which ``end_lost_object`` calls a free object lost


@dataclasses.dataclass(frozen=True)
class ProxyEnvConfig:
    """Settings of the proxy agent, the same for every task."""

    # the paper's text; Ag2Manip's code (which produced its results) uses 0.2 m, and so do
    # the training profiles (experiments/defaults.json)
    interact_radius: float = 0.10
    # m/s of the PD target at |a| = 1. The code's target += 20 dt a (20 m/s) throws the
    # sphere through a closed 2.4 cm door in MJX (tests/test_env.py; README, Fidelity).
    max_speed: float = 1.5
    max_force: float = 500.0  # N at sigmoid(a[6]) = 1 (the code's 500 N)
    gains: ProxyGains = ProxyGains()
    attach_hint: bool = False  # privileged: the vector to the nearest attach point in the obs
    end_lost_object: bool = False  # a free object leaving the grown workspace ends the episode

    def __post_init__(self):
        if self.interact_radius <= 0 or self.max_speed <= 0 or self.max_force <= 0:
            raise ValueError("ProxyEnvConfig: interact_radius, max_speed and max_force must be > 0")


class ProxyEnv(TaskEnv):
    """A functional MJX env: ``reset(rng) -> State``, ``step(state, action) -> State``."""

    def __init__(
        self,
        task: TaskConfig | str,
        config: ProxyEnvConfig = ProxyEnvConfig(),
        reward: RewardFn | RewardBuilder | None = None,
    ):
        self.task = tasks_lib.get(task) if isinstance(task, str) else task
        self.config = config
        self.mj_model, self.tm = compile_task(self.task, config.gains)
        self.mjx_model = mjx.put_model(self.mj_model, impl="jax")
        self._data0 = start_data(self.mj_model, self.tm.qpos0)
        self._attach_local = jnp.asarray(self.tm.attach_local, jnp.float32)
        self._lo = jnp.asarray(self.task.workspace[0], jnp.float32)
        self._hi = jnp.asarray(self.task.workspace[1], jnp.float32)
        self._start = jnp.asarray(self.task.proxy_start, jnp.float32)
        x, y, _ = self.task.proxy_start
        self._park = jnp.asarray([x, y, self.task.workspace[1][2] + PARK_HEIGHT], jnp.float32)
        self._install_reward(reward)

    # ----------------------------------------------------------------- brax Env interface
    @property
    def observation_size(self) -> int:
        hint = 3 if self.config.attach_hint else 0
        return 8 + hint + (2 if self.task.kind == "joint" else 13)

    @property
    def action_size(self) -> int:
        return 7

    # ----------------------------------------------------------------- state helpers
    def object_lost(self, d: mjx.Data) -> jax.Array:
        if not self.config.end_lost_object or self.task.kind != "free":
            return super().object_lost(d)
        p = self.object_state(d)[:3]
        return jnp.any((p < self._lo - LOST_MARGIN) | (p > self._hi + LOST_MARGIN))

    def proxy_pos(self, d: mjx.Data) -> jax.Array:
        a = self.tm.proxy_qadr
        return d.qpos[a : a + 3]

    def proxy_vel(self, d: mjx.Data) -> jax.Array:
        a = self.tm.proxy_dadr
        return d.qvel[a : a + 3]

    def observation(self, d: mjx.Data, info: dict[str, jax.Array]) -> jax.Array:
        p = self.proxy_pos(d)
        hint = [self.nearest_attach(d) - p] if self.config.attach_hint else []
        return jnp.concatenate(
            [
                p,
                self.proxy_vel(d),
                *hint,
                info["phase"][None],
                self.object_obs(d),
                self.time_feature(info),
            ]
        ).astype(jnp.float32)

    def initial_info(self) -> dict[str, jax.Array]:
        zero = jnp.zeros((), jnp.float32)
        return {
            "step": jnp.zeros((), jnp.int32),
            "target": self._start,
            "phase": zero,
            "attach_idx": jnp.zeros((), jnp.int32),
            "success": zero,
            "truncation": zero,
        }

    def _with_proxy_at(self, d: mjx.Data, pos: jax.Array, where: jax.Array) -> mjx.Data:
        a, v = self.tm.proxy_qadr, self.tm.proxy_dadr
        qpos = d.qpos.at[a : a + 3].set(jnp.where(where, pos, d.qpos[a : a + 3]))
        qvel = d.qvel.at[v : v + 3].set(jnp.where(where, 0.0, d.qvel[v : v + 3]))
        return d.replace(qpos=qpos, qvel=qvel)

    def step(self, state: State, action: jax.Array) -> State:
        info = dict(state.info)
        d = state.pipeline_state
        a = jnp.clip(action, -1.0, 1.0)
        interacting = info["phase"] > 0.5
        idx = info["attach_idx"]

        # Exploration moves the PD target; interaction pushes on the object.
        explore_target = jnp.clip(
            info["target"] + self.config.max_speed * self.dt * a[:3], self._lo, self._hi
        )
        force = push_force(a, self.config.max_force)
        force = jnp.where(interacting, force, 0.0)
        b = self.tm.object_body
        xfrc = jnp.zeros_like(d.xfrc_applied).at[b, :3].set(force)
        target = jnp.where(interacting, self._park, explore_target)
        d = self._physics(d.replace(ctrl=target, xfrc_applied=xfrc), self.task.substeps)

        # Attach (exploration only) to the nearest point within reach; park the sphere after.
        att = self.attach_world(d)
        dist = jnp.linalg.norm(att - self.proxy_pos(d)[None], axis=-1)
        nearest = jnp.argmin(dist)
        attach_now = (~interacting) & (dist[nearest] < self.config.interact_radius)
        idx = jnp.where(attach_now, nearest, idx)
        phase = jnp.where(interacting | attach_now, 1.0, 0.0)
        d = self._with_proxy_at(d, self._park, phase > 0.5)

        return self._finish(
            d, info, target=jnp.where(phase > 0.5, att[idx], target), phase=phase, attach_idx=idx
        )


def push_force(a: jax.Array, max_force: float) -> jax.Array:
    """``max_force sigmoid(a[6]) a[3:6] / |a[3:6]|`` (N; zero for a zero direction)."""
    n = jnp.linalg.norm(a[3:6])
    unit = jnp.where(n > 1e-6, a[3:6] / jnp.maximum(n, 1e-6), 0.0)
    return max_force * jax.nn.sigmoid(a[6]) * unit


def push_action(force: jax.Array, max_force: float) -> jax.Array:
    """The interaction part ``a[3:7]`` whose :func:`push_force` is closest to ``force``: its
    direction, and the magnitude clipped to what a in [-1, 1] reaches
    (``max_force`` times [sigmoid(-1), sigmoid(1)] = [0.27, 0.73])."""
    n = jnp.linalg.norm(force)
    frac = jnp.clip(n / max_force, jax.nn.sigmoid(-1.0), jax.nn.sigmoid(1.0))
    logit = jnp.log(frac) - jnp.log1p(-frac)
    return jnp.concatenate([force / jnp.maximum(n, 1e-9), logit[None]])


def make(
    task: TaskConfig | str, reward: RewardFn | RewardBuilder | None = None, **config_overrides: Any
) -> ProxyEnv:
    """``make('pull_drawer', interact_radius=0.1)``: an env with config fields overridden."""
    valid = {f.name for f in dataclasses.fields(ProxyEnvConfig)}
    bad = sorted(set(config_overrides) - valid)
    if bad:
        raise ValueError(f"unknown ProxyEnvConfig field(s) {bad}; valid: {sorted(valid)}")
    return ProxyEnv(task, ProxyEnvConfig(**config_overrides), reward)


__all__ = ["ProxyEnv", "ProxyEnvConfig", "make", "push_action", "push_force"]
