"""Retiming a joint path to the arm's joint speed.

Between consecutive steps k-1, k of a joint path q [K, n] the retimed path has

    n_k = max(1, ceil(max_j |q_k,j - q_k-1,j| / s_j))     (s_j: the largest step of joint j)

steps q_k-1 + (i / n_k) (q_k - q_k-1), i = 1 .. n_k, and step 0 is kept: no joint moves more
than s_j per step, every original step k is kept (at new step ``index[k]``, the last of its
group), and anything else carried along the path is interpolated the same way (`lerp`) or
takes the label of the later step (`take`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from ag2jax.scenes import panda as R

if TYPE_CHECKING:
    from ag2jax.retarget.retarget import RobotPlan


@dataclasses.dataclass(frozen=True)
class Retiming:
    """New step t lies between original steps ``lo[t]`` and ``hi[t]`` at ``alpha[t]``."""

    lo: np.ndarray  # [K'] int
    hi: np.ndarray  # [K'] int
    alpha: np.ndarray  # [K'] in [0, 1]
    index: np.ndarray  # [K] int: the new step of each original step

    def lerp(self, x: np.ndarray) -> np.ndarray:
        """x [K, ...] at the new steps, linear between the original ones."""
        x = np.asarray(x)
        a = self.alpha.reshape(-1, *([1] * (x.ndim - 1)))
        return x[self.lo] + a * (x[self.hi] - x[self.lo])

    def take(self, x: np.ndarray) -> np.ndarray:
        """x [K, ...] at the new steps, each the value of its later original step."""
        return np.asarray(x)[self.hi]


def retiming(q: np.ndarray, max_step: float | np.ndarray) -> Retiming:
    """The module docstring's retiming of q [K, n] with per-step bound ``max_step`` (a scalar
    or [n], > 0)."""
    q = np.asarray(q, float)
    s = np.broadcast_to(np.asarray(max_step, float), q.shape[1:])
    if q.ndim != 2 or len(q) == 0 or not np.all(s > 0):
        raise ValueError(f"retiming: need q [K>=1, n] and max_step > 0, got {q.shape}, {s}")
    dq = np.abs(np.diff(q, axis=0)) / s
    n = np.r_[1, np.maximum(1, np.ceil(dq.max(axis=1) - 1e-9).astype(int))]
    hi = np.repeat(np.arange(len(q)), n)
    index = np.cumsum(n) - 1
    i = np.arange(len(hi)) - (index - n + 1)[hi] + 1  # 1 .. n_k within group k
    alpha = np.where(hi == 0, 0.0, i / n[hi])
    return Retiming(np.maximum(hi - 1, 0), hi, alpha, index)


def retime_plan(p: RobotPlan) -> RobotPlan:
    """The solved plan retimed (`ag2jax.retarget.retime`) so that no arm joint target moves
    faster than the Panda's joint speed limits, s_j = ``R.JOINT_SPEED``_j * dt per robot step:
    targets, gripper widths and joints interpolated, labels and IK residuals of the later
    step, the closure step and unreachable targets re-indexed. The time limit is unchanged,
    so a retimed path that outlasts it can still fail on time."""
    if p.ik is None:
        raise ValueError("retime_plan needs a solved plan (call solve first)")
    r = retiming(p.joints[:, :7], R.JOINT_SPEED * p.dt)
    targets = r.take(p.targets).copy()
    targets[:, :3, 3] = r.lerp(p.targets[:, :3, 3])
    ik = dataclasses.replace(
        p.ik,
        q=r.lerp(p.ik.q),
        pos_residual=r.take(p.ik.pos_residual),
        rot_residual=r.take(p.ik.rot_residual),
        iterations=r.take(p.ik.iterations),
        failures=[dataclasses.replace(f, step=int(r.index[f.step])) for f in p.ik.failures],
    )
    return dataclasses.replace(
        p,
        targets=targets,
        gripper=r.lerp(p.gripper),
        segment=r.take(p.segment),
        weld_step=int(r.index[p.weld_step]),
        ik=ik,
    )


def retimed_seconds(p: RobotPlan, n: int) -> float:
    """Seconds the solved plan, retimed as :func:`retime_plan` retimes it, takes to end its
    first ``n`` steps ((index[n - 1] + 1) dt): whether the proxy's success comes within the
    time limit on the Panda's joint speeds."""
    if p.ik is None or not 1 <= n <= len(p.joints):
        raise ValueError(f"retimed_seconds needs a solved plan and 1 <= n <= {len(p.joints)}")
    r = retiming(p.joints[:n, :7], R.JOINT_SPEED * p.dt)
    return float(r.index[-1] + 1) * p.dt
