"""Retargeting a saved run in a child Python process, beside training in this one.

Retargeting (`ag2jax.retarget.hooks.retarget_saved`: mink IK, the MuJoCo replay, the video) is
a Python loop over thousands of robot steps that holds the interpreter lock while it runs.
On a thread of the training process it slowed the threads beside it: on an H200 Table I
(2026-12-24, twenty-fourth session) a run trained in 53-66 s instead of 37-42 s and the next
task's compile ahead took 160-187 s instead of 59-85 s while two 124-167 s retargetings ran.
:func:`retarget_apart` runs the same function in a child interpreter instead::

    python -m ag2jax.retarget.apart RUN_DIR RESULT_JSON [--no-video]

The child sees only the CPU (``JAX_PLATFORMS=cpu``: it never claims the accelerator, so the
robot video is ray-cast on the CPU: 19 s more for the tests' pull_drawer run on 2 cores), its
output lines are handed to ``log`` as they come, and its result dict is read back from
``RESULT_JSON``; a child that fails raises RuntimeError naming the run directory and the
child's last line, and a child still running when the parent stops is killed.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import pathlib
import subprocess
import sys
import tempfile
from collections.abc import Callable


def retarget_apart(
    run_dir: str | pathlib.Path, video: bool = True, log: Callable[[str], None] = print
) -> dict:
    """`retarget_saved(run_dir, video)` made by a child process; its lines go to ``log``."""
    with tempfile.TemporaryDirectory(prefix="ag2jax-retarget-") as d:
        out = pathlib.Path(d) / "result.json"
        cmd = [sys.executable, "-u", "-m", __name__, str(run_dir), str(out)]
        cmd += [] if video else ["--no-video"]
        env = dict(os.environ, JAX_PLATFORMS="cpu")
        tail: collections.deque[str] = collections.deque(maxlen=3)
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
        )
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                tail.append(line.rstrip("\n"))
                log(tail[-1])
            rc = proc.wait()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        if rc != 0 or not out.is_file():
            last = next((t for t in reversed(tail) if t.strip()), "no output")
            raise RuntimeError(
                f"retargeting {run_dir} in a child process failed (exit {rc}): {last}"
            )
        return json.loads(out.read_text())


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m ag2jax.retarget.apart", description=__doc__)
    p.add_argument("run_dir", help="run directory holding proxy_trajectory.npz")
    p.add_argument("result_json", help="where the result dict is written")
    p.add_argument("--no-video", action="store_true", help="skip robot.mp4")
    args = p.parse_args(argv)
    from ag2jax.io import write_json
    from ag2jax.retarget.hooks import retarget_saved

    res = retarget_saved(args.run_dir, video=not args.no_video, log=print)
    write_json(pathlib.Path(args.result_json), res)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
