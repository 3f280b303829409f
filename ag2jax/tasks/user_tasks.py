"""Tasks a user defines in a file, without editing the registry: ``load_task(path)`` and
``get(name_or_path)`` (a name ending in ``.json`` is a task file; any other, a registered task).

A task file is :func:`~ag2jax.tasks.config.task_to_dict`'s JSON with these conveniences:

- fields with a default may be left out (``TaskConfig``'s, the attach specs', the cameras',
  the family params'); ``suite`` defaults to ``'user'``, ``paper_id`` to ``''`` and
  ``family`` to ``'mjcf'`` (a user's MJCF scene, :mod:`ag2jax.scenes.user_scene`); keys
  starting with ``_`` are comments;
- family ``mjcf``: ``params.path`` may be relative to the task file's folder (it is stored
  absolute) and ``params.sha256`` is filled in from the file (it pins the scene a run
  trained on, so ``--resume`` refuses an edited one).

The task is validated whole before it is returned: the scene compiles for MuJoCo and MJX
(`mjx.put_model`), the object joint is a limited slide/hinge joint holding ``init`` and
``goal`` (or a free joint for ``kind='free'``), and the attach geoms lie on the object body.
Every problem is one ValueError (FileNotFoundError for a missing file) naming the file.
Runs store the whole TaskConfig (``config.json``'s ``_task``), so a resumed run needs the
scene file, not the task file.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
from typing import Any

import mujoco

from ag2jax.tasks import registry
from ag2jax.tasks.config import AttachSpec, Camera, TaskConfig, task_from_dict, task_to_dict

TASK_FILE_SUFFIX = ".json"
USER_DEFAULTS = {"suite": "user", "paper_id": "", "family": "mjcf"}


def is_task_file(name: str) -> bool:
    """Whether ``--task name`` names a task file rather than a registered task."""
    return name.endswith(TASK_FILE_SUFFIX)


def get(name: str, **overrides: Any) -> TaskConfig:
    """The task of a task file (``name`` ends in ``.json``: :func:`load_task`) or the
    registered task ``name`` (``ag2jax.tasks.registry.get``), with fields replaced."""
    if not is_task_file(name):
        try:
            return registry.get(name, **overrides)
        except ValueError as e:
            if name in registry.all_names():
                raise
            raise ValueError(f"{e}; or a task file of your own, a path ending in .json") from None
    task = load_task(name)
    bad = sorted(set(overrides) - {f.name for f in dataclasses.fields(TaskConfig)})
    if bad:
        raise ValueError(f"unknown TaskConfig field(s) {bad}; valid: {sorted(task_to_dict(task))}")
    return dataclasses.replace(task, **overrides) if overrides else task


def load_task(path: str | pathlib.Path) -> TaskConfig:
    """The :class:`TaskConfig` a JSON task file defines, validated (module docstring)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"task file {path} does not exist")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"task file {path}: not valid JSON ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"task file {path}: must hold one JSON object of TaskConfig fields")
    where = f"task file {path}"
    fields = {f.name: f for f in dataclasses.fields(TaskConfig)}
    given = {k for k in data if not k.startswith("_")}
    required = {n for n, f in fields.items() if f.default is dataclasses.MISSING}
    missing, unknown = sorted(required - given - set(USER_DEFAULTS)), sorted(given - set(fields))
    if missing or unknown:
        raise ValueError(
            f"{where}: missing field(s) {missing}, unknown field(s) {unknown}; TaskConfig's "
            f"fields: {sorted(fields)}"
        )
    try:
        task = task_from_dict(with_defaults(data, path.parent), where)
    except ValueError as e:  # a field's own check (Camera, AttachSpec, ...) names no file
        raise ValueError(str(e) if str(e).startswith(where) else f"{where}: {e}") from None
    if task.name in registry.all_names():
        raise ValueError(f"{where}: name {task.name!r} is a registered task's; choose another")
    try:
        check_task(task)
    except (ValueError, NotImplementedError) as e:
        raise ValueError(f"{where}: {e}") from None
    return task


def with_defaults(data: dict[str, Any], folder: pathlib.Path) -> dict[str, Any]:
    """``data`` (a task file's object) with left-out defaults filled in and an ``mjcf``
    scene's path made absolute (against ``folder``) and pinned by its SHA-256."""
    from ag2jax.io import file_sha256
    from ag2jax.scenes.objects import FAMILIES

    d = {**USER_DEFAULTS, **{k: v for k, v in data.items() if not k.startswith("_")}}
    d = {**_defaults(TaskConfig), **d}
    d["attach"], d["cameras"] = _each(d["attach"], AttachSpec), _each(d["cameras"], Camera)
    family, params = d.get("family"), d.get("params", {})
    if family in FAMILIES and isinstance(params, dict):
        params = {**_defaults(FAMILIES[family][0]), **params}
        if family == "mjcf" and isinstance(params.get("path"), str) and params["path"]:
            scene = (folder / params["path"]).resolve()
            params["path"] = str(scene)
            if not params.get("sha256") and scene.is_file():
                params["sha256"] = file_sha256(scene)
    d["params"] = params
    return d


def _defaults(cls: type) -> dict[str, Any]:
    """JSON of the defaults of dataclass ``cls``'s fields that have one."""
    fields = dataclasses.fields(cls)
    return {f.name: _json(f.default) for f in fields if f.default is not dataclasses.MISSING}


def _json(v: Any) -> Any:
    return [_json(x) for x in v] if isinstance(v, tuple) else v


def _each(items: Any, cls: type) -> Any:
    """Each mapping of ``items`` (a list) with ``cls``'s defaults filled in."""
    if not isinstance(items, list):
        return items  # task_from_dict names what is wrong
    return [{**_defaults(cls), **x} if isinstance(x, dict) else x for x in items]


def check_task(task: TaskConfig) -> None:
    """Compiles ``task`` for MuJoCo and MJX and checks its object joint (module docstring)."""
    from mujoco import mjx

    from ag2jax.scenes.user_scene import check_mjx_pairs
    from ag2jax.tasks.model import compile_task

    m, tm = compile_task(task)
    jnt = tm.object_joint
    if task.kind == "joint":
        kinds = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))
        if int(m.jnt_type[jnt]) not in kinds or not m.jnt_limited[jnt]:
            raise ValueError(
                f"object_joint {task.object_joint!r} must be a slide or hinge joint with a "
                "range (kind 'joint'); a free body is kind 'free'"
            )
    if m.jnt_bodyid[jnt] != tm.object_body:
        raise ValueError(
            f"object_joint {task.object_joint!r} is not a joint of object_body {task.object_body!r}"
        )
    check_mjx_pairs(m, f"of task {task.name!r}")  # the whole scene: the proxy's pairs included
    mjx.put_model(m, impl="jax")
