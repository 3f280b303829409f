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
