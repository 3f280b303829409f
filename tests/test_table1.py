"""benchmarks/table1.py: per-cell store, resume after a kill, rows never mix, refused configs,
the table's files. ``ag2jax.api.train`` is replaced by a fake that writes a run directory as
the real one does (config.json via ag2jax.runs, metrics.csv, summary.json, a checkpoint), so
no test trains (the real call is one line, `ag2jax.eval.table1.train_run`)."""

from __future__ import annotations

import csv
import json
import pathlib
import time

import pytest
import scripts

from ag2jax.eval import cells as cells_lib
from ag2jax.eval import table1, table1_store
from ag2jax.eval.table1_rows import ROWS, config_maker, encoder_resolver, select_rows

SEL = ["--tasks", "pull_drawer,open_door", "--cameras", "front,left", "--seeds", "0"]


def _script():
    return scripts.load("table1")


def _encoder(path: pathlib.Path, *families: str) -> None:
    from ag2jax.config import demo_profile
    from ag2jax.eval.encoders import write_provenance

    path.mkdir(parents=True)  # the profile's architecture, no weights (nothing loads them)
    cfg = demo_profile("cpu").encoder_config().to_dict()
    meta = {"format": "ag2jax-encoder-v1", "config": cfg}
    (path / "encoder_config.json").write_text(json.dumps(meta))
    (path / "variables.msgpack").write_bytes(b"")
    write_provenance(path, "test", families)


class FakeTrain:
    """Stands in for ``ag2jax.api.train``: a run directory as the real train writes it (its
    config.json through ag2jax.runs), success (seed + len(task)) % 2, the Panda failing,
    one checkpoint; ``kill_at``: raise KeyboardInterrupt in that call, after the run's start
    and its checkpoint; ``agent``: pretend every run was of that agent (a mixing bug)."""

    def __init__(self, kill_at: int | None = None, agent: str | None = None):
        self.calls, self.kill_at, self.agent = [], kill_at, agent
        self.defer = False  # honour retarget_now=False: leave the retargeting pending
        self.on_call = lambda: None

    def __call__(self, cfg=None, *, resume=None, on_start=None, **kw):
        from ag2jax import runs
        from ag2jax.rl import ppo

        if resume is not None:
            run_dir, cfg = pathlib.Path(resume), runs.read_run_config(pathlib.Path(resume))
        else:
            if self.agent:
                cfg = cfg.replace(agent=self.agent, retarget=False)
            run_dir = runs.new_run_dir(cfg)
            enc = pathlib.Path(cfg.encoder) if cfg.encoder else None
            runs.write_run_config(run_dir, cfg, enc, None, "cpu", {"source": "task"})
        self.calls.append((cfg.task.name, cfg.camera, cfg.seed, cfg.reward, resume))
        self.on_call()
        on_start(run_dir)
        ckpt = run_dir / "checkpoints" / "800"
        ckpt.mkdir(parents=True, exist_ok=True)
        (ckpt / ppo.ppo_checkpoint._CONFIG_FNAME).write_text("{}")
        if len(self.calls) == self.kill_at:
            raise KeyboardInterrupt
        (run_dir / "metrics.csv").write_text("step,success\n0,0.0\n800,0.5\n1600,1.0\n")
        ok = (cfg.seed + len(cfg.task.name)) % 2
        summary = {
            "task": cfg.task.name,
            "suite": cfg.task.suite,
            "camera": cfg.camera,
            "seed": cfg.seed,
            "reward": cfg.reward,
            "agent": cfg.agent,
            "steps": cfg.ppo.total_steps,
            "success": float(ok),
            "success_rate": 0.5,
            "device": "cpu",
            "run_dir": str(run_dir),
            "encoder": cfg.encoder,
            "wall_s": 1.0,
        }
        if cfg.retarget and self.defer and not kw.get("retarget_now", True):
            summary["retarget_pending"] = True
        elif cfg.retarget:
            summary["retarget"] = {"robot_success": False}
        (run_dir / "summary.json").write_text(json.dumps(summary))
        (run_dir / "status.json").write_text(json.dumps({"state": "complete"}))
        return type("Result", (), {"summary": summary})()


