"""Throughput of the proxy env and the ray-cast renderer on the current JAX device.

Prints a markdown table and writes CSV + JSON to ``--out``:

- physics: env control steps/s (each = ``substeps`` MJX physics steps) of ``pull_drawer``
  with random actions, ``--steps`` steps inside one jitted ``lax.scan``, for each env count;
- render: frames/s of shaded RGB (+ depth + geom id) at each resolution and env count, agent
  hidden, for each of ``--variants`` (``VARIANTS``): the fused primitive caster as in training
  (static geoms cast once per camera, cast and lit in one pass), and variants of it (cast then
  shade; one geom at a time; every geom every frame; with shadows), vmapped ``mjx.ray``, and a
  bare ``mjx.ray`` depth + geom-id probe for comparison;
- compile: wall time to jit-compile one batched env step.

Goals on one H100: >= 1M proxy-env physics steps/s; shaded RGB >= 200k frames/s at 128 px;
step compile <= 60 s. ``--quick`` runs tiny sizes (CPU smoke test).
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ag2jax import envs  # noqa: E402
from ag2jax.io import write_csv, write_json  # noqa: E402
from ag2jax.render.camera import camera_rays  # noqa: E402
from ag2jax.render.raycast import RenderConfig  # noqa: E402

# name -> (table label, RenderConfig fields; None: the bare mjx.ray depth + geom-id probe)
VARIANTS = {
    "fused": (
        "RGB frames, fused caster (static geoms cast once, cast + light in one pass)",
        dict(caster="fused"),
    ),
    "fused_twopass": (
        "RGB frames, fused caster, cast then shade",
        dict(caster="fused", one_pass_geoms=0),
    ),
    "fused_unrolled": (
        "RGB frames, fused caster, cast one geom at a time, then shade",
        dict(caster="fused", one_pass_geoms=0, fused_unroll=64),
    ),
    "fused_nocache": (
        "RGB frames, fused caster, all geoms every frame",
        dict(caster="fused", static_cache=False),
    ),
    "fused_nocache_onepass": (
        "RGB frames, fused caster, all geoms every frame, in one pass",
        dict(caster="fused", static_cache=False, one_pass_geoms=64),
    ),
    "fused_shadows": ("RGB frames + shadows, fused caster", dict(caster="fused", shadows=True)),
    "mjx": ("RGB frames, vmapped mjx.ray", dict(caster="mjx")),
    "bare": ("bare mjx.ray depth + geom id", None),
}


def _time(fn, *args, repeats: int) -> float:
    """Median wall time of ``fn(*args)`` (already compiled), synchronised."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_physics(env, num_envs: int, steps: int, repeats: int) -> dict:
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    state = jax.jit(jax.vmap(env.reset))(keys)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (steps, num_envs, 3), minval=-1, maxval=1)

    @jax.jit
    def run(s, acts):
        return jax.lax.scan(lambda st, a: (jax.vmap(env.step)(st, a), None), s, acts)[0].reward

    t0 = time.perf_counter()
    jax.block_until_ready(run(state, actions))
    compile_s = time.perf_counter() - t0
    dt = _time(run, state, actions, repeats=repeats)
    sps = num_envs * steps / dt
    return {
        "kind": "physics",
        "envs": num_envs,
        "res": "",
        "rate": sps,
        "physics_rate": sps * env.task.substeps,
        "compile_s": compile_s,
    }


def render_kind(variant: str) -> str:
    """The row ``kind`` of a render variant (``VARIANTS`` key)."""
    return "render_bare" if VARIANTS[variant][1] is None else f"render_rgb_{variant}"


def bench_render(
    env, num_envs: int, res: int, repeats: int, chunk: int | None, variant: str
) -> dict:
    fields = VARIANTS[variant][1]
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    d = jax.jit(jax.vmap(env.reset))(keys).pipeline_state
    cam = env.task.camera("front")
    renderer = env.renderer(RenderConfig(height=res, width=res, chunk=chunk, **(fields or {})))
    if fields is None:
        origin, dirs, _ = camera_rays(cam, res, res)
        groups = renderer._groups

        def one(dd):
            return jax.vmap(lambda v: mjx.ray(env.mjx_model, dd, origin, v, groups))(dirs)

        fn = jax.jit(
            lambda dd: (
                jax.vmap(one)(dd) if chunk is None else jax.lax.map(one, dd, batch_size=chunk)
            )
        )
    else:
        fn = jax.jit(lambda dd: renderer.render_batch(dd, cam).rgb)
    t0 = time.perf_counter()
    jax.block_until_ready(fn(d))
    compile_s = time.perf_counter() - t0
    dt = _time(fn, d, repeats=repeats)
    return {
        "kind": render_kind(variant),
        "envs": num_envs,
        "res": res,
        "rate": num_envs / dt,
        "physics_rate": "",
        "compile_s": compile_s,
    }


