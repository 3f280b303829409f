"""Task environments: the proxy agent (Ag2Manip's action representation) and the Franka."""

from ag2jax.envs.base import OracleReward, RewardBuilder, RewardFn, TaskEnv
from ag2jax.envs.proxy_env import ProxyEnv, ProxyEnvConfig, make

__all__ = [
    "OracleReward",
    "ProxyEnv",
    "ProxyEnvConfig",
    "RewardBuilder",
    "RewardFn",
    "TaskEnv",
    "make",
]
