"""Pretraining beyond one device, against one single-process reference run.

Every pretraining run here uses the CPU profile's config (``pipeline.pretrain_config('cpu', 2)``,
``distributed_worker.CFG``), so the in-process runs share one compiled init and train step:

* a job of two processes with two CPU devices each (gloo collectives between the processes, the
  global batch sharded over all four devices, the state replicated on them) pretrains on a shared
  global batch; its losses and final parameters must match the single-process, single-device
  reference run of that batch (data parallel over the local devices and across processes);
* your own videos end to end (``make pretrain DATA=DIR``): agent masks computed from the videos
  alone by the real MediaPipe (``.venv-human``, built by ``make test``), written as mask videos,
  then agent removal and pretraining through the CLI.

Also checks the ``AG2JAX_*`` environment parsing of :mod:`ag2jax.distributed`.
"""

import json
import os
import pathlib
import socket
import subprocess
import sys

import cv2
import numpy as np
import pytest

from ag2jax.distributed import DistSpec, initialize_from_env, parse_env

_HERE = pathlib.Path(__file__).resolve().parent
WORKER = _HERE / "distributed_worker.py"
TIMEOUT_S = 300
LOCAL_DEVICES = 2  # per process of the 2-process job


def _worker_module():
    sys.path.insert(0, str(_HERE))
    try:
        import distributed_worker as w
    finally:
        sys.path.remove(str(_HERE))
    return w


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The single-process, single-device run of the worker's config and data."""
    from ag2jax.vision.pretrain import pretrain

    w = _worker_module()
    return pretrain(w.CFG, w.make_dataset(), tmp_path_factory.mktemp("single"), progress=False)


def test_parse_env():
    assert parse_env({}) is None
    spec = parse_env(
        {
            "AG2JAX_COORDINATOR": "10.0.0.1:1234",
            "AG2JAX_NUM_PROCESSES": "4",
            "AG2JAX_PROCESS_ID": "3",
            "AG2JAX_LOCAL_DEVICE_IDS": "0, 1",
        }
    )
    assert spec == DistSpec("10.0.0.1:1234", 4, 3, (0, 1))
    with pytest.raises(ValueError, match="AG2JAX_NUM_PROCESSES, AG2JAX_PROCESS_ID are missing"):
        parse_env({"AG2JAX_COORDINATOR": "h:1"})
    with pytest.raises(ValueError, match="AG2JAX_COORDINATOR is missing"):
        parse_env({"AG2JAX_NUM_PROCESSES": "2", "AG2JAX_PROCESS_ID": "0"})
    with pytest.raises(ValueError, match="must lie in"):
        parse_env(
            {"AG2JAX_COORDINATOR": "h:1", "AG2JAX_NUM_PROCESSES": "2", "AG2JAX_PROCESS_ID": "2"}
        )
    with pytest.raises(ValueError, match="host:port"):
        parse_env(
            {"AG2JAX_COORDINATOR": "h", "AG2JAX_NUM_PROCESSES": "2", "AG2JAX_PROCESS_ID": "0"}
        )
    with pytest.raises(ValueError, match="must be an integer"):
        parse_env(
            {"AG2JAX_COORDINATOR": "h:1", "AG2JAX_NUM_PROCESSES": "two", "AG2JAX_PROCESS_ID": "0"}
        )
    with pytest.raises(ValueError, match="AG2JAX_LOCAL_DEVICE_IDS is set"):
        parse_env({"AG2JAX_LOCAL_DEVICE_IDS": "0"})


def test_initialize_without_env_is_single_process():
    info = initialize_from_env({})
    assert (
        info.process_count == 1
        and info.process_index == 0
        and info.is_primary
        and not info.multi_process
    )
    assert initialize_from_env({}) == info  # idempotent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _last_json(stdout: str) -> dict:
    """The worker's result line (gloo prints connection notes on stdout too)."""
    lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise AssertionError(f"no JSON result line in worker stdout:\n{stdout}")
    return json.loads(lines[-1])


