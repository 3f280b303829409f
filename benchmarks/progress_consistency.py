"""Progress consistency of visual encoders (Ag2Manip paper, Table II).

For every task and each of ``N`` scripted expert trajectories (the expert of
`ag2jax.envs.expert` with varied gains and start offsets; agent hidden), render frames
``o_0 .. o_{T-1}`` from the task's front camera and the goal image ``o_g`` (object at its goal,
not part of the trajectory), embed them with encoder f and score

    S_t = -|| f(o_t) - f(o_g) ||_2,        rho = Spearman(t, S_t)

Spearman's rho is the Pearson correlation of the ranks, ties given their average rank:

    rho = cov(r(x), r(y)) / (sd(r(x)) sd(r(y)))      (nan if either input is constant)

Reported: mean +- std of rho over a suite's trajectories (``task.suite``) and over all of them,
as a markdown table beside the paper's overall numbers. Encoders: ``--encoders name=path,...``
(artifacts of `ag2jax.vision.resnet.save_encoder`) and ``random`` (random-init ResNet).

    python benchmarks/progress_consistency.py --encoders ours=~/.cache/ag2jax/pretrain-gpu/encoder \
        --out results/progress_consistency
    python benchmarks/progress_consistency.py --quick --out /tmp/pc   # CPU smoke run
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from ag2jax.io import write_csv, write_json

# Paper Table II, overall Spearman correlation (their encoders; not reproduced here).
PAPER_OVERALL = {
    "Ag2Manip (Ours)": 0.740,
    "ResNet50 (ImageNet)": 0.418,
    "CLIP": 0.490,
    "R3M": 0.474,
    "VIP": 0.401,
}
# Expert variants: (k_p, k_e, k_d) gains and proxy start offsets (m).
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
    task: str, resolution: int, variants=EXPERT_VARIANTS, stride: int = 1
) -> tuple[list[np.ndarray], np.ndarray, str, list[float]]:
    """Rendered expert trajectories [T, R, R, 3] (one per variant), the goal image, the suite
    and each trajectory's final task progress."""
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
):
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
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez_compressed(
            tmp,
            goal=goal,
            suite=suite,
            progress=np.asarray(progress),
            **{f"traj{i}": t for i, t in enumerate(trajs)},
        )
        tmp.replace(path)
    return trajs, goal, suite, progress


def load_encoders(
    spec: str | None, random_depth: int, resolution: int, seed: int = 0
) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """name -> embed(uint8 [N, R, R, 3]) -> [N, D]; ``spec`` is 'name=path,...' (may be None).

    Weights are arguments of one jitted function per encoder config, so encoders of the same
    architecture share one compilation."""
    import functools

    import jax

    from ag2jax.vision.resnet import EncoderConfig, embed, embed_train, init_encoder, load_encoder

    @functools.cache
    def jitted(cfg):
        return jax.jit(lambda v, im: embed(v, im, cfg))

    def wrap(variables, cfg):
        f = jitted(cfg)
        return lambda images: np.asarray(f(variables, images))

    out = {}
    for item in [s for s in (spec or "").split(",") if s]:
        if "=" not in item:
            raise ValueError(f"--encoders item {item!r} must be name=path")
        name, path = item.split("=", 1)
        if name in out or name == "random":
            raise ValueError(f"encoder name {name!r} used twice (or reserved: 'random')")
        out[name] = wrap(*load_encoder(pathlib.Path(path).expanduser()))
    cfg = EncoderConfig(depth=random_depth, embed_dim=256, dtype="float32")
    variables = init_encoder(cfg, jax.random.PRNGKey(seed), resolution)
    # A random-init ResNet with its initial BN running statistics (mean 0, var 1) maps our
    # rendered frames to (near-)identical embeddings (dead ReLUs); the random baseline therefore
    # normalises with the statistics of the evaluated batch (one trajectory + its goal image).
    f = jax.jit(lambda im: embed_train(variables, im, cfg)[0])
    out["random"] = lambda images: np.asarray(f(images))
    return out


