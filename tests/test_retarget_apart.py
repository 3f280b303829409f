"""Table I's retargeting in a child process (`ag2jax.retarget.apart`)."""

import json
import pathlib
import shutil

import pytest

from ag2jax.io import json_safe
from ag2jax.retarget import apart, hooks

DATA = pathlib.Path(__file__).parent / "data" / "pull_drawer_gpu_policy_s1.npz"


def test_a_child_process_retargets_a_run_as_this_process_does(tmp_path):
    """A GPU-trained pull_drawer trajectory (tests/data) retargeted by a child process: the
    same result as in this process (robot success, base, IK steps and failures), and the
    child's own lines reach the caller's log."""
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(DATA, run / "proxy_trajectory.npz")
    here = hooks.retarget_saved(run, video=False, log=lambda m: None)
    lines: list[str] = []
    child = apart.retarget_apart(run, video=False, log=lines.append)
    keys = ("robot_success", "proxy_success", "steps", "placement", "unreachable", "collision")
    assert child["robot_success"] is True
    expected = json.loads(json.dumps(json_safe({k: here[k] for k in keys})))  # as stored
    assert {k: child[k] for k in keys} == expected
    assert any(line.startswith("pull_drawer: robot success") for line in lines), lines


def test_a_failing_child_names_the_run_and_its_error(tmp_path):
    """No trajectory in the run directory: RuntimeError with the run and the child's error."""
    with pytest.raises(RuntimeError, match=r"retargeting .*empty in a child process failed"):
        apart.retarget_apart(tmp_path / "empty", video=False, log=lambda m: None)
