"""A user's own task, defined in files (experiments/my_task: an MJCF scene and task.json), no
registry edit: it loads, compiles for MuJoCo and MJX, round-trips through config.json's
``_task``, renders its goal, the scripted expert solves it on MuJoCo C and doing nothing
does not; bad task files stop in one line naming the file."""

import json
import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from proxy_cpu import expert_and_idle

from ag2jax import api, envs, runs, tasks
from ag2jax.cli import main
from ag2jax.cli.train import check_resume_task
from ag2jax.config import load_config
from ag2jax.io import file_sha256, write_png
from ag2jax.render.raycast import RenderConfig
from ag2jax.run_goal import resolve_goal
from ag2jax.scenes.builder import PROXY_BIT
from ag2jax.tasks.config import task_from_dict, task_to_dict
from ag2jax.tasks.model import compile_task, goal_qpos

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "experiments" / "my_task" / "task.json"
SCENE = EXAMPLE.parent / "box_with_lid.xml"
_G = mujoco.mjtGeom


def _id(m, kind, name):
    return mujoco.mj_name2id(m, kind, name)


@pytest.fixture(scope="module")
def task():
    return tasks.load_task(EXAMPLE)


@pytest.fixture(scope="module")
def env(task):
    return envs.make(task)


def test_example_loads_and_compiles_for_mujoco_and_mjx(task):
    assert (task.name, task.suite, task.family) == ("slide_box_lid", "user", "mjcf")
    assert task.params.path == str(SCENE) and task.params.sha256 == file_sha256(SCENE)
    assert tasks.get(str(EXAMPLE)) == task  # every `--task` consumer goes through get()
    m, tm = compile_task(task)
    mjx.put_model(m, impl="jax")
    # the scene keeps its names; ag2jax's floor is added (the scene has none); the env's
    # actuators are the proxy's alone
    assert m.body_parentid[tm.object_body] == _id(m, mujoco.mjtObj.mjOBJ_BODY, "box")
    assert m.jnt_type[tm.object_joint] == mujoco.mjtJoint.mjJNT_SLIDE
    assert np.allclose(m.jnt_range[tm.object_joint], (0.0, 0.25))
    assert _id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0 and m.nu == 3
    wood = _id(m, mujoco.mjtObj.mjOBJ_MATERIAL, "scene/wood")
    assert m.geom_matid[_id(m, mujoco.mjtObj.mjOBJ_GEOM, "table_top")] == wood
    # attach points from the knob: its centre and +-0.6 of its half-length along y
    assert np.allclose(tm.attach_local, [(0, 0, 0.025), (0, -0.036, 0.025), (0, 0.036, 0.025)])
    proxy = _id(m, mujoco.mjtObj.mjOBJ_GEOM, "proxy_sphere")
    scene = [g for g in range(m.ngeom) if g != proxy]
    assert np.all(m.geom_conaffinity[scene] & PROXY_BIT)  # the proxy meets every scene geom
    assert not np.any(m.geom_contype[scene] & 1)  # and the scene's parts never each other


def test_task_round_trips_through_config_json(task, tmp_path):
    assert task_from_dict(json.loads(json.dumps(task_to_dict(task)))) == task
    cfg = load_config(str(EXAMPLE), "cpu", {"reward": "oracle", "out_dir": str(tmp_path)})
    run = api.create_run_dir(cfg, None, None)  # what `train --task task.json` writes first
    assert runs.read_run_config(run).task == task and runs.read_run_config(run) == cfg
    check_resume_task(run, str(EXAMPLE))  # `--resume RUN --task task.json`: the same task
    edited = _write(tmp_path, lambda d: d.update(tol=0.05))
    with pytest.raises(ValueError, match=r"differs from the requested .* tol: 0.03 != 0.05"):
        check_resume_task(run, str(edited))


def test_expert_succeeds_and_idle_fails_on_cpu(env):
    expert, idle = expert_and_idle(env)
    assert abs(expert["state"][-1][0] - 0.18) < 0.03
    assert np.abs(idle["state"][:, 0]).max() < 1e-3  # the lid stays shut


def test_goal_image_renders_and_is_a_goal_for_training(env, tmp_path):
    view = env.renderer(RenderConfig(height=16, width=16)).view(env.task.camera("front"))
    batch = jax.tree.map(
        lambda *x: jnp.stack(x),
        *[env.state_at(q) for q in (env.tm.qpos0, goal_qpos(env.task, env.tm))],
    )
    start, goal = np.asarray(jax.jit(jax.vmap(lambda d: view.render(d).rgb))(batch))
    assert goal.shape == (16, 16, 3) and goal.std() > 5 and not np.array_equal(goal, start)
    # `train --task experiments/my_task/task.json --goal-image goal.png`: the checks before compute
    png = write_png(tmp_path / "goal.png", goal)
    cfg = load_config(str(EXAMPLE), "cpu", {"goal_image": str(png), "image_size": 16})
    assert cfg.task == env.task
    goal_rec = resolve_goal(cfg, log=lambda m: None)
    assert goal_rec.record["source"] == "image" and np.array_equal(goal_rec.rgb, goal)
    cfg = load_config(str(EXAMPLE), "cpu", {"goal_state": (0.3,)})
    with pytest.raises(ValueError, match="outside the range of joint 'lid_slide'"):
        resolve_goal(cfg, log=lambda m: None)