@pytest.fixture
def home(tmp_path, monkeypatch):
    """$AG2JAX_HOME with stand-ins of every row's encoder source (cpu profile)."""
    from ag2jax.pipeline import default_paths

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path / "home"))
    _encoder(default_paths("cpu")["encoder"], "lid", "knob")
    _encoder(default_paths("cpu", demo_set="in_domain")["encoder"], "drawer", "door")
    _encoder(default_paths("cpu", "agent_aware")["encoder"], "lid")
    _encoder(default_paths("cpu", "vip")["encoder"], "lid")
    _encoder(tmp_path / "home" / "random-init-cpu" / "encoder")
    return tmp_path


@pytest.fixture
def fake(monkeypatch):
    import ag2jax.api

    f = FakeTrain()
    monkeypatch.setattr(ag2jax.api, "train", f)
    return f


def _args(tmp: pathlib.Path, *extra: str) -> list[str]:
    store, runs = str(tmp / "store"), str(tmp / "runs")
    # stand-in trainers and encoders: nothing to measure the encoder-bound limit on
    flags = ["--profile", "cpu", "--store", store, "--runs", runs, "--no-encoder-bound"]
    flags += ["--no-compile-ahead"]  # nothing real to compile
    return [*flags, *SEL, *extra]


def test_killed_table_resumes_without_recomputing(home, fake, capsys):
    """A table killed in its 3rd run keeps its 2 finished runs' cells; --resume makes only the
    rest (the killed run continued from its checkpoint) and never rewrites a stored cell."""
    cli = _script()
    fake.kill_at = 1  # killed in its first run: nothing stored, no table, one unfinished run
    other = ["--rows", "oracle", "--store", str(home / "other")]
    assert cli.main(_args(home, *other)) == 130
    assert cells_lib.Store(home / "other").keys() == [] and "no table" in capsys.readouterr().out
    fake.calls.clear()
    fake.kill_at = 3
    rows = ["--rows", "ours,ours_proxy,oracle"]
    assert cli.main(_args(home, *rows)) == 130
    store = cells_lib.Store(home / "store")
    first = {k: store.path(k).stat().st_mtime_ns for k in store.keys()}
    # run 1: Ours + Ours (Proxy) of one run; run 2: oracle
    assert sorted(str(k) for k in first) == [
        "oracle/pull_drawer/front/s0",
        "ours/pull_drawer/front/s0",
        "ours_proxy/pull_drawer/front/s0",
    ]
    assert len(store.all_pending()) == 1
    with pytest.raises(SystemExit, match="pass --resume"):
        cli.main(_args(home, *rows))
    fake.kill_at, n = None, len(fake.calls)
    assert cli.main(_args(home, *rows, "--resume")) == 0
    made = fake.calls[n:]
    assert len(made) == 8 - 2  # 2 tasks x 2 cameras x (one Ours run + one oracle run)
    assert made[0][-1] is not None  # the killed run continued from its checkpoint
    assert len(store.keys()) == 12 and not store.all_pending()
    assert all(store.path(k).stat().st_mtime_ns == t for k, t in first.items())
    assert cli.main(_args(home, *rows, "--resume")) == 0 and len(fake.calls) == n + 6
    cell = store.read(cells_lib.CellKey("ours", "pull_drawer", "left", 0))
    assert cell["success"] == 0 and cell["policy_success"] == 1  # the Panda failed
    assert cell["curve"] == [[0, 0.0], [800, 0.5], [1600, 1.0]] and cell["card"] == "cpu"
    assert cell["provenance"]["families"] == ["knob", "lid"]
    assert set(cell) >= {"steps", "encoder", "date", "config_hash", "config", "camera"}
    capsys.readouterr()


