"""Is a task learnable under the force rule at its object's mass? Oracle-reward proxy PPO.

    python benchmarks/object_mass.py --tasks pick_up_cube,press_button --masses 0.1,2 \
        --seeds 0,1 --out benchmarks/results/cpu_<date>/object_mass_oracle

The proxy pushes with 500 sigmoid(a) N (the code's rule, a floor of 134 N at a = -1), so a
light body gains F dt / m per control step whatever the policy does. For each (task, mass,
seed) this trains the proxy with the state-based oracle reward (no encoder: the physics alone
decides) on the task with ``params.mass`` replaced, and reports the deterministic policy's
success and the stochastic evaluation episodes' success rate. ``--masses`` default: the
task's own mass and 2 kg. Writes ``object_mass.{md,csv,json}`` to --out after every run.
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys
import time

from ag2jax.eval import bench

FIELDS = ("task", "mass_kg", "seed", "steps", "success", "episode_success_rate", "wall_s")


def with_mass(name: str, mass: float):
    """The registered task ``name`` with its object's mass ``mass`` (kg)."""
    from ag2jax import tasks

    t = tasks.get(name)
    if not hasattr(t.params, "mass"):
        have = [n for n in tasks.names() if hasattr(tasks.get(n).params, "mass")]
        raise SystemExit(f"object_mass: task {name!r} has no object mass; choose from {have}")
    return dataclasses.replace(t, params=dataclasses.replace(t.params, mass=mass))


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    ap.add_argument("--tasks", default="pick_up_cube,press_button")
    ap.add_argument("--masses", default=None, help="comma-separated kg (default: own, 2)")
    ap.add_argument("--seeds", default="0", type=bench.csv_ints)
    ap.add_argument("--profile", default="cpu", choices=("cpu", "gpu"))
    ap.add_argument("--steps", type=int, default=None, help="env steps (default: profile's)")
    bench.add_common_args(ap, quick_help="20,480 env steps per run (a smoke run)")
    a = ap.parse_args(argv)
    from ag2jax import tasks
    from ag2jax.api import train
    from ag2jax.config.load import load_config

    names = [n for n in a.tasks.split(",") if n]
    plan = []
    for name in names:
        with_mass(name, 2.0)  # a task without an object mass is refused before any run
        own = tasks.get(name).params.mass
        masses = [float(x) for x in a.masses.split(",")] if a.masses else [own, 2.0]
        plan += [(name, m, s) for m in masses for s in a.seeds]
    steps = 20480 if a.quick else a.steps
    out, rows = pathlib.Path(a.out), []
    for name, mass, seed in plan:
        over = {"reward": "oracle", "seed": seed, "retarget": False, "out_dir": str(out / "runs")}
        over["run_name"] = f"{name}-m{mass:g}-s{seed}"
        cfg = load_config(with_mass(name, mass), a.profile, over)
        if steps:
            cfg = cfg.replace(ppo=dataclasses.replace(cfg.ppo, num_timesteps=steps))
        t0 = time.time()
        s = train(cfg).summary
        rows.append(
            {
                "task": name,
                "mass_kg": mass,
                "seed": seed,
                "steps": s["steps"],
                "success": s["success"],
                "episode_success_rate": s["success_rate"],
                "wall_s": round(time.time() - t0, 1),
            }
        )
        note = f"Oracle reward, proxy agent, {a.profile} profile, on {bench.device_card()}."
        md = bench.write_rows(out / "object_mass", rows, FIELDS, note=note)
        print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
