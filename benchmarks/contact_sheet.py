"""Contact sheet of the tasks' goal images: one row per task, one column per camera.

    python benchmarks/contact_sheet.py                         # all 24 tasks, 128 px (GPU)
    python benchmarks/contact_sheet.py --quick                 # 3 tasks, 32 px (CPU smoke)
    python benchmarks/contact_sheet.py --tasks pull_drawer,press_button --resolution 64

Each cell is the reward renderer's image of the task's goal state (the agent hidden), the
training renderer and resolution by default. Beside the sheet, per (task, camera): the pixels
in which the goal frame differs from the start frame (how much visual change the reward has to
see) and the wall time of the task (its scene's compile included). Writes
``contact_sheet.png`` and ``contact_sheet.{csv,json,md}`` into ``--out``; an existing sheet is
never overwritten (choose another ``--out``).
"""

from __future__ import annotations

import pathlib
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ag2jax.eval import bench  # noqa: E402
from ag2jax.io import markdown_table  # noqa: E402

LABEL_W = 150  # px of the task-name column


def _parse(argv: list[str] | None):
    ap = bench.parser(__doc__)
    bench.add_common_args(ap, quick_help="3 tasks at 32 px (CPU smoke run)")
    ap.add_argument("--tasks", default="all", help="comma-separated task names, or 'all'")
    ap.add_argument("--resolution", type=int, default=128)
    return ap.parse_args(argv)


def render_task(name: str, px: int) -> tuple[np.ndarray, list[int], float]:
    """(goal frames [3, px, px, 3] uint8, changed pixels goal vs start per camera, seconds)."""
    import jax
    import jax.numpy as jnp

    from ag2jax import envs
    from ag2jax.render.raycast import RenderConfig
    from ag2jax.tasks.model import goal_qpos

    t0 = time.perf_counter()
    env = envs.make(name)
    r = env.renderer(RenderConfig(height=px, width=px))
    views = [r.view(c) for c in env.task.cameras]
    states = [env.state_at(q) for q in (env.tm.qpos0, goal_qpos(env.task, env.tm))]
    batch = jax.tree.map(lambda *x: np.stack([np.asarray(v) for v in x]), *states)
    img = jax.jit(jax.vmap(lambda d: jnp.stack([v.render(d).rgb for v in views])))(batch)
    start, goal = np.asarray(jax.block_until_ready(img))
    changed = [int((goal[c] != start[c]).any(-1).sum()) for c in range(len(views))]
    return goal, changed, time.perf_counter() - t0


def sheet(names: list[str], frames: list[np.ndarray], cameras: list[str]) -> np.ndarray:
    """The grid (RGB uint8): a header row of camera names, then one row per task."""
    px = frames[0].shape[1]
    head = np.full((24, LABEL_W + px * len(cameras), 3), 255, np.uint8)
    for c, cam in enumerate(cameras):
        cv2.putText(head, cam, (LABEL_W + c * px + 4, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.45, 0, 1)
    rows = [head]
    for name, f in zip(names, frames):
        label = np.full((px, LABEL_W, 3), 255, np.uint8)
        cv2.putText(label, name, (4, px // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, 0, 1)
        rows.append(np.concatenate([label, *f], axis=1))
    return np.concatenate(rows, axis=0)


def main(argv: list[str] | None = None) -> int:
    a = _parse(argv)
    from ag2jax import tasks
    from ag2jax.io import write_png

    valid = tasks.names()
    names = valid if a.tasks == "all" else [n for n in a.tasks.split(",") if n]
    bad = [n for n in names if n not in valid]
    if bad:
        print(f"contact_sheet: unknown task(s) {bad}; valid: {', '.join(valid)}")
        return 2
    px = a.resolution
    if a.quick:
        names, px = ["pull_drawer", "press_button", "open_microwave"], 32
    out = pathlib.Path(a.out)
    png = out / "contact_sheet.png"
    if png.exists():
        print(f"contact_sheet: {png} exists; choose another --out (nothing is overwritten)")
        return 2
    cameras = [c.name for c in tasks.get(names[0]).cameras]
    frames, rows = [], []
    for n in names:
        goal, changed, sec = render_task(n, px)
        frames.append(goal)
        row = {"task": n, "resolution": px, "seconds": round(sec, 2)}
        row.update({f"changed_px_{c}": v for c, v in zip(cameras, changed)})
        rows.append(row)
        print(f"{n:22s} {sec:6.1f} s  changed pixels (goal vs start) {changed}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    write_png(png, sheet(names, frames, cameras))
    keys = list(rows[0])
    md = markdown_table(keys, [[r[k] for k in keys] for r in rows])
    md = f"Goal images on {bench.device_card()}: ![sheet](contact_sheet.png)\n\n{md}"
    bench.write_table(
        out / "contact_sheet", rows, markdown=md, meta={"device": bench.device_card()}
    )
    print(f"wrote {png} and {out / 'contact_sheet'}.{{csv,json,md}}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
