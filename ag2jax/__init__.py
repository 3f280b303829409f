"""ag2jax: Ag2Manip's agent-agnostic visual and action representations, rebuilt on JAX + MJX.

Data flows top to bottom through the sub-packages (imports point down only):

    scenes/   MjSpec builders (object families, the Panda)   tasks/  registry of TaskConfig
    envs/     proxy-agent and Franka MJX envs                  render/ jit camera, goal images
    data/     demo videos, readers, agent removal, datasets    vision/ ResNet, losses, pretraining
    rl/       reward, PPO trainer                              retarget/ proxy path -> Panda
    eval/     policy evaluation, Tables I/II, benchmark harness
    config/   the one config tree (experiments/*.json)         pipeline  demos -> ... -> retarget
    api       train(cfg)    api_runs  train_runs(cfgs): one task's runs in one program
    runs      run directories    run_end  evaluation, summary    io  writers    cli/  commands
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ag2jax.api import TrainResult
    from ag2jax.config import TrainConfig
    from ag2jax.tasks.config import TaskConfig

__version__ = "0.1.0"


def train(task_cfg: TrainConfig | TaskConfig | str | None = None, **kwargs) -> TrainResult:
    """``ag2jax.train(TrainConfig | task name, resume=None) -> TrainResult`` (see ag2jax.api)."""
    from ag2jax.api import train as _train

    return _train(task_cfg, **kwargs)


def train_runs(cfgs: Sequence[TrainConfig], **kwargs) -> list[TrainResult]:
    """``ag2jax.train_runs([TrainConfig, ...]) -> [TrainResult]``: runs of one task that
    differ in seed, camera or goal, trained in one vmapped program (see ag2jax.api_runs)."""
    from ag2jax.api_runs import train_runs as _train_runs

    return _train_runs(cfgs, **kwargs)


def _import_mjx_quietly() -> None:
    """`mujoco.mjx` prints "Failed to import warp" when the optional warp backend is absent.
    ag2jax always uses MJX's JAX implementation (impl='jax'), so that line is only noise."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        try:
            from mujoco import mjx  # noqa: F401
        except ImportError:  # the MediaPipe environment (.venv-human) has no mujoco: nothing
            pass  # to quieten; modules that need mujoco still fail on their own import


_import_mjx_quietly()
