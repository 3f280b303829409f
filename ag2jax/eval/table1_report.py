"""Table I from the stored cells (`ag2jax.eval.cells`): markdown, CSV, bar plots, curves.

Counting is `ag2jax.eval.tables.success_rates` on each row's cells: with C_t the cells of task
t and T_s the tasks of suite s that have cells,

    rate_t = sum_{c in C_t} s_c / |C_t|     (printed as successes / runs: out of 9 for 3 x 3)
    suite_s = mean_{t in T_s} rate_t,     overall = sum_c s_c / (number of cells)

Each row is counted on its own cells only, with its denominators printed; the paper's numbers
(`ag2jax.eval.paper.TABLE1`) stand beside the row they correspond to (per suite only where the
paper gives suites). Curves: per task, each row's mean evaluation success rate (stochastic
policy, brax evaluation after every epoch) over its cells vs env steps; the robot row has no
curve of its own (it is the proxy row's runs, retargeted once at the end).
"""

from __future__ import annotations

import io
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

from ag2jax.eval.paper import SUITE_TITLES, SUITES, TABLE1
from ag2jax.eval.table1_rows import ROWS, Row
from ag2jax.eval.tables import success_rates
from ag2jax.io import atomic_write_bytes, write_csv

PAPER = {name: (suites, overall) for name, suites, overall in TABLE1}
Grouped = Mapping[str, Sequence[Mapping[str, Any]]]


def by_row(cells: Sequence[Mapping[str, Any]], rows: Sequence[Row] = ROWS) -> dict[str, list]:
    """The cells of each of ``rows`` that has any (table order), each checked to be of its
    row (`ag2jax.eval.table1_rows.check_cell`); sorted by task, camera, seed."""
    from ag2jax.eval.table1_rows import check_cell

    out: dict[str, list] = {}
    for r in rows:
        mine = [c for c in cells if c["row"] == r.key]
        for c in mine:
            check_cell(r, c)
        if mine:
            out[r.key] = sorted(mine, key=lambda c: (c["task"], c["camera"], c["seed"]))
    return out


def _row(key: str) -> Row:
    return next(r for r in ROWS if r.key == key)


def _steps(cells: Sequence[Mapping[str, Any]]) -> str:
    steps = sorted({int(c["steps"]) for c in cells})
    text = ", ".join(f"{s / 1e6:.2f}M" if s >= 1e5 else str(s) for s in steps)
    return text if len(steps) == 1 else f"mixed: {text}"


def _suite_cell(ours: float | None, cells: Sequence[Mapping[str, Any]], paper: float | None) -> str:
    """``'50.0 (3/6)'`` (the suite's % and its successes / runs), the paper's beside it."""
    won = sum(int(c["success"]) for c in cells)
    text = "-" if ours is None else f"{ours:.1f} ({won}/{len(cells)})"
    return text + (f"; paper {paper:.1f}" if paper is not None else "")


def markdown(grouped: Grouped, note: str = "") -> str:
    """Per-task successes / runs of each row, then suite and overall averages (%) with the
    paper's beside them, runs, tasks and env steps per run; ``note`` tags our labels."""
    tag = f" ({note})" if note else ""
    keys = list(grouped)
    cells = [c for k in keys for c in grouped[k]]
    tasks = sorted(
        {c["task"] for c in cells}, key=lambda t: ({c["task"]: c["suite"] for c in cells}[t], t)
    )
    rates = {k: success_rates(grouped[k]) for k in keys}
    lines = [
        "Successes / runs per task (each row counted on its own runs):",
        "",
        "| Task | Suite | " + " | ".join(_row(k).label + tag for k in keys) + " |",
        "|---" * (len(keys) + 2) + "|",
    ]
    for t in tasks:
        suite = next(c["suite"] for c in cells if c["task"] == t)
        got = [rates[k][0].get(t) for k in keys]
        row_cells = [f"{g[1]}/{g[2]}" if g else "-" for g in got]
        lines.append(f"| {t} | {SUITE_TITLES.get(suite, suite)} | " + " | ".join(row_cells) + " |")
    lines += [
        "",
        "Success rate (%) (successes / runs): suites average their tasks' rates, overall counts "
        "all runs; the paper's number beside ours:",
        "",
        "| Row | " + " | ".join(SUITE_TITLES[s] for s in SUITES) + " | Overall | Paper overall "
        "| Runs | Tasks | Env steps / run |",
        "|---" * (len(SUITES) + 6) + "|",
    ]
    for k in keys:
        per_task, suites, overall = rates[k]
        row = _row(k)
        p_suites, p_overall = PAPER.get(row.paper, ({}, None))
        won = sum(int(c["success"]) for c in grouped[k])
        paper = f"{p_overall:.1f} ({row.paper})" if row.paper else "-"
        lines.append(
            f"| {row.label}{tag} | "
            + " | ".join(
                _suite_cell(
                    suites.get(s), [c for c in grouped[k] if c["suite"] == s], p_suites.get(s)
                )
                for s in SUITES
            )
            + f" | {overall:.1f} ({won}/{len(grouped[k])}) | {paper} | {len(grouped[k])} | "
            f"{len(per_task)} | {_steps(grouped[k])} |"
        )
    cards = sorted({c["card"] for c in cells})
    dates = sorted(c["date"][:10] for c in cells)
    lines += [
        "",
        f"{len(cells)} cells over {len(tasks)} task(s) on {', '.join(cards)}, measured "
        f"{dates[0]} .. {dates[-1]}; the paper ran 3 seeds x 3 cameras on 24 tasks, so a "
        "partial table is not directly comparable.",
    ]
    if "oracle" in grouped:
        lines.append(
            "The state-oracle row is a privileged upper bound (true object state), printed "
            "beside the paper's Eureka row in its place: not the same method."
        )
    mixed = [_row(k).label for k in keys if _steps(grouped[k]).startswith("mixed")]
    if mixed:
        lines.append(f"Warning: rows with runs of different env-step budgets: {', '.join(mixed)}.")
    return "\n".join(lines)


