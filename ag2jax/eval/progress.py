"""Task-progress consistency of a visual encoder (Ag2Manip paper, Table II).

For a task and each of ``N`` scripted expert trajectories (the expert of `ag2jax.envs.expert`
with varied gains and start offsets; agent hidden), frames ``o_0 .. o_{T-1}`` are rendered from
the task's front camera, with the goal image ``o_g`` (object at its goal, not part of the
trajectory); with encoder f the score of frame t and the trajectory's consistency are

    S_t = -|| f(o_t) - f(o_g) ||_2,        rho = Spearman(t, S_t)

Spearman's rho is the Pearson correlation of the ranks, ties given their average rank:

    rho = cov(r(x), r(y)) / (sd(r(x)) sd(r(y)))      (nan if either input is constant)

A good encoder's distance to the goal falls as the expert makes progress (rho near 1). Two
reference rows come with every table: ``random`` (a random-init ResNet) and ``pixels`` (f the
frame itself, flattened: how far the raw image moves towards the goal image; not in the paper).
Tables report mean +- std of rho over a suite's trajectories (``task.suite``) and over all.
"""

from __future__ import annotations

import functools
import os
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ag2jax.eval.paper import TABLE2_OVERALL as PAPER_OVERALL

Embed = Callable[[np.ndarray], np.ndarray]  # uint8 [N, R, R, 3] -> [N, D]
RESERVED = ("random", "pixels")  # the reference rows' names (module docstring)
Frames = tuple[list[np.ndarray], np.ndarray, str, list[float]]  # trajs, goal, suite, progress

# Expert variants: (k_p, k_e, k_d) gains and proxy start offsets (m). Different speeds and start
# points, so rho is not measured on a single path.
EXPERT_VARIANTS = (
    ((12.0, 4.0, 0.6), (0.0, 0.0, 0.0)),
    ((8.0, 3.0, 0.45), (0.06, -0.04, 0.03)),
    ((16.0, 5.5, 0.8), (-0.06, 0.03, -0.03)),
)


def rankdata(x: Sequence[float]) -> np.ndarray:
    """1-based ranks; tied values all get the mean of the ranks they span."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"rankdata needs a 1-D sequence, got shape {x.shape}")
    order = np.argsort(x, kind="mergesort")
    xs = x[order]
    ranks = np.empty(len(x))
    i = 0
    while i < len(x):
        j = i
        while j + 1 < len(x) and xs[j + 1] == xs[i]:
            j += 1
        ranks[order[i : j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rho (module docstring); nan if x or y is constant."""
    rx, ry = rankdata(x), rankdata(y)
    if len(rx) != len(ry) or len(rx) < 2:
        raise ValueError(
            f"spearman needs two sequences of equal length >= 2, got {len(rx)} and {len(ry)}"
        )
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = np.sqrt(np.sum(rx**2) * np.sum(ry**2))
    return float(np.sum(rx * ry) / den) if den > 0 else float("nan")


