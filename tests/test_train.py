"""Goal-conditioned PPO (tiny CPU configs): oracle learning, visual end-to-end, resume, errors."""

import json
import pathlib

import jax
import numpy as np
import pytest

from ag2jax.config import TrainConfig, load_config

TINY = dict(
    num_envs=8,
    unroll_length=10,
    batch_size=8,
    num_minibatches=2,
    num_updates_per_batch=2,
    num_timesteps=1600,
    num_checkpoints=2,
    num_eval_envs=16,
    eval_episodes=16,
    video_size=32,
    image_size=32,
)  # evaluation sizes as ORACLE's: same eval graphs, compiled once


# Shared by the oracle-learning and resume tests: identical graphs, so the second test hits the
# compilation cache. 5 PPO updates of 1600 env steps per epoch. The privileged attach vector
# (attach_hint) is on: a test of the training loop, not a result; without it this tiny run
# does not attach within 32k steps (measured on CPU, 2026-12-16).
ORACLE = dict(
    reward="oracle",
    attach_hint=True,
    num_envs=16,
    unroll_length=25,
    batch_size=16,
    num_minibatches=4,
    num_updates_per_batch=4,
    num_eval_envs=16,
    eval_episodes=16,
    video_size=32,
    learning_rate=1e-3,
)


@pytest.mark.slow
def test_oracle_ppo_improves_success(tmp_path):
    from ag2jax.api import train

    cfg = load_config(
        "pull_drawer",
        "cpu",
        {
            **ORACLE,
            "out_dir": str(tmp_path),
            "num_timesteps": 32000,
            "num_checkpoints": 4,
            "retarget": True,
        },
    )
    from ag2jax.run_end import retarget_later

    res = train(cfg, log=lambda m: None, retarget_now=False)  # as Table I trains
    first, last = res.metrics[0], res.metrics[-1]
    assert first["step"] == 0  # brax's evaluation of the untrained policy
    assert last["eval/episode_final_success"] > first["eval/episode_final_success"]
    assert res.success_rate > 0.0
    # retarget=True: the trained policy's proxy episode is saved and retargeted to the Panda,
    # here later (retarget_now=False: pending in summary.json until retarget_later).
    assert (res.run_dir / "proxy_trajectory.npz").is_file()
    pending = json.loads((res.run_dir / "summary.json").read_text())
    assert pending["retarget_pending"] is True and "retarget" not in pending
    assert not (res.run_dir / "retarget").exists()
    assert retarget_later(pending, log=lambda m: None)["retarget"]["robot_success"] in (True, False)
    rt = json.loads((res.run_dir / "summary.json").read_text())["retarget"]
    assert isinstance(rt["robot_success"], bool)
    if "error" not in rt:  # the policy attached: joints and the robot video exist
        assert (res.run_dir / "retarget" / "joints.npz").is_file()


