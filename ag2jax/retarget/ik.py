"""Differential IK with mink: a joint trajectory for a sequence of 6D grasp-site targets.

At each target T* = (R*, p*) the configuration q is iterated from the previous solution:

    v  = argmin_v  |J_G v + k e_G|^2_W + |v - k e_post|^2_{W_post} + lambda |v|^2
         s.t.  q_min <= q + v dt <= q_max,   |v_i| <= v_max_i
    q <- q (+) v dt

with e_G = log(T_G(q)^-1 T*) the grasp-site frame error (mink FrameTask, body-frame twist),
e_post the posture error to ``posture`` and the QP solved by DAQP. Iteration stops when the
residuals  r_p = |p* - p_G(q)|  and  r_R = angle(R_G(q)^T R*)  are below
``converge_frac`` times ``pos_tol`` / ``rot_tol``. Targets still above tolerance after
``max_iters`` are *reported* (`UnreachableTarget`: step, residuals), never silently clipped;
the best q is kept.
Finger joints are frozen (zero velocity bound) in the arm IK.
"""

from __future__ import annotations

import dataclasses
import time

import mink
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ag2jax.retarget.grasp import rotation_angle


@dataclasses.dataclass(frozen=True)
class UnreachableTarget:
    step: int
    pos_residual: float  # m
    rot_residual: float  # rad

    def __str__(self):
        return (
            f"target {self.step} unreachable: position residual {self.pos_residual * 1e3:.1f} mm, "
            f"rotation residual {self.rot_residual:.3f} rad"
        )


class IKError(RuntimeError):
    """Raised by ``solve_trajectory(strict=True)`` when some target is unreachable."""

    def __init__(self, failures: list[UnreachableTarget]):
        self.failures = failures
        super().__init__(f"{len(failures)} unreachable target(s); first: {failures[0]}")


@dataclasses.dataclass(frozen=True)
class IKConfig:
    pos_tol: float = 0.005
    rot_tol: float = 0.05
    max_iters: int = 200
    lm_damping: float = 1e-2
    dt: float = 0.02  # integration step of one iteration (s)
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-2
    damping: float = 1e-4
    max_joint_speed: float = 2.0  # rad/s (Panda: 2.175-2.61)
    solver: str = "daqp"
    converge_frac: float = 0.5  # iterate until residuals < converge_frac * tolerance
    # ... or until the residual score has not improved by stall_frac for stall_iters steps:
    # the arm is as close as it gets (a target out of reach, e.g. following a thrown object)
    stall_iters: int = 25
    stall_frac: float = 1e-3


@dataclasses.dataclass
class IKResult:
    q: np.ndarray  # [N, nq] configuration per target
    pos_residual: np.ndarray  # [N] m
    rot_residual: np.ndarray  # [N] rad
    iterations: np.ndarray  # [N]
    failures: list[UnreachableTarget]
    seconds: float

    @property
    def ok(self) -> bool:
        return not self.failures