def expert_frames(
    task: str,
    resolution: int,
    variants: Sequence[tuple[tuple[float, float, float], tuple[float, float, float]]] = (
        EXPERT_VARIANTS
    ),
    stride: int = 1,
) -> Frames:
    """Rendered expert trajectories [T, R, R, 3] (one per variant, every ``stride``-th frame),
    the goal image, the suite and each trajectory's final task progress."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from ag2jax import envs
    from ag2jax.envs.expert import expert_action
    from ag2jax.envs.rollout import rollout
    from ag2jax.render.goal import render_goal
    from ag2jax.render.raycast import RenderConfig

    env = envs.make(task)
    cfg = RenderConfig(height=resolution, width=resolution)
    cam = env.task.camera("front")
    renderer = env.renderer(cfg)
    lo, hi = np.asarray(env.task.workspace[0]), np.asarray(env.task.workspace[1])

    @jax.jit
    def run(gains, start):
        s = env.reset(jax.random.PRNGKey(0))
        a = env.tm.proxy_qadr
        d = s.pipeline_state
        d = mjx.forward(env.mjx_model, d.replace(qpos=d.qpos.at[a : a + 3].set(start)))
        s = s.replace(pipeline_state=d, info={**s.info, "target": start})
        pol = lambda st: expert_action(env, st, gains[0], gains[1], gains[2])  # noqa: E731
        final, ds = rollout(env, pol, s, keep=lambda st: st.pipeline_state)
        ds = jax.tree.map(lambda v: v[::stride], ds)
        return renderer.render_batch(ds, cam).rgb, final.metrics["progress"]

    trajs, progress = [], []
    for gains, offset in variants:
        start = np.clip(np.asarray(env.task.proxy_start) + offset, lo, hi).astype(np.float32)
        rgb, prog = run(jnp.asarray(gains, jnp.float32), jnp.asarray(start))
        trajs.append(np.asarray(rgb))
        progress.append(float(prog))
    return trajs, render_goal(env, "front", cfg), env.task.suite, progress


def cached_expert_frames(
    task: str, resolution: int, n_traj: int, stride: int, cache: str | pathlib.Path | None = None
) -> Frames:
    """:func:`expert_frames` of the first ``n_traj`` variants, stored in / read from ``cache``
    (``<task>-r<res>-n<n>-s<stride>.npz``) when a cache folder is given."""
    path = None
    if cache is not None:
        path = pathlib.Path(cache) / f"{task}-r{resolution}-n{n_traj}-s{stride}.npz"
        if path.is_file():
            z = np.load(path)
            return (
                [z[f"traj{i}"] for i in range(n_traj)],
                z["goal"],
                str(z["suite"]),
                z["progress"].tolist(),
            )
    trajs, goal, suite, progress = expert_frames(task, resolution, EXPERT_VARIANTS[:n_traj], stride)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")  # processes may share it
        np.savez_compressed(
            tmp,
            goal=goal,
            suite=suite,
            progress=np.asarray(progress),
            **{f"traj{i}": t for i, t in enumerate(trajs)},
        )
        tmp.replace(path)
    return trajs, goal, suite, progress


@functools.cache
def _jitted_embed(cfg: Any) -> Callable:
    """One jitted ``embed(variables, images)`` per encoder config (shared by every load)."""
    import jax

    from ag2jax.vision.resnet import embed

    return jax.jit(lambda v, im: embed(v, im, cfg))


def load_encoders(
    spec: str | None, random_depth: int, resolution: int, seed: int = 0
) -> dict[str, Embed]:
    """name -> embed(uint8 [N, R, R, 3]) -> [N, D]; ``spec`` is 'name=path,...' (may be None).

    Weights are arguments of one jitted function per encoder config, so encoders of the same
    architecture share one compilation."""
    import jax

    from ag2jax.vision.encoder_artifact import load_encoder
    from ag2jax.vision.resnet import EncoderConfig, embed_train, init_encoder

    def wrap(variables, cfg):
        f = _jitted_embed(cfg)
        return lambda images: np.asarray(f(variables, images))

    out = {}
    for item in [s for s in (spec or "").split(",") if s]:
        if "=" not in item:
            raise ValueError(f"--encoders item {item!r} must be name=path")
        name, path = item.split("=", 1)
        if name in out or name in RESERVED:
            raise ValueError(
                f"encoder name {name!r} used twice (or reserved: {', '.join(RESERVED)})"
            )
        out[name] = wrap(*load_encoder(pathlib.Path(path).expanduser()))
    cfg = EncoderConfig(depth=random_depth, embed_dim=256, dtype="float32")
    variables = init_encoder(cfg, jax.random.PRNGKey(seed), resolution)
    # A random-init ResNet with its initial BN running statistics (mean 0, var 1) maps our
    # rendered frames to (near-)identical embeddings (dead ReLUs); the random baseline therefore
    # normalises with the statistics of the evaluated batch (one trajectory + its goal image).
    f = jax.jit(lambda im: embed_train(variables, im, cfg)[0])
    out["random"] = lambda images: np.asarray(f(images))
    out["pixels"] = lambda images: np.asarray(images, np.float32).reshape(len(images), -1)
    return out


def consistency(embed_fn: Embed, frames: np.ndarray, goal: np.ndarray) -> float:
    """rho = Spearman(t, -||f(o_t) - f(o_g)||) for one trajectory."""
    z = embed_fn(np.concatenate([frames, goal[None]], 0))
    score = -np.linalg.norm(z[:-1] - z[-1][None], axis=-1)
    return spearman(np.arange(len(frames)), score)


def _fmt(v: list[float]) -> str:
    v = [x for x in v if np.isfinite(x)]
    return f"{np.mean(v):.3f} ± {np.std(v):.3f}" if v else "n/a"


def markdown(rows: list[dict], suites: list[str]) -> str:
    """Markdown table: mean +- std of rho per encoder (labelled with its rows' ``demos``, e.g.
    'in-domain demos', when they say), per suite and overall, then the paper's overall
    numbers."""
    names = list(dict.fromkeys(r["encoder"] for r in rows))
    head = "| Encoder | " + " | ".join(suites) + " | overall |"
    lines = [head, "|" + "---|" * (len(suites) + 2)]
    for n in names:
        cells = [
            _fmt([r["rho"] for r in rows if r["encoder"] == n and r["suite"] == s]) for s in suites
        ]
        demos = sorted({r.get("demos") or "" for r in rows if r["encoder"] == n} - {""})
        tag = f"{'/'.join(demos)} demos; measured here" if demos else "measured here"
        lines.append(
            f"| {n} ({tag}) | "
            + " | ".join(cells)
            + f" | {_fmt([r['rho'] for r in rows if r['encoder'] == n])} |"
        )
    for n, v in PAPER_OVERALL.items():
        lines.append(f"| {n} (paper) | " + " | ".join("—" for _ in suites) + f" | {v:.3f} |")
    return "\n".join(lines + seed_summary(rows))


def recipe_of(name: str) -> str:
    """An encoder's recipe: its name before ``@`` (``ours@s1`` and ``ours`` are both 'ours')."""
    return name.split("@", 1)[0]