def test_rows_are_distinct_configs_and_never_mix(home, fake):
    """Every row is its own config except Ours / Ours (Proxy), which share one run; a run
    whose config or agent is not its row's is never stored; --set cannot change a row; an
    encoder of the wrong demos is refused per row."""
    from ag2jax.pipeline import default_paths

    make = config_maker("cpu", {}, home / "runs", encoder_resolver("cpu", {}))
    key = cells_lib.CellKey("", "pull_drawer", "front", 0)
    hashes = {
        r.key: cells_lib.config_hash(cells_lib.config_record(make(r, key), r.encoder)) for r in ROWS
    }
    assert hashes["ours"] == hashes["ours_proxy"]
    assert len(set(hashes.values())) == len(ROWS) - 1
    store = cells_lib.Store(home / "store")
    done, todo = table1.plan(store, select_rows("ours"), ["pull_drawer"], ["front"], [0], make)
    assert not done and len(todo) == 1
    fake.agent = "franka"  # a Franka run where an Ours run was asked for
    with pytest.raises(ValueError, match="not the planned config"):
        table1.run_table(store, todo, log=lambda m: None)
    assert store.keys() == []
    fake.agent = None
    good = fake(todo[0].cfg, on_start=lambda d: None).summary
    table1_store.check_run(todo[0], good)  # the planned config and row: accepted
    with pytest.raises(ValueError, match="a 'w/o Act.Repr.' run, not one of row 'ours'"):
        table1_store.check_run(todo[0], {**good, "agent": "franka"})
    with pytest.raises(ValueError, match="a 'w/o Rew.Shp. \\(Proxy\\)' run, not one of row"):
        table1_store.check_run(todo[0], {**good, "reward": "similarity"})
    with pytest.raises(ValueError, match="no retargeting result for row ours"):
        table1_store.measure(ROWS[0], {**good, "retarget": None})
    with pytest.raises(SystemExit, match=r"--set \['agent'\]: set by the rows"):
        _script().main(_args(home, "--set", "agent=franka"))
    seen = home / "seen"
    _encoder(seen, "drawer")  # saw pull_drawer's family: refused for Ours, required in-domain
    with pytest.raises(SystemExit, match="row ours: encoder .* has 'in-domain' demos for pull_d"):
        _script().main(_args(home, "--rows", "ours", "--encoder", f"ours={seen}"))
    lid = str(default_paths("cpu")["encoder"])
    with pytest.raises(SystemExit, match="row in_domain: .* 'out-of-domain' demos for pull_d"):
        _script().main(_args(home, "--rows", "in_domain", "--encoder", f"in_domain={lid}"))
    with pytest.raises(SystemExit, match="unknown row"):
        _script().main(_args(home, "--rows", "eureka"))
    with pytest.raises(
        SystemExit, match="build it with `python -m ag2jax pretrain --profile gpu --variant vip`"
    ):
        _script().main(_args(home, "--rows", "vip", "--profile", "gpu"))


def test_stored_cell_of_another_config_is_refused(home, fake):
    """A stored cell measured with other settings is refused in one line naming the field,
    and stays as it was; a cell moved to another row's place is refused too."""
    cli = _script()
    assert cli.main(_args(home, "--rows", "oracle", "--steps", "1600")) == 0
    store = cells_lib.Store(home / "store")
    key = cells_lib.CellKey("oracle", "pull_drawer", "front", 0)
    before = store.path(key).read_bytes()
    n = len(fake.calls)
    with pytest.raises(SystemExit) as e:
        cli.main(_args(home, "--rows", "oracle", "--steps", "3200", "--resume"))
    msg = str(e.value)
    assert "\n" not in msg and "ppo.num_timesteps: 1600 -> 3200" in msg and "(and 3 more" in msg
    assert len(fake.calls) == n and store.path(key).read_bytes() == before
    # a cell measured before a field existed: accepted (and said) if the field is requested
    # at its neutral value, refused otherwise
    cell = json.loads(before)
    del cell["config"]["goal_image"], cell["config"]["ppo"]["max_devices_per_host"]
    cell["config_hash"] = cells_lib.config_hash(cell["config"])
    assert cells_lib.check_same_config(cell, json.loads(before)["config"], "x") == [
        "goal_image",
        "ppo.max_devices_per_host",
    ]
    del cell["config"]["alpha"]
    with pytest.raises(ValueError, match=r"\(alpha: \(none\) -> 3.0\)"):
        cells_lib.check_same_config(cell, json.loads(before)["config"], "x")
    moved = store.path(cells_lib.CellKey("ours_proxy", "pull_drawer", "front", 0))
    moved.parent.mkdir(parents=True)
    moved.write_bytes(before)
    with pytest.raises(ValueError, match="holds the cell oracle/pull_drawer/front/s0, not ours_"):
        store.read(cells_lib.CellKey("ours_proxy", "pull_drawer", "front", 0))
    with pytest.raises(FileExistsError, match="never rewritten"):
        store.write(key, {})