class FrankaIK:
    """mink IK on the grasp site of a compiled robot scene (only arm joints move)."""

    def __init__(
        self, m: mujoco.MjModel, site: str, arm_joints: tuple[str, ...], cfg: IKConfig = IKConfig()
    ):
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site) < 0:
            raise ValueError(f"IK site {site!r} not in the model")
        self.m, self.cfg, self.site = m, cfg, site
        self.sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        self.conf = mink.Configuration(m)
        self.frame = mink.FrameTask(
            site,
            "site",
            position_cost=cfg.position_cost,
            orientation_cost=cfg.orientation_cost,
            lm_damping=cfg.lm_damping,
        )
        cost = np.zeros(m.nv)
        arm_dofs = [
            m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in arm_joints
        ]
        cost[arm_dofs] = cfg.posture_cost
        self.posture = mink.PostureTask(m, cost=cost)
        vel = {j: cfg.max_joint_speed for j in arm_joints}
        # every other dof (object, fingers) gets a zero speed bound: frozen
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            if name not in vel and m.jnt_type[j] in (
                mujoco.mjtJoint.mjJNT_HINGE,
                mujoco.mjtJoint.mjJNT_SLIDE,
            ):
                vel[name] = 1e-9
        self.limits = [mink.ConfigurationLimit(m), mink.VelocityLimit(m, vel)]
        self.arm_qadr = np.array(
            [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in arm_joints]
        )

    def residual(self, target: np.ndarray) -> tuple[float, float]:
        """(|p* - p|, angle(R^T R*)) of the grasp site at the current configuration."""
        d = self.conf.data
        p, r = d.site_xpos[self.sid], d.site_xmat[self.sid].reshape(3, 3)
        return float(np.linalg.norm(target[:3, 3] - p)), rotation_angle(r, target[:3, :3])

    def solve_trajectory(
        self,
        q0: np.ndarray,
        targets: np.ndarray,
        posture: np.ndarray | None = None,
        strict: bool = False,
    ) -> IKResult:
        """Solves targets [N, 4, 4] (world homogeneous grasp-site poses) from q0 [nq]."""
        targets = np.asarray(targets, float)
        if targets.ndim != 3 or targets.shape[1:] != (4, 4):
            raise ValueError(f"targets must be [N, 4, 4] homogeneous poses, got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            bad = int(np.flatnonzero(~np.isfinite(targets).all(axis=(1, 2)))[0])
            raise ValueError(f"target {bad} is not finite")
        cfg = self.cfg
        self.conf.update(np.asarray(q0, float).copy())
        self.posture.set_target(np.asarray(posture if posture is not None else q0, float))
        n = len(targets)
        qs = np.zeros((n, self.m.nq))
        rp, rr, its = np.zeros(n), np.zeros(n), np.zeros(n, int)
        fails: list[UnreachableTarget] = []
        t0 = time.perf_counter()
        for k, T in enumerate(targets):
            self.frame.set_target(mink.SE3.from_matrix(T))
            q, ep, er, it = self._descend(T, [self.frame, self.posture])
            if self._near_miss(ep, er):  # the posture pull may hold it off: the pose alone
                self.conf.update(q)
                q, ep, er, _ = self._descend(T, [self.frame])
            self.conf.update(q)
            qs[k], rp[k], rr[k], its[k] = q, ep, er, it
            if ep > cfg.pos_tol or er > cfg.rot_tol:
                fails.append(UnreachableTarget(k, ep, er))
        res = IKResult(qs, rp, rr, its, fails, time.perf_counter() - t0)
        if strict and fails:
            raise IKError(fails)
        return res

    def _near_miss(self, ep: float, er: float) -> bool:
        """Beyond the bound but within twice it: what the posture pull (cost
        ``posture_cost``) can hold the pose task off by; a farther miss is the arm's."""
        cfg = self.cfg
        out = ep > cfg.pos_tol or er > cfg.rot_tol
        return out and ep <= 2 * cfg.pos_tol and er <= 2 * cfg.rot_tol

    def _descend(self, T: np.ndarray, tasks: list) -> tuple[np.ndarray, float, float, int]:
        """Up to ``max_iters`` IK steps of ``tasks`` towards ``T`` from the current
        configuration (within the limits), until both residuals are under ``converge_frac``
        of their tolerances, or the score s = e_p / pos_tol + e_r / rot_tol has not fallen
        below (1 - ``stall_frac``) of its best for ``stall_iters`` steps (stalled: out of
        reach): the best configuration seen (the start included), its position and
        rotation residuals, and the last iteration's index."""
        cfg = self.cfg
        best, improved = (np.inf, None, 0.0, 0.0), 0
        for it in range(cfg.max_iters + 1):
            ep, er = self.residual(T)
            score = ep / cfg.pos_tol + er / cfg.rot_tol
            if score < best[0] * (1.0 - cfg.stall_frac):
                improved = it
            if score < best[0]:
                best = (score, self.conf.q.copy(), ep, er)
            converged = (
                ep <= cfg.converge_frac * cfg.pos_tol and er <= cfg.converge_frac * cfg.rot_tol
            )
            if converged or it == cfg.max_iters or it - improved >= cfg.stall_iters:
                break
            v = mink.solve_ik(
                self.conf, tasks, cfg.dt, cfg.solver, damping=cfg.damping, limits=self.limits
            )
            self.conf.integrate_inplace(v, cfg.dt)
        return best[1], best[2], best[3], min(it, cfg.max_iters - 1)


def pose(rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Homogeneous 4x4 from rotation (3, 3) and position (3,)."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rot, pos
    return T


def interp_poses(T0: np.ndarray, T1: np.ndarray, n: int) -> list[np.ndarray]:
    """n poses from T0 (excluded) to T1 (included): lerp positions, slerp rotations."""
    sl = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))
    return [
        pose(sl(a).as_matrix(), (1 - a) * T0[:3, 3] + a * T1[:3, 3])
        for a in np.linspace(0, 1, n + 1)[1:]
    ]


def upsample_poses(Ts: list[np.ndarray], k: int) -> list[np.ndarray]:
    out = [Ts[0]]
    for a, b in zip(Ts[:-1], Ts[1:]):
        out += interp_poses(a, b, k)
    return out


def lifted_poses(poses: list[np.ndarray], lift: float, ramp: int) -> list[np.ndarray]:
    """``poses`` ([4, 4], world) raised along world z by
    lift * min(1, (i + 1) / r, (N - 1 - i) / r), r = min(ramp, N // 3): up over the first r,
    back onto the path at the last."""
    n = len(poses)
    r = max(1, min(ramp, n // 3))
    i = np.arange(n)
    dz = lift * np.clip(np.minimum((i + 1) / r, (n - 1 - i) / r), 0.0, 1.0)
    out = [T.copy() for T in poses]
    for T, z in zip(out, dz):
        T[2, 3] += z
    return out
