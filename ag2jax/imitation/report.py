"""Table III as markdown and as a bar plot, our rows beside the paper's.

Per (method, task), over the seeds s = 1 .. S with k_s successes out of K episodes:

    cell = mean_s k_s ± std_s k_s  (out of K; k_1 alone for one seed; "(n=S)" after a cell
                                    with fewer seeds than the table's most)

The paper's rows (`ag2jax.eval.paper.TABLE3`, successes out of 10 on the real robot) are
printed under ours, in the column of the paper task each simulated task stands for.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ag2jax.eval.paper import TABLE3, TABLE3_TASKS

Row = Mapping[str, Any]


def _cells(rows: Sequence[Row]) -> tuple[list[str], list[str], dict]:
    """(methods, tasks, {(method, task): [successes per seed]}) in first-seen order."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    got: dict = {}
    for r in rows:
        got.setdefault((r["method"], r["task"]), []).append(int(r["successes"]))
    return methods, tasks, got


def _header(rows: Sequence[Row], tasks: list[str]) -> str:
    paper_of = {r["task"]: r["paper_task"] for r in rows}
    return " | ".join(f"{t} ({paper_of[t] or 'no paper task'})" for t in tasks)


def _cell(v: list[int], most: int) -> str:
    """One cell of the module docstring from its successes per seed ``v``."""
    if not v:
        return "—"
    text = str(v[0]) if len(v) == 1 else f"{np.mean(v):.1f} ± {np.std(v):.1f}"
    return text if len(v) == most else f"{text} (n={len(v)})"


def markdown(rows: Sequence[Row]) -> str:
    """The table of the module docstring (plus the seeds and episodes it counts)."""
    methods, tasks, got = _cells(rows)
    k = sorted({int(r["episodes"]) for r in rows})
    seeds = sorted({int(r["seed"]) for r in rows})
    lines = [
        f"| Method | {_header(rows, tasks)} |",
        "|" + "---|" * (len(tasks) + 1),
    ]
    most = max(map(len, got.values()))
    for m in methods:
        cells = [_cell(got.get((m, t), []), most) for t in tasks]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    paper_of = {r["task"]: r["paper_task"] for r in rows}
    for name, vals in TABLE3.items():
        by_task = dict(zip(TABLE3_TASKS, vals))
        cells = [str(by_task[paper_of[t]]) if paper_of[t] in by_task else "—" for t in tasks]
        lines.append(f"| {name} (paper, real robot) | " + " | ".join(cells) + " |")
    demos = {r["task"]: f"{r['demos_succeeded']}/{r['demos']}" for r in rows}
    lines += [
        "",
        f"Successes out of {'/'.join(map(str, k))} evaluation episodes, mean ± std over seeds "
        f"{seeds} (one seed: its count); paper: out of 10 on the real Franka. "
        "Demonstrations that succeeded: " + ", ".join(f"{t} {v}" for t, v in demos.items()) + ".",
    ]
    return "\n".join(lines)


def plot(rows: Sequence[Row], path: str | pathlib.Path) -> pathlib.Path:
    """Grouped bars (mean ± std over seeds) per task and method; the paper's numbers, scaled
    to our episode count, as black markers on the rows they stand for."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ag2jax.imitation.features import ROLES

    methods, tasks, got = _cells(rows)
    paper_of = {r["task"]: r["paper_task"] for r in rows}
    paper_row = {ROLES[r["encoder"]].paper: r["method"] for r in rows if r["encoder"] in ROLES}
    k = max(int(r["episodes"]) for r in rows)
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(tasks), 3.6))
    xs = np.arange(len(tasks))
    for i, m in enumerate(methods):
        vals = [got.get((m, t), [np.nan]) for t in tasks]
        pos = xs - 0.4 + (i + 0.5) * width
        ax.bar(pos, [np.mean(v) for v in vals], width, yerr=[np.std(v) for v in vals], label=m)
        for name, scores in TABLE3.items():
            if paper_row.get(name) != m:
                continue
            by_task = dict(zip(TABLE3_TASKS, scores))
            ys = [by_task.get(paper_of[t], np.nan) * k / 10 for t in tasks]
            ax.plot(pos, ys, "k_", markersize=12, mew=2)
    ax.set_xticks(xs, [f"{t}\n({paper_of[t]})" if paper_of[t] else t for t in tasks], fontsize=8)
    ax.set_ylabel(f"successes / {k}")
    ax.set_ylim(0, k)
    ax.set_title("Few-shot imitation (AWR); black: paper, real robot", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