def consistency(
    embed_fn: Callable[[np.ndarray], np.ndarray], frames: np.ndarray, goal: np.ndarray
) -> float:
    """rho = Spearman(t, -||f(o_t) - f(o_g)||) for one trajectory."""
    z = embed_fn(np.concatenate([frames, goal[None]], 0))
    score = -np.linalg.norm(z[:-1] - z[-1][None], axis=-1)
    return spearman(np.arange(len(frames)), score)


def _fmt(v: list[float]) -> str:
    v = [x for x in v if np.isfinite(x)]
    return f"{np.mean(v):.3f} ± {np.std(v):.3f}" if v else "n/a"


def markdown(rows: list[dict], suites: list[str]) -> str:
    names = list(dict.fromkeys(r["encoder"] for r in rows))
    head = "| Encoder | " + " | ".join(suites) + " | overall |"
    lines = [head, "|" + "---|" * (len(suites) + 2)]
    for n in names:
        cells = [
            _fmt([r["rho"] for r in rows if r["encoder"] == n and r["suite"] == s]) for s in suites
        ]
        lines.append(
            f"| {n} (ours) | "
            + " | ".join(cells)
            + f" | {_fmt([r['rho'] for r in rows if r['encoder'] == n])} |"
        )
    for n, v in PAPER_OVERALL.items():
        lines.append(f"| {n} (paper) | " + " | ".join("—" for _ in suites) + f" | {v:.3f} |")
    return "\n".join(lines)


def evaluate(
    tasks: Sequence[str],
    encoders: dict,
    resolution: int,
    n_traj: int = 3,
    stride: int = 1,
    log=print,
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


def main(argv: list[str] | None = None) -> int:
    from ag2jax.tasks import registry

    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--encoders", default=None, help="name=path,... encoder artifacts")
    p.add_argument("--tasks", default=None, help="comma-separated task names (default: all)")
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--trajectories", type=int, default=3, choices=(1, 2, 3))
    p.add_argument("--stride", type=int, default=1, help="keep every k-th frame")
    p.add_argument("--random-depth", type=int, default=50, choices=(18, 34, 50))
    p.add_argument("--quick", action="store_true", help="CPU smoke run: ResNet18, 32 px, 2 tasks")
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
        "--out",
        default=None,
        help="output folder (CSV, JSON, markdown); required unless --frames-only",
    )
    a = p.parse_args(argv)
    if a.frames_only and not a.frames_cache:
        p.error("--frames-only needs --frames-cache DIR")
    if not a.frames_only and not a.out:
        p.error("--out is required")
    if a.quick:
        a.resolution, a.random_depth, a.stride = 32, 18, max(a.stride, 3)
        a.tasks = a.tasks or "pull_drawer,open_door"
    tasks = a.tasks.split(",") if a.tasks else registry.names()
    for t in tasks:
        registry.get(t)  # raises naming the valid tasks
    if a.frames_only:
        for t in tasks:
            t0 = time.perf_counter()
            cached_expert_frames(t, a.resolution, a.trajectories, a.stride, a.frames_cache)
            print(
                f"[progress-consistency] frames of {t}: {time.perf_counter() - t0:.0f}s", flush=True
            )
        return 0
    rows = evaluate(
        tasks,
        load_encoders(a.encoders, a.random_depth, a.resolution),
        a.resolution,
        a.trajectories,
        a.stride,
        cache=a.frames_cache,
    )
    suites = sorted({r["suite"] for r in rows})
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "progress_consistency.csv", rows)
    table = markdown(rows, suites)
    write_json(
        out / "progress_consistency.json",
        {"args": vars(a), "rows": rows, "paper_overall": PAPER_OVERALL},
        indent=1,
    )
    (out / "progress_consistency.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
