"""Table I tabulation (ag2jax.eval.tables): counts, suite averages, collecting runs."""

from __future__ import annotations

import json
import pathlib

import pytest

from ag2jax.eval import bench, tables


def _run(
    root: pathlib.Path,
    task: str,
    suite: str,
    seed: int,
    cam: str,
    success: float,
    reward: str = "shaped",
    agent: str = "proxy",
    **extra,
) -> None:
    d = root / f"{task}-{cam}-s{seed}-{reward}-{agent}"
    d.mkdir(parents=True)
    (d / "summary.json").write_text(
        json.dumps(
            {
                "task": task,
                "suite": suite,
                "seed": seed,
                "camera": cam,
                "reward": reward,
                "agent": agent,
                "success": success,
                "success_rate": success,
                "steps": 100,
                **extra,
            }
        )
    )


def test_collect_and_table(tmp_path):
    for seed, ok in enumerate((1.0, 1.0, 0.0)):
        _run(tmp_path, "pull_drawer", "partmanip", seed, "front", ok)
    _run(tmp_path, "open_door", "partmanip", 0, "left", 0.0)
    _run(tmp_path, "pick_up_cube", "maniskill", 0, "front", 1.0)
    (tmp_path / "unfinished").mkdir()  # no summary.json: not a finished run
    rows = tables.collect(tmp_path)
    assert len(rows) == 5 and sum(r["success"] for r in rows) == 3
    assert len(tables.collect(tmp_path, tasks=["pull_drawer"])) == 3
    assert len(tables.collect(tmp_path, cameras=["left"])) == 1
    md = tables.success_table(rows)
    assert "| pull_drawer | PartManip | 2/3 |" in md
    # suite average over its tasks' rates: PartManip (2/3 + 0/1) / 2; overall over runs 3/5
    assert "| Ours (Proxy) | - | 100.0 | 33.3 | 60.0 | 5 |" in md
    # the paper's rows follow ours
    assert "| Ours (paper) | 88.9 | 65.3 | 79.6 | 78.7 |" in md
    paths = bench.write_table(tmp_path / "out" / "success_table_collected", rows, markdown=md)
    assert [p.name for p in paths] == [
        "success_table_collected.csv",
        "success_table_collected.json",
        "success_table_collected.md",
    ]
    assert json.loads(paths[1].read_text())[0]["run_dir"].endswith("open_door-left-s0-shaped-proxy")
    with pytest.raises(SystemExit, match="no finished runs"):
        tables.collect(tmp_path / "unfinished")


def test_quick_profile_is_a_valid_training_config():
    from ag2jax.config import load_config, smoke_overrides

    quick = smoke_overrides()  # the config tree's smoke section, used by --quick
    cfg = load_config("pull_drawer", "cpu", quick)
    assert cfg.ppo.num_envs == quick["num_envs"] == 8 and cfg.image_size == 32


def test_rows_never_mix_agents_rewards_or_encoders(tmp_path):
    """A Franka, similarity or oracle run never lands in "Ours (Proxy)"; "Ours" is the
    retargeted robot's success of the proxy runs; two encoders are two rows."""
    rt = {"retarget": {"robot_success": False}}
    ood, ind = _encoder(tmp_path / "e/ood", "lid", "knob"), _encoder(tmp_path / "e/ind", "drawer")
    runs = tmp_path / "runs"
    _run(runs, "pull_drawer", "partmanip", 0, "front", 1.0, encoder=ood, **rt)
    _run(runs, "pull_drawer", "partmanip", 1, "front", 1.0, encoder=ood)
    _run(runs, "pull_drawer", "partmanip", 2, "front", 0.0, encoder=ind)
    ood2 = _encoder(tmp_path / "e/ood2", "sash")
    _run(runs, "pull_drawer", "partmanip", 3, "front", 0.0, encoder=ood2)
    _run(runs, "pull_drawer", "partmanip", 0, "front", 1.0, agent="franka", encoder=ood)
    _run(runs, "pull_drawer", "partmanip", 0, "front", 1.0, reward="similarity", encoder=ood)
    _run(runs, "pull_drawer", "partmanip", 0, "front", 1.0, reward="oracle")
    rows = tables.collect(runs)
    g = tables.groups(rows)
    assert sorted(g) == sorted(
        [
            f"Ours (Proxy) [encoder {ood}]",
            f"Ours (Proxy) [encoder {ood2}]",
            f"Ours (Proxy), in-domain demos [encoder {ind}]",
            "Ours",
            "w/o Act.Repr.",
            "w/o Rew.Shp. (Proxy)",
            "State-oracle reward (upper bound)",
        ]
    )
    assert [r["success"] for r in g["Ours"]] == [0]  # the robot failed where the proxy succeeded
    assert [r["success"] for r in g[f"Ours (Proxy) [encoder {ood}]"]] == [1, 1]
    md = tables.success_table(rows, note="quick: not a result")
    assert "| Ours (quick: not a result) | - | - | 0.0 | 0.0 | 1 |" in md
    assert len(tables.collect(runs, agent="franka")) == 1
    assert len(tables.collect(runs, agent="proxy", reward="shaped", encoder=ood)) == 2
    with pytest.raises(SystemExit, match="matching the filters"):
        tables.collect(runs, agent="ur5")