def test_budget_stops_between_cells(home, fake):
    make = config_maker("cpu", {}, home / "runs", encoder_resolver("cpu", {}))
    store = cells_lib.Store(home / "store")
    _, todo = table1.plan(
        store, select_rows("oracle"), ["pull_drawer"], ["front", "left"], [0, 1], make
    )
    said = []

    def slow(cfg, resume, on_start):  # every run takes >= 30 ms
        time.sleep(0.03)
        return table1.train_run(cfg, resume, on_start)

    # run 1 starts (nothing measured yet); run 2 would need 30 ms more than the 50 ms left
    new = table1.run_table(store, todo, slow, budget_s=0.05, log=said.append)
    stop = [m for m in said if "continue with --resume" in m]
    assert len(new) == 1 and len(fake.calls) == 1 and len(stop) == 1
    assert "3 of 4 runs left" in stop[0]
    # every run and the table say how many XLA programs they built
    unit = [m for m in said if m.startswith("[table1] 1/4 ")]
    assert len(unit) == 1 and "XLA compile(s)" in unit[0]
    assert said[-1].startswith("[table1] compiles for 1 new cell")


def test_batched_runs_share_a_program_and_store_the_same_cells(home, fake, monkeypatch):
    """--batch-runs 3: the new runs of one row and task (seeds x cameras) go to
    ``ag2jax.train_runs`` in groups of at most 3, never mixing rows or tasks; a killed run
    with a checkpoint is continued alone; the cells are those the one-by-one table stores."""
    import ag2jax.api_runs

    groups = []

    def fake_runs(cfgs, *, on_start, log=print, **kw):
        ag2jax.api_runs.check_batchable(cfgs)
        groups.append([(c.task.name, c.camera, c.seed, c.reward) for c in cfgs])
        return [fake(c, on_start=lambda d, i=i: on_start(i, d)) for i, c in enumerate(cfgs)]

    monkeypatch.setattr(ag2jax.api_runs, "train_runs", fake_runs)
    cli = _script()
    sel = ["--tasks", "pull_drawer,open_door", "--cameras", "front,left", "--seeds", "0,1"]
    one = [
        "--profile",
        "cpu",
        "--no-encoder-bound",
        "--no-compile-ahead",
        "--runs",
        str(home / "runs"),
        *sel,
        "--rows",
        "ours,oracle",
    ]
    assert cli.main([*one, "--store", str(home / "single")]) == 0
    singles = len(fake.calls)
    assert singles == 16 and not groups
    fake.calls.clear()
    fake.kill_at = 2  # the first group's second run: killed after its checkpoint
    batched = [*one, "--store", str(home / "batched"), "--batch-runs", "3"]
    assert cli.main(batched) == 130
    assert len(groups) == 1 and len(groups[0]) == 3
    fake.kill_at = None
    assert cli.main([*batched, "--resume"]) == 0
    # the group's finished run is stored without training, the killed one continued alone,
    # then groups of 2-3 runs of one task and reward (a lone leftover trains alone) make the
    # other 14
    resumed = [c[:4] for c in fake.calls[2:] if c[-1] is not None]
    assert resumed == [("pull_drawer", "front", 1, "shaped")]
    assert all(len({(t, r) for t, _, _, r in g}) == 1 and 2 <= len(g) <= 3 for g in groups)
    assert len(fake.calls) == 2 + 1 + 14 and sum(len(g) for g in groups[1:]) >= 10
    a, b = cells_lib.Store(home / "single"), cells_lib.Store(home / "batched")
    assert a.keys() == b.keys() and len(a.keys()) == 24
    for k in a.keys():
        x, y = a.read(k), b.read(k)
        assert (x["success"], x["config_hash"]) == (y["success"], y["config_hash"])


