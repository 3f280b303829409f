"""Throughput of the proxy env and the ray-cast renderer on the current JAX device.

Prints a markdown table and writes CSV + JSON to ``--out``:

- physics: env control steps/s (each = ``substeps`` MJX physics steps) of ``pull_drawer``
  with random actions, ``--steps`` steps inside one jitted ``lax.scan``, for each env count;
- render: frames/s of shaded RGB (+ depth + geom id) at each resolution and env count, agent
  hidden, for each of ``--variants`` (``VARIANTS``): the training renderer (fused primitive
  caster, static geoms cast once per camera, cast and lit in one pass), every geom every
  frame, with shadows, the vmapped ``mjx.ray`` reference, and a bare ``mjx.ray`` depth +
  geom-id probe for comparison;
- compile: wall time to jit-compile one batched env step.

Goals on one H100: >= 1M proxy-env physics steps/s; shaded RGB >= 200k frames/s at 128 px;
step compile <= 60 s. ``--quick`` runs tiny sizes (CPU smoke test). Writes
``throughput_<platform>.{csv,json,md}``.
"""

from __future__ import annotations

import pathlib
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

from ag2jax import envs
from ag2jax.eval import bench
from ag2jax.render.camera import camera_rays
from ag2jax.render.raycast import RayRenderer, RenderConfig

# name -> (table label, renderer of (env, px); None: the bare mjx.ray depth + geom-id probe)
VARIANTS = {
    "fused": (
        "RGB frames, training renderer (fused caster, static geoms cast once, one pass)",
        lambda env, res: env.renderer(RenderConfig(res, res)),
    ),
    "fused_nocache": (
        "RGB frames, fused caster, all geoms every frame",
        lambda env, res: (r := env.renderer(RenderConfig(res, res))).with_arrays(
            geom_size=r.geom_size
        ),
    ),
    "fused_shadows": (
        "RGB frames + shadows, fused caster",
        lambda env, res: env.renderer(RenderConfig(res, res, shadows=True)),
    ),
    "mjx": (
        "RGB frames, vmapped mjx.ray (the reference)",
        lambda env, res: RayRenderer(env.mj_model, env.mjx_model, RenderConfig(res, res), True),
    ),
    "bare": ("bare mjx.ray depth + geom id", None),
}


def bench_physics(env, num_envs: int, steps: int, repeats: int) -> dict:
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    state = jax.jit(jax.vmap(env.reset))(keys)
    actions = jax.random.uniform(
        jax.random.PRNGKey(1), (steps, num_envs, env.action_size), minval=-1, maxval=1
    )

    @jax.jit
    def run(s, acts):
        return jax.lax.scan(lambda st, a: (jax.vmap(env.step)(st, a), None), s, acts)[0].reward

    t0 = time.perf_counter()
    jax.block_until_ready(run(state, actions))
    compile_s = time.perf_counter() - t0
    dt = bench.median_time(run, state, actions, repeats=repeats)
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
    build = VARIANTS[variant][1]
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    d = jax.jit(jax.vmap(env.reset))(keys).pipeline_state
    cam = env.task.camera("front")
    if build is None:
        origin, dirs, _ = camera_rays(cam, res, res)
        groups = env.renderer(RenderConfig(res, res)).groups

        def one(dd):
            return jax.vmap(lambda v: mjx.ray(env.mjx_model, dd, origin, v, groups))(dirs)

    else:
        view = build(env, res).view(cam)

        def one(dd):
            return view.render(dd).rgb

    fn = jax.jit(
        lambda dd: jax.vmap(one)(dd) if chunk is None else jax.lax.map(one, dd, batch_size=chunk)
    )
    t0 = time.perf_counter()
    jax.block_until_ready(fn(d))
    compile_s = time.perf_counter() - t0
    dt = bench.median_time(fn, d, repeats=repeats)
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
    step.lower(state, jnp.zeros((num_envs, env.action_size))).compile()
    return time.perf_counter() - t0


FIELDS = (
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
)


def markdown(rows: list[dict], card: str, step_compile: float) -> str:
    """The result table, one row per measurement (a failed one shows its error)."""
    labels = {
        "physics": "env steps",
        **{render_kind(v): label for v, (label, _) in VARIANTS.items()},
    }
    lines = [
        "| what | envs | px | rate (/s) | physics steps/s | compile (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        phys = f"{r['physics_rate']:,.0f}" if r["physics_rate"] != "" else ""
        lines.append(
            f"| {labels[r['kind']]} | {r['envs']} | {r['res']} | {r['rate']:,.0f} | {phys} "
            f"| {r['compile_s']:.1f} |" + (f" {r['error']}" if r.get("error") else "")
        )
    lines.append(f"\ncard: {card}; step compile: {step_compile:.1f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = bench.parser(__doc__)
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
    bench.add_common_args(p)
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
    card = bench.device_card()
    rows = []
    compile_env = bench.csv_ints(args.physics_envs)[0]
    step_compile = bench_step_compile(env, compile_env)
    print(
        f"# {args.task} on {card}; jit compile of one batched step ({compile_env} envs): "
        f"{step_compile:.1f} s",
        flush=True,
    )
    for n in bench.csv_ints(args.physics_envs):
        rows.append(bench_physics(env, n, args.steps, args.repeats))
        print(rows[-1], flush=True)
    for res in bench.csv_ints(args.resolutions):
        for n in bench.csv_ints(args.render_envs):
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
    stem = pathlib.Path(args.out) / f"throughput_{jax.devices()[0].platform}"
    md = markdown(rows, card, step_compile)
    bench.write_table(stem, rows, fields=FIELDS, markdown=md, indent=1)
    print("\n" + md + f"; wrote {stem}.csv/.json/.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