@pytest.mark.slow
def test_resume_after_kill_matches_uninterrupted_run(tmp_path):
    """Killed after its first checkpoint, then resumed: the checkpoints hold the whole training
    state (Adam moments, keys), so the run ends with the same parameters as an uninterrupted
    one, bit for bit (each epoch is 3 PPO updates = 300 steps per env = 4 whole episodes, and
    the env restarts every episode from its fixed start state). The metrics row of the killed
    epoch, checkpointed but not yet logged, is logged from the checkpoint."""
    import csv

    from ag2jax import api
    from ag2jax.rl.ppo import list_checkpoints

    over = {**ORACLE, "num_timesteps": 14400, "num_checkpoints": 3}
    whole = api.train(
        load_config("pull_drawer", "cpu", {**over, "out_dir": str(tmp_path / "a")}),
        log=lambda m: None,
    )
    cfg = load_config("pull_drawer", "cpu", {**over, "out_dir": str(tmp_path / "b")})
    assert cfg.ppo.steps_per_epoch == 4800

    class Killed(RuntimeError):
        pass

    def kill(step, path):
        raise Killed(step)

    with pytest.raises(Killed):
        api.train(cfg, log=lambda m: None, on_checkpoint=kill)
    run = tmp_path / "b" / "pull_drawer-front-s0-oracle"
    assert [s for s, _ in list_checkpoints(run)] == [4800]
    assert not (run / "summary.json").exists()
    said = []
    res = api.train(resume=run, log=said.append)
    assert res.run_dir == run and any("from step 4800" in m for m in said)
    assert [s for s, _ in list_checkpoints(run)] == [4800, 9600, 14400]
    assert res.summary["steps"] == 14400 and (run / "summary.json").is_file()
    for a, b in zip(jax.tree.leaves(whole.params), jax.tree.leaves(res.params), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    rows = {
        r: list(csv.DictReader((d / "metrics.csv").open()))
        for r, d in (("whole", whole.run_dir), ("resumed", run))
    }
    assert [int(float(r["step"])) for r in rows["resumed"]] == [0, 4800, 9600, 14400]
    for key in ("reward", "train_success", "success"):
        assert [r[key] for r in rows["resumed"]] == [r[key] for r in rows["whole"]], key


def test_train_runs_refuses_runs_of_other_programs(tmp_path):
    """Runs of one program may differ only in seed, camera and goal: anything else is refused
    in one line naming the field, before any directory or compile (the vmapped training
    itself: tests/test_trainer.py)."""
    from ag2jax import train_runs

    base = {**TINY, "reward": "oracle", "out_dir": str(tmp_path)}
    a = load_config("pull_drawer", "cpu", base)
    b = load_config("pull_drawer", "cpu", {**base, "seed": 1, "camera": "left"})
    c = load_config("pull_drawer", "cpu", {**base, "reward": "similarity"})
    with pytest.raises(ValueError, match="differs from config 0 in 'reward'"):
        train_runs([a, b, c])
    with pytest.raises(ValueError, match="at least one"):
        train_runs([])
    assert not any(tmp_path.iterdir())


def test_bad_inputs(tmp_path):
    from ag2jax.api import train

    with pytest.raises(ValueError, match="unknown task 'nope'"):
        load_config("nope")
    with pytest.raises(ValueError, match="unknown camera 'top'.*front"):
        load_config("pull_drawer", overrides={"camera": "top"})
    with pytest.raises(ValueError, match=r"unknown config key\(s\) \['num_env'\].*num_envs"):
        load_config("pull_drawer", overrides={"num_env": 4})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['bogus'\]"):
        TrainConfig.from_dict({"task": "pull_drawer", "bogus": 1})
    with pytest.raises(ValueError, match="unknown profile"):
        load_config("pull_drawer", "tpu")
    with pytest.raises(ValueError, match="reward mode"):
        load_config("pull_drawer", overrides={"reward": "sparse"})
    # every field's type is checked at load time, in one line naming the key
    for key, value, msg in (
        ("learning_rate", "abc", "ppo.learning_rate must be a number, got 'abc'"),
        ("seed", "abc", "seed must be an int, got 'abc'"),
        ("eval_episodes", "abc", "eval_episodes must be an int"),
        ("alpha", "abc", "alpha must be a number"),
        ("hidden_layers", "abc", "ppo.hidden_layers must be a list of ints, got 'abc'"),
        ("normalize_observations", 1, "ppo.normalize_observations must be true or false"),
        ("ppo", 3, "ppo must be a mapping of PPO fields, got 3"),
    ):
        with pytest.raises(ValueError, match=msg):
            load_config("pull_drawer", overrides={key: value, "out_dir": str(tmp_path / "r")})
    assert not (tmp_path / "r").exists()  # nothing was created
    cfg = load_config(
        "pull_drawer", overrides={"encoder": str(tmp_path / "missing"), "out_dir": str(tmp_path)}
    )
    with pytest.raises(FileNotFoundError, match="encoder path .*missing"):
        train(cfg, log=lambda m: None)
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        train(resume=tmp_path, log=lambda m: None)


def test_cli_errors(capsys, tmp_path):
    from ag2jax.cli import main

    assert main(["train", "--task", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown task 'nope'" in capsys.readouterr().err
    assert (
        main(
            [
                "train",
                "--task",
                "pull_drawer",
                "--encoder",
                str(tmp_path / "x"),
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "encoder path" in capsys.readouterr().err
    both = ["train", "--task", "pull_drawer", "--no-precompile", "--compile-process"]
    assert main([*both, "--out", str(tmp_path)]) == 2
    assert "exclude each other" in capsys.readouterr().err


def test_run_dirs_are_absolute_and_never_reused(tmp_path, monkeypatch):
    """orbax refuses relative checkpoint paths: a relative --out must still work."""
    from ag2jax.config import load_config
    from ag2jax.runs import new_run_dir

    monkeypatch.chdir(tmp_path)
    cfg = load_config("pull_drawer", "cpu", {"out_dir": "runs"})
    a, b = new_run_dir(cfg), new_run_dir(cfg)
    assert a.is_absolute() and a.parent == (tmp_path / "runs").resolve()
    assert a != b and a.is_dir() and b.is_dir()


def test_agent_and_retarget_options_are_validated():
    from ag2jax.config import load_config

    assert load_config("pull_drawer", "cpu", {"agent": "franka"}).agent == "franka"
    with pytest.raises(
        ValueError, match="unknown agent 'ur5'; valid: \\['proxy', 'franka', 'franka_ee'\\]"
    ):
        load_config("pull_drawer", "cpu", {"agent": "ur5"})
    with pytest.raises(ValueError, match="retarget=True needs agent='proxy'"):
        load_config("pull_drawer", "cpu", {"agent": "franka", "retarget": True})


def test_env_options_and_cli_set(tmp_path):
    from ag2jax.api import build_eval_env
    from ag2jax.cli import main
    from ag2jax.cli.train import parse_sets
    from ag2jax.config import load_config
    from ag2jax.envs import ProxyEnvConfig

    cfg = load_config("pull_drawer", "cpu")
    # the env's default is the paper's 0.10 m; the training profiles set the code's 0.2 m
    assert ProxyEnvConfig().interact_radius == 0.10 and cfg.interact_radius == 0.2
    assert build_eval_env(cfg).config.interact_radius == 0.2
    none = TrainConfig(task=cfg.task)  # None: the env's default, not a second copy of it
    assert none.interact_radius is None and build_eval_env(none).config.interact_radius == 0.10
    with pytest.raises(ValueError, match="interact_radius"):
        load_config("pull_drawer", "cpu", {"interact_radius": -1.0})
    assert build_eval_env(cfg).config.max_speed == ProxyEnvConfig().max_speed
    fast = load_config("pull_drawer", "cpu", {"proxy_speed": 3.0})
    assert build_eval_env(fast).config.max_speed == 3.0
    for bad in (0.0, 25.0, "fast"):
        with pytest.raises(ValueError, match="proxy_speed"):
            load_config("pull_drawer", "cpu", {"proxy_speed": bad})
    assert build_eval_env(cfg).config.max_force == ProxyEnvConfig().max_force == 500.0
    soft = load_config("pull_drawer", "cpu", {"proxy_force": 50.0})
    assert build_eval_env(soft).config.max_force == 50.0
    with pytest.raises(ValueError, match=r"proxy_force must be a force in \(0, 1000\] N"):
        load_config("pull_drawer", "cpu", {"proxy_force": 0.0})
    assert cfg.still_frame_chunks is None  # the still_frames default (every frame embedded)
    for bad in (-1, 65, 2.5, "all"):
        with pytest.raises(ValueError, match="still_frame_chunks must be an int"):
            load_config("pull_drawer", "cpu", {"still_frame_chunks": bad})
    assert not build_eval_env(cfg).config.end_lost_object  # not in the code: off by default
    lost = load_config("pick_up_cube", "cpu", {"end_lost_object": True})
    assert build_eval_env(lost).config.end_lost_object
    with pytest.raises(ValueError, match="end_lost_object=True needs agent='proxy'"):
        load_config("pick_up_cube", "cpu", {"end_lost_object": True, "agent": "franka"})
    assert not build_eval_env(cfg).config.attach_hint  # privileged hint: off by default
    hinted = load_config("pull_drawer", "cpu", {"attach_hint": True})
    assert build_eval_env(hinted).config.attach_hint
    with pytest.raises(ValueError, match="attach_hint must be true or false"):
        load_config("pull_drawer", "cpu", {"attach_hint": "yes"})
    with pytest.raises(ValueError, match="unknown config key\\(s\\) \\['render_caster'\\]"):
        load_config("pull_drawer", "cpu", {"render_caster": "fused"})
    assert parse_sets(["image_size=64", "reward=oracle", "hidden_layers=[64, 64]"]) == {
        "image_size": 64,
        "reward": "oracle",
        "hidden_layers": [64, 64],
    }
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_sets(["image_size"])
    assert (
        main(["train", "--task", "pull_drawer", "--set", "bogus_key=1", "--out", str(tmp_path)])
        == 2
    )


def test_native_franka_agent_fits_the_trainer():
    """The "w/o Act.Repr." ablation: ``agent='franka'`` builds the Panda env (joint-delta
    actions) and the programs ``train()`` runs on it (the trainer's init and epoch, the
    evaluator) trace with its shapes: params, optimizer state and the epoch's metrics come
    out as for the proxy. Traced, not compiled (MJX compiles the Panda slowly on CPU): the
    Panda step itself is compiled and stepped in tests/test_retarget.py, and the rest of
    ``train()`` is agent-independent and run on the proxy above."""
    from ag2jax.api import build_env, build_eval_env, goal_image
    from ag2jax.envs.franka import FrankaEnv
    from ag2jax.rl import hyper, loop, trainer

    small = dict(num_envs=2, batch_size=2, unroll_length=10, num_timesteps=160)
    cfg = load_config(
        "pull_drawer", "cpu", {**TINY, **small, "reward": "oracle", "agent": "franka"}
    )
    assert cfg.ppo.steps_per_epoch == 80
    env = build_env(cfg)
    assert isinstance(env, FrankaEnv) and goal_image(env, cfg).shape == (32, 32, 3)
    inputs = trainer.reward_inputs(env)
    state = jax.eval_shape(lambda: trainer.init(env, cfg.ppo, cfg.seed, inputs))
    epoch = trainer.make_epoch(env, cfg.ppo)
    after, m = jax.eval_shape(epoch, state, *inputs, hyper.values(cfg.ppo))
    assert jax.tree.map(lambda x: (x.shape, x.dtype), after) == jax.tree.map(
        lambda x: (x.shape, x.dtype), state
    )
    assert state.env_state.obs.shape == (cfg.ppo.num_envs, env.observation_size)
    policy_out = jax.tree.leaves(state.params.policy)[-1].shape[-1]
    assert policy_out == 2 * env.action_size  # brax's normal tanh: mean and scale per joint
    assert {"episode/sum_reward", "training/policy_loss"} <= set(m)
    ev = loop.Evaluator(build_eval_env(cfg), cfg.ppo)
    out = jax.eval_shape(ev._run, state.inference_params, jax.random.PRNGKey(0))
    assert "success" in out.episode_metrics


def test_train_never_pretrains_silently(tmp_path, monkeypatch):
    """``train(cfg)`` with no encoder and no default encoder built names the command to run and
    creates no run directory; the pipeline (CLI, make train) is what builds the encoder."""
    from ag2jax.api import train

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path / "home"))
    cfg = load_config("pull_drawer", "cpu", {"out_dir": str(tmp_path / "runs")})
    with pytest.raises(FileNotFoundError, match="python -m ag2jax pretrain --profile cpu"):
        train(cfg, log=lambda m: None)
    assert not (tmp_path / "runs").exists() and not (tmp_path / "home").exists()


def test_profile_follows_the_backend(monkeypatch):
    """``train`` without --profile: gpu when JAX's backend is a GPU, else cpu, and says why."""
    from ag2jax.cli.train import auto_profile

    assert auto_profile()[0] == "cpu"  # the tests run on the CPU backend

    class H100:
        device_kind = "NVIDIA H100 80GB HBM3"

    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    monkeypatch.setattr(jax, "devices", lambda *a: [H100()])
    assert auto_profile() == ("gpu", "JAX sees NVIDIA H100 80GB HBM3")


def test_cli_interrupt_and_unwritable_out(tmp_path, capsys, monkeypatch):
    """An unwritable --out fails in one line before any compute; Ctrl-C (or an OS error such as
    a full disk) during training says what was kept and the exact --resume command."""
    from ag2jax import api
    from ag2jax.cli import main

    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    argv = ["train", "--task", "pull_drawer", "--reward", "oracle"]
    assert main([*argv, "--out", str(blocker / "runs")]) == 2
    assert "cannot write there" in capsys.readouterr().err

    def interrupted(cfg=None, resume=None, on_start=None, on_checkpoint=None, **kw):
        run = pathlib.Path(cfg.out_dir).resolve() / "r"
        on_start(run)
        on_checkpoint(8000, run / "checkpoints" / "8000")
        raise KeyboardInterrupt

    monkeypatch.setattr(api, "train", interrupted)
    assert main([*argv, "--out", str(tmp_path / "runs")]) == 130
    err = capsys.readouterr().err
    assert "step 8000" in err and f"--resume {tmp_path / 'runs' / 'r'}" in err

    def disk_full(cfg=None, resume=None, on_start=None, on_checkpoint=None, **kw):
        on_start(pathlib.Path(resume))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(api, "train", disk_full)
    assert main(["train", "--resume", str(tmp_path / "runs" / "r")]) == 1
    assert "No space left on device" in capsys.readouterr().err
