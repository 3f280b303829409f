"""The demonstration dataset of one task: N scripted noisy demonstrations, rolled out in the
native Franka env, saved as one ``.npz``.

Demonstration i uses schedule seed ``seed * 1000 + i`` (`ag2jax.imitation.script`), so the
dataset is a pure function of (task, N, seed, horizon, image size, plan and noise configs).
Arrays (T = horizon, steps t = 0 .. T-1; frames and proprioception also at t = T):

    proprio      float32 [N, T+1, 18]      (`ag2jax.imitation.robot`)
    rgb          uint8   [N, T+1, H, W, 3] robot visible (the policy's frame)
    rgb_removed  uint8   [N, T+1, H, W, 3] robot left out
    actions      float32 [N, T, 8]         what the demonstrator did at t
    progress     float32 [N, T+1]          the task's progress (for reports only, never learned)
    success      float32 [N]               the env's latched success at the end
    fail_mode    str     [N]               the schedule's intended failure ('' for none)
    goal_rgb     uint8   [H, W, 3]         the goal image (robot left out)
"""

from __future__ import annotations

import dataclasses
import functools
import json
import pathlib
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from ag2jax.imitation.plan import NominalPlan, PlanConfig, nominal_plan
from ag2jax.imitation.robot import ImitationRobot, robot_for
from ag2jax.imitation.script import DemoNoise, demo_action, schedule
from ag2jax.tasks.config import TaskConfig, task_to_dict

FORMAT = "ag2jax-imitation-demos-v1"
FIELDS = ("proprio", "rgb", "rgb_removed", "actions", "progress", "success", "fail_mode")


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    num_demos: int = 20
    seed: int = 0
    horizon: int = 260
    image_size: int = 96
    plan: PlanConfig = PlanConfig()
    noise: DemoNoise = DemoNoise()

    def __post_init__(self):
        if self.num_demos < 1 or self.horizon < 2:
            raise ValueError(
                f"DemoConfig: num_demos >= 1 and horizon >= 2 needed, got {self.num_demos}, "
                f"{self.horizon}"
            )


def record(
    robot: ImitationRobot, policy: Callable, states: State, steps: int
) -> tuple[State, tuple[np.ndarray, ...]]:
    """Runs ``steps`` batched control steps from ``states`` with ``policy(t, states, obs)``
    (obs: proprio [N, 18], visible and removed frames [N, H, W, 3]) -> actions [N, 8], and
    returns the final states and, stacked over time, (proprio, visible, removed, progress)
    [T+1, N, ...] and actions [T, N, 8]. A Python loop over the robot's batched ``observe``
    and ``step``: the demonstrations and evaluations of a task share one robot
    (`ag2jax.imitation.robot.robot_for`) and so those two compilations."""
    cols: list[list[np.ndarray]] = [[], [], [], [], []]
    s = states
    for t in range(steps + 1):
        o = robot.observe(s)
        for c, v in zip(cols, (*o, s.metrics["progress"])):
            c.append(np.asarray(v))
        if t == steps:
            break
        a = policy(t, s, o)
        cols[4].append(np.asarray(a))
        s = robot.step(s, a)
    prop, vis, rem, prog, act = (np.stack(c) for c in cols)
    return s, (prop, vis, rem, prog, act)


def _to_batch_major(x: jax.Array) -> np.ndarray:
    return np.swapaxes(np.asarray(x), 0, 1)


def generate(
    task: TaskConfig, cfg: DemoConfig = DemoConfig(), plan: NominalPlan | None = None
) -> dict:
    """The dataset of the module docstring as a dict of numpy arrays (plus ``meta``)."""
    plan = plan or nominal_plan(task, cfg.plan)
    robot = robot_for(task, plan.placement, cfg.horizon, cfg.image_size)
    scheds = [
        schedule(plan, cfg.horizon, cfg.noise, cfg.seed * 1000 + i) for i in range(cfg.num_demos)
    ]
    xs = [
        jnp.asarray(np.stack([getattr(s, k) for s in scheds], 1), jnp.float32)
        for k in ("q_ref", "width", "eps")
    ]
    states = robot.starts(np.stack([s.dq0 for s in scheds]))
    act = jax.jit(jax.vmap(functools.partial(demo_action, max_delta=robot.max_delta)))

    def policy(t, s, o):
        return act(s.info["target"], xs[0][t], xs[1][t], xs[2][t])

    final, (prop, vis, rem, prog, act) = record(robot, policy, states, cfg.horizon)
    return {
        "proprio": _to_batch_major(prop),
        "rgb": _to_batch_major(vis),
        "rgb_removed": _to_batch_major(rem),
        "actions": _to_batch_major(act),
        "progress": _to_batch_major(prog),
        "success": np.asarray(final.info["success"], np.float32),
        "fail_mode": np.asarray([s.fail_mode for s in scheds]),
        "goal_rgb": robot.goal_rgb,
        "meta": _meta(task, cfg),
    }


def _meta(task: TaskConfig, cfg: DemoConfig) -> dict:
    return {"format": FORMAT, "task": task_to_dict(task), "config": dataclasses.asdict(cfg)}


def save(path: str | pathlib.Path, data: dict, overwrite: bool = False) -> pathlib.Path:
    """Writes ``data`` to ``path`` (.npz, whole then renamed); refuses an existing file unless
    ``overwrite``."""
    path = pathlib.Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"demo dataset {path} exists; pass overwrite=True to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v for k, v in data.items() if k != "meta"}
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, meta=np.asarray(json.dumps(data["meta"])), **arrays)
    tmp.replace(path)
    return path


def load(path: str | pathlib.Path, expect: dict | None = None) -> dict:
    """The dataset at ``path``; with ``expect`` (a ``meta`` dict) a ValueError naming the
    differing entries when the file was made for another task or configuration."""
    z = np.load(pathlib.Path(path))
    meta = json.loads(str(z["meta"]))
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: not an imitation demo dataset ({meta.get('format')!r})")
    if expect is not None and json.loads(json.dumps(expect)) != meta:
        keys = sorted(k for k in set(meta) | set(expect) if meta.get(k) != expect.get(k))
        raise ValueError(f"{path} was made with other settings ({keys}): delete it or use --data")
    out = {k: z[k] for k in z.files if k != "meta"}
    out["meta"] = meta
    return out


def cached(
    task: TaskConfig,
    cfg: DemoConfig,
    folder: str | pathlib.Path | None,
    log: Callable[[str], None] | None = print,
) -> dict:
    """:func:`generate`, stored in / read from ``folder/<task>-n<N>-s<seed>.npz`` when a folder
    is given (a stored file made with other settings is refused, never overwritten)."""
    if folder is None:
        return generate(task, cfg)
    path = pathlib.Path(folder) / f"{task.name}-n{cfg.num_demos}-s{cfg.seed}.npz"
    if path.is_file():
        return load(path, _meta(task, cfg))
    data = generate(task, cfg)
    save(path, data)
    if log:
        log(f"[table3] demos of {task.name}: {int(data['success'].sum())}/{cfg.num_demos} succeed")
    return data