def test_report_has_denominators_and_the_papers_numbers(home, fake, capsys):
    """table1.md: successes/runs per task, suite and overall % with counts beside the paper's;
    table1.csv / table1_summary.csv well formed; a bar plot per suite and curves per task."""
    cli = _script()
    rows = "ours,ours_proxy,wo_act_repr,oracle"
    assert cli.main(_args(home, "--rows", rows)) == 0
    capsys.readouterr()
    assert cli.main(_args(home, "--rows", rows, "--report")) == 0
    md = (home / "store" / "table1.md").read_text()
    head = "| Task | Suite | Ours (Panda, retargeted) | Ours (Proxy) | w/o Act.Repr."
    assert head in md and md == capsys.readouterr().out.split("\nwrote ")[0] + "\n"
    # success = (seed + len(task)) % 2 with seed 0: open_door (9) 1, pull_drawer (11) 1
    assert "| pull_drawer | PartManip | 0/2 | 2/2 | 2/2 | 2/2 |" in md
    from ag2jax.config import load_config

    steps = load_config("pull_drawer", "cpu").ppo.total_steps  # the cpu profile's run length
    ours = "| Ours (Panda, retargeted) | -; paper 88.9 | 0.0 (0/2); paper 65.3 | "
    tail = f"| 78.7 (Ours (paper)) | 4 | 2 | {steps / 1e6:.2f}M |"
    assert ours + "0.0 (0/2); paper 79.6 | 0.0 (0/4) " + tail in md
    proxy = "| Ours (Proxy) | - | 100.0 (2/2) | 100.0 (2/2) | 100.0 (4/4) | 85.7 (Ours (Proxy) "
    assert proxy in md
    assert "Eureka (paper)" in md and "not the same method" in md
    with (home / "store" / "table1.csv").open() as f:
        per_task = list(csv.DictReader(f))
    assert len(per_task) == 4 * 2 and per_task[0].keys() >= {"row", "task", "successes", "runs"}
    assert {r["runs"] for r in per_task} == {"2"}
    with (home / "store" / "table1_summary.csv").open() as f:
        summary = list(csv.DictReader(f))
    ours = [r for r in summary if r["row"] == "ours"]
    assert [(r["scope"], r["successes"], r["runs"], r["paper_percent"]) for r in ours] == [
        ("maniskill", "0", "2", "65.3"),
        ("partmanip", "0", "2", "79.6"),
        ("overall", "0", "4", "78.7"),
    ]
    path = home / "store" / "ours_proxy" / "open_door" / "left-s0.json"
    cell = json.loads(path.read_text())
    cell["config"]["agent"] = "franka"  # a Franka run put where an Ours (Proxy) cell belongs
    path.write_text(json.dumps(cell))
    with pytest.raises(SystemExit, match="has agent 'franka', not row ours_proxy's 'proxy'"):
        cli.main(_args(home, "--rows", rows, "--report"))
    for name in ("table1_partmanip.png", "table1_overall.png", "curves/pull_drawer.png"):
        assert (home / "store" / name).stat().st_size > 1000, name


def test_random_init_encoder_records_no_demos(tmp_path, monkeypatch):
    """The random-init row's encoder: the profile's architecture, made once, its provenance
    saying it saw no demo family (so it is accepted as never having seen the task)."""
    from ag2jax.eval.encoders import read_provenance, task_demos
    from ag2jax.eval.table1_rows import random_encoder

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path))
    path = random_encoder("cpu")
    cfg = json.loads((path / "encoder_config.json").read_text())["config"]
    assert cfg["depth"] == 18 and read_provenance(path)["families"] == []
    assert task_demos("pull_drawer", path) == "out-of-domain"
    stamp = (path / "variables.msgpack").stat().st_mtime_ns
    assert (
        random_encoder("cpu") == path and (path / "variables.msgpack").stat().st_mtime_ns == stamp
    )
    with pytest.raises(ValueError, match="--encoder expects ROW=PATH with ROW one of ours, "):
        _script().encoder_templates(["eureka=/x"])


def test_default_encoder_of_another_architecture_is_refused(tmp_path, monkeypatch):
    """A row's default-location encoder of an older architecture (the standard width where
    the profile now has its narrow one) is refused in one line, not used for the row."""
    import dataclasses

    from ag2jax.config import demo_profile
    from ag2jax.eval.table1_rows import source_encoder
    from ag2jax.pipeline import default_paths

    monkeypatch.setenv("AG2JAX_HOME", str(tmp_path))
    enc = default_paths("cpu")["encoder"]
    _encoder(enc, "lid")
    assert source_encoder("default", "cpu", False, print) == enc
    old = dataclasses.replace(demo_profile("cpu").encoder_config(), width=64).to_dict()
    (enc / "encoder_config.json").write_text(
        json.dumps({"format": "ag2jax-encoder-v1", "config": old})
    )
    with pytest.raises(ValueError, match="move that directory away"):
        source_encoder("default", "cpu", False, print)


def test_a_budget_of_fewer_updates_than_checkpoints_is_not_inflated():
    """The paper's 1.92M-step budget on the gpu profile (163,840 env steps per update, 20
    checkpoints) is 12 updates: 12 epochs of one update, not 20 (3.28M steps); a budget of
    many updates keeps the profile's 20 epochs, rounded up to whole updates per epoch."""
    from ag2jax.config import load_config

    ppo = load_config("pull_drawer", "gpu", {"num_timesteps": 1966080}).ppo
    assert (ppo.steps_per_update, ppo.num_checkpoints) == (163840, 20)
    assert (ppo.num_epochs, ppo.updates_per_epoch, ppo.total_steps) == (12, 1, 1966080)
    big = load_config("pull_drawer", "gpu", {"num_timesteps": 20_000_000}).ppo
    assert big.num_epochs == 20 and 20_000_000 <= big.total_steps < 20_000_000 + 20 * 163840


