"""Goal-conditioned visual reward (Ag2Manip Sec. III-C), computed inside the jitted env step.

Per control step t, for every env, the task camera is rendered with the agent hidden and
embedded by the frozen encoder f (inference mode: BatchNorm running statistics, compute dtype
of the encoder config, bf16 by default)::

    z_t = f(render(s_t)),   z_g = f(goal image)          (z_g: once per (task, camera))
    S_t = -||z_t - z_g||_2                                (similarity, <= 0)
    beta = S_0                                            (per env, stored at reset)
    R_t = exp((1 + alpha 1[S_t - beta > 0]) (S_t - beta) / |beta|) - 1,   alpha = 3

The paper writes ``(S_t - beta) / beta``; because S (and so beta) is negative that would
flip the sign (moving towards the goal would be punished), so ``|beta|`` is used. Progress
beyond the start (S_t > beta) is amplified by ``1 + alpha``; R_t > -1 always, R_0 = 0.

Reward modes (one switch, :data:`REWARD_MODES`):

- ``shaped``      R_t above (default).
- ``similarity``  plain S_t (the paper's "w/o Rew.Shp." ablation).
- ``oracle``      dense state-based progress (``ag2jax.envs.OracleReward``: task progress
                  plus a reach term). Uses privileged simulator state: an upper bound for
                  sanity checks ONLY, never a result.

The mode is validated where a run's config is built (``ag2jax.config.check_reward_mode``)
and by :func:`make_reward`, the one constructor of rewards. With ``still_chunks`` K >= 1 a frame
equal to the env's previous one keeps its similarity instead of being embedded again
(``ag2jax.rl.still_frames``; the same S_t, fewer encoder calls).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ag2jax.config import check_reward_mode
from ag2jax.config.train import ENCODER_IMPLS
from ag2jax.envs.base import OracleReward, RewardBuilder, RewardFn, TaskEnv
from ag2jax.render.goal import render_goal
from ag2jax.render.raycast import RenderConfig
from ag2jax.render.view import CameraView
from ag2jax.rl.still_frames import distance_similarity, reused_similarity
from ag2jax.vision.resnet import EncoderConfig, embed

VISUAL_MODES = ("shaped", "similarity")
_BETA_EPS = 1e-6  # absolute |beta| floor
_BETA_REL_EPS = 1e-3  # |beta| floor relative to ||z_g|| (float noise guard, see VisualReward)


def shaped_reward(
    s: jax.Array, beta: jax.Array, alpha: float = 3.0, eps: float = _BETA_EPS
) -> jax.Array:
    """``exp((1 + alpha 1[s - beta > 0]) (s - beta) / max(|beta|, eps)) - 1``."""
    s = jnp.asarray(s, jnp.float32)
    beta = jnp.asarray(beta, jnp.float32)
    gain = 1.0 + alpha * (s - beta > 0).astype(jnp.float32)
    return jnp.expm1(gain * (s - beta) / jnp.maximum(jnp.abs(beta), eps))


class VisualReward:
    """``RewardFn`` for :class:`ag2jax.envs.ProxyEnv`: render -> embed -> S_t -> reward.

    Build it with :func:`make_reward` (the env calls the builder while it is constructed).
    Per env (vmap adds the batch axis): ``reset`` stores ``beta = S_0`` and ``similarity`` in
    ``info``; ``__call__`` returns the step reward and the new ``similarity``. The env computes
    its start state's reset entries once (``TaskEnv._start_info0``), so the NaN guard does not
    render a second frame per step. ``still_chunks`` K >= 1: ``info`` also keeps the last
    frame, a still frame is not embedded again (``ag2jax.rl.still_frames``, K chunks of the
    changed ones) and ``info['embedded']`` says whether this step's was; 0: every frame.

    Numerical guard: |beta| is floored at ``eps = max(1e-6, 1e-3 ||z_g||)``. The same frame
    embedded in two differently fused XLA graphs differs by float noise (~1e-7 ||z||); for an
    encoder that maps every frame to nearly the same point (e.g. random-init), |beta| is of that
    order and dividing by it would turn the noise into O(1) rewards. A trained encoder has
    |beta| >> eps, where the floor never acts.
    """

    def __init__(
        self,
        renderer,
        camera,
        variables: Mapping[str, Any],
        encoder_cfg: EncoderConfig,
        z_goal: jax.Array,
        mode: str = "shaped",
        alpha: float = 3.0,
        impl: str = "reference",
        still_chunks: int = 0,
    ):
        if mode not in VISUAL_MODES:
            raise ValueError(f"VisualReward mode must be one of {list(VISUAL_MODES)}, got {mode!r}")
        if alpha < 0:
            raise ValueError(f"reward alpha must be >= 0, got {alpha}")
        self.name, self.mode, self.alpha = mode, mode, float(alpha)
        self.renderer, self.camera, self.impl = renderer, camera, impl
        self.variables, self.encoder_cfg = variables, encoder_cfg
        self._embed = encoder_fn(encoder_cfg, impl)
        self.still_chunks = still_chunks
        self._reused = reused_similarity(self._embed, still_chunks) if still_chunks else None
        self.z_goal = jnp.asarray(z_goal, jnp.float32)
        self.eps = max(_BETA_EPS, _BETA_REL_EPS * float(jnp.linalg.norm(self.z_goal)))
        self.view = renderer.view(camera)

    def inputs(self) -> tuple[dict, dict]:
        """Per run: the camera pose, the goal embedding and its |beta| floor; shared: the
        encoder's variables. A compiled training program takes them as arguments, so every
        (seed, camera, goal) run of a task and every encoder of one architecture reuse it."""
        c = self.camera
        per_run = {
            "pos": jnp.asarray(c.pos, jnp.float32),
            "lookat": jnp.asarray(c.lookat, jnp.float32),
            "fovy": jnp.asarray(c.fovy, jnp.float32),
            "z_goal": self.z_goal,
            "eps": jnp.asarray(self.eps, jnp.float32),
        }
        return per_run, {"variables": self.variables}

    def bind(self, per_run: dict, shared: dict) -> VisualReward:
        """This reward on (traced) ``inputs()``-shaped arrays; the camera's view (its static
        layer) is built here, where the caller binds (once per program call)."""
        rf = copy.copy(self)
        rf.variables, rf.z_goal, rf.eps = shared["variables"], per_run["z_goal"], per_run["eps"]
        pose = (per_run["pos"], per_run["lookat"], per_run["fovy"])
        rf.view = CameraView(self.renderer, None, pose=pose)
        return rf

    def structure(self) -> tuple:
        """What the compiled reward depends on besides ``inputs()``."""
        r = self.renderer.cfg
        return ("visual", self.mode, self.alpha, self.impl, r, self.encoder_cfg, self.still_chunks)

    def embed_frame(self, rgb: jax.Array) -> jax.Array:
        """uint8 [H, W, 3] -> z [K] (``embed`` wants a batch; vmap batches it further)."""
        return self._embed(self.variables, rgb[None])[0]

    def similarity(self, data: mjx.Data) -> jax.Array:
        """S = -||f(render(data)) - z_g||_2 for one env."""
        return distance_similarity(self.embed_frame(self.view.render(data).rgb), self.z_goal)

    def reset(self, env: TaskEnv, data: mjx.Data) -> dict[str, jax.Array]:
        if not self.still_chunks:
            s0 = self.similarity(data)
            return {"beta": s0, "similarity": s0}
        rgb = self.view.render(data).rgb
        s0 = distance_similarity(self.embed_frame(rgb), self.z_goal)
        return {"beta": s0, "similarity": s0, "frame": rgb, "embedded": jnp.zeros(())}

    def __call__(self, env, data, info):
        if self.still_chunks:
            rgb = self.view.render(data).rgb
            args = (info["frame"], info["similarity"], self.variables, self.z_goal)
            s, embedded = self._reused(rgb, *args)
            extra = {"similarity": s, "frame": rgb, "embedded": embedded.astype(jnp.float32)}
        else:
            s = self.similarity(data)
            extra = {"similarity": s}
        r = shaped_reward(s, info["beta"], self.alpha, self.eps) if self.mode == "shaped" else s
        return r, extra


def encoder_fn(cfg: EncoderConfig, impl: str) -> Callable[[Any, jax.Array], jax.Array]:
    """``(variables, uint8 images [B, H, W, 3]) -> z [B, K]`` of the inference ``impl``:
    'reference' (Flax, eval mode) or 'folded' (``ag2jax.vision.infer``; its variables are
    :func:`encoder_variables`' folded pytree)."""
    if impl == "folded":
        from ag2jax.vision.infer import embed_fn, spec_for

        return embed_fn(spec_for(cfg))
    if impl not in ENCODER_IMPLS:
        raise ValueError(f"unknown encoder impl {impl!r}; valid: {list(ENCODER_IMPLS)}")
    return lambda v, x: embed(v, x, cfg)


def encoder_variables(variables: Mapping[str, Any], cfg: EncoderConfig, impl: str) -> Any:
    """The variables :func:`encoder_fn` of ``impl`` takes (folded once for 'folded')."""
    if impl != "folded":
        return variables
    from ag2jax.vision.infer import fold_encoder, spec_for

    return fold_encoder(variables, spec_for(cfg))


def make_reward(
    mode: str = "shaped",
    camera: str = "front",
    encoder: tuple[Mapping[str, Any], EncoderConfig] | None = None,
    image_size: int = 128,
    alpha: float = 3.0,
    goal_rgb: np.ndarray | None = None,
    show_agent: bool = False,
    impl: str = "reference",
    still_chunks: int = 0,
) -> RewardFn | RewardBuilder:
    """The reward of ``mode``, to pass as an env's ``reward`` argument.

    ``oracle`` is :class:`OracleReward` (no encoder). The visual modes return a builder: the
    env under construction calls it, and it renders the goal image with the env's renderer at
    ``image_size`` px from ``camera`` (agent hidden) unless ``goal_rgb`` (uint8 [H, W, 3] at
    that size) is given, embeds it once and returns the :class:`VisualReward`, which keeps
    the image as ``goal_rgb``. ``show_agent``: the per-step observation renders show the
    agent (the R3M / VIP baselines as Ag2Manip's code runs them); the goal image never does.
    ``impl``: the inference encoder (:func:`encoder_fn`); the goal is embedded by the same one.
    ``still_chunks``: :class:`VisualReward`'s (0: every frame embedded).
    """
    check_reward_mode(mode)
    if mode == "oracle":
        return OracleReward()
    if encoder is None:
        raise ValueError(f"reward mode {mode!r} needs an encoder (variables, EncoderConfig)")
    enc_cfg = encoder[1]
    variables = encoder_variables(encoder[0], enc_cfg, impl)

    def build(env: TaskEnv) -> VisualReward:
        rcfg = RenderConfig(height=image_size, width=image_size)
        goal = render_goal(env, camera, rcfg) if goal_rgb is None else np.asarray(goal_rgb)
        z_goal = jax.jit(encoder_fn(enc_cfg, impl))(variables, jnp.asarray(goal)[None])[0]
        obs_cfg = RenderConfig(height=image_size, width=image_size, show_agent=show_agent)
        cam = env.task.camera(camera)
        rf = VisualReward(
            env.renderer(obs_cfg), cam, variables, enc_cfg, z_goal, mode, alpha, impl, still_chunks
        )
        rf.goal_rgb = np.asarray(goal)
        return rf

    return build
