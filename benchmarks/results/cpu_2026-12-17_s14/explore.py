import sys, numpy as np, mujoco, dataclasses
sys.path.insert(0, "/work/main/tests")
from ag2jax import envs
from ag2jax.envs.proxy_env import PARK_HEIGHT, ProxyEnvConfig
def attach_rate(name, speed, n=64, seed=0, std=0.69, radius=0.2):
    env = envs.make(name)
    m, tm, task = env.mj_model, env.tm, env.task
    lo, hi = np.asarray(task.workspace[0]), np.asarray(task.workspace[1])
    rng = np.random.default_rng(seed)
    att_local = np.asarray(tm.attach_local); pa = tm.proxy_qadr; b = tm.object_body
    hits, mind = 0, []
    for _ in range(n):
        d = mujoco.MjData(m); d.qpos[:] = tm.qpos0; mujoco.mj_forward(m, d)
        target = np.asarray(task.proxy_start, float); best = 9
        for t in range(task.episode_length):
            a = np.tanh(rng.normal(0, std, 3))
            target = np.clip(target + speed * task.control_dt * a, lo, hi)
            d.ctrl[:3] = target
            for _ in range(task.substeps): mujoco.mj_step(m, d)
            att = d.xpos[b] + att_local @ d.xmat[b].reshape(3, 3).T
            dist = np.linalg.norm(att - d.qpos[pa:pa+3], axis=-1).min(); best = min(best, dist)
            if dist < radius: hits += 1; break
        mind.append(best)
    return hits / n, float(np.median(mind))
for name in sys.argv[1].split(","):
    for sp in (1.5, 3.0, 5.0):
        r, md = attach_rate(name, sp)
        print(name, sp, "attach rate", r, "median min dist", round(md, 3), flush=True)
