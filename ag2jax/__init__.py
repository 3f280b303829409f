"""ag2jax: Ag2Manip's agent-agnostic visual and action representations, rebuilt on JAX + MJX.

Data flows top to bottom through the sub-packages:

    scenes/  MjSpec builders          tasks/   registry of TaskConfig
    envs/    proxy-agent MJX env      render/  jit ray-cast camera, goal images
    vision/  encoder + TCN pretraining rl/     reward shaping, PPO glue
"""

__version__ = "0.1.0"


def train(task_cfg=None, **kwargs):
    """``ag2jax.train(TrainConfig | task name, resume=None) -> TrainResult`` (see ag2jax.api)."""
    from ag2jax.api import train as _train

    return _train(task_cfg, **kwargs)


def _import_mjx_quietly() -> None:
    """`mujoco.mjx` prints "Failed to import warp" when the optional warp backend is absent.
    ag2jax always uses MJX's JAX implementation (impl='jax'), so that line is only noise."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        from mujoco import mjx  # noqa: F401


_import_mjx_quietly()
