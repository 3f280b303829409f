"""A first run that succeeds, your own goal, failures that cost nothing (issue 19): the
end-of-run block, --goal-image / --goal-state, truncated images, failed-run marking, the
whole TaskConfig in config.json, atomic writers, and Ctrl-C on the real CLI. No PPO compile:
the pieces the CLI uses are tested directly."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shlex
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from ag2jax import api, run_status, runs, tasks
from ag2jax.config import load_config
from ag2jax.io import plot_training_curve, read_image_rgb, write_csv, write_json, write_png

ROOT = pathlib.Path(__file__).resolve().parents[1]
ORACLE = {"reward": "oracle"}


def _summary(**over):
    s = {
        "task": "pull_drawer",
        "camera": "front",
        "seed": 0,
        "reward": "shaped",
        "steps": 28800,
        "episodes": 16,
        "successes": 12,
        "success_rate": 0.75,
        "deterministic_success": 1.0,
        "success": 1.0,
        "video": "eval.mp4",
        "wall_s": 312.0,
        "proxy_trajectory": "proxy_trajectory.npz",
    }
    return {**s, **over}


# ----------------------------------------------------------------------------- summary block
def test_end_of_run_block_names_files_and_the_real_next_commands(tmp_path):
    from ag2jax.cli import build_parser

    run = tmp_path / "runs" / "pull_drawer-front-s0-shaped"
    text = run_status.format_run_summary(run, _summary())
    assert "12/16 evaluation episodes" in text and "deterministic policy: success" in text
    for name in ("eval.mp4", "curve.png", "checkpoints"):
        assert str(run / name) in text
    cmds = [ln.split("   #")[0].strip() for ln in text.splitlines() if "python " in ln]
    retarget = shlex.split(cmds[0])
    assert retarget[:3] == ["python", "-m", "ag2jax"]
    args = build_parser().parse_args(retarget[3:])  # the retarget CLI as it really parses
    assert args.command == "retarget" and pathlib.Path(args.run_dir) == run
    assert shlex.split(cmds[1]) == [
        "python",
        "benchmarks/success_table.py",
        "--collect",
        str(run.parent),
    ]
    # retargeted at the end of training: its result instead of the command; a franka run
    # has no proxy episode to retarget
    done = run_status.format_run_summary(run, _summary(retarget={"robot_success": False}))
    assert "robot failure" in done and "ag2jax retarget" not in done
    franka = _summary(deterministic_success=0.0)
    del franka["proxy_trajectory"]
    text = run_status.format_run_summary(run, franka)
    assert "deterministic policy: failure" in text and "ag2jax retarget" not in text


# ----------------------------------------------------------------------------- goal images
def _jpeg(path: pathlib.Path, h=48, w=64) -> pathlib.Path:
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 2] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]  # BGR: a red ramp
    img[h // 2 :, :, 1] = 180
    assert cv2.imwrite(str(path), img)
    return path


def test_goal_image_is_read_as_rgb_resized_and_recorded(tmp_path):
    from ag2jax.io import file_sha256
    from ag2jax.render.goal import read_goal_image

    path = _jpeg(tmp_path / "goal.jpg")
    rgb, rec = read_goal_image(path, 32)
    assert rgb.shape == (32, 32, 3) and rgb[:, -1, 0].mean() > 200  # red stays in channel 0
    assert rec["sha256"] == file_sha256(path) and rec["path"] == str(path.resolve())
    assert rec["original_size"] == [48, 64] and rec["interpolation"] == "INTER_AREA"
    assert rec["stretched"]  # 64x48 -> 32x32
    _, up = read_goal_image(path, 96)
    assert up["interpolation"] == "INTER_LINEAR"


def test_truncated_empty_and_foreign_images_fail_in_one_line_naming_the_file(tmp_path):
    noise = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    assert cv2.imwrite(str(tmp_path / "full.jpg"), cv2.GaussianBlur(noise, (9, 9), 3))
    full = (tmp_path / "full.jpg").read_bytes()
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(full[: len(full) // 2])
    # cv2.imread decodes the cut file without an error (its bottom rows flat grey): the
    # check must come before decoding
    grey = cv2.imread(str(cut))
    assert grey is not None and grey[-10:].std() == 0
    with pytest.raises(ValueError, match=r"goal image .*cut\.jpg is truncated.*FFD9") as e:
        read_image_rgb(cut, "goal image")
    assert "\n" not in str(e.value)
    ok = tmp_path / "ok.png"
    write_png(ok, np.full((8, 8, 3), 9, np.uint8))
    png = ok.read_bytes()
    (tmp_path / "cut.png").write_bytes(png[:-12])  # the IEND chunk cut off
    with pytest.raises(ValueError, match=r"cut\.png is truncated.*IEND"):
        read_image_rgb(tmp_path / "cut.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty\.png is empty"):
        read_image_rgb(tmp_path / "empty.png")
    (tmp_path / "notes.png").write_text("hello")
    with pytest.raises(ValueError, match=r"notes\.png could not be read as an image"):
        read_image_rgb(tmp_path / "notes.png")
    with pytest.raises(FileNotFoundError, match=r"nope\.png does not exist"):
        read_image_rgb(tmp_path / "nope.png")
    assert (read_image_rgb(ok) == 9).all()


def test_cli_bad_goal_image_fails_before_any_compute(tmp_path, capsys, monkeypatch):
    from ag2jax.cli import main

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path / "home"))  # a default encoder would go here
    full = _jpeg(tmp_path / "g.jpg").read_bytes()
    (tmp_path / "g.jpg").write_bytes(full[:-40])
    out = tmp_path / "runs"
    argv = ["train", "--task", "pull_drawer", "--profile", "cpu", "--out", str(out)]
    assert main([*argv, "--goal-image", str(tmp_path / "g.jpg")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "g.jpg is truncated" in err
    assert not list(out.iterdir()) and not (tmp_path / "home").exists()
    assert main([*argv, "--goal-state", "0.9"]) == 2  # pull_drawer's joint range is [0, 0.5]
    assert "outside the range of joint 'object_joint': [0] to [0.5]" in capsys.readouterr().err
    assert main([*argv, "--goal-state", "0.1,x"]) == 2
    assert "--goal-state expects comma-separated numbers" in capsys.readouterr().err
    assert main([*argv, "--goal-state", "0.3", "--reward", "oracle"]) == 2
    assert "reward 'oracle' ignores them" in capsys.readouterr().err
    assert not list(out.iterdir())


# ----------------------------------------------------------------------------- goal states
def test_goal_state_is_checked_against_the_object_joint_or_workspace():
    from ag2jax.cli.train import parse_goal_state
    from ag2jax.render.goal import check_goal_state

    drawer, cube = tasks.get("pull_drawer"), tasks.get("pick_up_cube")
    assert check_goal_state(drawer, [0.25]) == (0.25,)
    with pytest.raises(ValueError, match=r"must be 1 number\(s\) \(the position of joint"):
        check_goal_state(drawer, (0.1, 0.2))
    with pytest.raises(ValueError, match=r"outside the range of joint"):
        check_goal_state(drawer, (-0.1,))
    assert check_goal_state(cube, (0.0, 0.0, 1.4)) == (0.0, 0.0, 1.4)
    with pytest.raises(ValueError, match=r"outside the task workspace"):
        check_goal_state(cube, (0.0, 0.0, 3.0))
    assert parse_goal_state("0,0,1.4") == (0.0, 0.0, 1.4)
    for bad in ("nan", "", "1,,2"):
        with pytest.raises(ValueError, match="comma-separated numbers"):
            parse_goal_state(bad)
    with pytest.raises(ValueError, match="goal_image or goal_state, not both"):
        load_config("pull_drawer", "cpu", {"goal_image": "a.png", "goal_state": [0.2]})
    with pytest.raises(ValueError, match=r"goal_state of task 'pick_up_cube' must be 3"):
        load_config("pick_up_cube", "cpu", {"goal_state": [0.2]})
    assert load_config("pull_drawer", "cpu", {"goal_state": [0.2]}).goal_state == (0.2,)


def test_the_reward_embeds_the_users_goal(tmp_path, monkeypatch):
    """The visual reward's z_goal is the embedding of the user's image (or of the task
    rendered at the user's object state), not of the task's rendered goal."""
    import jax.numpy as jnp

    import ag2jax.rl.reward as reward_mod

    # a cheap stand-in encoder: the mean colour (no ResNet compile)
    monkeypatch.setattr(
        reward_mod, "embed", lambda v, x, c: jnp.mean(x.astype(jnp.float32), axis=(1, 2))
    )
    user = np.zeros((32, 32, 3), np.uint8)
    user[..., 0] = 200
    write_png(tmp_path / "mine.png", user)
    cfg = load_config("pull_drawer", "cpu", {"goal_image": str(tmp_path / "mine.png")})
    goal = api.resolve_goal(cfg)
    env = api.build_env(cfg, ({}, None), goal.rgb)
    np.testing.assert_array_equal(env.reward_fn.goal_rgb, user)
    np.testing.assert_allclose(np.asarray(env.reward_fn.z_goal), [200.0, 0.0, 0.0])
    assert env.reward_fn.renderer.cfg.show_agent is False  # ours: the agent hidden
    seen = api.build_env(cfg.replace(reward_sees_agent=True), ({}, None), goal.rgb)
    assert seen.reward_fn.renderer.cfg.show_agent is True  # the code's baselines see it
    np.testing.assert_array_equal(seen.reward_fn.goal_rgb, user)
    at = load_config("pull_drawer", "cpu", {"goal_state": [0.2]})
    env_at = api.build_env(at, ({}, None))
    task_goal = api.goal_image(api.build_eval_env(at), at)  # the task's own goal render
    assert np.abs(env_at.reward_fn.goal_rgb.astype(int) - task_goal).max() > 50
    assert api.resolve_goal(at).record == {"source": "state", "state": [0.2]}


def test_run_dir_keeps_the_users_goal_and_resume_uses_it(tmp_path):
    path = _jpeg(tmp_path / "g.jpg")
    cfg = load_config(
        "pull_drawer", "cpu", {"goal_image": str(path), "out_dir": str(tmp_path / "r")}
    )
    goal = api.resolve_goal(cfg)
    run = api.create_run_dir(cfg, None, None, goal)
    stored = json.loads((run / "config.json").read_text())
    assert stored["goal_image"] == str(path) and stored["_goal"]["sha256"] == goal.record["sha256"]
    np.testing.assert_array_equal(read_image_rgb(run / "goal.png"), goal.rgb)
    _jpeg(path, 40, 40)  # the user's file changes after the run started
    notes = []
    again = api.resolve_goal(runs.read_run_config(run), run, notes.append)
    np.testing.assert_array_equal(again.rgb, goal.rgb)  # the stored goal, not the new file
    assert any("changed since the run started" in n for n in notes)
    (run / "goal.png").unlink()
    with pytest.raises(FileNotFoundError, match="goal.png, the goal image this run trained on"):
        api.resolve_goal(cfg, run)
    at = load_config("pull_drawer", "cpu", {"goal_state": [0.2], "out_dir": str(tmp_path / "s")})
    run_at = api.create_run_dir(at, None, None)
    stored = json.loads((run_at / "config.json").read_text())
    assert stored["_goal"] == {"source": "state", "state": [0.2]} and stored["goal_state"] == [0.2]
    assert runs.read_run_config(run_at).goal_state == (0.2,)


# ----------------------------------------------------------------------------- run status
def test_failed_run_is_marked_and_resume_refuses_it(tmp_path, capsys):
    from ag2jax.cli import main

    cfg = load_config("pull_drawer", "cpu", {**ORACLE, "out_dir": str(tmp_path)})
    run = api.create_run_dir(cfg, None, None)
    with pytest.raises(RuntimeError):
        with run_status.RunStatus(run):
            assert run_status.read_status(run)["state"] == "running"
            raise RuntimeError("RESOURCE_EXHAUSTED: out of memory\nfull XLA dump ...")
    status = run_status.read_status(run)
    assert status["state"] == "failed" and status["last_checkpoint"] is None
    assert status["error"] == "RuntimeError: RESOURCE_EXHAUSTED: out of memory"
    with pytest.raises(ValueError, match="failed before its first checkpoint.*start a new run"):
        api.train(resume=run, log=lambda m: None)
    assert main(["train", "--resume", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "RESOURCE_EXHAUSTED" in err and "start a new run" in err


def test_interrupted_run_resumes_from_zero_and_complete_run_refuses(tmp_path):
    cfg = load_config("pull_drawer", "cpu", {**ORACLE, "out_dir": str(tmp_path)})
    run = api.create_run_dir(cfg, None, None)
    with pytest.raises(KeyboardInterrupt):
        with run_status.RunStatus(run):
            raise KeyboardInterrupt
    assert run_status.read_status(run)["state"] == "interrupted"
    logs = []
    start = api.resolve_start(None, run, logs.append)
    assert start.step == 0 and start.run_dir == run and start.cfg == cfg
    assert "previous session was interrupted" in logs[-1]
    with run_status.RunStatus(run):
        pass
    assert run_status.read_status(run)["state"] == "complete"
    with pytest.raises(FileExistsError, match="already complete"):
        api.resolve_start(None, run, logs.append)


# ----------------------------------------------------------------------------- TaskConfig
def _custom_task():
    t = tasks.get("pull_drawer")
    cams = (dataclasses.replace(t.cameras[0], pos=(0.1, -1.4, 1.7)), *t.cameras[1:])
    return dataclasses.replace(t, params=dataclasses.replace(t.params, travel=0.6), cameras=cams)


def test_every_task_round_trips_through_json():
    from ag2jax.tasks.config import task_from_dict, task_to_dict

    for name in tasks.names():
        t = tasks.get(name)
        assert task_from_dict(json.loads(json.dumps(task_to_dict(t)))) == t
    d = task_to_dict(tasks.get("pull_drawer"))
    del d["params"]["travel"]
    with pytest.raises(ValueError, match=r"task.params: missing field\(s\) \['travel'\]"):
        task_from_dict(d)
    with pytest.raises(ValueError, match="unknown 'boat'"):
        task_from_dict({**task_to_dict(tasks.get("pull_drawer")), "family": "boat"})


def test_custom_task_is_stored_whole_and_rebuilt_on_resume(tmp_path, capsys):
    from ag2jax.cli import main

    custom = _custom_task()
    cfg = load_config(custom, "cpu", {**ORACLE, "out_dir": str(tmp_path)})
    run = api.create_run_dir(cfg, None, None)
    logs = []
    back = runs.read_run_config(run, logs.append)
    assert back.task == custom and back == cfg
    assert "differs from the registry's 'pull_drawer' in:" in logs[0]
    assert "cameras[0].pos" in logs[0] and "params.travel" in logs[0]
    # requesting another task for the run: refused in one line naming the fields
    assert main(["train", "--resume", str(run), "--task", "pull_drawer"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "params.travel: 0.6 != 0.5" in err
    # a hand-edited config.json: the task cannot be rebuilt as stored
    stored = json.loads((run / "config.json").read_text())
    write_json(run / "config.json", {**stored, "task": "push_drawer"})
    with pytest.raises(ValueError, match="_task is named 'pull_drawer' but task is 'push_drawer'"):
        runs.read_run_config(run)
    # a config.json written before whole tasks were stored: the registry's, saying so
    legacy = {k: v for k, v in stored.items() if k != "_task"}
    write_json(run / "config.json", legacy)
    logs.clear()
    assert runs.read_run_config(run, logs.append).task == tasks.get("pull_drawer")
    assert "records only the task name" in logs[0]


# ----------------------------------------------------------------------------- atomic writes
def test_run_files_are_replaced_atomically(tmp_path, monkeypatch):
    """Every writer of a file rewritten during a run goes through a temporary file and
    os.replace: with os.replace failing, the previous file is intact and no temp is left."""
    import ag2jax.io as io_mod

    cfg = load_config("pull_drawer", "cpu", {**ORACLE, "out_dir": str(tmp_path)})
    run = api.create_run_dir(cfg, None, None)
    run_status.write_status(run, "running")
    rows = [{f: 1.0 for f in runs.CSV_FIELDS}]
    write_csv(run / "metrics.csv", rows, runs.CSV_FIELDS)
    plot_training_curve(rows, run / "curve.png", "t")
    write_json(run / "summary.json", {"ok": 1})
    write_png(run / "goal.png", np.zeros((4, 4, 3), np.uint8))
    before = {p.name: p.read_bytes() for p in run.iterdir()}

    def crash(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(io_mod.os, "replace", crash)
    writers = {
        "config.json": lambda: runs.write_run_config(run, cfg, None, None, "gpu", {}),
        "status.json": lambda: run_status.write_status(run, "failed", error="x"),
        "metrics.csv": lambda: write_csv(run / "metrics.csv", rows * 2, runs.CSV_FIELDS),
        "curve.png": lambda: plot_training_curve(rows * 2, run / "curve.png", "u"),
        "summary.json": lambda: write_json(run / "summary.json", {"ok": 2}),
        "goal.png": lambda: write_png(run / "goal.png", np.ones((4, 4, 3), np.uint8)),
    }
    for name, write in writers.items():
        with pytest.raises(OSError, match="No space left"):
            write()
        assert (run / name).read_bytes() == before[name], name
    assert sorted(p.name for p in run.iterdir()) == sorted(before)  # no temporary file left


# ----------------------------------------------------------------------------- Ctrl-C, real CLI
# `python -m ag2jax ARGS` with Python's own SIGINT handler: pytest-xdist workers ignore SIGINT
# and a child inherits that, so the child sets the handler a user's terminal process has.
_WITH_SIGINT = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv = ['ag2jax', *sys.argv[1:]]; runpy.run_module('ag2jax', run_name='__main__')"
)


def test_ctrl_c_on_the_real_cli_exits_130_with_the_resume_command(tmp_path):
    """``python -m ag2jax train`` in a subprocess, SIGINT once its run directory exists
    (before any compile): exit 130, status 'interrupted', the exact --resume command."""
    out = tmp_path / "runs"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "AG2JAX_HOME": str(tmp_path / "home")}
    argv = ["train", "--task", "pull_drawer", "--reward", "oracle", "--profile", "cpu"]
    proc = subprocess.Popen(
        [sys.executable, "-c", _WITH_SIGINT, *argv, "--out", str(out)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + 120
        while not list(out.glob("*/status.json")) and proc.poll() is None:
            assert time.time() < deadline, "no run directory after 120 s"
            time.sleep(0.05)
        time.sleep(0.3)  # inside the run's status block
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    run = out / "pull_drawer-front-s0-oracle"
    assert proc.returncode == 130, err
    assert f"restart it from step 0 with: python -m ag2jax train --resume {run}" in err
    assert run_status.read_status(run)["state"] == "interrupted"
    assert "Traceback" not in err


def test_a_ctrl_c_python_would_lose_is_sent_again_and_stops_the_run(monkeypatch, tmp_path, capsys):
    """Ctrl-C raised where Python does not propagate it (a finaliser: it goes to
    ``sys.unraisablehook``) is taken silently and sent again a moment later, and the run stops
    at its next log line in any case: exit 130 and the message; SIGINT's handler and the hook
    are restored after the run."""
    from ag2jax.cli import ctrl_c
    from ag2jax.cli import train as cli_train

    run, lines, sent = tmp_path / "run", [], []
    hook = sys.unraisablehook

    class Timer:  # records the re-sent signal instead of sending it to this test process
        def __init__(self, delay, fn, args):
            self.call = (delay, fn, args)

        def start(self):
            sent.append(self.call)

        def cancel(self):
            sent.append("cancelled")

    class Finalised:
        def __del__(self):  # where Python hands the exception to sys.unraisablehook
            signal.getsignal(signal.SIGINT)(signal.SIGINT, None)

    def fake_train(on_start, on_checkpoint, log, **kw):
        on_start(run)
        log("set up")
        obj = Finalised()
        del obj  # Ctrl-C lands in its finaliser: lost to the run
        for step in range(3):
            log(f"step {step}")
            lines.append(step)
        raise AssertionError("the run went on after Ctrl-C")

    monkeypatch.setattr(api, "train", fake_train)
    monkeypatch.setattr(ctrl_c.threading, "Timer", Timer)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # a terminal's handler
    try:
        assert cli_train._train_reporting(cli_train._Progress()) == 130
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)
    assert sys.unraisablehook is hook and lines == []
    # sent again once, and that timer cancelled when the run ended
    assert sent == [(ctrl_c.CtrlC.RETRY_S, os.kill, (os.getpid(), signal.SIGINT)), "cancelled"]
    out, err = capsys.readouterr()
    assert "set up" in out and "step 0" not in out and "Exception ignored" not in err
    assert f"interrupted: no checkpoint was written yet in {run}" in err


def test_retargeting_uses_the_runs_own_task(tmp_path):
    """``retarget RUN_DIR`` rebuilds the task the run stored (a custom camera and travel
    here), not the registry's task of that name; a plan refuses a task of another name."""
    from ag2jax.retarget.retarget import as_task, plan
    from ag2jax.retarget.run import run_task

    custom = _custom_task()
    cfg = load_config(custom, "cpu", {**ORACLE, "out_dir": str(tmp_path)})
    run = api.create_run_dir(cfg, None, None)
    assert run_task(run, lambda m: None) == custom != tasks.get("pull_drawer")
    assert run_task(tmp_path) is None  # a bare trajectory folder: the registry's task
    assert as_task("pull_drawer") == tasks.get("pull_drawer") and as_task(custom) is custom

    class Traj:
        task = "open_door"

    with pytest.raises(ValueError, match="of task 'open_door', not 'pull_drawer'"):
        plan(Traj(), task=custom)
