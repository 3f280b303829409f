"""The one config tree: every default of a run, loaded from ``experiments/*.json``.

``experiments/defaults.json`` holds ``common`` (training fields shared by all profiles) and
``profiles.<cpu|gpu>``: the profile's training fields plus its ``demos`` (the embedded demo
videos) and ``pretrain`` (the default encoder's pretraining) sections, so one profile name
sizes the whole chain (make demos -> remove agent -> pretrain -> train). Its ``smoke``
section holds the tiny overrides of benchmark ``--quick`` runs. ``<task>.json``
may override training fields with the same ``common`` / ``profiles`` layout.

Training resolution order (later wins): defaults ``common`` -> defaults ``profiles[p]`` ->
``<task>.json`` ``common`` -> its ``profiles[p]`` -> caller overrides. Unknown keys are
rejected everywhere with the list of valid ones. Values that belong to one module (e.g. the
proxy's attach radius, ``ProxyEnvConfig``) are not repeated here.
"""

from ag2jax.config.load import (
    DEFAULTS_FILE,
    EXPERIMENTS_DIR,
    DemoProfile,
    check_default_architecture,
    demo_profile,
    load_config,
    smoke_overrides,
)
from ag2jax.config.train import (
    ACTIVATIONS,
    AGENTS,
    PROFILES,
    REWARD_MODES,
    PPOConfig,
    TrainConfig,
    check_profile,
    check_reward_mode,
)

__all__ = [
    "ACTIVATIONS",
    "AGENTS",
    "DEFAULTS_FILE",
    "EXPERIMENTS_DIR",
    "PROFILES",
    "REWARD_MODES",
    "DemoProfile",
    "PPOConfig",
    "TrainConfig",
    "check_profile",
    "check_reward_mode",
    "check_default_architecture",
    "demo_profile",
    "load_config",
    "smoke_overrides",
]
