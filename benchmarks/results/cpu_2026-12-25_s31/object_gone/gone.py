"""Is an object thrown out of view closer to the goal image than the object at its start?
For each free-body task: S = -||f(o) - f(goal)|| of the start frame and of a frame with the
object 100 m away (out of view), per encoder (the CPU-profile encoders of the thirtieth session)."""
import sys
import jax
import numpy as np
from ag2jax import envs
from ag2jax.eval.progress import load_encoders
from ag2jax.render.goal import render_goal
from ag2jax.render.raycast import RenderConfig

spec = sys.argv[1]
res = int(sys.argv[2]) if len(sys.argv) > 2 else 32
encs = load_encoders(spec, 18, res)
encs.pop("random")
cfg = RenderConfig(height=res, width=res)
print("task".ljust(16), " ".join(n[:11].rjust(11) for n in encs), "   (S_gone - S_start) / |S_start|")
for task in ("move_kettle", "pick_up_kettle", "pick_up_clutter", "pick_up_cube", "stack_cube", "insert_peg"):
    env = envs.make(task)
    t = env.task
    start = tuple(float(v) for v in t.init[:3])
    goal = render_goal(env, "front", cfg)
    first = render_goal(env, "front", cfg, state=start)
    q = env.tm.qpos0.copy()
    q[env.tm.object_qadr] += 100.0  # the free body 100 m aside: out of every camera's view
    cam = env.task.camera("front")
    gone = np.asarray(jax.jit(lambda dd: env.renderer(cfg).render(dd, cam).rgb)(env.state_at(q)))
    assert not np.array_equal(gone, first)
    row = []
    for name, f in encs.items():
        z = f(np.stack([goal, first, gone]))
        s_start, s_gone = -np.linalg.norm(z[1] - z[0]), -np.linalg.norm(z[2] - z[0])
        row.append((s_gone - s_start) / abs(s_start))
    print(task.ljust(16), " ".join(f"{v:11.3f}" for v in row))
