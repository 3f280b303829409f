"""Encoder pretraining: loss goes down, checkpoints, exact resume after a crash, refusal to
overwrite.

ResNet18 at 32 px on 8 moving-bar clips, 4 clips per batch, 3 negatives.  All runs share one
``PretrainConfig`` so they share one compiled init and train step (losses are evaluated with that
step too).  Data parallel and multi-process pretraining: ``tests/test_distributed.py``.
"""

import csv
import dataclasses

import jax
import numpy as np
import pytest
import scripts
from jax.sharding import NamedSharding, PartitionSpec

from ag2jax.data.clips import ClipDataset, InMemoryClips, gather_frames, moving_bar_clips
from ag2jax.vision.encoder_artifact import load_encoder
from ag2jax.vision.pretrain import pretrain
from ag2jax.vision.pretrain_config import PretrainConfig
from ag2jax.vision.pretrain_data import make_batch, sample_batch_indices
from ag2jax.vision.pretrain_step import (
    DATA_AXIS,
    chunk_frames_spec,
    init_state,
    make_mesh,
    make_train_chunk,
    make_train_step,
    precompile_train_step,
)
from ag2jax.vision.resnet import EncoderConfig

CFG = PretrainConfig(
    encoder=EncoderConfig(depth=18, embed_dim=32),
    batch_clips=4,
    lr=3e-4,
    resolution=32,
    num_steps=4,
    log_every=1,
    ckpt_every=2,
    num_negatives=3,
    seed=0,
)


@pytest.fixture(scope="module")
def dataset():
    return InMemoryClips(moving_bar_clips(num_clips=8, length=12, size=32, seed=0))


