"""The run config dataclasses (`TrainConfig`, `PPOConfig`) and the valid choices of their
fields; the defaults of the 'cpu' profile are the field defaults (see ``ag2jax.config``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ag2jax import tasks as tasks_lib
from ag2jax.checks import check_field_types, is_positive_int, reject_unknown_keys, type_ok
from ag2jax.tasks.config import CAMERA_NAMES, TaskConfig

PROFILES = ("cpu", "gpu")
ACTIVATIONS = ("elu", "relu", "swish", "tanh")
AGENTS = ("proxy", "franka", "franka_ee")
REWARD_MODES = ("shaped", "similarity", "oracle")


def check_reward_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`REWARD_MODES`, else a ValueError naming them."""
    if mode not in REWARD_MODES:
        raise ValueError(f"unknown reward mode {mode!r}; valid: {list(REWARD_MODES)}")
    return mode


def check_profile(profile: str) -> str:
    """``profile`` if it is one of :data:`PROFILES`, else a ValueError naming them."""
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; valid: {list(PROFILES)}")
    return profile


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """brax PPO settings. One env step per training step is counted per env.

    Env steps per PPO update: ``batch_size * num_minibatches * unroll_length``; training runs
    ``num_epochs = min(num_checkpoints, ceil(num_timesteps / that))`` epochs (no epoch without
    an update, so a budget under ``num_checkpoints`` updates is not inflated to that many) of
    ``ceil(num_timesteps / (num_epochs * that))`` updates, each epoch ending with an orbax
    checkpoint and a brax evaluation.
    """

    num_envs: int = 64
    num_timesteps: int = 307200
    num_checkpoints: int = 6
    unroll_length: int = 10
    batch_size: int = 64
    num_minibatches: int = 8
    num_updates_per_batch: int = 8
    learning_rate: float = 1e-3
    entropy_cost: float = 1e-3
    discounting: float = 0.97
    gae_lambda: float = 0.95
    clipping_epsilon: float = 0.2
    reward_scaling: float = 1.0
    normalize_observations: bool = True
    max_grad_norm: float | None = 1.0
    hidden_layers: tuple[int, ...] = (128, 128, 128)
    activation: str = "elu"
    num_eval_envs: int = 8
    max_devices_per_host: int | None = None  # None: every local device (brax pmaps over them)
    # the policy's last layer (mean and std logits) at initialisation, times this
    # (ag2jax.rl.ppo.scale_last_layer); 1 is brax's init, whose random mean action drifts
    # the proxy one seed-dependent way, so some seeds never reach an attach point
    policy_init_scale: float = 0.01

    def __post_init__(self):
        check_field_types(self, "ppo.")
        object.__setattr__(self, "hidden_layers", tuple(self.hidden_layers))
        for k in (
            "num_envs",
            "num_timesteps",
            "num_checkpoints",
            "unroll_length",
            "batch_size",
            "num_minibatches",
            "num_updates_per_batch",
            "num_eval_envs",
        ):
            v = getattr(self, k)
            if not is_positive_int(v):
                raise ValueError(f"ppo.{k} must be a positive int, got {v!r}")
        if (self.batch_size * self.num_minibatches) % self.num_envs:
            raise ValueError(
                f"ppo.batch_size * ppo.num_minibatches ({self.batch_size * self.num_minibatches}) "
                f"must be a multiple of ppo.num_envs ({self.num_envs})"
            )
        m = self.max_devices_per_host
        if m is not None and not is_positive_int(m):
            raise ValueError(f"ppo.max_devices_per_host must be a positive int or null, got {m!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"ppo.activation {self.activation!r} unknown; valid: {list(ACTIVATIONS)}"
            )
        if not self.policy_init_scale > 0:  # a number: check_field_types
            raise ValueError(f"ppo.policy_init_scale must be > 0, got {self.policy_init_scale!r}")
        if not 0 < self.discounting <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError("ppo.discounting must be in (0, 1] and ppo.gae_lambda in [0, 1]")

    @property
    def steps_per_update(self) -> int:
        return self.batch_size * self.num_minibatches * self.unroll_length

    @property
    def num_epochs(self) -> int:
        """Epochs (each: a checkpoint and an evaluation): ``num_checkpoints``, or one per update
        when the budget holds fewer updates."""
        return min(self.num_checkpoints, -(-self.num_timesteps // self.steps_per_update))

    @property
    def updates_per_epoch(self) -> int:
        return -(-self.num_timesteps // (self.num_epochs * self.steps_per_update))

    @property
    def steps_per_epoch(self) -> int:
        return self.updates_per_epoch * self.steps_per_update

    @property
    def total_steps(self) -> int:
        """Env steps actually run (num_timesteps rounded up to whole updates per epoch)."""
        return self.num_epochs * self.steps_per_epoch


def check_goal_state_size(task: TaskConfig, state: Any) -> tuple[float, ...]:
    """``state`` as a tuple of floats when it has the size of ``task``'s object state (1: the
    joint position; 3: a free body's x, y, z), else a ValueError saying which size."""
    if task.kind == "joint":
        n, what = 1, f"the position of joint {task.object_joint!r}"
    else:
        n, what = 3, f"the x, y, z of free body {task.object_body!r}"
    if not type_ok(state, tuple[float, ...]) or len(state) != n:
        raise ValueError(
            f"goal_state of task {task.name!r} must be {n} number(s) ({what}), got {state!r}"
        )
    return tuple(float(v) for v in state)


def check_goal_fields(cfg: TrainConfig) -> None:
    """A ValueError unless ``cfg``'s own goal is usable: ``goal_image`` or ``goal_state`` (not
    both), only with a visual reward, ``goal_state`` of the task's object-state size (its
    range needs the compiled task: ``ag2jax.render.goal.check_goal_state``)."""
    if cfg.goal_image is None and cfg.goal_state is None:
        return
    if cfg.goal_image is not None and cfg.goal_state is not None:
        raise ValueError("give goal_image or goal_state, not both")
    if cfg.goal_image is not None and not cfg.goal_image.strip():
        raise ValueError("goal_image must be the path of a PNG/JPG file, got ''")
    if cfg.reward == "oracle":
        raise ValueError(
            "goal_image / goal_state set the visual reward's goal; reward 'oracle' ignores "
            "them (valid with: shaped, similarity)"
        )
    if cfg.goal_state is not None:
        object.__setattr__(cfg, "goal_state", check_goal_state_size(cfg.task, cfg.goal_state))


ENCODER_IMPLS = ("reference", "folded")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything one goal-conditioned training run needs (``ag2jax.train(cfg)``).

    The field defaults are the 'cpu' profile (sized for `make train` on 2 CPU cores);
    ``experiments/defaults.json`` holds what the 'gpu' profile changes. ``encoder``: path of
    an encoder written by ``save_encoder`` (None: the profile's default encoder, which
    ``ag2jax.pipeline.default_encoder`` builds; unused by ``reward='oracle'``).
    ``encoder_dtype`` overrides the encoder's compute dtype (None keeps the saved one).
    ``encoder_impl``: the reward's inference encoder, ``reference`` (the Flax ResNet in eval
    mode) or ``folded`` (batch norm folded into the convolutions, ``ag2jax.vision.infer``).
    ``interact_radius``: the proxy's attach distance in m, None for ``ProxyEnvConfig``'s.
    ``proxy_speed``: m/s of the exploring proxy's PD target at |a| = 1, None for
    ``ProxyEnvConfig.max_speed`` (the code's 20 tunnels through doors in MJX: README).
    ``proxy_force``: N of the attached proxy's push at sigmoid(a[6]) = 1, None for
    ``ProxyEnvConfig.max_force`` (the code's 500 N); one value for every task.
    ``reward_sees_agent``: the reward's per-step renders show the agent (how Ag2Manip's code
    runs the R3M / VIP baselines; ours hides it, the default).
    ``still_frame_chunks`` K >= 1: the visual reward embeds only the frames that changed since
    the env's previous step, in K chunks of the envs (``ag2jax.rl.still_frames``: the same
    S_t); 0: every frame embedded; None: that module's default.
    ``end_lost_object``: a free object that leaves the scene ends the episode
    (`ag2jax.envs.proxy_env`; not in the code: a labelled option, off by default).
    ``attach_hint``: the privileged vector to the nearest attach point in the policy
    observation (not in the paper or its code; a labelled option, off by default).
    ``goal_image`` / ``goal_state`` (at most one): the visual reward's goal embedding comes from
    that PNG/JPG, or from the task rendered with its object at that state, instead of the
    task's goal; success is still evaluated on the task's own success band.
    """

    task: TaskConfig
    camera: str = "front"
    seed: int = 0
    reward: str = "shaped"
    alpha: float = 3.0
    encoder: str | None = None
    encoder_dtype: str | None = None
    encoder_impl: str = "reference"
    image_size: int = 32
    profile: str = "cpu"
    out_dir: str = "runs"
    run_name: str | None = None
    eval_episodes: int = 16
    video_size: int = 128
    agent: str = "proxy"  # 'proxy' (Ag2Manip) | 'franka' / 'franka_ee' ("w/o Act.Repr.")
    retarget: bool = False  # retarget the trained proxy skill to the Panda at the end
    interact_radius: float | None = None  # None: ProxyEnvConfig's
    proxy_speed: float | None = None  # None: ProxyEnvConfig's max_speed
    proxy_force: float | None = None  # None: ProxyEnvConfig's max_force
    attach_hint: bool = False
    end_lost_object: bool = False
    still_frame_chunks: int | None = None  # None: ag2jax.rl.still_frames.DEFAULT_CHUNKS
    reward_sees_agent: bool = False
    goal_image: str | None = None  # a user's PNG/JPG goal image instead of the task's render
    goal_state: tuple[float, ...] | None = None  # a user's goal object state, rendered
    ppo: PPOConfig = PPOConfig()

    def __post_init__(self):
        if not isinstance(self.ppo, PPOConfig):
            raise ValueError(f"ppo must be a mapping of PPO fields, got {self.ppo!r}")
        check_field_types(self, "")
        if not isinstance(self.task, TaskConfig):
            raise ValueError(
                f"TrainConfig.task must be a TaskConfig, got {type(self.task).__name__}"
            )
        if self.agent not in AGENTS:
            raise ValueError(f"unknown agent {self.agent!r}; valid: {list(AGENTS)}")
        if self.end_lost_object and self.agent != "proxy":
            raise ValueError("end_lost_object=True needs agent='proxy' (the proxy env's option)")
        if self.retarget and self.agent != "proxy":
            raise ValueError(
                "retarget=True needs agent='proxy' (the robot agent needs no retargeting)"
            )
        if self.camera not in CAMERA_NAMES:
            raise ValueError(f"unknown camera {self.camera!r}; valid: {list(CAMERA_NAMES)}")
        check_reward_mode(self.reward)
        check_profile(self.profile)
        if not isinstance(self.image_size, int) or not 8 <= self.image_size <= 512:
            raise ValueError(f"image_size must be an int in [8, 512], got {self.image_size!r}")
        if self.eval_episodes < 1:
            raise ValueError(f"eval_episodes must be >= 1, got {self.eval_episodes}")
        if self.alpha < 0:
            raise ValueError(f"alpha must be >= 0, got {self.alpha}")
        for k in ("attach_hint", "end_lost_object"):
            if not isinstance(getattr(self, k), bool):
                raise ValueError(f"{k} must be true or false, got {getattr(self, k)!r}")
        for k, hi, what, unit in (
            ("interact_radius", 1, "distance", "m"),
            ("proxy_speed", 20, "speed", "m/s"),
            ("proxy_force", 1000, "force", "N"),
        ):
            v = getattr(self, k)  # a number or None: check_field_types
            if v is not None and not 0 < v <= hi:
                raise ValueError(f"{k} must be a {what} in (0, {hi}] {unit} or null, got {v!r}")
        c = self.still_frame_chunks
        if c is not None and not (isinstance(c, int) and 0 <= c <= 64):
            raise ValueError(f"still_frame_chunks must be an int in [0, 64] or null, got {c!r}")
        if self.encoder_impl not in ENCODER_IMPLS:
            raise ValueError(
                f"unknown encoder_impl {self.encoder_impl!r}; valid: {list(ENCODER_IMPLS)}"
            )
        check_goal_fields(self)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["task"] = self.task.name
        d["ppo"] = dataclasses.asdict(self.ppo)
        d["ppo"]["hidden_layers"] = list(self.ppo.hidden_layers)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrainConfig:
        """From a dict like :meth:`to_dict`'s (``task`` a name or TaskConfig, ``ppo`` a dict)."""
        d = {k: v for k, v in d.items() if not k.startswith("_")}
        reject_unknown_keys(cls, d, "TrainConfig")
        if "task" not in d:
            raise ValueError("TrainConfig needs 'task' (a task name or TaskConfig)")
        ppo = d.get("ppo", {})
        if isinstance(ppo, Mapping):
            reject_unknown_keys(PPOConfig, ppo, "TrainConfig.ppo")
            ppo = PPOConfig(**ppo)
        task = d["task"]
        task = tasks_lib.get(task) if isinstance(task, str) else task
        return cls(**{**d, "task": task, "ppo": ppo})

    def replace(self, **overrides: Any) -> TrainConfig:
        """Overrides top-level fields and/or PPO fields (flat, e.g. ``num_envs=8``)."""
        top = {f.name for f in dataclasses.fields(self)}
        ppo_keys = {f.name for f in dataclasses.fields(PPOConfig)}
        bad = sorted(set(overrides) - top - ppo_keys)
        if bad:
            raise ValueError(f"unknown config key(s) {bad}; valid keys: {sorted(top | ppo_keys)}")
        ppo = {k: v for k, v in overrides.items() if k in ppo_keys and k not in top}
        rest = {k: v for k, v in overrides.items() if k in top}
        if isinstance(rest.get("task"), str):
            rest["task"] = tasks_lib.get(rest["task"])
        base = rest.pop("ppo", self.ppo)
        if isinstance(base, Mapping):
            reject_unknown_keys(PPOConfig, base, "ppo")
            base = dataclasses.replace(self.ppo, **base)
        if not isinstance(base, PPOConfig):
            raise ValueError(f"ppo must be a mapping of PPO fields, got {base!r}")
        new_ppo = dataclasses.replace(base, **ppo)
        return dataclasses.replace(self, **rest, ppo=new_ppo)