def _write(tmp_path, task_edit=None, scene_edit=None, name="task.json"):
    """The example with its task data and/or scene text edited, written to ``tmp_path``."""
    data = json.loads(EXAMPLE.read_text())
    xml = SCENE.read_text()
    if scene_edit:
        xml = scene_edit(xml)
    (tmp_path / "scene.xml").write_text(xml)
    data["params"] = {"path": "scene.xml"}
    if task_edit:
        task_edit(data)
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


_GROUND_POST = (  # a ground plane, and a cylinder post the lid's new block hits
    '<geom name="ground" type="plane" size="2 2 0.1"/><geom name="post" type="cylinder" '
    'pos="0.3 0.2 0.85" size="0.02 0.1" contype="1" conaffinity="1"/><body name="table"'
)
_BLOCK = (
    '<geom name="block" type="box" size="0.05 0.05 0.05" contype="1" conaffinity="1"/>'
    '<geom name="lid_plate"'
)


def _post_and_block(xml):
    return xml.replace('<body name="table"', _GROUND_POST, 1).replace(
        '<geom name="lid_plate"', _BLOCK, 1
    )


BAD = {
    "not JSON": (lambda p: p.write_text("{name: 1"), "not valid JSON"),
    "unknown field": (lambda d: d.update(colour="red"), r"unknown field\(s\) \['colour'\]"),
    "missing field": (lambda d: d.pop("tol"), r"missing field\(s\) \['tol'\]"),
    "no scene": (lambda d: d["params"].update(path="nope.xml"), "MJCF scene .*nope.xml does not"),
    "no joint": (lambda d: d.update(object_joint="hinge"), "'lid'/'hinge' not in the scene"),
    "goal range": (lambda d: d.update(goal=[0.4]), r"goal 0.4 outside joint range \[0.0, 0.25\]"),
    "registered": (lambda d: d.update(name="pull_drawer"), "'pull_drawer' is a registered task"),
    "cameras": (lambda d: d["cameras"].pop(), r"cameras must be named \('front'"),
    "attach geom": (lambda d: d["attach"][0].update(geom="box_front"), "not on the object body"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_task_files_stop_in_one_line(tmp_path, case):
    edit, match = BAD[case]
    path = _write(tmp_path, None if case == "not JSON" else edit)
    if case == "not JSON":
        edit(path)
    with pytest.raises((ValueError, FileNotFoundError), match=match) as e:
        tasks.load_task(path)
    assert "\n" not in str(e.value) and (str(path) in str(e.value) or case == "no scene")


def test_mjx_pairs_checked_ground_plane_kept(tmp_path):
    path = _write(tmp_path, scene_edit=_post_and_block)
    with pytest.raises(ValueError, match=r"no collision for geoms 'post' \(cylinder\) and 'block'"):
        tasks.load_task(path)
    path = _write(
        tmp_path,
        lambda d: d["params"].update(cylinders_as_capsules=True),
        _post_and_block,
    )
    m, _ = compile_task(tasks.load_task(path))
    assert m.geom_type[_id(m, mujoco.mjtObj.mjOBJ_GEOM, "post")] == _G.mjGEOM_CAPSULE
    assert _id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor") < 0  # the scene's own ground instead
    assert m.geom_type[_id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")] == _G.mjGEOM_PLANE


def test_cli_missing_task_file_is_one_line(tmp_path, capsys):
    assert main(["train", "--task", str(tmp_path / "mine.json"), "--profile", "cpu"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: task file {tmp_path / 'mine.json'} does not exist"


def test_an_edited_scene_is_refused(tmp_path):
    """A run stores the scene's SHA-256: resuming on an edited MJCF stops, naming it."""
    path = _write(tmp_path)
    task = tasks.load_task(path)
    scene = tmp_path / "scene.xml"
    scene.write_text(scene.read_text().replace('range="0 0.25"', 'range="0 0.3"'))
    with pytest.raises(ValueError, match=f"MJCF scene {scene} changed since its task was defined"):
        compile_task(task)
    assert tasks.load_task(path).params.sha256 == file_sha256(scene)  # a new run: re-pinned


def test_meshes_resolve_against_the_scene_file(tmp_path):
    """A mesh named relative to the scene's meshdir loads wherever the task is compiled."""
    (tmp_path / "meshes").mkdir()
    tet = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    (tmp_path / "meshes" / "tet.obj").write_text(tet)

    def add_mesh(xml):
        xml = xml.replace(
            '<compiler angle="radian"/>', '<compiler angle="radian" meshdir="meshes"/>'
        )
        xml = xml.replace("<asset>", '<asset><mesh name="tet" file="tet.obj"/>')
        return xml.replace(
            '<body name="box"',
            '<geom name="rock" type="mesh" mesh="tet" pos="0.3 0 0.6"/><body name="box"',
        )

    m, _ = compile_task(tasks.load_task(_write(tmp_path, scene_edit=add_mesh)))
    assert m.geom_type[_id(m, mujoco.mjtObj.mjOBJ_GEOM, "rock")] == _G.mjGEOM_MESH