@pytest.fixture(scope="module")
def full_run(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("pretrain") / "full"
    return pretrain(CFG, dataset, out, progress=False), out


class CrashingClips:
    """Wraps a dataset and raises once frames for update ``crash_step`` are requested."""

    def __init__(self, inner: ClipDataset, crash_step: int, batch_clips: int) -> None:
        self.inner, self.num_clips, self.lengths = inner, inner.num_clips, inner.lengths
        self.budget = crash_step * batch_clips  # frames() is called once per clip of each batch

    def frames(self, clip_index, frame_indices):
        if self.budget <= 0:
            raise RuntimeError("simulated crash")
        self.budget -= 1
        return self.inner.frames(clip_index, frame_indices)


def test_dataset_protocol(dataset):
    assert isinstance(dataset, ClipDataset)
    assert dataset.num_clips == 8 and dataset.lengths.tolist() == [12] * 8
    f = dataset.frames(3, np.array([0, 5, 11]))
    assert f.shape == (3, 32, 32, 3) and f.dtype == np.uint8
    small = InMemoryClips(moving_bar_clips(2, 4, 48), resolution=32)
    assert small.frames(1, np.array([0])).shape == (1, 32, 32, 3)
    with pytest.raises(ValueError, match=">= 3"):
        InMemoryClips([np.zeros((2, 8, 8, 3), np.uint8)])


def test_batches_are_pure_in_seed_and_step(dataset):
    a = sample_batch_indices(CFG, dataset.lengths, 5)
    b = sample_batch_indices(CFG, dataset.lengths, 5)
    c = sample_batch_indices(CFG, dataset.lengths, 6)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not (np.array_equal(a[0], c[0]) and np.array_equal(a[1], c[1]))
    clip_ids, frame_idx = a
    assert (
        len(set(clip_ids.tolist())) == CFG.batch_clips
    )  # distinct clips: negatives never the same clip
    assert np.all(np.diff(frame_idx, axis=1) > 0)
    assert make_batch(CFG, dataset, 5).shape == (4, 3, 32, 32, 3)


@pytest.mark.parametrize("loss", ["tcn", "vip"])
def test_chunk_indices_are_the_per_update_formula(dataset, loss):
    # one call for a chunk = key_s = fold_in(root_key(seed, DATA_STREAM), s) for each s
    from ag2jax.vision.pretrain_config import DATA_STREAM, root_key
    from ag2jax.vision.pretrain_data import _batch_indices, sample_chunk_indices

    cfg = dataclasses.replace(CFG, loss=loss)
    clip_ids, frame_idx = sample_chunk_indices(cfg, dataset.lengths, 7, 5)
    assert clip_ids.shape == (5, 4) and frame_idx.shape[:2] == (5, 4)
    for i, s in enumerate(range(7, 12)):
        key = jax.random.fold_in(root_key(cfg.seed, DATA_STREAM), s)
        want = _batch_indices(key, jax.numpy.asarray(dataset.lengths, "int32"), 4, loss)
        np.testing.assert_array_equal(clip_ids[i], want[0])
        np.testing.assert_array_equal(frame_idx[i], want[1])


def test_gather_in_one_operation_equals_clip_by_clip(dataset):
    # the benchmark's wrapper: only the protocol (no ``array``), so read clip by clip
    by_clip = scripts.load("pretrain_feed").ClipByClip
    ids, idx = (
        np.array([[3, 0], [7, 7]]),
        np.array([[[0, 4, 11], [1, 2, 3]], [[5, 6, 9], [0, 1, 2]]]),
    )
    got = gather_frames(dataset, ids, idx, 32)
    assert got.shape == (2, 2, 3, 32, 32, 3)
    np.testing.assert_array_equal(got, gather_frames(by_clip(dataset), ids, idx, 32))
    np.testing.assert_array_equal(got[0, 0], dataset.frames(3, np.array([0, 4, 11])))
    with pytest.raises(IndexError):
        gather_frames(dataset, np.array([1]), np.array([[0, 1, 12]]), 32)  # clip has 12 frames
    with pytest.raises(IndexError):
        gather_frames(dataset, np.array([8]), np.array([[0, 1, 2]]), 32)
    # a padded chunk: n batches, then zeros, the same with either reader
    from ag2jax.vision.pretrain_data import make_chunk

    cfg = dataclasses.replace(CFG, updates_per_call=3)
    chunk = make_chunk(cfg, dataset, 2, 2, (1, 3))
    assert chunk.shape == (3, 2, 3, 32, 32, 3) and not chunk[2].any()
    np.testing.assert_array_equal(chunk, make_chunk(cfg, by_clip(dataset), 2, 2, (1, 3)))
    np.testing.assert_array_equal(chunk[1], make_batch(CFG, dataset, 3)[1:3])


def test_feeder_blocks_are_the_chunks(dataset):
    from ag2jax.vision.pretrain_data import ChunkFeeder, make_chunk

    cfg = dataclasses.replace(CFG, updates_per_call=3)
    feeder = ChunkFeeder(cfg, dataset, (0, 4), block_calls=2)  # blocks of 6 updates
    for first, n in [(0, 3), (4, 3), (11, 2), (3, 3)]:  # within a block, across, padded, back
        np.testing.assert_array_equal(feeder(first, n), make_chunk(cfg, dataset, first, n, (0, 4)))
    assert len(feeder.blocks) <= 2


def _fixed_loss(variables, frames) -> float:
    """Mean TCN loss (training-mode BatchNorm) of the fixed frames [8, 3, R, R, 3] under
    ``variables`` (None: the initial encoder), as two batches of 4 clips with the negatives of
    update 1: by the shared compiled train step, whose loss is that of the state it is given
    (before its update). Inputs are placed as :func:`pretrain` places them (same executable)."""
    mesh = make_mesh()
    repl, data = NamedSharding(mesh, PartitionSpec()), NamedSharding(mesh, PartitionSpec(DATA_AXIS))
    losses = []
    for half in (frames[:4], frames[4:]):
        state = init_state(CFG)  # fresh buffers (the step donates its input state), same rng
        if variables is not None:
            state = state.replace(**jax.device_put(variables, repl))
        metrics = make_train_step(CFG)(state, {"frames": jax.device_put(half, data)})[1]
        losses.append(float(metrics["loss"]))
    return float(np.mean(losses))


def test_loss_decreases(full_run, dataset):
    result, out = full_run
    frames = gather_frames(dataset, np.arange(8), np.tile([[1, 5, 10]], (8, 1)), 32)
    before = _fixed_loss(None, frames)
    after = _fixed_loss(result.variables, frames)
    assert after < 0.9 * before, (before, after)
    assert [int(m["step"]) for m in result.metrics] == list(range(1, CFG.num_steps + 1))
    assert all(np.isfinite(m["loss"]) for m in result.metrics)


def test_run_artifacts(full_run):
    result, out = full_run
    assert result.final_step == CFG.num_steps and result.encoder_path == out / "encoder"
    variables, enc_cfg = load_encoder(out / "encoder")
    assert enc_cfg == CFG.encoder
    np.testing.assert_array_equal(
        np.asarray(variables["params"]["head"]["kernel"]),
        np.asarray(result.variables["params"]["head"]["kernel"]),
    )
    assert sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit()) == [
        2,
        4,
    ]
    with (out / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["step", "loss", "l_tcn", "l_vip", "l_reg", "clips_per_s"]
    assert [float(r["loss"]) for r in rows] == [m["loss"] for m in result.metrics]
    assert any(p.name.startswith("events.out.tfevents") for p in (out / "tb").iterdir())


def test_resume_after_crash_is_exact(full_run, dataset, tmp_path):
    result, _ = full_run
    out = tmp_path / "crashy"
    with pytest.raises(RuntimeError, match="simulated crash"):
        pretrain(CFG, CrashingClips(dataset, crash_step=3, batch_clips=4), out, progress=False)
    assert not (out / "encoder").exists()
    with (out / "metrics.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 3  # step 3 ran past the step-2 checkpoint
    resumed = pretrain(CFG, dataset, out, progress=False)
    assert resumed.final_step == result.final_step == CFG.num_steps
    assert [m["step"] for m in resumed.metrics] == [m["step"] for m in result.metrics]
    assert [m["loss"] for m in resumed.metrics] == [m["loss"] for m in result.metrics]
    for a, b in zip(jax.tree.leaves(resumed.variables), jax.tree.leaves(result.variables)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_finished_run_is_not_overwritten(full_run, dataset):
    result, out = full_run
    stamp = (out / "encoder" / "variables.msgpack").stat().st_mtime_ns
    with pytest.raises(FileExistsError, match="resume=True"):
        pretrain(CFG, dataset, out, resume=False, progress=False)
    again = pretrain(CFG, dataset, out, resume=True, progress=False)  # already finished: just loads
    assert again.final_step == CFG.num_steps and [m["loss"] for m in again.metrics] == [
        m["loss"] for m in result.metrics
    ]
    assert (out / "encoder" / "variables.msgpack").stat().st_mtime_ns == stamp
    with pytest.raises(ValueError, match="lr"):
        pretrain(dataclasses.replace(CFG, lr=1e-3), dataset, out, progress=False)


def test_config_validation():
    with pytest.raises(ValueError, match="tcn, vip"):
        PretrainConfig(loss="triplet")
    with pytest.raises(ValueError, match="num_negatives \\+ 1 = 4"):
        PretrainConfig(batch_clips=3, num_negatives=3)
    with pytest.raises(ValueError, match="batch_clips=4 distinct clips"):
        pretrain(
            CFG,
            InMemoryClips(moving_bar_clips(3, 5, 32)),
            "/nonexistent/never-created",
            progress=False,
        )
    assert PretrainConfig.from_dict(CFG.to_dict()) == CFG


def test_vip_objective_step(dataset):
    cfg = dataclasses.replace(CFG, loss="vip")
    # the initial state does not depend on the objective: CFG's (compiled) init serves
    state, step = init_state(CFG), make_train_step(cfg)
    batch = make_batch(cfg, dataset, 0)
    assert batch.shape == (4, 4, 32, 32, 3)  # (o_0, o_t, o_t+1, goal) per clip
    head0 = np.asarray(state.params["head"]["kernel"]).copy()
    state, m = step(state, {"frames": batch})
    assert (
        int(state.step) == 1
        and np.isfinite(float(m["l_vip"]))
        and np.isfinite(float(m["grad_norm"]))
    )
    assert not np.array_equal(np.asarray(state.params["head"]["kernel"]), head0)


def test_precompiled_update_is_not_compiled_again(dataset):
    """``precompile_train_step`` (run by the chain while the demos render) compiles the chunk
    of updates `pretrain` calls, without data: the first real call then hands no program to
    XLA (a call of a config never compiled here hands at least one)."""
    from ag2jax.eval import compiles

    cfg = dataclasses.replace(CFG, lr=2e-4, seed=7)  # programs of its own (init and update)
    mesh = make_mesh()
    spec = chunk_frames_spec(cfg, mesh)
    frames = jax.device_put(np.zeros(spec.shape, np.uint8), spec.sharding)
    n = jax.device_put(np.int32(3), NamedSharding(mesh, PartitionSpec()))
    c0 = compiles.counts()
    precompile_train_step(cfg)
    c1 = compiles.counts()
    state = make_train_chunk(cfg)(init_state(cfg), frames, n)[0]
    assert (c1 - c0).programs >= 2 and (compiles.counts() - c1).programs == 0
    assert int(state.step) == 3  # the padding batches 3..K-1 were skipped
    other = dataclasses.replace(CFG, lr=5e-4)
    c2 = compiles.counts()
    make_train_chunk(other)(init_state(other), frames, n)
    assert (compiles.counts() - c2).programs >= 1


def test_updates_per_call_groups_the_same_updates(dataset, tmp_path):
    """13 updates as one call of 10 and a padded call of 3 (the default ``updates_per_call``)
    end bit for bit where 13 calls of one update end, with the same logged losses."""
    cfg = dataclasses.replace(CFG, num_steps=13, log_every=13, ckpt_every=13)
    assert cfg.updates_per_call == 10
    grouped = pretrain(cfg, dataset, tmp_path / "k10", progress=False)
    single_cfg = dataclasses.replace(cfg, updates_per_call=1)
    single = pretrain(single_cfg, dataset, tmp_path / "k1", progress=False)
    assert grouped.final_step == single.final_step == 13
    assert [m["loss"] for m in grouped.metrics] == [m["loss"] for m in single.metrics]
    for a, b in zip(jax.tree.leaves(grouped.variables), jax.tree.leaves(single.variables)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="updates_per_call"):
        dataclasses.replace(cfg, updates_per_call=0)


def test_time_budget_stops_checkpointed_and_resumes_exactly(full_run, dataset, tmp_path):
    result, _ = full_run
    out = tmp_path / "budget"
    short = pretrain(CFG, dataset, out, progress=False, max_seconds=1e-9)  # spent after one update
    assert short.final_step == 1 < CFG.num_steps
    assert (out / "encoder" / "encoder_config.json").is_file()  # usable encoder at step 1
    assert sorted(int(p.name) for p in (out / "checkpoints").iterdir() if p.name.isdigit()) == [1]
    assert [m["step"] for m in short.metrics] == [1.0]
    rest = pretrain(CFG, dataset, out, progress=False)  # resume: same trajectory
    assert rest.final_step == CFG.num_steps
    assert [m["loss"] for m in rest.metrics] == [m["loss"] for m in result.metrics]
    for a, b in zip(jax.tree.leaves(rest.variables), jax.tree.leaves(result.variables)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="max_seconds"):
        pretrain(CFG, dataset, tmp_path / "bad", progress=False, max_seconds=0)


def test_default_encoder_of_another_architecture_is_refused(tmp_path, monkeypatch):
    """A default encoder built before its profile changed architecture (here the standard
    width 64 where the 'cpu' profile now has its narrow one) is neither used nor rebuilt over:
    one line says what to do, and the directory is untouched."""
    from ag2jax import pipeline
    from ag2jax.config import demo_profile
    from ag2jax.eval.encoders import write_provenance
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import init_encoder

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path))
    want = demo_profile("cpu").encoder_config()
    old = dataclasses.replace(want, width=64)
    assert want.width != 64
    enc = pipeline.default_paths("cpu")["encoder"]
    save_encoder(enc, init_encoder(old, jax.random.PRNGKey(0), 16), old)
    write_provenance(enc, "test", ["lid"])
    stamp = (enc / "variables.msgpack").stat().st_mtime_ns
    with pytest.raises(ValueError, match="move that directory away") as e:
        pipeline.default_encoder("cpu", log=None)
    assert "\n" not in str(e.value) and "width=64" in str(e.value)
    assert (enc / "variables.msgpack").stat().st_mtime_ns == stamp


def test_the_runs_compile_waits_for_the_update_compile_and_the_chain_waits_for_it(
    tmp_path, monkeypatch
):
    """`train`'s compile of the run's programs (``after``) starts only once the pretraining
    update has compiled, so the two compiles never compete; the pretraining waits for the
    update's compile; the chain returns only after both; an existing encoder runs nothing."""
    import threading
    import time
    import types

    from ag2jax import pipeline
    from ag2jax.data import dataset as dataset_mod
    from ag2jax.eval import encoders
    from ag2jax.vision import pretrain as pretrain_mod
    from ag2jax.vision import pretrain_step

    events: list[str] = []
    lock = threading.Lock()

    def note(what: str) -> None:
        with lock:
            events.append(what)

    def update_compile(cfg, mesh=None):
        time.sleep(0.3)
        note("update compiled")

    def fake_pretrain(cfg, dataset, out, **kw):
        note("pretraining")
        return types.SimpleNamespace(encoder_path=tmp_path / "enc")

    def run_compile():
        note("run compile starts")
        time.sleep(0.3)
        note("run compiled")

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path))
    monkeypatch.setattr(pretrain_step, "precompile_train_step", update_compile)
    monkeypatch.setattr(pipeline, "prepare_data", lambda *a, **k: note("data") or tmp_path)
    monkeypatch.setattr(dataset_mod, "load_clip_dataset", lambda *a, **k: None)
    monkeypatch.setattr(pretrain_mod, "pretrain", fake_pretrain)
    monkeypatch.setattr(encoders, "write_provenance", lambda *a, **k: None)
    enc = pipeline.default_encoder("cpu", log=None, after=run_compile)
    assert enc == tmp_path / "enc"
    assert events.index("run compile starts") > events.index("update compiled")
    assert events.index("pretraining") > max(events.index("update compiled"), events.index("data"))
    assert "run compiled" in events  # before default_encoder returned
    events.clear()
    monkeypatch.setattr(pipeline, "pretrain_encoder", lambda *a, **k: pytest.fail("rebuilt"))
    monkeypatch.setattr(pipeline, "_refuse_other_set", lambda *a, **k: None)
    monkeypatch.setattr(pipeline, "check_default_architecture", lambda *a, **k: None)
    existing = pipeline.default_paths("cpu")["encoder"]
    existing.mkdir(parents=True)
    (existing / pipeline.ENCODER_CONFIG).write_text("{}")
    assert pipeline.default_encoder("cpu", log=None, after=run_compile) == existing
    assert events == []


