"""Noisy, partly suboptimal demonstrations from a nominal plan, as a teleoperator makes them.

Each demonstration i draws, from its own seed, a *schedule* over the horizon t = 0 .. T-1:

    cursor    c_{t+1} = c_t + v_i  (v_i ~ U[speed]), except during pauses: at each step a pause
              of U[pause_steps] steps starts with probability ``pause_prob``;
              k_t = min(round(c_t), K - 1) indexes the nominal plan (q_k, w_k)
    detour    with probability ``detour_prob``, once before the pre-grasp: a bump
              delta_t = A sin(pi (t - t_0) / L) u (u a random unit vector in joint space,
              A = ``detour_amp`` rad) over L = ``detour_steps`` steps
    failure   with probability ``fail_prob`` one of FAIL_MODES:
              'give_up'  the cursor stops for good at a step drawn uniformly from the
                         approach to 20% into the object's motion, and the jaw opens;
              'miss'     a constant joint offset of ``miss_amp`` rad in a random direction from
                         the pre-grasp on (the grasp closes beside the handle)
    noise     eps_t ~ N(0, ``action_std``^2) on the 7 arm entries
    start     the arm starts at q_ready + dq_0, dq_0 ~ N(0, ``start_std``^2)

The demonstrator's action (``FrankaEnv`` joint-delta actions, u <- u + dq_max a):

    a_arm  = clip(clip((q_{k_t} + delta_t - u_t) / dq_max, -1, 1) + eps_t, -1, 1)
    a_grip = 1 - 2 w_{k_t} / w_max          (w_max: the open jaw width; a = 1 closes it)

with u_t the env's current joint target (``info['target']``). Whether a demonstration
succeeded is the env's latched success, not the schedule's intent: a 'miss' may still push
the object home, and noise alone may spoil a demonstration.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ag2jax.imitation.plan import APPROACH, INTERACT, PRE, NominalPlan
from ag2jax.scenes import panda as R

FAIL_MODES = ("give_up", "miss")


@dataclasses.dataclass(frozen=True)
class DemoNoise:
    """How far a demonstration strays from the nominal plan (module docstring)."""

    speed: tuple[float, float] = (0.85, 1.15)
    pause_prob: float = 0.03
    pause_steps: tuple[int, int] = (3, 8)
    detour_prob: float = 0.4
    detour_amp: float = 0.3
    detour_steps: int = 16
    fail_prob: float = 0.3
    miss_amp: float = 0.12
    action_std: float = 0.15
    start_std: float = 0.03

    def __post_init__(self):
        for k in ("pause_prob", "detour_prob", "fail_prob"):
            if not 0.0 <= getattr(self, k) <= 1.0:
                raise ValueError(f"DemoNoise.{k} must be in [0, 1], got {getattr(self, k)}")
        if not 0 < self.speed[0] <= self.speed[1]:
            raise ValueError(f"DemoNoise.speed must be 0 < lo <= hi, got {self.speed}")
        if not 1 <= self.pause_steps[0] <= self.pause_steps[1]:
            raise ValueError(f"DemoNoise.pause_steps must be 1 <= lo <= hi, got {self.pause_steps}")


NO_NOISE = DemoNoise(
    speed=(1.0, 1.0),
    pause_prob=0.0,
    detour_prob=0.0,
    fail_prob=0.0,
    action_std=0.0,
    start_std=0.0,
)  # the nominal demonstrator: the plan at its own pace from q_ready, nothing added


@dataclasses.dataclass(frozen=True)
class Schedule:
    """One demonstration's references over the horizon: ``q_ref`` [T, 7] (detour included),
    ``width`` [T], ``eps`` [T, 7], start offset ``dq0`` [7], its failure mode ('' for none)."""

    q_ref: np.ndarray
    width: np.ndarray
    eps: np.ndarray
    dq0: np.ndarray
    fail_mode: str


def schedule(plan: NominalPlan, horizon: int, noise: DemoNoise, seed: int) -> Schedule:
    """The schedule of demonstration ``seed`` (module docstring); a pure function of its
    arguments (numpy ``default_rng(seed)``)."""
    rng = np.random.default_rng(seed)
    n = len(plan)
    fail = FAIL_MODES[rng.integers(len(FAIL_MODES))] if rng.random() < noise.fail_prob else ""
    i0 = plan.interact_start
    move = int(np.sum(plan.segment == INTERACT))
    approach = int(np.flatnonzero(plan.segment == APPROACH)[0])
    stop = int(rng.integers(approach, i0 + int(0.2 * move) + 1)) if fail == "give_up" else n - 1
    v = rng.uniform(*noise.speed)
    ks, c, pause = [], 0.0, 0
    for _ in range(horizon):
        ks.append(min(int(round(c)), stop))
        if pause > 0:
            pause -= 1
        elif rng.random() < noise.pause_prob:
            pause = int(rng.integers(noise.pause_steps[0], noise.pause_steps[1] + 1))
        else:
            c += v
    k = np.asarray(ks)
    delta = np.zeros((horizon, 7))
    pre = int(np.flatnonzero(plan.segment == PRE)[0])
    if rng.random() < noise.detour_prob:
        u = rng.normal(size=7)
        t0 = int(rng.integers(0, max(1, int(pre / v) - noise.detour_steps)))
        ts = np.arange(noise.detour_steps)
        span = slice(t0, t0 + noise.detour_steps)
        delta[span] += (
            noise.detour_amp
            * np.sin(np.pi * ts / noise.detour_steps)[: len(delta[span]), None]
            * (u / np.linalg.norm(u))
        )
    if fail == "miss":
        u = rng.normal(size=7)
        delta[k >= pre] += noise.miss_amp * u / np.linalg.norm(u)
    width = plan.width[k]
    if fail == "give_up":
        width = np.where(k >= stop, R.GRIPPER_MAX_WIDTH, width)
    return Schedule(
        q_ref=plan.q[k] + delta,
        width=width,
        eps=rng.normal(0.0, noise.action_std, size=(horizon, 7)),
        dq0=rng.normal(0.0, noise.start_std, size=7),
        fail_mode=fail,
    )


def demo_action(
    target: jax.Array, q_ref: jax.Array, width: jax.Array, eps: jax.Array, max_delta: float
) -> jax.Array:
    """The demonstrator's 8-D action (module docstring) for one env."""
    arm = jnp.clip(jnp.clip((q_ref - target) / max_delta, -1.0, 1.0) + eps, -1.0, 1.0)
    grip = 1.0 - 2.0 * width / R.GRIPPER_MAX_WIDTH
    return jnp.concatenate([arm, jnp.clip(grip, -1.0, 1.0)[None]]).astype(jnp.float32)