def _encoder(d: pathlib.Path, *families: str) -> str:
    from ag2jax.eval.encoders import write_provenance

    d.mkdir(parents=True)
    write_provenance(d, "test", families)
    return str(d)


def test_leave_family_out_encoders_per_task(tmp_path):
    """Each task gets the encoder of its family's template; one that saw the family, or of
    unknown provenance, is refused unless allowed; per-task encoders share one table row,
    an in-domain encoder is its own labelled row."""
    from ag2jax.eval.encoders import demos_label, encoder_for_task

    tmpl = str(tmp_path / "without-{family}")
    lfo = {
        f: _encoder(tmp_path / f"without-{f}", *({"drawer", "door"} - {f}))
        for f in ("drawer", "door")
    }
    assert str(encoder_for_task("pull_drawer", tmpl)) == lfo["drawer"]
    assert str(encoder_for_task("open_door", tmpl)) == lfo["door"]
    assert demos_label("drawer", ["door"]) == "leave-family-out"
    assert demos_label("drawer", ["lid"]) == "out-of-domain"
    assert demos_label("drawer", None) == "unknown"
    seen = _encoder(tmp_path / "seen", "drawer")
    with pytest.raises(ValueError, match="saw the 'drawer' family of pull_drawer"):
        encoder_for_task("pull_drawer", seen)
    assert str(encoder_for_task("pull_drawer", seen, allow_seen=True)) == seen
    with pytest.raises(ValueError, match="demo families unknown"):
        encoder_for_task("pull_drawer", str(tmp_path))
    runs = tmp_path / "runs"
    _run(runs, "pull_drawer", "partmanip", 0, "front", 1.0, encoder=lfo["drawer"])
    _run(runs, "open_door", "partmanip", 0, "front", 0.0, encoder=lfo["door"])
    seen_door = _encoder(tmp_path / "seen-door", "door", "lid")
    _run(runs, "open_door", "partmanip", 1, "front", 1.0, encoder=seen_door)
    _run(runs, "open_door", "partmanip", 2, "front", 1.0, encoder=lfo["door"], goal="image")
    g = tables.groups(tables.collect(runs))
    assert sorted(g) == [
        "Ours (Proxy)",
        "Ours (Proxy), in-domain demos",
        "Ours (Proxy), own goal image",
    ]
    assert [r["demos"] for r in g["Ours (Proxy)"]] == ["leave-family-out"] * 2


def test_table2_specs_per_task(tmp_path):
    """Table II's ``name=path`` specs: '{family}' filled per task, seen families refused."""
    from ag2jax.eval.encoders import spec_demos, task_specs

    a = _encoder(tmp_path / "without-drawer", "door")
    b = _encoder(tmp_path / "without-door", "drawer")
    specs = task_specs(f"ours={tmp_path}/without-{{family}}", ["pull_drawer", "open_door"], False)
    assert specs == {"pull_drawer": f"ours={a}", "open_door": f"ours={b}"}
    assert spec_demos(specs["open_door"], "ours", "open_door") == "leave-family-out"
    assert spec_demos(specs["open_door"], "random", "open_door") == ""
    with pytest.raises(ValueError, match="saw the 'door' family"):
        task_specs(f"ours={a}", ["open_door"], False)
    with pytest.raises(ValueError, match="name=path"):
        task_specs(str(b), ["open_door"], False)


def test_default_encoder_must_record_the_out_of_domain_set(tmp_path):
    """A default encoder from before demo sets (no record), of the in-domain set or of an older
    demo generator is refused with the fix; one recording today's out-of-domain set is accepted."""
    from ag2jax.data.demo_scenes import DEMO_VERSION
    from ag2jax.eval.encoders import check_default_encoder, read_provenance, write_provenance

    enc = tmp_path / "pretrain-cpu" / "encoder"
    enc.mkdir(parents=True)
    with pytest.raises(ValueError, match="has no demo_families.json .*pretrain --profile cpu"):
        check_default_encoder(enc, "cpu")
    write_provenance(enc, "in_domain", ["drawer"])
    with pytest.raises(ValueError, match="records demo set 'in_domain'"):
        check_default_encoder(enc, "cpu")
    write_provenance(enc, "out_of_domain", ["lid"])
    assert read_provenance(enc)["demo_version"] == DEMO_VERSION
    check_default_encoder(enc, "cpu")
    # pretrained on an older demo generator's clips (no version recorded: 1): refused
    prov = enc / "demo_families.json"
    prov.write_text(json.dumps({"demo_set": "out_of_domain", "families": ["lid"]}))
    with pytest.raises(ValueError, match=r"generator version 1, not \d+: move .*pretrain"):
        check_default_encoder(enc, "cpu")
