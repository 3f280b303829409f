"""`TaskConfig`: everything that defines one benchmark task, as a frozen dataclass.

A task is an object family with parameters (the scene), the object's degree of freedom
(a slide/hinge joint, or a free body's pose), start and goal states, a latched success
band, attach points derived from grasp geoms, three cameras, the proxy's start and the
direction the object faces (``front``, world; grasps approach against it).

Progress and success (jit-able, on the object state ``x``: joint position q; or the free
body's world position p, followed by its quaternion u (MuJoCo's w, x, y, z) when the task
succeeds on pose, i.e. has a ``goal_quat`` u*):

    joint:  progress = clip((q - q0) / (q* - q0), 0, 1),
            success = |q - q*| < tol, or lo < q < hi with ``success_range`` (lo, hi)
    free:   progress = clip(1 - |p - p*| / |p0 - p*|, 0, 1),
            success = |p - p*| < tol, or |(p, u) - (p*, u*)| < tol on pose

which reproduces every "success" of Ag2Manip's code and its "score" but for the kettle
moves (whose score is on y alone). The free body starts at ``init`` with quaternion
``init_quat``; other free bodies of the scene (the peg's hole box, the clutter) start at
their scene poses and are no part of the object state.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal

import jax.numpy as jnp
import numpy as np

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
CAMERA_NAMES = ("front", "left", "right")


@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole camera looking from ``pos`` at ``lookat`` (world z-up), square pixels."""

    name: str
    pos: Vec3
    lookat: Vec3
    # Field of view, degrees (square images: vertical = horizontal). Ag2Manip's code never
    # sets one, so IsaacGym's default horizontal 90 degrees applies.
    fovy: float = 90.0

    def __post_init__(self):
        if np.allclose(self.pos, self.lookat):
            raise ValueError(f"camera {self.name!r}: pos and lookat coincide")
        if not 1.0 <= self.fovy <= 170.0:
            raise ValueError(
                f"camera {self.name!r}: fovy must be in [1, 170] degrees, got {self.fovy}"
            )


