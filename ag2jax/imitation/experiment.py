"""Table III in simulation: per task, one demonstration dataset; per encoder and seed, one
policy trained offline (AWR weighted by that encoder, or BC) and evaluated closed loop.

For task T, encoder E and seed s:

    D_T        = the task's N demonstrations (`ag2jax.imitation.demos`, fixed dataset seed)
    x_t        = [f_E(o_t), p_t]                    (policy features, robot visible)
    w_t        = AWR weights from f_E's goal similarity on E's view (`ag2jax.imitation.awr`);
                 1 for the BC row (features of 'ours')
    pi_{E,T,s} = argmin L_AWR on D_T, initialised and batched from seed s
    row        = successes of pi_{E,T,s} in K evaluation episodes of seed s

Every row of a task shares D_T, the network, the optimiser and the step count. Diagnostics per
row: the Pearson correlation of A_t with the true progress increment (how well the weights
track progress; never used for training) and the mean weight of successful over failed
demonstrations' transitions.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Collection
from typing import Any

import numpy as np

from ag2jax.imitation import awr, demos
from ag2jax.imitation.evaluate import evaluate
from ag2jax.imitation.features import BC, BC_LABEL, ROLES, FrozenEncoder
from ag2jax.imitation.plan import nominal_plan
from ag2jax.imitation.policy import Policy, inputs
from ag2jax.imitation.robot import robot_for
from ag2jax.imitation.tasks import paper_task, task_config

FIELDS = (
    "task",
    "paper_task",
    "encoder",
    "method",
    "seed",
    "successes",
    "episodes",
    "demos_succeeded",
    "demos",
    "adv_progress_corr",
    "weight_success_over_failed",
    "final_loss",
    "seconds",
)


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    demos: demos.DemoConfig = demos.DemoConfig()
    episodes: int = 10
    seeds: tuple[int, ...] = (0, 1, 2)
    train_steps: int = 3000
    batch: int = 256
    lr: float = 1e-3
    hidden: tuple[int, ...] = (256, 256)
    temperature: float = awr.TEMPERATURE
    max_weight: float = awr.MAX_WEIGHT


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.ravel(a) - np.mean(a), np.ravel(b) - np.mean(b)
    den = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return float(np.sum(a * b) / den) if den > 0 else float("nan")


def _weight_ratio(w: np.ndarray, success: np.ndarray) -> float:
    ok, bad = success > 0.5, success <= 0.5
    if not ok.any() or not bad.any():
        return float("nan")
    return float(w[ok].mean() / w[bad].mean())


def run_task(
    task_name: str,
    encoders: dict[str, FrozenEncoder],
    cfg: ExperimentConfig,
    data_dir: str | None = None,
    log: Callable[[str], None] | None = print,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    done: Collection[tuple[str, str, int]] = (),
) -> list[dict[str, Any]]:
    """The rows of one task (module docstring) for ``encoders`` (name -> encoder of a role in
    ``ROLES``; 'ours' is required: the BC row uses its features), except the (task, encoder,
    seed) rows in ``done`` (made by an earlier, cut run)."""
    if "ours" not in encoders:
        raise ValueError("the 'ours' encoder is required (the BC row uses its features)")
    task = task_config(task_name)
    plan = nominal_plan(task, cfg.demos.plan)
    data = demos.cached(task, cfg.demos, data_dir, log)
    robot = robot_for(task, plan.placement, cfg.demos.horizon, cfg.demos.image_size)
    n, t = data["actions"].shape[:2]
    success = np.repeat(data["success"][:, None], t, 1)
    dprog = np.diff(data["progress"], axis=1)
    rows = []
    for name in [*encoders, BC]:
        seeds = [seed for seed in cfg.seeds if (task.name, name, seed) not in done]
        if not seeds:
            continue
        enc = encoders["ours" if name == BC else name]
        z = enc(data["rgb"])
        x = inputs(z[:, :-1], data["proprio"][:, :-1]).reshape(n * t, -1)
        a = data["actions"].reshape(n * t, -1)
        if name == BC:
            w, corr = None, float("nan")
        else:
            view = data["rgb_removed"] if ROLES[name].view == "removed" else data["rgb"]
            zv = z if view is data["rgb"] else enc(view)
            adv, scale = awr.advantages(zv, enc(data["goal_rgb"][None])[0])
            w = awr.awr_weights(adv, scale, cfg.temperature, cfg.max_weight).reshape(-1)
            corr = _corr(adv, dprog)
        policy = Policy.for_inputs(x, cfg.hidden)
        for seed in seeds:
            t0 = time.perf_counter()
            params, losses = awr.fit(policy, x, a, w, seed, cfg.train_steps, cfg.batch, cfg.lr)
            ok, _ = evaluate(
                robot, enc, policy, params, cfg.episodes, seed, cfg.demos.noise.start_std
            )
            row = {
                "task": task.name,
                "paper_task": paper_task(task.name),
                "encoder": name,
                "method": BC_LABEL if name == BC else ROLES[name].label,
                "seed": seed,
                "successes": int(ok.sum()),
                "episodes": cfg.episodes,
                "demos_succeeded": int(data["success"].sum()),
                "demos": n,
                "adv_progress_corr": corr,
                "weight_success_over_failed": (
                    1.0 if w is None else _weight_ratio(w, success.reshape(-1))
                ),
                "final_loss": float(losses[-10:].mean()),
                "seconds": time.perf_counter() - t0,
            }
            rows.append(row)
            if on_row:
                on_row(row)
            if log:
                log(
                    f"[table3] {task.name} {name} seed {seed}: {row['successes']}/{cfg.episodes}"
                    f" (loss {row['final_loss']:.3f}, {row['seconds']:.0f}s)"
                )
    return rows
