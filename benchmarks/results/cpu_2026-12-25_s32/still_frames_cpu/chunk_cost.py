import sys, time, jax, jax.numpy as jnp, numpy as np
from ag2jax.vision.encoder_artifact import load_encoder
from ag2jax.rl.reward import encoder_fn
from ag2jax.rl.still_frames import reused_similarity, distance_similarity
v, cfg = load_encoder(sys.argv[1]); n = int(sys.argv[2]); px = int(sys.argv[3])
emb = encoder_fn(cfg, "reference")
rng = np.random.default_rng(0)
prev = jnp.asarray(rng.integers(0, 255, (n, px, px, 3), dtype=np.uint8))
z = jnp.zeros((cfg.embed_dim,))
def t(fn, *a):
    jax.block_until_ready(fn(*a)); ts=[]
    for _ in range(5):
        s=time.perf_counter(); jax.block_until_ready(fn(*a)); ts.append(time.perf_counter()-s)
    return 1e3*sorted(ts)[2]
full = jax.jit(lambda v, x: distance_similarity(emb(v, x), z))
print(f"plain batch of {n}: {t(full, v, prev):.1f} ms")
for K in (1, 2, 4, 8):
    f = jax.jit(jax.vmap(reused_similarity(emb, K), in_axes=(0, 0, 0, None, None)))
    row = []
    for m in (0, n // 8, n // 4, n // 2, n):
        fr = prev.at[:m, 0, 0, 0].add(1)
        row.append(f"{m}:{t(f, fr, prev, jnp.zeros(n), v, z):.1f}")
    print(f"K={K}: " + " ".join(row) + " ms (changed:ms)", flush=True)