def _run_two_process_job(out_dir: pathlib.Path) -> list[dict]:
    port = _free_port()
    procs = []
    for pid in range(2):
        env = {
            k: v for k, v in os.environ.items() if not k.startswith("AG2JAX_") and k != "XLA_FLAGS"
        }
        env.update(
            JAX_PLATFORMS="cpu",
            XLA_FLAGS=f"--xla_force_host_platform_device_count={LOCAL_DEVICES}",
            AG2JAX_COORDINATOR=f"127.0.0.1:{port}",
            AG2JAX_NUM_PROCESSES="2",
            AG2JAX_PROCESS_ID=str(pid),
            PYTHONPATH=os.pathsep.join([str(_HERE.parent), env.get("PYTHONPATH", "")]),
        )
        procs.append(
            subprocess.Popen(
                [sys.executable, str(WORKER), str(out_dir)],
                env=env,
                text=True,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
        )
    outputs = []
    try:
        for p in procs:
            outputs.append(p.communicate(timeout=TIMEOUT_S))
    except subprocess.TimeoutExpired:
        for p in procs:
            p.kill()
        details = "\n".join(
            f"--- process {i} stderr ---\n{p.communicate()[1]}" for i, p in enumerate(procs)
        )
        pytest.fail(f"2-process job did not finish within {TIMEOUT_S}s\n{details}")
    for i, (p, (out, err)) in enumerate(zip(procs, outputs)):
        assert p.returncode == 0, (
            f"process {i} exited with {p.returncode}\nstdout:\n{out}\nstderr:\n{err}"
        )
    return [_last_json(out) for out, _ in outputs]


@pytest.mark.slow
def test_two_process_pretraining_matches_single_process(reference, tmp_path):
    from ag2jax.vision.encoder_artifact import load_encoder

    w = _worker_module()
    n_dev = 2 * LOCAL_DEVICES
    multi = _run_two_process_job(tmp_path / "multi")
    for i, r in enumerate(multi):
        assert (
            r["process_index"] == i and r["process_count"] == 2 and r["info_process_count"] == 2
        ), r
        assert r["device_count"] == n_dev and r["local_device_count"] == LOCAL_DEVICES, r
        assert r["final_step"] == w.CFG.num_steps, r
        assert r["envs_per_device_8"] == 8 // n_dev, r
        assert f"num_envs=3 must be divisible by the {n_dev} devices" in (r["num_envs_error"] or "")
        # the compiled step keeps the state replicated on every device of the job
        assert r["state_devices"] == n_dev and r["state_local_shards"] == LOCAL_DEVICES, r
        assert r["extra_update_loss"] == r["losses"][0], r  # the same update, recomputed
    assert multi[0]["losses"] == multi[1]["losses"] and multi[0]["checksum"] == multi[1]["checksum"]

    ref_losses = [m["loss"] for m in reference.metrics]
    assert len(ref_losses) == w.CFG.num_steps
    # Step 1: same forward pass on the sharded batch; step 2 also checks the all-reduced gradient
    # (and BatchNorm statistics) over the 4 devices of 2 processes.
    np.testing.assert_allclose(multi[0]["losses"], ref_losses, rtol=1e-5)
    np.testing.assert_allclose(multi[0]["checksum"], w.checksum(reference.variables), rtol=1e-5)

    out = tmp_path / "multi"
    variables, enc_cfg = load_encoder(out / "encoder")
    assert enc_cfg == w.CFG.encoder
    np.testing.assert_allclose(w.checksum(variables), multi[0]["checksum"], rtol=1e-6)
    with (out / "metrics.csv").open() as f:
        assert (
            len(f.read().strip().splitlines()) == 1 + w.CFG.num_steps
        )  # header + one row per step, once
    events = [p for p in (out / "tb").iterdir() if p.name.startswith("events.out.tfevents")]
    assert len(events) == 1, events  # only process 0 writes tensorboard events
    assert sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit()) == [2]


def test_check_num_envs():
    import jax

    from ag2jax.distributed import check_num_envs, data_parallel_device_count

    n = data_parallel_device_count()
    assert n == jax.device_count()
    assert check_num_envs(8 * n) == 8
    assert data_parallel_device_count(max_devices_per_host=1) == jax.process_count()
    if n > 1:
        with pytest.raises(
            ValueError, match=f"num_envs={8 * n + 1} must be divisible by the {n} devices"
        ):
            check_num_envs(8 * n + 1)


