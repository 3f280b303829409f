"""The shaped visual-reward run end to end (tiny CPU config): every file a run writes. Its own
file, so ``make test`` can run it on one worker while ``test_train.py`` runs on the other."""

import json
import os
import pathlib
import subprocess
import sys

import jax
import numpy as np
import pytest
from test_train import TINY

from ag2jax.config import TrainConfig, load_config


@pytest.fixture(scope="module")
def encoder_dir(tmp_path_factory):
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import EncoderConfig, init_encoder

    cfg = EncoderConfig(depth=18, embed_dim=32, dtype="bfloat16")
    path = tmp_path_factory.mktemp("enc") / "encoder"
    save_encoder(path, init_encoder(cfg, jax.random.PRNGKey(0), 32), cfg)
    return path


def _artefacts(run: pathlib.Path):
    for name in ("config.json", "goal.png", "metrics.csv", "curve.png", "eval.mp4", "summary.json"):
        assert (run / name).is_file() and (run / name).stat().st_size > 0, name
    assert any((run / "tb").iterdir())
    assert any((run / "checkpoints").iterdir())


@pytest.mark.slow
def test_shaped_visual_run_writes_everything(tmp_path, encoder_dir):
    from ag2jax.api import train

    cfg = load_config(
        "pull_drawer", "cpu", {**TINY, "encoder": str(encoder_dir), "out_dir": str(tmp_path)}
    )
    res = train(cfg, log=lambda m: None)
    _artefacts(res.run_dir)
    s = json.loads((res.run_dir / "summary.json").read_text())
    assert s["episodes"] == 16 and 0.0 <= s["success_rate"] <= 1.0 and s["reward"] == "shaped"
    # the proxy episode is always kept (for `ag2jax retarget RUN_DIR`); no retargeting was asked for
    assert (res.run_dir / "proxy_trajectory.npz").is_file() and "retarget" not in s
    assert [m["step"] for m in res.metrics] == [0, 800, 1600]
    assert np.isfinite(res.metrics[-1]["episode/sum_reward"])  # training episodes, visual reward
    assert 0.0 <= res.metrics[-1]["eval/episode_final_success"] <= 1.0
    stored = json.loads((res.run_dir / "config.json").read_text())
    assert TrainConfig.from_dict(stored).ppo == cfg.ppo
    # a second run with the same config gets a new directory (nothing is overwritten)
    assert res.run_dir.name == "pull_drawer-front-s0-shaped"


def test_a_run_compiled_before_its_encoder_exists_compiles_nothing_again(tmp_path):
    """`make train` on a bare machine compiles the run's programs on a thread while the
    default encoder is built (`run_precompile.precompiling_run`): with a random-init encoder
    of the profile's architecture. The run with the encoder the chain then writes (other
    weights, the same architecture) finds its initial state, epoch and evaluator compiled:
    they hand no program to XLA, nor do its final evaluation and video."""
    from ag2jax import api
    from ag2jax.config.load import demo_profile
    from ag2jax.eval import compiles, policy
    from ag2jax.rl import hyper, loop, networks, trainer
    from ag2jax.run_end import compile_run_end, video_config
    from ag2jax.run_precompile import precompile_run
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import init_encoder

    over = {**TINY, "unroll_length": 5, "out_dir": str(tmp_path)}  # programs of their own
    cfg = load_config("pull_drawer", "cpu", over)
    c0 = compiles.counts()
    precompile_run(cfg)
    assert (compiles.counts() - c0).programs >= 3
    enc_cfg = demo_profile("cpu").encoder_config()
    path = tmp_path / "encoder"
    save_encoder(path, init_encoder(enc_cfg, jax.random.PRNGKey(1), cfg.image_size), enc_cfg)
    run = cfg.replace(encoder=str(path))
    encoder, _ = api.load_run_encoder(run)
    env = api.build_env(run, encoder, api.resolve_goal(run, log=lambda m: None).rgb)
    template, epoch, evaluate = loop.programs(env, api.build_eval_env(run), run.ppo)
    assert template is not env  # the program precompiled for this structure
    inputs = trainer.reward_inputs(env)
    c1 = compiles.counts()
    state = trainer.init(template, run.ppo, run.seed, inputs)
    state, m = epoch(state, inputs, hyper.values(run.ppo))
    evaluate(state.inference_params, jax.random.PRNGKey(0))
    # the run's end too: its final evaluation and the video of its deterministic episode
    _, episode = policy.evaluate(
        api.build_eval_env(run),
        networks.make_policy(env, run.ppo),
        state.inference_params,
        run.eval_episodes,
        seed=run.seed + 1,
    )
    frames = policy.render_frames(
        env, video_config(run), env.task.camera(run.camera), episode.pipeline_state
    )
    assert (compiles.counts() - c1).programs == 0
    assert frames.shape == (env.episode_length + 1, run.video_size, run.video_size, 3)
    # from the initial state's shapes alone (what `train` compiles on a thread while it
    # trains), for another episode count: the evaluation then compiles nothing either
    compile_run_end(run.replace(eval_episodes=3), env, api.build_eval_env(run))
    c2 = compiles.counts()
    policy.evaluate(
        api.build_eval_env(run), networks.make_policy(env, run.ppo), state.inference_params, 3
    )
    assert (compiles.counts() - c2).programs == 0
    # Table I's compile ahead (own_encoder): the next run's own encoder, the program it runs
    made = []

    def record(env, *a):
        made.append(env.structure())
        raise _Recorded

    real = loop.precompile
    loop.precompile = record
    try:
        precompile_run(run)  # a run with its own encoder: nothing without own_encoder
        with pytest.raises(_Recorded):
            precompile_run(run.replace(camera="left", seed=3), own_encoder=True)
    finally:
        loop.precompile = real
    assert made == [env.structure()]


_FROM_PROCESS = """
import json, sys
from ag2jax.config import load_config
from ag2jax.eval import compiles
from ag2jax.run_precompile import start_compile_process
cfg = load_config("pull_drawer", "cpu", json.loads(sys.argv[1]))
job = start_compile_process(cfg)  # the child compiles while this process waits
c0 = compiles.counts()
job()
c = compiles.counts() - c0
print(json.dumps({"programs": c.programs, "cached": c.cached}))
"""


def test_the_compile_process_leaves_nothing_to_compile_here(tmp_path):
    """`train --compile-process`: the child compiles the run's programs into a fresh
    persistent cache; the parent, a fresh process too, then compiles the same programs and
    XLA compiles none of them: every one is read from the cache the child wrote."""
    over = {**TINY, "unroll_length": 6, "out_dir": str(tmp_path / "runs")}
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", None)  # the child sets its own
    out = subprocess.run(
        [sys.executable, "-c", _FROM_PROCESS, json.dumps(over)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    assert counts["programs"] >= 3 and counts["cached"] == counts["programs"], counts


def test_the_compile_process_needs_the_persistent_cache():
    from ag2jax.run_precompile import start_compile_process

    cache = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", None)
    try:
        with pytest.raises(ValueError, match="JAX_COMPILATION_CACHE_DIR"):
            start_compile_process(load_config("pull_drawer", "cpu", TINY))
    finally:
        jax.config.update("jax_compilation_cache_dir", cache)


class _Recorded(Exception):
    """Stops ``precompile_run`` once its programs' env was recorded."""
