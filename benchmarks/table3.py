"""Few-shot imitation by advantage-weighted regression (Ag2Manip paper, Table III), simulated.

Per task (simulated analogs of PushDrawer, CloseCabinet, PickBag, MoveBasket:
`ag2jax.imitation.tasks`): 20 scripted noisy demonstrations on the native Franka (pauses,
detours, give-ups, misses; fixed dataset seed), then per encoder and seed a policy
(frozen-encoder features of the robot-camera frame + proprioception -> joint-delta action)
trained offline by AWR with weights exp(A / tau), A_t = S(z_{t+1}, z_g) - S(z_t, z_g),
S = -||z - z_g||_2 (`ag2jax.imitation.awr`), and evaluated closed loop: successes out of 10.
Rows: ours (agent removed), the agent-aware TCN (R3M analog), the VIP loss, a random-init
ResNet of ours' architecture (ResNet50 on the gpu profile: the ImageNet analog) and BC
(uniform weights) as the floor. Writes ``table3.{md,csv,json}`` and ``table3.png`` to --out,
the demonstrations to --data.

    python -m ag2jax pretrain --profile gpu                 # and --variant agent_aware / vip
    python benchmarks/table3.py --out results/table3        # default encoder folders
    python benchmarks/table3.py --quick --out /tmp/t3       # CPU smoke run, tiny encoders
    python benchmarks/table3.py --profile cpu --image-size 32 --seeds 0 --out /tmp/t3cpu
                                            # CPU: the 'cpu' profile's pretrained encoders
    python benchmarks/table3.py --merge A,B --out C  # tables of the same settings in one
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys

from ag2jax.eval import bench
from ag2jax.io import json_safe

ROLE_ARGS = {"ours": "ours", "agent_aware": "agent_aware", "vip": "vip"}  # role -> pretrain variant
# --quick's defaults (flags given explicitly still win): one task, few demos, short training;
# dataset seed 3: its 4 demos are 2 clean successes (final progress 0.91, 0.82) and 2 give-ups,
# so the smoke run's AWR weights see both outcomes.
QUICK = {
    "tasks": "pick_up_cube",
    "seeds": "0",
    "episodes": 2,
    "demos": 4,
    "demo_seed": 3,
    "horizon": 150,
    "image_size": 32,
    "train_steps": 100,
}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    from ag2jax.imitation.tasks import ANALOGS

    p = bench.parser(__doc__)
    for role in ROLE_ARGS:
        p.add_argument(
            f"--{role.replace('_', '-')}",
            dest=role,
            default=None,
            metavar="DIR",
            help=f"the '{role}' encoder (default: where `pretrain --variant {role}` puts it)",
        )
    p.add_argument("--tasks", default=",".join(ANALOGS.values()), help="comma-separated tasks")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated training/evaluation seeds")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--demos", type=int, default=20)
    p.add_argument("--demo-seed", type=int, default=0)
    p.add_argument("--horizon", type=int, default=260, help="control steps per episode")
    p.add_argument("--image-size", type=int, default=96)
    p.add_argument("--train-steps", type=int, default=3000)
    p.add_argument(
        "--random-depth",
        type=int,
        default=None,
        choices=(18, 34, 50),
        help="the random-init row's ResNet depth (default: the 'ours' encoder's architecture)",
    )
    p.add_argument("--profile", default="gpu", help="pretrain profile of the default folders")
    p.add_argument("--data", default=None, metavar="DIR", help="demo datasets (default OUT/demos)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the table in --out (same settings; more --seeds or --tasks allowed): its "
        "rows are kept, not made again",
    )
    p.add_argument(
        "--merge",
        default=None,
        metavar="DIR,...",
        help="only join these tables (same settings and encoder folders, e.g. one table's "
        "tasks measured in several calls) into a new table in --out, each row with its device",
    )
    bench.add_common_args(p, quick_help="CPU smoke run: tiny encoders, 1 task, 4 demos, 32 px")
    if p.parse_args(argv).quick:
        p.set_defaults(**QUICK)
    return p.parse_args(argv)


def encoder_paths(a: argparse.Namespace) -> dict[str, pathlib.Path]:
    """role -> folder: --quick's tiny encoders, else the given or default folders (SystemExit
    with one line naming the missing folder and the command that makes it)."""
    from ag2jax.imitation.features import quick_encoders
    from ag2jax.pipeline import default_paths, has_encoder

    if a.quick:
        return quick_encoders(a.out, a.image_size)
    out = {}
    for role, variant in ROLE_ARGS.items():
        path = pathlib.Path(
            getattr(a, role) or default_paths(a.profile, variant)["encoder"]
        ).expanduser()
        if not has_encoder(path):
            flag = f"--{role.replace('_', '-')}"
            raise SystemExit(
                f"no '{role}' encoder at {path} ({flag}): make it with `python -m ag2jax "
                f"pretrain --profile {a.profile} --variant {variant}` or pass {flag} DIR"
            )
        out[role] = path
    return out


def config(a: argparse.Namespace):
    """The ``ExperimentConfig`` of the parsed arguments."""
    from ag2jax.imitation import demos
    from ag2jax.imitation.experiment import ExperimentConfig
    from ag2jax.imitation.plan import PlanConfig

    plan = PlanConfig(reach_steps=12, move_steps=25, lead_steps=8) if a.quick else PlanConfig()
    return ExperimentConfig(
        demos=demos.DemoConfig(a.demos, a.demo_seed, a.horizon, a.image_size, plan),
        episodes=a.episodes,
        seeds=tuple(bench.csv_ints(a.seeds)),
        train_steps=a.train_steps,
        hidden=(64, 64) if a.quick else (256, 256),
    )


def _settings(m: dict) -> tuple:
    """What two tables must share to be one table: the config but its seeds, the encoders."""
    m = json.loads(json.dumps(json_safe({k: m.get(k) for k in ("config", "encoders")})))
    return {k: v for k, v in (m["config"] or {}).items() if k != "seeds"}, m["encoders"]


def earlier_rows(path: pathlib.Path, meta: dict, resume: bool) -> list[dict]:
    """The rows of the table at ``path`` to continue (``resume``), or none for a fresh one;
    SystemExit in one line for a table there without ``resume`` (it is never overwritten) or
    one made with other settings or encoders. Seeds and tasks may differ: ``--resume --seeds
    0,1,2`` extends a seed-0 table by the missing rows."""
    if not path.is_file():
        return []
    if not resume:
        raise SystemExit(f"{path} holds a Table III: pass --resume to continue it or choose --out")
    saved = json.loads(path.read_text())
    if _settings(saved) != _settings(meta):
        raise SystemExit(f"{path} was made with other settings or encoders; choose another --out")
    return list(saved["rows"])


def merge(sources: list[str], out: pathlib.Path) -> int:
    """``--merge``: the rows of ``sources``' tables in one new table at ``out``, each row with
    its table's device. SystemExit in one line for a table of other settings or encoder
    folders, a cell measured twice with different results, or a table already at ``out``.
    The folders are compared by path: an encoder pretrained again in the same folder (a bare
    machine's chain) counts as the same, so the merged table lists where each row came from."""
    from ag2jax.imitation import report
    from ag2jax.imitation.experiment import FIELDS

    if (out / "table3.json").is_file():
        raise SystemExit(f"{out} holds a Table III: choose another --out")
    rows, cells, devices = [], {}, {}
    first = None
    for src in sources:
        path = pathlib.Path(src) / "table3.json"
        if not path.is_file():
            raise SystemExit(f"--merge: no table3.json in {src}")
        t = json.loads(path.read_text())
        first = first or t
        if _settings(t) != _settings(first):
            raise SystemExit(
                f"--merge: {src} was made with other settings or encoders than {sources[0]}"
            )
        devices[src] = t.get("device", "")
        for r in t["rows"]:
            r = {**r, "device": r.get("device", devices[src])}
            key = (r["task"], r["encoder"], r["seed"])
            if key in cells and cells[key]["successes"] != r["successes"]:
                raise SystemExit(
                    f"--merge: {key} differs between the tables: "
                    f"{cells[key]['successes']} vs {r['successes']}"
                )
            if key not in cells:
                cells[key] = r
                rows.append(r)
    meta = {k: first.get(k) for k in ("encoders", "config")} | {"merged_from": devices}
    md = (
        report.markdown(rows)
        + "\n\nRows from: "
        + "; ".join(f"{s} ({d})" for s, d in devices.items())
        + "."
    )
    bench.write_table(
        out / "table3", rows, fields=(*FIELDS, "device"), markdown=md, meta=meta, indent=1
    )
    report.plot(rows, out / "table3.png")
    print(md)
    return 0


def main(argv: list[str] | None = None) -> int:
    from ag2jax.imitation import report
    from ag2jax.imitation.experiment import FIELDS, run_task
    from ag2jax.imitation.features import load_roles, random_encoder
    from ag2jax.imitation.tasks import task_config

    a = parse_args(argv)
    if a.merge:
        return merge([d for d in a.merge.split(",") if d], pathlib.Path(a.out))
    tasks = [t for t in a.tasks.split(",") if t]
    try:
        for t in tasks:
            task_config(t)
        paths = encoder_paths(a)
        encoders = load_roles(paths)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(str(e)) from None
    ours = encoders["ours"].cfg  # the random-init row: ours' architecture, random weights
    depth = a.random_depth or ours.depth
    encoders["random"] = random_encoder(depth, ours.embed_dim, a.image_size, width=ours.width)
    cfg = config(a)
    out = pathlib.Path(a.out)
    random_arch = f"random init: ResNet{depth}, width {ours.width}, embedding {ours.embed_dim}"
    meta = {
        "device": bench.device_card(),
        "args": vars(a),
        "encoders": {**{k: str(v) for k, v in paths.items()}, "random": random_arch},
        "config": dataclasses.asdict(cfg),
    }
    rows = earlier_rows(out / "table3.json", meta, a.resume)

    def save(row: dict | None = None) -> None:
        if row is not None:
            rows.append(row)
        md = report.markdown(rows)
        bench.write_table(out / "table3", rows, fields=FIELDS, markdown=md, meta=meta, indent=1)

    done = {(r["task"], r["encoder"], r["seed"]) for r in rows}
    for t in tasks:
        run_task(t, encoders, cfg, a.data or str(out / "demos"), on_row=save, done=done)
    save()
    report.plot(rows, out / "table3.png")
    print(report.markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
