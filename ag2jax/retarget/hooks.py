"""Glue for `ag2jax.train(..., retarget=True)`: save the trained policy's proxy trajectory
into the run directory and retarget it to the Panda.

Intended use at the end of ``train`` (after evaluation, which keeps the deterministic
policy's episode)::

    from ag2jax.retarget.hooks import after_train
    rt = after_train(run_dir, trajectory_from_states(env, episode), retarget=cfg.retarget)

``after_train`` always writes ``RUN_DIR/proxy_trajectory.npz`` and, if ``retarget``, runs
`ag2jax.retarget.run.run_retarget` on it.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable

from ag2jax.retarget.trajectory import ProxyTrajectory


def after_train(
    run_dir: str | pathlib.Path,
    traj: ProxyTrajectory,
    retarget: bool = False,
    video: bool = True,
    log: Callable[[str], None] = print,
) -> dict | None:
    """Saves the proxy trajectory; if ``retarget``, returns the retargeting result dict."""
    path = traj.save(pathlib.Path(run_dir))
    log(f"proxy trajectory -> {path}")
    return retarget_saved(run_dir, video, log) if retarget else None


def retarget_saved(
    run_dir: str | pathlib.Path, video: bool = True, log: Callable[[str], None] = print
) -> dict:
    """The retargeting result of the proxy trajectory saved in ``run_dir`` (a policy that never
    attaches: ``robot_success`` False and the reason in ``error``)."""
    from ag2jax.retarget.run import run_retarget

    try:
        return run_retarget(run_dir, video=video, log=log)
    except ValueError as e:  # e.g. the policy never attached: nothing to retarget
        log(f"retargeting skipped: {e}")
        return {"robot_success": False, "error": str(e)}