@dataclasses.dataclass(frozen=True)
class AttachSpec:
    """Where the proxy may attach, derived from a box geom of the object.

    ``mode='bar'``: the geom's centre and two points at +-``spread`` of its half-length along
    its longest axis (a handle bar). ``mode='faces'``: the centres of the listed faces of the
    box, named in the geom frame ('+x', '-x', '+y', '-y', '+z', '-z').
    """

    geom: str = "handle"
    mode: Literal["bar", "faces"] = "bar"
    faces: tuple[str, ...] = ()
    spread: float = 0.6

    def __post_init__(self):
        if self.mode not in ("bar", "faces"):
            raise ValueError(f"AttachSpec.mode must be 'bar' or 'faces', got {self.mode!r}")
        bad = [f for f in self.faces if f not in ("+x", "-x", "+y", "-y", "+z", "-z")]
        if bad:
            raise ValueError(f"AttachSpec.faces: unknown {bad}; valid: +x -x +y -y +z -z")
        if self.mode == "faces" and not self.faces:
            raise ValueError("AttachSpec(mode='faces') needs at least one face")


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """One task. ``init``/``goal`` are (q,) for joint tasks and (x, y, z) for free bodies."""

    name: str
    suite: str
    paper_id: str
    family: str
    params: Any
    kind: Literal["joint", "free"]
    init: tuple[float, ...]
    goal: tuple[float, ...]
    tol: float
    attach: tuple[AttachSpec, ...]
    cameras: tuple[Camera, ...]
    proxy_start: Vec3
    workspace: tuple[Vec3, Vec3]
    expert_force: float  # N: the scripted expert's push (never a limit on the policy)
    twin: str | None = None
    object_body: str = "object"
    object_joint: str = "object_joint"
    episode_length: int = 75
    control_dt: float = 1.0 / 60.0
    substeps: int = 2
    description: str = ""
    front: Vec3 = (0.0, -1.0, 0.0)  # unit direction the object faces (world)
    success_range: tuple[float, float] | None = None  # joint: lo < q < hi instead of tol
    init_quat: Quat = (1.0, 0.0, 0.0, 0.0)  # free: start orientation (w, x, y, z)
    goal_quat: Quat | None = None  # free: succeed on pose (position and quaternion)
    # free: positions the scripted expert leads the body through on its way to the goal
    # (around an obstacle: over the base cube, in front of the hole); no part of the task
    via: tuple[Vec3, ...] = ()

    def __post_init__(self):
        n = 1 if self.kind == "joint" else 3
        if not np.isclose(np.linalg.norm(self.front), 1.0):
            raise ValueError(f"task {self.name!r}: front must be a unit vector, got {self.front}")
        for label, q in (("init_quat", self.init_quat), ("goal_quat", self.goal_quat)):
            if q is not None and not np.isclose(np.linalg.norm(q), 1.0):
                raise ValueError(f"task {self.name!r}: {label} must be a unit quaternion")
        if self.kind == "joint" and (self.goal_quat is not None or self.via):
            raise ValueError(f"task {self.name!r}: goal_quat and via are for free bodies")
        if self.success_range is not None and (
            self.kind != "joint" or not self.success_range[0] < self.goal[0] < self.success_range[1]
        ):
            raise ValueError(
                f"task {self.name!r}: success_range is for joint tasks and must contain the goal"
            )
        if self.kind not in ("joint", "free"):
            raise ValueError(
                f"task {self.name!r}: kind must be 'joint' or 'free', got {self.kind!r}"
            )
        if len(self.init) != n or len(self.goal) != n:
            raise ValueError(
                f"task {self.name!r}: init/goal must have {n} values for kind {self.kind!r}"
            )
        if tuple(c.name for c in self.cameras) != CAMERA_NAMES:
            raise ValueError(f"task {self.name!r}: cameras must be named {CAMERA_NAMES}")
        if self.tol <= 0 or self.expert_force <= 0 or self.episode_length <= 0:
            raise ValueError(
                f"task {self.name!r}: tol, expert_force and episode_length must be > 0"
            )
        lo, hi = np.asarray(self.workspace[0]), np.asarray(self.workspace[1])
        if not np.all(lo < hi) or not np.all((lo <= self.proxy_start) & (self.proxy_start <= hi)):
            raise ValueError(
                f"task {self.name!r}: proxy_start {self.proxy_start} outside workspace"
            )

    # ------------------------------------------------------------------ derived quantities
    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.substeps

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise ValueError(
            f"unknown camera {name!r} for task {self.name!r}; valid: {list(CAMERA_NAMES)}"
        )

    @property
    def state_size(self) -> int:
        """Length of the object state: 1 (joint), 3 (free, position), 7 (free, on pose)."""
        return 1 if self.kind == "joint" else (3 if self.goal_quat is None else 7)

    @property
    def goal_state(self) -> tuple[float, ...]:
        """The goal as an object state (the goal quaternion appended on pose)."""
        return self.goal + (() if self.goal_quat is None else self.goal_quat)

    def progress(self, x: jnp.ndarray) -> jnp.ndarray:
        """Task progress in [0, 1] of object state ``x`` (Ag2Manip's per-task score)."""
        init, goal = jnp.asarray(self.init), jnp.asarray(self.goal)
        if self.kind == "joint":
            return jnp.clip((x[..., 0] - init[0]) / (goal[0] - init[0]), 0.0, 1.0)
        d0 = float(np.linalg.norm(np.subtract(self.init, self.goal)))
        return jnp.clip(1.0 - jnp.linalg.norm(x[..., :3] - goal, axis=-1) / d0, 0.0, 1.0)

    def success(self, x: jnp.ndarray) -> jnp.ndarray:
        """Whether object state ``x`` is inside the success band (not latched; the env latches)."""
        if self.kind == "joint":
            if self.success_range is not None:
                lo, hi = self.success_range
                return (x[..., 0] > lo) & (x[..., 0] < hi)
            return jnp.abs(x[..., 0] - self.goal[0]) < self.tol
        goal = jnp.asarray(self.goal_state)
        return jnp.linalg.norm(x[..., : len(self.goal_state)] - goal, axis=-1) < self.tol

    @property
    def goal_distance(self) -> float:
        """|goal - init| in the task's units (m or rad): the distance the object must travel."""
        return float(math.dist(self.init, self.goal))


# ----------------------------------------------------------------------------- JSON
# TaskConfig fields added after tasks were first stored; their defaults are the older tasks'
ADDED_FIELDS = ("front", "success_range", "init_quat", "goal_quat", "via")


