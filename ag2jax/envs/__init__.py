"""Proxy-agent MJX environments."""

from ag2jax.envs.proxy_env import ProgressReward, ProxyEnv, ProxyEnvConfig, RewardFn, make

__all__ = ["ProgressReward", "ProxyEnv", "ProxyEnvConfig", "RewardFn", "make"]
