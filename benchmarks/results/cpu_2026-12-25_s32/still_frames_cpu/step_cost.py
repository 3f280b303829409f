import sys, time, jax, jax.numpy as jnp, numpy as np
from ag2jax.api import build_env
from ag2jax.config import load_config
from ag2jax.vision.encoder_artifact import load_encoder
from ag2jax.rl.wrappers import AutoResetTrainingWrapper
enc_dir = sys.argv[1]; n = int(sys.argv[2])
encoder = load_encoder(enc_dir)
for name, over in (("oracle", {"reward": "oracle"}), ("k0", {"still_frame_chunks": 0}), ("k8", {"still_frame_chunks": 8})):
    cfg = load_config("pull_drawer", "cpu", {"encoder": enc_dir, "num_envs": n, **over})
    env = build_env(cfg, encoder if name != "oracle" else None)
    w = AutoResetTrainingWrapper(env)
    s0 = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(0), n))
    @jax.jit
    def run(s, key):
        def body(s, k):
            a = jax.random.uniform(k, (n, env.action_size), minval=-1, maxval=1)
            return w.step(s, a), None
        return jax.lax.scan(body, s, jax.random.split(key, 20))[0].reward
    jax.block_until_ready(run(s0, jax.random.PRNGKey(1)))
    ts = []
    for r in range(7):
        t = time.perf_counter(); jax.block_until_ready(run(s0, jax.random.PRNGKey(2 + r))); ts.append((time.perf_counter() - t) / 20)
    print(f"{name}: {sorted(ts)[3]*1e3:.1f} ms/step  (all {[round(x*1e3,1) for x in ts]})", flush=True)
