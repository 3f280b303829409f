"""Multi-process JAX on CPU: two processes form one job (gloo collectives) and pretrain on a
shared global batch; losses and final parameters must match a single-process run of that batch.

Also checks the ``AG2JAX_*`` environment parsing of :mod:`ag2jax.distributed`.
"""

import json
import os
import pathlib
import socket
import subprocess
import sys

import numpy as np
import pytest

from ag2jax.distributed import DistSpec, initialize_from_env, parse_env

_HERE = pathlib.Path(__file__).resolve().parent
WORKER = _HERE / "distributed_worker.py"
TIMEOUT_S = 300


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
            XLA_FLAGS="--xla_force_host_platform_device_count=1",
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
def test_two_process_pretraining_matches_single_process(tmp_path):
    sys.path.insert(0, str(_HERE))
    try:
        import distributed_worker as w
    finally:
        sys.path.remove(str(_HERE))
    from ag2jax.vision.encoder_artifact import load_encoder
    from ag2jax.vision.pretrain import pretrain

    multi = _run_two_process_job(tmp_path / "multi")
    for i, r in enumerate(multi):
        assert (
            r["process_index"] == i and r["process_count"] == 2 and r["info_process_count"] == 2
        ), r
        assert r["device_count"] == 2 and r["final_step"] == w.CFG.num_steps, r
        assert r["envs_per_device_4"] == 2, r
        assert "num_envs=3 must be divisible by the 2 devices" in (r["num_envs_error"] or ""), r
    assert multi[0]["losses"] == multi[1]["losses"] and multi[0]["checksum"] == multi[1]["checksum"]

    single = pretrain(w.CFG, w.make_dataset(), tmp_path / "single", progress=False)
    ref_losses = [m["loss"] for m in single.metrics]
    assert len(ref_losses) == w.CFG.num_steps
    # Step 1: same forward pass on the sharded batch; step 2 also checks the all-reduced gradient.
    np.testing.assert_allclose(multi[0]["losses"], ref_losses, rtol=1e-5)
    np.testing.assert_allclose(multi[0]["checksum"], w.checksum(single.variables), rtol=1e-5)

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