def test_the_encoder_bound_limit_is_env_steps_over_the_measured_encoder_rate(tmp_path):
    """The reward encoder of a run, as the run applies it, embeds a batch of num_envs frames
    at a measured rate R > 0; the printed limit is env steps / R."""
    import re

    import jax
    import numpy as np

    from ag2jax.config import demo_profile, load_config
    from ag2jax.eval.encoder_bound import encoder_bound_line, encoder_images_per_second
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import init_encoder

    enc_cfg = demo_profile("cpu").encoder_config()
    save_encoder(tmp_path / "enc", init_encoder(enc_cfg, jax.random.PRNGKey(0), 32), enc_cfg)
    over = {"encoder": str(tmp_path / "enc"), "num_envs": 4, "image_size": 32}
    cfg = load_config("pull_drawer", "cpu", over)
    rate = encoder_images_per_second(cfg, repeats=2)
    assert np.isfinite(rate) and rate > 0
    line = encoder_bound_line(int(rate * 90), 300.0, rate, cfg)
    assert re.search(r"in 5\.0 min; encoder-bound limit 1\.5 min", line), line
    # a run that skips still frames is bound by the frames it embedded
    from ag2jax.eval.encoder_bound import embedded_share
    from ag2jax.io import write_csv

    write_csv(
        tmp_path / "a" / "metrics.csv",
        [{"step": 0, "embedded": 0.25}, {"step": 1, "embedded": 0.75}],
    )
    write_csv(tmp_path / "b" / "metrics.csv", [{"step": 0, "embedded": float("nan")}])
    assert embedded_share(tmp_path / "a") == 0.5 and embedded_share(tmp_path / "b") == 1.0
    line = encoder_bound_line(int(rate * 90), 300.0, rate, cfg, rate * 45)
    assert re.search(r"limit of the 50% embedded frames 0\.8 min", line), line
    with pytest.raises(ValueError, match="oracle"):
        encoder_images_per_second(load_config("pull_drawer", "cpu", {"reward": "oracle"}))


def test_merge_copies_new_cells_and_never_overwrites_a_different_one(home, fake, capsys):
    """--merge SRC copies SRC's cells that the store lacks, skips identical ones, and names a
    cell stored with other content, keeping the stored one (exit 1)."""
    cli = _script()
    src = home / "gpu_store"
    assert cli.main(_args(home, "--rows", "ours_proxy", "--store", str(src))) == 0
    keys = cells_lib.Store(src).keys()
    assert len(keys) == 8  # 2 tasks x 2 cameras, Ours and Ours (Proxy) of each run
    dest = cells_lib.Store(home / "dest")
    mine = dict(cells_lib.Store(src).read(keys[0]), wall_s=123.0)  # the same key, other content
    dest.write(keys[0], mine)
    dest.write(keys[1], cells_lib.Store(src).read(keys[1]))  # the same cell
    merge = ["--rows", "ours_proxy", "--store", str(dest.root), "--merge", str(src)]
    assert cli.main(_args(home, *merge)[2:]) == 1
    out = capsys.readouterr().out
    assert "6 cell(s) added, 1 already stored, 1 conflict(s)" in out
    assert f"conflict: {keys[0]}" in out and "wall_s" in out
    assert dest.keys() == keys and dest.read(keys[0])["wall_s"] == 123.0
    assert dest.read(keys[2]) == cells_lib.Store(src).read(keys[2])
    assert cli.main(_args(home, *merge)[2:]) == 1  # again: nothing added, the conflict stays
    assert "0 cell(s) added, 7 already stored" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="no such store"):
        cli.main(["--store", str(dest.root), "--merge", str(home / "nowhere")])


