"""Progress consistency of visual encoders (Ag2Manip paper, Table II).

For every task, ``--trajectories`` scripted expert trajectories are rendered and each encoder's
Spearman correlation between time and negative distance to the goal embedding is computed
(definition: `ag2jax.eval.progress`). Reported: mean +- std over a suite's trajectories and
over all of them, as a markdown table beside the paper's overall numbers. Encoders:
``--encoders name=path,...`` (artifacts of `ag2jax.vision.resnet.save_encoder`) and ``random``
(random-init ResNet).

    python benchmarks/progress_consistency.py --encoders ours=~/.cache/ag2jax/pretrain-gpu/encoder \
        --out results/progress_consistency
    python benchmarks/progress_consistency.py --quick --out /tmp/pc   # CPU smoke run
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

from ag2jax.eval import bench, progress
from ag2jax.eval import encoders as encoders_lib


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = bench.parser(__doc__)
    p.add_argument(
        "--encoders",
        default=None,
        help="name=path,... encoder artifacts; '{family}' in a path is replaced by each task's "
        "family (leave-family-out encoders)",
    )
    p.add_argument(
        "--allow-seen-families",
        action="store_true",
        help="evaluate encoders that saw a task's family (or of unknown demo families): an "
        "ablation, labelled in the rows' 'demos' column; refused without it",
    )
    p.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--trajectories", type=int, default=3, choices=(1, 2, 3))
    p.add_argument("--stride", type=int, default=1, help="keep every k-th frame")
    p.add_argument("--random-depth", type=int, default=50, choices=(18, 34, 50))
    p.add_argument(
        "--frames-cache",
        default=None,
        metavar="DIR",
        help="store / reuse the rendered expert frames here (one npz per task)",
    )
    p.add_argument(
        "--frames-only",
        action="store_true",
        help="only render the expert frames into --frames-cache (no encoders)",
    )
    p.add_argument(
        "--worker",
        default="0/1",
        metavar="I/N",
        help="with --frames-only: render only every N-th task from the I-th (N processes "
        "sharing one cache render disjoint tasks)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="go on with the table in --out: keep its rows, make only the missing (task, "
        "encoder) rows (same settings and encoder paths, else refused)",
    )
    bench.add_common_args(p, quick_help="CPU smoke run: ResNet18, 32 px, 2 tasks", out_default="")
    a = p.parse_args(argv)
    if a.frames_only and not a.frames_cache:
        p.error("--frames-only needs --frames-cache DIR")
    i, _, n = a.worker.partition("/")
    if not (i.isdigit() and n.isdigit() and int(i) < int(n)):
        p.error(f"--worker must be I/N with 0 <= I < N, got {a.worker!r}")
    a.worker = (int(i), int(n))
    if not a.frames_only and not a.out:
        p.error("--out is required")
    if a.quick:
        a.resolution, a.random_depth, a.stride = 32, 18, max(a.stride, 3)
        a.tasks = a.tasks or "pull_drawer,open_door"
    return a


SETTINGS = ("resolution", "trajectories", "stride", "random_depth")


def earlier_rows(
    stem: pathlib.Path, resume: bool, settings: dict, specs: dict[str, str]
) -> list[dict]:
    """The rows of ``STEM.json`` to go on with (``--resume``); [] when there is none. Refused
    (one line) when it exists without ``--resume``, was made with other settings, or names an
    encoder of this run at another path."""
    path = stem.with_suffix(".json")
    if not path.is_file():
        return []
    if not resume:
        raise SystemExit(f"{path} exists: pass --resume to go on with it, or another --out")
    old = json.loads(path.read_text())
    if old.get("settings") != settings:
        raise SystemExit(
            f"--resume: {path} was made with {old.get('settings')}, this run asks {settings}"
        )
    # the JSON writes nan (a constant embedding distance) as null
    rows = [{**r, "rho": float("nan") if r["rho"] is None else r["rho"]} for r in old["rows"]]
    for task, spec in specs.items():
        paths = encoders_lib.spec_paths(spec)
        for r in rows:
            n = r["encoder"]
            if r["task"] == task and n in paths and r.get("encoder_path") != paths[n]:
                raise SystemExit(
                    f"--resume: {path} has encoder {n!r} of {task} from "
                    f"{r.get('encoder_path')}, this run gives {paths[n]}"
                )
    return rows


def main(argv: list[str] | None = None) -> int:
    from ag2jax.tasks import registry

    a = parse_args(argv)
    tasks = a.tasks.split(",") if a.tasks else registry.names()
    for t in tasks:
        registry.get(t)  # raises naming the valid tasks
    if a.frames_only:
        for t in tasks[a.worker[0] :: a.worker[1]]:
            t0 = time.perf_counter()
            progress.cached_expert_frames(t, a.resolution, a.trajectories, a.stride, a.frames_cache)
            print(
                f"[progress-consistency] frames of {t}: {time.perf_counter() - t0:.0f}s", flush=True
            )
        return 0
    try:
        specs = encoders_lib.task_specs(a.encoders, tasks, a.allow_seen_families)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    stem = pathlib.Path(a.out) / "progress_consistency"
    settings = {k: getattr(a, k) for k in SETTINGS}
    rows = earlier_rows(stem, a.resume, settings, specs)
    meta = {"args": vars(a), "settings": settings, "paper_overall": progress.PAPER_OVERALL}

    def write(complete: bool) -> str:
        table = progress.markdown(rows, sorted({r["suite"] for r in rows}))
        bench.write_table(stem, rows, markdown=table, meta={**meta, "complete": complete}, indent=1)
        return table

    loaded: dict = {}
    for task, spec in specs.items():
        if spec not in loaded:  # once, unless per-family encoders differ between tasks
            loaded = {spec: progress.load_encoders(spec, a.random_depth, a.resolution)}
        have = {r["encoder"] for r in rows if r["task"] == task}
        todo = {n: f for n, f in loaded[spec].items() if n not in have}
        if not todo:
            print(f"[progress-consistency] {task}: rows kept from {stem}.json", flush=True)
            continue
        got = progress.evaluate(
            [task], todo, a.resolution, a.trajectories, a.stride, cache=a.frames_cache
        )
        paths = encoders_lib.spec_paths(spec)
        rows += [
            {
                **r,
                "demos": encoders_lib.spec_demos(spec, r["encoder"], task),
                "encoder_path": paths.get(r["encoder"], ""),
            }
            for r in got
        ]
        write(complete=False)  # a run cut short keeps every task it finished
    table = write(complete=True)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
