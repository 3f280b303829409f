"""A training run's programs compiled before its encoder exists.

`make train` on a bare machine first builds the profile's default encoder (demo videos, agent
removal, pretraining: `ag2jax.pipeline.default_encoder`), then trains. The run's compiled
programs (the initial state, the PPO epoch, the evaluator, and the run's end: its final
evaluation and video, `ag2jax.run_end.compile_run_end`) take the encoder's weights, the
goal embedding and the camera pose as inputs (`ag2jax.rl.reward.VisualReward.inputs`), so
they depend on the encoder only through its architecture: `precompile_run` compiles them with
a random-init encoder of the architecture the default encoder will have, on a thread while the
encoder is built (the train CLI passes it to `ag2jax.pipeline.default_encoder` as
``after_update_compile``: it compiles after the pretraining update, on the same thread, so the
two compiles never compete), and the run then finds them compiled (`ag2jax.rl.loop.precompile`).
"""

from __future__ import annotations

import dataclasses

import jax

from ag2jax.config import TrainConfig


def precompile_run(cfg: TrainConfig, own_encoder: bool = False, end: bool = True) -> None:
    """Compiles the programs ``ag2jax.train(cfg)`` runs, for the profile's default encoder
    architecture (``cfg.encoder_dtype`` applied, as the run applies it) with random weights,
    or with ``own_encoder`` for the run's own encoder (it must exist: Table I compiles its
    next task's run this way while the current one trains), and with ``end`` the run's end
    too (`ag2jax.run_end.compile_run_end`). Nothing for an 'oracle' run, a run with its own encoder
    unless ``own_encoder``, or several local devices (brax's data-parallel trainer runs
    there, compiled by brax)."""
    from ag2jax import api
    from ag2jax.config.load import demo_profile
    from ag2jax.distributed import data_parallel_device_count
    from ag2jax.rl import loop
    from ag2jax.run_end import compile_run_end
    from ag2jax.vision.resnet import init_encoder

    if cfg.reward == "oracle" or (cfg.encoder is not None and not own_encoder):
        return
    if data_parallel_device_count(cfg.ppo.max_devices_per_host) > 1:
        return
    if own_encoder:
        encoder, _ = api.load_run_encoder(cfg)
    else:
        enc_cfg = demo_profile(cfg.profile).encoder_config()
        if cfg.encoder_dtype is not None:
            enc_cfg = dataclasses.replace(enc_cfg, dtype=cfg.encoder_dtype)
        encoder = (init_encoder(enc_cfg, jax.random.PRNGKey(0), cfg.image_size), enc_cfg)
    goal = api.resolve_goal(cfg, None, log=lambda m: None)
    env, eval_env = api.build_env(cfg, encoder, goal.rgb), api.build_eval_env(cfg)
    params = loop.precompile(env, eval_env, cfg.ppo, cfg.seed)
    if end:
        compile_run_end(cfg, env, eval_env, params)