def seed_summary(rows: list[dict]) -> list[str]:
    """Markdown lines (none unless a recipe has several encoders, e.g. ``ours``, ``ours@s1``,
    ``ours@s2``: one per pretraining seed): per recipe, each encoder's overall mean rho, their
    mean +- sample std s (n - 1), and on how many tasks the recipe's mean over its encoders leads
    every other such recipe's with as many encoders (single encoders, e.g. the reference rows,
    are left out); then the first recipe's mean minus each other's, +- the standard error of
    that difference, sqrt(s_1^2 / n_1 + s_2^2 / n_2)."""
    names = list(dict.fromkeys(r["encoder"] for r in rows))
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(recipe_of(n), []).append(n)
    if all(len(g) < 2 for g in groups.values()):
        return []

    def overall(n: str) -> float:
        return float(np.nanmean([r["rho"] for r in rows if r["encoder"] == n]))

    def task_mean(g: list[str], task: str) -> float:
        v = [r["rho"] for r in rows if r["encoder"] in g and r["task"] == task]
        return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")

    tasks = list(dict.fromkeys(r["task"] for r in rows))
    out = ["", "Over pretraining seeds (encoders named recipe@seed):", ""]
    out += [
        "| Recipe | encoders | overall of each | mean ± std | tasks ahead |",
        "|---|---|---|---|---|",
    ]
    stats = {}  # recipe -> (mean, sample std, encoders)
    for rec, g in groups.items():
        if len(g) < 2:
            continue
        vals = [overall(n) for n in g]
        stats[rec] = (float(np.mean(vals)), float(np.std(vals, ddof=1)), len(vals))
        rivals = [h for r2, h in groups.items() if r2 != rec and len(h) == len(g)]
        ahead = (
            sum(all(task_mean(g, t) > task_mean(h, t) for h in rivals) for t in tasks)
            if rivals
            else None
        )
        out.append(
            f"| {rec} | {len(g)} | {' / '.join(f'{v:.3f}' for v in vals)} | "
            f"{stats[rec][0]:.3f} ± {stats[rec][1]:.3f} | "
            f"{'—' if ahead is None else f'{ahead} of {len(tasks)}'} |"
        )
    (first, (m1, s1, n1)), *others = stats.items()
    diffs = [
        f"{first} − {r} {m1 - m:+.3f} ± {np.sqrt(s1**2 / n1 + s**2 / n):.3f}"
        for r, (m, s, n) in others
    ]
    if diffs:
        out += ["", "Difference of the means ± its standard error: " + "; ".join(diffs)]
    return out


def evaluate(
    tasks: Sequence[str],
    encoders: dict[str, Embed],
    resolution: int,
    n_traj: int = 3,
    stride: int = 1,
    log: Callable[[str], None] | None = print,
    cache: str | pathlib.Path | None = None,
) -> list[dict]:
    """One row per (encoder, task, trajectory): rho, suite, final expert progress."""
    rows = []
    for task in tasks:
        t0 = time.perf_counter()
        trajs, goal, suite, progress = cached_expert_frames(task, resolution, n_traj, stride, cache)
        for name, fn in encoders.items():
            for i, fr in enumerate(trajs):
                rows.append(
                    {
                        "encoder": name,
                        "task": task,
                        "suite": suite,
                        "trajectory": i,
                        "frames": len(fr),
                        "expert_progress": progress[i],
                        "rho": consistency(fn, fr, goal),
                    }
                )
        if log:
            log(f"[progress-consistency] {task}: {time.perf_counter() - t0:.0f}s")
    return rows