# --------------------------------------------------------------------------- your own videos
# MediaPipe needs numpy < 2, which JAX cannot use: ``make test`` builds ``.venv-human`` (as
# ``make pretrain DATA=DIR`` does) and the masks come from its python, the documented command.
HUMAN_PYTHON = _HERE.parent / ".venv-human" / "bin" / "python"


def _video(path: pathlib.Path, seed: int, n: int = 24, size: int = 48) -> None:
    """A textured scene with a red 'hand' sweeping across it (mp4, like a user's clip)."""
    rng = np.random.default_rng(seed)
    bg = rng.integers(40, 200, (size, size, 3), dtype=np.uint8)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (size, size))
    for t in range(n):
        f = bg.copy()
        x = 2 + t
        f[16:30, x : x + 10] = (255, 0, 0)  # RGB red
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()


def _red(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 180) & (g < 90) & (b < 90)


def _mask_frames(path: pathlib.Path) -> np.ndarray:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while (got := cap.read())[0]:
        frames.append(got[1][..., 0] > 127)
    cap.release()
    return np.stack(frames)


def test_mask_folder_writes_one_mask_video_per_video_and_keeps_existing(tmp_path):
    from ag2jax.data.mask_videos import mask_folder

    videos, masks = tmp_path / "v", tmp_path / "v-masks"
    videos.mkdir()
    for i in range(2):
        _video(videos / f"clip{i}.mp4", i)
    written = mask_folder(videos, masks, _red, log=lambda m: None)
    assert [p.name for p in written] == ["clip0.mp4", "clip1.mp4"]
    frames = _mask_frames(written[0])
    assert frames.shape == (24, 48, 48) and 100 < frames[0].sum() < 200  # the 14 x 10 px patch
    again = mask_folder(videos, masks, lambda f: np.zeros(f.shape[:2], bool), log=lambda m: None)
    assert again == written and _mask_frames(written[0])[0].sum() > 0  # kept, not recomputed


def test_own_videos_to_encoder_with_mediapipe_masks(tmp_path, monkeypatch):
    """``make pretrain DATA=DIR`` step by step: MediaPipe (in ``.venv-human``) masks the clips,
    then agent removal and pretraining through the CLI; no simulator mask anywhere."""
    from ag2jax import pipeline
    from ag2jax.cli import main
    from ag2jax.eval.encoders import seen_families

    assert HUMAN_PYTHON.is_file(), f"{HUMAN_PYTHON} missing: run `make human-venv` (make test does)"
    # the CLI trains the reference's config: one compile serves both (module docstring)
    assert pipeline.pretrain_config("cpu", 2) == _worker_module().CFG
    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path / "home"))
    videos, masks = tmp_path / "my_videos", tmp_path / "my_videos-masks"
    videos.mkdir()
    n = pipeline.pretrain_config("cpu").batch_clips + 1  # a batch samples that many distinct clips
    for i in range(n):
        _video(videos / f"clip{i}.mp4", i)
    cmd = [str(HUMAN_PYTHON), "-m", "ag2jax.data.mask_videos", "--videos", str(videos)]
    done = subprocess.run(
        [*cmd, "--out", str(masks)], capture_output=True, text=True, timeout=TIMEOUT_S
    )
    assert done.returncode == 0, done.stderr[-2000:]
    for i in range(n):
        m = _mask_frames(masks / f"clip{i}.mp4")
        # every frame masked at the clip's size; no person in a textured card: little flagged
        assert m.shape == (24, 48, 48) and m.mean() < 0.2, (i, m.shape, m.mean())
    argv = ["pretrain", "--profile", "cpu", "--data", str(videos), "--masks", str(masks)]
    assert main([*argv, "--steps", "2"]) == 0
    run = tmp_path / "home" / "pretrain-cpu-data-my_videos"
    manifest = json.loads((run / "agent_removed" / "manifest.json").read_text())
    assert manifest["agent_removed"] and len(manifest["clips"]) == n
    assert seen_families(run / "encoder") == ()  # none of the benchmark's families
    prov = json.loads((run / "encoder" / "demo_families.json").read_text())
    assert prov["demo_set"] == "user_videos" and prov["source"] == str(videos.resolve())