def test_jobs_in_order_never_overlap_and_their_error_surfaces_at_the_end():
    """`background.in_order`: the jobs run one after another (the second starts after the
    first ended) beside the body, a None job is skipped, and a job's error is raised when the
    body ends, not swallowed."""
    import threading
    import time

    from ag2jax.background import in_order

    spans: list[tuple[str, float, float]] = []
    main = threading.get_ident()

    def job(name: str, fail: bool = False):
        def run():
            assert threading.get_ident() != main
            t = time.perf_counter()
            time.sleep(0.1)
            spans.append((name, t, time.perf_counter()))
            if fail:
                raise RuntimeError(f"{name} failed")

        return run

    with in_order(job("a"), None, job("b")) as (fa, skipped, fb):
        assert skipped is None
    (_, a0, a1), (_, b0, _) = spans
    assert fa.done() and fb.done() and b0 >= a1 > a0
    with pytest.raises(RuntimeError, match="c failed"):
        with in_order(job("c", fail=True)):
            pass


def test_a_progress_line_says_where_the_span_went():
    """Each progress line gives the span since the last one and the seconds of it the loop
    waited for its next batch and spent handing checkpoints over (H200 cold starts showed
    5-11 s stalls between rows, not yet attributed)."""
    import time

    import jax.numpy as jnp

    from ag2jax.vision.pretrain_log import MetricsLog, Waits

    lines: list[str] = []
    log = MetricsLog(CFG, [], None, None, lines.append)
    metrics = {"loss": jnp.float32(0.5), "l_reg": jnp.float32(0.0)}
    now = time.perf_counter()
    log.record(4, metrics, now - 2.0, 0, Waits(data=1.25, save=0.5, since=now - 3.0))
    assert "data wait 1.2s, checkpoint 0.5s" in lines[-1] and "(last 3.0s" in lines[-1]
    log.record(8, metrics, now - 2.0, 0)
    assert "data wait" not in lines[-1] and log.rows[-1]["step"] == 8.0