def test_retargeting_runs_beside_the_next_training_and_a_killed_one_resumes(
    home, fake, monkeypatch
):
    """The table trains with the retargeting left pending and makes it on a thread while the
    next run trains (the stand-in retargeting of run 1 waits until run 2 has started); the
    "Ours" cell takes the later result, written into the run's summary.json. A retargeting
    killed after its run finished is made on --resume, without training again."""
    import threading

    import ag2jax.retarget.apart

    cli = _script()
    fake.defer = True
    second_started, waited, done = threading.Event(), [], []
    fake.on_call = lambda: second_started.set() if len(fake.calls) == 2 else None

    def retarget_apart(run_dir, video=True, log=print):
        waited.append(second_started.wait(timeout=20))
        done.append(pathlib.Path(run_dir).name)
        return {"robot_success": True}

    monkeypatch.setattr(ag2jax.retarget.apart, "retarget_apart", retarget_apart)
    flags = _args(home)[: -len(SEL)]
    sel = ["--rows", "ours", "--tasks", "pull_drawer", "--cameras", "front", "--seeds", "0,1"]
    assert cli.main(flags + sel) == 0
    assert waited[0] is True and len(done) == 2 and len(fake.calls) == 2
    store = cells_lib.Store(home / "store")
    cell = store.read(cells_lib.CellKey("ours", "pull_drawer", "front", 0))
    assert cell["success"] == 1 and cell["policy_success"] == 1  # the later result
    summary = json.loads((home / "runs" / done[0] / "summary.json").read_text())
    assert summary["retarget"] == {"robot_success": True} and "retarget_pending" not in summary

    def killed(run_dir, video=True, log=print):
        raise KeyboardInterrupt

    monkeypatch.setattr(ag2jax.retarget.apart, "retarget_apart", killed)
    other = ["--store", str(home / "other")]
    one = ["--rows", "ours", "--tasks", "open_door", "--cameras", "front", "--seeds", "0"]
    assert cli.main(flags + one + other) == 130
    assert cells_lib.Store(home / "other").keys() == [] and len(fake.calls) == 3
    monkeypatch.setattr(ag2jax.retarget.apart, "retarget_apart", retarget_apart)
    assert cli.main(flags + one + other + ["--resume"]) == 0
    assert len(fake.calls) == 3  # finished: retargeted and stored, not trained again
    assert len(cells_lib.Store(home / "other").keys()) == 2  # Ours and Ours (Proxy)


def test_a_failed_retargeting_keeps_the_table_going_and_resume_makes_it(
    home, fake, monkeypatch, capsys
):
    """A run whose retargeting raises (the H200 table of 2026-12-24 died on one) gets its
    Ours (Proxy) cell, not its Ours cell; the next run still trains and is stored; the table
    names the failed run and exits 1; --resume retargets it without training again."""
    import ag2jax.retarget.apart

    cli = _script()
    fake.defer = True

    def flaky(run_dir, video=True, log=print):
        if "s0" in pathlib.Path(run_dir).name:
            raise NotImplementedError("(cylinder, box) collisions not implemented.")
        return {"robot_success": True}

    monkeypatch.setattr(ag2jax.retarget.apart, "retarget_apart", flaky)
    flags = _args(home)[: -len(SEL)]
    sel = ["--rows", "ours", "--tasks", "pull_drawer", "--cameras", "front", "--seeds", "0,1"]
    assert cli.main(flags + sel) == 1
    out = capsys.readouterr().out
    assert "not retargeted: ours/pull_drawer/front/s0" in out and "NotImplementedError" in out
    store = cells_lib.Store(home / "store")
    key = lambda row, seed: cells_lib.CellKey(row, "pull_drawer", "front", seed)  # noqa: E731
    assert store.read(key("ours", 0)) is None and store.read(key("ours_proxy", 0)) is not None
    assert store.read(key("ours", 1))["success"] == 1 and len(fake.calls) == 2
    monkeypatch.setattr(
        ag2jax.retarget.apart, "retarget_apart", lambda *a, **k: {"robot_success": True}
    )
    assert cli.main(flags + sel + ["--resume"]) == 0
    assert len(fake.calls) == 2 and store.read(key("ours", 0))["success"] == 1