def csv_rows(grouped: Grouped) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(one row per table row and task: successes, runs, rate; one row per table row and
    suite / overall: our % with its successes and runs, the paper's %)."""
    per_task, summary = [], []
    for k, cells in grouped.items():
        row = _row(k)
        tasks, suites, overall = success_rates(cells)
        for t, (suite, won, n) in tasks.items():
            per_task.append(
                {"row": k, "label": row.label, "task": t, "suite": suite, "successes": won}
                | {
                    "runs": n,
                    "rate": round(won / n, 4),
                    "steps": _steps([c for c in cells if c["task"] == t]),
                }
            )
        p_suites, p_overall = PAPER.get(row.paper, ({}, None))
        for scope in (*[s for s in SUITES if s in suites], "overall"):
            mine = cells if scope == "overall" else [c for c in cells if c["suite"] == scope]
            summary.append(
                {"row": k, "label": row.label, "scope": scope}
                | {"percent": round(overall if scope == "overall" else suites[scope], 2)}
                | {"successes": sum(int(c["success"]) for c in mine), "runs": len(mine)}
                | {"paper_percent": p_overall if scope == "overall" else p_suites.get(scope, "")}
                | {"paper_row": row.paper or ""}
            )
    return per_task, summary


def _save(fig: Any, path: pathlib.Path) -> pathlib.Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(path, buf.getvalue())


def bar_plots(summary: Sequence[Mapping[str, Any]], out: pathlib.Path) -> list[pathlib.Path]:
    """``table1_<suite>.png`` per suite with cells and ``table1_overall.png``: each row's
    success % (bar labelled successes/runs) beside the paper's where it has one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for scope in dict.fromkeys(s["scope"] for s in summary):
        mine = [s for s in summary if s["scope"] == scope]
        fig, ax = plt.subplots(figsize=(1.2 + 1.1 * len(mine), 3.6))
        x = range(len(mine))
        bars = ax.bar([i - 0.2 for i in x], [s["percent"] for s in mine], 0.4, label="ours")
        for b, s in zip(bars, mine, strict=True):
            ax.annotate(
                f"{s['successes']}/{s['runs']}",
                (b.get_x() + 0.2, b.get_height()),
                ha="center",
                va="bottom",
                fontsize=7,
            )
        paper = [
            (i, s["paper_percent"])
            for i, s in zip(x, mine, strict=True)
            if s["paper_percent"] != ""
        ]
        if paper:
            ax.bar(
                [i + 0.2 for i, _ in paper],
                [p for _, p in paper],
                0.4,
                label="paper",
                hatch="//",
                color="tab:gray",
            )
        ax.set_xticks(list(x), [s["label"] for s in mine], rotation=30, ha="right", fontsize=7)
        ax.set(
            ylabel="success (%)", ylim=(0, 105), title=f"Table I: {SUITE_TITLES.get(scope, scope)}"
        )
        ax.legend(fontsize=7)
        paths.append(_save(fig, out / f"table1_{scope}.png"))
    return paths


def curve_plots(grouped: Grouped, out: pathlib.Path) -> list[pathlib.Path]:
    """``curves/<task>.png``: per row, the mean evaluation success rate over its cells of
    the task vs env steps (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({c["task"] for cells in grouped.values() for c in cells})
    paths = []
    for t in tasks:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        for k, cells in grouped.items():
            mine = [c for c in cells if c["task"] == t and c.get("curve")]
            if not mine or _row(k).measure != "policy":
                continue
            at: dict[int, list[float]] = {}
            for c in mine:
                for step, success in c["curve"]:
                    at.setdefault(int(step), []).append(success)
            steps = sorted(at)
            ax.plot(
                steps,
                [sum(at[s]) / len(at[s]) for s in steps],
                marker=".",
                label=f"{_row(k).label} ({len(mine)} runs)",
            )
        ax.set(xlabel="env steps", ylabel="eval success rate", ylim=(-0.05, 1.05), title=t)
        ax.legend(fontsize=7)
        paths.append(_save(fig, out / "curves" / f"{t}.png"))
    return paths


def write_report(
    cells: Sequence[Mapping[str, Any]], rows: Sequence[Row], out: pathlib.Path, note: str = ""
) -> tuple[str, list[pathlib.Path]]:
    """(markdown, files written): ``table1.md``, ``table1.csv`` (per row and task),
    ``table1_summary.csv`` (per row and suite), the bar plots and the curves, into ``out``."""
    from ag2jax.io import atomic_write_text

    grouped = by_row(cells, rows)
    if not grouped:
        raise ValueError(f"no stored cells of rows {[r.key for r in rows]} to tabulate")
    md = markdown(grouped, note)
    per_task, summary = csv_rows(grouped)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        atomic_write_text(out / "table1.md", md + "\n"),
        write_csv(out / "table1.csv", per_task),
        write_csv(out / "table1_summary.csv", summary),
    ]
    return md, paths + bar_plots(summary, out) + curve_plots(grouped, out)
