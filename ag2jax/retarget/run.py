"""Retarget one training run's proxy trajectory to the Panda, replay it, render it.

Reads ``RUN_DIR/proxy_trajectory.npz`` (`ag2jax.retarget.trajectory.ProxyTrajectory`),
writes ``RUN_DIR/retarget/joints.npz`` (joints [N, 9], targets [N, 4, 4], gripper, segment,
IK residuals), ``result.json`` (robot vs proxy success, grasp, IK failures and times) and
``robot.mp4`` (ray-cast render, robot primitives visible). The command line is
``python -m ag2jax retarget RUN_DIR`` (`ag2jax.cli.retarget`).
"""

from __future__ import annotations

import copy
import dataclasses
import pathlib
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ag2jax.io import write_json
from ag2jax.retarget.trajectory import FILENAME, ProxyTrajectory

if TYPE_CHECKING:
    from ag2jax.retarget.retarget import RetargetConfig, RobotPlan
    from ag2jax.tasks.config import Camera, TaskConfig


def robot_camera(p: RobotPlan) -> Camera:
    """A camera beside the robot-object line (task cameras sit behind the robot):
    mid = (base + grasp) / 2, pos = mid + 1.8 r - 0.6 f + 0.6 z, with f the base's forward
    and r = f x z its right."""
    from ag2jax.tasks.config import Camera

    yaw = p.placement.yaw
    f = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    r = np.cross(f, [0.0, 0.0, 1.0])
    mid = (np.asarray(p.placement.pos) + p.grasp.pos) / 2
    pos = mid + 1.8 * r - 0.6 * f + [0.0, 0.0, 0.6]
    return Camera("robot", tuple(pos), tuple(mid), 50.0)


def render_video(
    p: RobotPlan,
    qpos: np.ndarray,
    path: pathlib.Path,
    camera: str | None = None,
    size: int = 160,
    fps: int = 30,
) -> pathlib.Path:
    """Renders qpos rows [F, nq] of the plan's robot scene with the ray renderer to ``path``
    (``camera``: a task camera name; None: `robot_camera`). Kinematics only: the MJX model is
    put from a copy of the replay scene with every collision bit cleared, so a scene whose
    colliders MJX cannot pair (cylinder-box) still renders."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from ag2jax.io import write_video
    from ag2jax.render.raycast import RayRenderer, RenderConfig
    from ag2jax.retarget.retarget import scene_model

    m = copy.deepcopy(scene_model(p.task, p.placement))  # a copy: the replay's model is cached
    m.geom_contype[:] = m.geom_conaffinity[:] = 0  # kinematics only: no collision pair for MJX
    mx = mjx.put_model(m, impl="jax")  # to refuse (it has no cylinder-box: switches, faucets)
    rr = RayRenderer(m, mx, RenderConfig(size, size, show_agent=True))
    cam = robot_camera(p) if camera is None else p.task.camera(camera)
    d0 = mjx.make_data(mx, impl="jax")

    @jax.jit
    def frame(q):
        d = mjx.kinematics(mx, d0.replace(qpos=q))
        return rr.render(d, cam).rgb

    frames = np.stack([np.asarray(frame(jnp.asarray(q, d0.qpos.dtype))) for q in qpos])
    return write_video(path, frames, fps)


def run_task(run_dir: pathlib.Path, log: Callable[[str], None] = print) -> TaskConfig | None:
    """The task a training run stored (its whole TaskConfig, ``ag2jax.runs``), so a custom
    or perturbed task is retargeted as trained; None for a trajectory outside a run dir."""
    from ag2jax import runs

    if not (run_dir / runs.CONFIG_FILE).is_file():
        return None
    return runs.read_run_config(run_dir, log).task


def run_retarget(
    run_dir: str | pathlib.Path,
    video: bool = True,
    log: Callable[[str], None] = print,
    cfg: RetargetConfig | None = None,
    grasp_mode: str = "friction",
) -> dict[str, Any]:
    """Retargets ``RUN_DIR``'s proxy trajectory, replays it and (optionally) renders it;
    returns the result dict (also saved as ``result.json``). ``cfg`` (default
    ``RetargetConfig()``) and ``grasp_mode`` are recorded in the result."""
    from ag2jax.retarget.replay import replay
    from ag2jax.retarget.retarget import RetargetConfig, retarget

    cfg = cfg or RetargetConfig()
    run_dir = pathlib.Path(run_dir)
    traj = ProxyTrajectory.load(run_dir / FILENAME)
    task = run_task(run_dir, log)
    out = run_dir / "retarget"
    out.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    p = retarget(traj, cfg, task=task)
    t_plan = time.perf_counter() - t0
    frames: list[np.ndarray] = []
    r = replay(
        p,
        every=3 if video else 0,
        on_frame=lambda d: frames.append(d.qpos.copy()),
        grasp_mode=grasp_mode,
    )
    np.savez(
        out / "joints.npz",
        joints=p.joints,
        targets=p.targets,
        gripper=p.gripper,
        segment=p.segment,
        pos_residual=p.ik.pos_residual,
        rot_residual=p.ik.rot_residual,
        dt=p.dt,
        weld_step=p.weld_step,
    )
    res = {
        "task": p.task.name,
        "robot_success": r.success,
        "proxy_success": traj.proxy_success,
        "task_success_in_time": r.task_success,
        "collision": r.collision,
        "time_limit_s": p.time_limit,
        "grasped": r.grasped,
        "grasp_mode": grasp_mode,
        "slowdown": cfg.slowdown,
        "retime": cfg.retime,
        "band_time_s": r.band_time,
        "grasp_error_m": r.grasp_error,
        "final_object_state": np.asarray(r.object_state[-1]).tolist(),
        "ik_seconds": p.ik.seconds,
        "plan_seconds": t_plan,
        "steps": len(p.targets),
        "ik_max_pos_residual_m": float(p.ik.pos_residual.max()),
        "ik_max_rot_residual_rad": float(p.ik.rot_residual.max()),
        "unreachable": [dataclasses.asdict(f) for f in p.ik.failures],
        "placement": dataclasses.asdict(p.placement),
    }
    if video and frames:
        res["video"] = render_video(p, np.stack(frames), out / "robot.mp4").name
    write_json(out / "result.json", res)
    why = f", arm hit the scene: {r.collision}" if r.collision else ""
    log(
        f"{p.task.name}: robot {'success' if r.success else 'failure'} (proxy "
        f"{'success' if traj.proxy_success else 'failure'}), {len(p.ik.failures)} unreachable "
        f"target(s){why}, IK {p.ik.seconds:.2f} s -> {out}"
    )
    return res