def task_to_dict(task: TaskConfig) -> dict[str, Any]:
    """``task`` as JSON data: nested dataclasses (the family's ``params``, attach specs,
    cameras) as dicts, tuples as lists. :func:`task_from_dict` rebuilds the same task."""
    return _jsonable(dataclasses.asdict(task))


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def task_from_dict(d: Any, where: str = "task") -> TaskConfig:
    """The :class:`TaskConfig` of :func:`task_to_dict`'s data. Every field must be present
    and known (data of another ag2jax version would rebuild another task): a ValueError
    naming ``where`` and the fields otherwise; ``params`` is the ``*Params`` class of the
    task's family (``ag2jax.scenes.objects.FAMILIES``)."""
    from ag2jax.scenes.objects import FAMILIES

    if not isinstance(d, dict):
        raise ValueError(f"{where} must be a mapping of TaskConfig fields, got {d!r}")
    family = d.get("family")
    if family not in FAMILIES:
        raise ValueError(f"{where}.family: unknown {family!r}; valid: {sorted(FAMILIES)}")
    return _build(TaskConfig, d, where, {"params": FAMILIES[family][0]})


def _build(cls: type, d: Any, where: str, overrides: dict[str, type] | None = None) -> Any:
    """Dataclass ``cls`` from dict ``d`` (exactly its fields), converting lists back to the
    annotated tuples; ``overrides``: field -> dataclass type for fields annotated ``Any``."""
    if not isinstance(d, dict):
        raise ValueError(f"{where} must be a mapping of {cls.__name__} fields, got {d!r}")
    later = ADDED_FIELDS if cls is TaskConfig else ()  # absent in older data: defaults
    names = [f.name for f in dataclasses.fields(cls) if f.name in d or f.name not in later]
    missing, unknown = sorted(set(names) - set(d)), sorted(set(d) - set(names))
    if missing or unknown:
        raise ValueError(
            f"{where}: missing field(s) {missing}, unknown field(s) {unknown} for "
            f"{cls.__name__} (written by another version of ag2jax?)"
        )
    hints = typing.get_type_hints(cls)
    tps = {**hints, **(overrides or {})}
    try:
        return cls(**{n: _from_json(d[n], tps[n], f"{where}.{n}") for n in names})
    except TypeError as e:
        raise ValueError(f"{where}: {e}") from None


def _from_json(v: Any, tp: Any, where: str) -> Any:
    """``v`` (JSON data) as annotated type ``tp``: dataclasses and tuples rebuilt, rest as is."""
    if dataclasses.is_dataclass(tp):
        return _build(tp, v, where)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        if v is None:
            return None
        inner = [a for a in args if a is not type(None)]
        return _from_json(v, inner[0], where) if len(inner) == 1 else v
    if origin is tuple:
        if not isinstance(v, (list, tuple)):
            raise ValueError(f"{where} must be a list, got {v!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_json(x, args[0], f"{where}[{i}]") for i, x in enumerate(v))
        if len(v) != len(args):
            raise ValueError(f"{where} must have {len(args)} values, got {v!r}")
        return tuple(_from_json(x, a, f"{where}[{i}]") for i, (x, a) in enumerate(zip(v, args)))
    return v


def task_differences(a: TaskConfig, b: TaskConfig) -> list[str]:
    """``'field: a-value != b-value'`` for every leaf field (dotted path, e.g.
    ``params.travel`` or ``cameras[0].pos``) where tasks ``a`` and ``b`` differ."""
    return data_differences(task_to_dict(a), task_to_dict(b))


def data_differences(a: Any, b: Any) -> list[str]:
    """:func:`task_differences` of two JSON data trees (e.g. stored and rebuilt tasks)."""
    fa, fb = _flatten(_jsonable(a)), _flatten(_jsonable(b))
    return [
        f"{k}: {fa.get(k, '<absent>')!r} != {fb.get(k, '<absent>')!r}"
        for k in sorted(set(fa) | set(fb))
        if fa.get(k, "<absent>") != fb.get(k, "<absent>")
    ]


def _flatten(v: Any, prefix: str = "") -> dict[str, Any]:
    """Leaves of JSON data by path: dicts by ``.key``, lists of dicts by ``[i]``."""
    if isinstance(v, dict):
        out: dict[str, Any] = {}
        for k, x in v.items():
            out.update(_flatten(x, f"{prefix}.{k}" if prefix else k))
        return out
    if isinstance(v, list) and any(isinstance(x, dict) for x in v):
        out = {}
        for i, x in enumerate(v):
            out.update(_flatten(x, f"{prefix}[{i}]"))
        return out
    return {prefix: v}