def bench_step_compile(env, num_envs: int) -> float:
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    state = jax.jit(jax.vmap(env.reset))(keys)
    step = jax.jit(jax.vmap(env.step))
    t0 = time.perf_counter()
    step.lower(state, jnp.zeros((num_envs, 3))).compile()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--task", default="pull_drawer")
    p.add_argument("--physics-envs", default="1024,4096,16384")
    p.add_argument("--render-envs", default="1024,4096")
    p.add_argument("--resolutions", default="64,128")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--chunk", type=int, default=512, help="envs per render chunk (0: no chunking)")
    p.add_argument(
        "--variants",
        default=",".join(VARIANTS),
        help=f"render variants to time, comma-separated from {','.join(VARIANTS)}",
    )
    p.add_argument("--quick", action="store_true", help="tiny sizes for a CPU smoke run")
    p.add_argument("--out", default="benchmarks/results")
    args = p.parse_args(argv)
    chosen = [v for v in args.variants.split(",") if v]
    bad = sorted(set(chosen) - set(VARIANTS))
    if bad or not chosen:
        p.error(f"unknown render variant(s) {bad or chosen}; valid: {', '.join(VARIANTS)}")
    if args.quick:
        args.physics_envs, args.render_envs, args.resolutions = "8", "4", "32"
        args.steps, args.repeats = 10, 2
    chunk = args.chunk or None
    env = envs.make(args.task)
    device = jax.devices()[0]
    card = f"{device.platform}:{getattr(device, 'device_kind', '?')}"
    rows = []
    compile_env = int(args.physics_envs.split(",")[0])
    step_compile = bench_step_compile(env, compile_env)
    print(
        f"# {args.task} on {card}; jit compile of one batched step ({compile_env} envs): "
        f"{step_compile:.1f} s",
        flush=True,
    )
    for n in map(int, args.physics_envs.split(",")):
        rows.append(bench_physics(env, n, args.steps, args.repeats))
        print(rows[-1], flush=True)
    for res in map(int, args.resolutions.split(",")):
        for n in map(int, args.render_envs.split(",")):
            for name in chosen:
                try:
                    rows.append(bench_render(env, n, res, args.repeats, min(chunk or n, n), name))
                except Exception as e:  # noqa: BLE001 - report OOMs etc. in the table
                    rows.append(
                        {
                            "kind": render_kind(name),
                            "envs": n,
                            "res": res,
                            "rate": float("nan"),
                            "physics_rate": "",
                            "compile_s": float("nan"),
                            "error": type(e).__name__,
                        }
                    )
                print(rows[-1], flush=True)
    for r in rows:
        r.update(card=card, task=args.task, step_compile_s=step_compile)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"throughput_{device.platform}"
    keys = [
        "card",
        "task",
        "kind",
        "envs",
        "res",
        "rate",
        "physics_rate",
        "compile_s",
        "step_compile_s",
        "error",
    ]
    write_csv(f"{stem}.csv", rows, keys)
    write_json(f"{stem}.json", rows, indent=1)
    print(
        "\n| what | envs | px | rate (/s) | physics steps/s | compile (s) |\n|---|---|---|---|---|---|"
    )
    labels = {
        "physics": "env steps",
        **{render_kind(v): label for v, (label, _) in VARIANTS.items()},
    }
    for r in rows:
        name = labels[r["kind"]]
        phys = f"{r['physics_rate']:,.0f}" if r["physics_rate"] != "" else ""
        print(
            f"| {name} | {r['envs']} | {r['res']} | {r['rate']:,.0f} | {phys} | {r['compile_s']:.1f} |"
            + (f" {r['error']}" if r.get("error") else "")
        )
    print(f"\ncard: {card}; step compile: {step_compile:.1f} s; wrote {stem}.csv/.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
