import sys, time, jax, jax.numpy as jnp, numpy as np
from ag2jax.api import build_env
from ag2jax.config import load_config
from ag2jax.envs.expert import expert_action
from ag2jax.vision.encoder_artifact import load_encoder
from ag2jax.rl.wrappers import AutoResetTrainingWrapper
enc_dir = sys.argv[1]; n = int(sys.argv[2]); frac = float(sys.argv[3])
encoder = load_encoder(enc_dir)
moving = (jnp.arange(n) < int(frac * n)).astype(jnp.float32)[:, None]
for k in (0, 2, 8):
    cfg = load_config("pull_drawer", "cpu", {"encoder": enc_dir, "num_envs": n, "still_frame_chunks": k})
    env = build_env(cfg, encoder)
    w = AutoResetTrainingWrapper(env)
    s0 = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(0), n))
    @jax.jit
    def run(s):
        def body(s, _):
            a = jax.vmap(lambda st: expert_action(env, st))(s) * moving
            s = w.step(s, a)
            return s, s.metrics.get("embedded_per_step", jnp.ones(n)).mean()
        return jax.lax.scan(body, s, None, length=40)
    jax.block_until_ready(run(s0))
    ts = []
    for r in range(5):
        t = time.perf_counter(); out = run(s0); jax.block_until_ready(out); ts.append((time.perf_counter() - t) / 40)
    print(f"k={k} frac={frac}: {sorted(ts)[2]*1e3:.1f} ms/step, embedded {float(out[1].mean()):.3f}", flush=True)