def test_the_next_tasks_run_compiles_while_the_current_one_trains(home, fake):
    """run_table(precompile=): while a run trains, the next unit's run compiles on a thread
    when it is of a program not made yet (another task), never one already made (the same
    task's other seeds); the next run starts only once its compile is done; a failed compile
    ahead is logged and the run still trains."""
    import threading

    make = config_maker("cpu", {}, home / "runs", encoder_resolver("cpu", {}))
    store = cells_lib.Store(home / "store")
    tasks = ["pull_drawer", "open_door", "press_button"]
    _, todo = table1.plan(store, select_rows("ours"), tasks, ["front"], [0, 1], make)
    events, compiled = [], threading.Event()

    def precompile(cfg):
        events.append(("compile", cfg.task.name, cfg.seed))
        if cfg.task.name == "press_button":
            raise RuntimeError("out of memory")
        compiled.set()

    def trainer(cfg, resume, on_start):
        if cfg.task.name == "pull_drawer" and cfg.seed == 0:
            assert compiled.wait(timeout=20)  # open_door compiled while pull_drawer trains
        events.append(("train", cfg.task.name, cfg.seed))
        return table1.train_run(cfg, resume, on_start)

    said = []
    new = table1.run_table(store, todo, trainer, log=said.append, precompile=precompile)
    assert len(new) == 12  # 6 runs, Ours and Ours (Proxy) each
    assert [e for e in events if e[0] == "compile"] == [
        ("compile", "open_door", 0),
        ("compile", "press_button", 0),
    ]
    order = [e[1:] for e in events]
    assert (
        order.index(("open_door", 0))
        < order.index(("pull_drawer", 0))
        < order.index(("press_button", 0))
    )
    assert any("compiling ours/press_button/front/s0 ahead failed (RuntimeError" in m for m in said)
    assert ("train", "press_button", 0) in events  # trained all the same


def test_while_a_new_task_compiles_the_seeds_of_a_trained_one_train_first(home, fake):
    """run_table(precompile=): the plan's order is seed-major (every task's seed 0 first), but
    while the next task's programs still compile ahead, a later run of a program the table
    has made (the same task's next seed) trains instead of waiting for the compiler; the
    compile ahead then looks past the runs of made programs to the next new task."""
    import threading

    make = config_maker("cpu", {}, home / "runs", encoder_resolver("cpu", {}))
    store = cells_lib.Store(home / "store")
    tasks = ["pull_drawer", "open_door", "press_button"]
    _, todo = table1.plan(store, select_rows("ours"), tasks, ["front"], [0, 1], make)
    events = []
    # each task compiles until the previous task's seed 1 trains
    release = {"open_door": threading.Event(), "press_button": threading.Event()}
    after = {("pull_drawer", 1): "open_door", ("open_door", 1): "press_button"}

    def precompile(cfg):
        events.append(("compile", cfg.task.name, cfg.seed))
        assert release[cfg.task.name].wait(timeout=20)

    def trainer(cfg, resume, on_start):
        events.append(("train", cfg.task.name, cfg.seed))
        if (cfg.task.name, cfg.seed) in after:
            release[after[cfg.task.name, cfg.seed]].set()
        return table1.train_run(cfg, resume, on_start)

    said = []
    new = table1.run_table(store, todo, trainer, log=said.append, precompile=precompile)
    assert len(new) == 12
    trained = [e[1:] for e in events if e[0] == "train"]
    assert trained == [
        ("pull_drawer", 0),
        ("pull_drawer", 1),  # while open_door compiles
        ("open_door", 0),
        ("open_door", 1),  # while press_button compiles
        ("press_button", 0),
        ("press_button", 1),
    ]
    assert [e[1] for e in events if e[0] == "compile"] == ["open_door", "press_button"]
    assert sum("compiled ahead in" in m for m in said) == 2


def test_cells_of_an_older_demo_generator_are_refused(tmp_path):
    """An encoder pretrained on today's demos records the generator's version in its recipe,
    so a stored cell of an encoder made from older demos (no version) is refused, in one line
    naming the field, instead of counting as the same row."""
    from ag2jax.data.demo_scenes import DEMO_VERSION
    from ag2jax.eval.encoders import write_provenance

    enc = tmp_path / "encoder"
    enc.mkdir()
    (enc / "encoder_config.json").write_text(json.dumps({"config": {"depth": 18}}))
    write_provenance(enc, "out_of_domain", ["lid"])
    record = {"encoder": cells_lib.encoder_recipe(enc, "default"), "task": "pull_drawer"}
    assert record["encoder"]["provenance"]["demo_version"] == DEMO_VERSION
    old = json.loads(json.dumps(record))
    del old["encoder"]["provenance"]["demo_version"]
    cell = {"config": old, "config_hash": cells_lib.config_hash(old)}
    same = {"config": record, "config_hash": cells_lib.config_hash(record)}
    assert cells_lib.check_same_config(same, record, "x") == []
    with pytest.raises(
        ValueError, match=rf"encoder.provenance.demo_version: \(none\) -> {DEMO_VERSION}"
    ):
        cells_lib.check_same_config(cell, record, "x")
