"""Paper Table I (policy success) and the retargeting rows ("Ours" on the Panda vs "Ours (Proxy)").

Table I. A run is one (task, seed, camera) trained with ``ag2jax.train``; it is a success
(s_r = 1) when its deterministic evaluation episode succeeds (``summary.json['success']``).
With R_t the runs of task t and T_s the tasks of suite s that were run:

    rate_t = sum_{r in R_t} s_r / |R_t|                 (out of 9 for 3 seeds x 3 cameras)
    suite_s = mean_{t in T_s} rate_t,     overall = sum_r s_r / (number of runs)

so the overall figure weighs tasks by their run count, as the paper's average over all runs.
Runs are never pooled across what they measure: each Table I row (:func:`method_of`: agent
and reward; split further by encoder where runs of one row used several) is counted on its
own, with its denominator printed. "Ours (Proxy)" is the proxy's success, "Ours" the
retargeted Panda's success of the same runs.

The retargeting rows are `ag2jax.eval.robot_table`.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

from ag2jax.eval.paper import SUITE_TITLES, SUITES, TABLE1


# ----------------------------------------------------------------------------- Table I
def quick_encoder(out: pathlib.Path) -> pathlib.Path:
    """A random-init ResNet18 (32 px) saved under ``out`` for --quick runs, so no pretraining
    is needed; reused when already there."""
    import jax

    from ag2jax.pipeline import has_encoder
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import EncoderConfig, init_encoder

    path = pathlib.Path(out) / "quick_encoder"
    if not has_encoder(path):
        cfg = EncoderConfig(depth=18, embed_dim=128, dtype="float32")
        save_encoder(path, init_encoder(cfg, jax.random.PRNGKey(0), 32), cfg)
    return path


def method_of(agent: str, reward: str) -> str:
    """The Table I row a run of (``agent``, ``reward``) measures, named as the paper names it.

    A proxy run's success is "Ours (Proxy)"; "Ours" is the success of the same run retargeted
    to the Panda (:func:`robot_rows`). The ORACLE reward is a privileged upper bound, never a
    row of the method (the paper's Eureka row, which needs an LLM, has no analog here).
    """
    if reward == "oracle":
        return "State-oracle reward (upper bound)"
    if agent != "proxy":
        return "w/o Act.Repr." + ("" if reward == "shaped" else f" ({reward} reward)")
    return "Ours (Proxy)" if reward == "shaped" else "w/o Rew.Shp. (Proxy)"


def run_row(summary: Mapping[str, Any], run_dir: str | pathlib.Path) -> dict[str, Any]:
    """The table row of one finished run from its ``summary.json`` contents."""
    s = summary
    rt = s.get("retarget") or {}
    agent = s.get("agent", "proxy")
    return {
        "method": method_of(agent, s["reward"]),
        "task": s["task"],
        "suite": s["suite"],
        "seed": s["seed"],
        "camera": s["camera"],
        "agent": agent,
        "reward": s["reward"],
        "encoder": s.get("encoder") or "",
        "demos": _demos(s),
        "goal": s.get("goal", "task"),
        "success": int(s["success"] > 0.5),
        "success_rate": s["success_rate"],
        "robot_success": "" if "robot_success" not in rt else int(bool(rt["robot_success"])),
        "steps": s["steps"],
        "run_dir": str(run_dir),
    }


def _demos(s: Mapping[str, Any]) -> str:
    """The run's ``demos`` label (`ag2jax.eval.encoders`); '' for runs without an encoder."""
    from ag2jax.eval.encoders import task_demos
    from ag2jax.tasks import registry

    if s["reward"] == "oracle" or not s.get("encoder"):
        return ""
    if s["task"] not in registry.names():  # a task outside the registry: family not known
        return "unknown"
    return task_demos(s["task"], s["encoder"])


def robot_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The "Ours" rows: every retargeted "Ours (Proxy)" run, scored by the Panda's success."""
    return [
        {**r, "method": "Ours", "success": int(r["robot_success"])}
        for r in rows
        if r["method"] == "Ours (Proxy)" and r["robot_success"] != ""
    ]


def collect(
    root: pathlib.Path,
    tasks: Sequence[str] | None = None,
    cameras: Sequence[str] | None = None,
    **match: str,
) -> list[dict[str, Any]]:
    """One row per finished run directory ``root/*/summary.json`` (sorted by name), optionally
    only of ``tasks`` / ``cameras`` and of rows whose fields equal ``match`` (``agent=``,
    ``reward=``, ``encoder=``); ``SystemExit`` if there is none."""
    rows = []
    for f in sorted(pathlib.Path(root).glob("*/summary.json")):
        r = run_row(json.loads(f.read_text()), f.parent)
        if (tasks and r["task"] not in tasks) or (cameras and r["camera"] not in cameras):
            continue
        if any(v is not None and str(r[k]) != str(v) for k, v in match.items()):
            continue
        rows.append(r)
    if not rows:
        raise SystemExit(f"no finished runs (*/summary.json) under {root} matching the filters")
    return rows


VARIANTS_TAG = ", held-out variants"


def variant_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Each run that was also evaluated on K held-out variants (``variants`` = K and
    ``variant_success`` = its deterministic successes / K, `ag2jax.tasks.variants`), once
    per variant: as many rows of success 1 as variants it solved, so that row group counts
    out of runs x K."""
    out = []
    for r in rows:
        k = int(r.get("variants") or 0)
        if k > 0 and r.get("variant_success", "") != "":
            wins = round(float(r["variant_success"]) * k)
            out += [{**r, "success": int(i < wins)} for i in range(k)]
    return out


def group_label(r: Mapping[str, Any], split_encoders: Mapping[str, bool]) -> str:
    """The row's method, its demos label unless the encoder never saw the task's family
    ("Ours (Proxy), in-domain demos" is an ablation), the goal's source unless the task's
    own ("own goal image" / "own goal state"), plus its encoder where the method's
    runs of one task used more than one encoder (``split_encoders[method]``)."""
    from ag2jax.eval.encoders import CHECKED

    label = r["method"]
    if r.get("demos") and r["demos"] not in CHECKED:
        label += f", {r['demos']} demos"
    if r.get("goal", "task") != "task":  # --goal-image / --goal-state runs: their own row
        label += f", own goal {r['goal']}"
    if split_encoders[r["method"]]:
        label += f" [encoder {r['encoder'] or 'default'}]"
    return label


def groups(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    """Rows split into Table I rows (method and demos label, and encoder where one task of a
    method and demos label ran with several), never pooled; per-task encoders
    (leave-family-out) share a row; the "Ours" (retargeted) rows are added beside
    "Ours (Proxy)", and each row's "..., held-out variants" (:func:`variant_rows`) after."""
    measured, rows = rows, [*rows, *robot_rows(rows)]
    per_task: dict[tuple[str, str, str], set[str]] = {}
    for r in rows:
        per_task.setdefault((r["method"], r.get("demos", ""), r["task"]), set()).add(r["encoder"])
    split: dict[str, bool] = {}
    for (method, _, _), encs in per_task.items():
        split[method] = split.get(method, False) or len(encs) > 1
    out: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault(group_label(r, split), []).append(r)
    for r in variant_rows(measured):  # the same runs' policies on perturbed tasks
        out.setdefault(group_label(r, split) + VARIANTS_TAG, []).append(r)
    return out


def success_rates(rows: Sequence[Mapping[str, Any]]) -> tuple[dict, dict, float]:
    """``({task: (suite, successes, runs)}, {suite: %}, overall %)`` of one group of rows
    (module docstring); tasks in first-seen order, suites only where a task of theirs ran."""
    per_task: dict[str, tuple[str, int, int]] = {}
    for r in rows:
        suite, k, n = per_task.get(r["task"], (r["suite"], 0, 0))
        per_task[r["task"]] = (suite, k + int(r["success"]), n + 1)
    rates = {s: [k / n for ss, k, n in per_task.values() if ss == s] for s in SUITES}
    suites = {s: 100 * sum(v) / len(v) for s, v in rates.items() if v}
    overall = 100 * sum(int(r["success"]) for r in rows) / len(rows)
    return per_task, suites, overall


def success_table(rows: Sequence[Mapping[str, Any]], note: str = "") -> str:
    """Markdown: successes per task for each Table I row (with its denominator), then every
    row's suite averages beside the paper's rows. ``note`` is appended to each of our labels
    (e.g. "quick: not a result")."""
    grouped = groups(rows)
    tag = f" ({note})" if note else ""
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    suite_of = {r["task"]: r["suite"] for r in rows}
    names = list(grouped)
    lines = [
        "| Task | Suite | " + " | ".join(n + tag for n in names) + " |",
        "|---" * (len(names) + 2) + "|",
    ]
    rates = {n: success_rates(g) for n, g in grouped.items()}
    for t in tasks:
        cells = []
        for n in names:
            k_n = rates[n][0].get(t)
            cells.append(f"{k_n[1]}/{k_n[2]}" if k_n else "-")
        title = SUITE_TITLES.get(suite_of[t], suite_of[t])
        lines.append(f"| {t} | {title} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| Method | " + " | ".join(SUITE_TITLES[s] for s in SUITES) + " | Overall | Runs |",
        "|---" * (len(SUITES) + 3) + "|",
    ]

    def row(name: str, suites: Mapping[str, float], ov: float, runs: str) -> str:
        cells = (f"{suites[s]:.1f}" if s in suites else "-" for s in SUITES)
        return f"| {name} | " + " | ".join(cells) + f" | {ov:.1f} | {runs} |"

    for n in names:
        _, suites, overall = rates[n]
        runs = str(len(grouped[n]))
        if n.endswith(VARIANTS_TAG):  # counted per variant: say of how many runs
            runs += f" (variants of {len({r['run_dir'] for r in grouped[n]})} runs)"
        lines.append(row(n + tag, suites, overall, runs))
    lines += [row(name, suites, ov, "9 per task") for name, suites, ov in TABLE1]
    lines.append(
        f"\nOurs: {len(rows)} runs over {len(tasks)} task(s); the paper used 3 seeds x 3 "
        "cameras on all 24 tasks, so partial subsets are not directly comparable."
    )
    if any(n.endswith(VARIANTS_TAG) for n in names):
        lines.append(
            f"Rows '...{VARIANTS_TAG}': each run's policy evaluated (deterministic episode) "
            "on K perturbed copies of its task (ag2jax.tasks.variant), counted per variant."
        )
    return "\n".join(lines)
