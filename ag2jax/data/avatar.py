"""A non-robot demonstrator: a capsule hand-and-arm avatar added to a task scene.

Structure (hand frame H: origin at the wrist, ``z_H`` along the fingers, ``x_H`` across the
knuckles, ``y_H`` the palm normal; fingers curl towards ``+y_H``):

- mocap body ``avatar`` (pose = ``mocap_pos``/``mocap_quat``): sleeve + forearm capsules along
  ``-z_H``, a palm box;
- four fingers, each two phalanges (hinges about ``x_H``), and a thumb (hinge about ``z_H``);
  every hinge is driven by one scalar *curl* c: finger joints at c, the thumb at 0.6 c.

All avatar geoms are in ``AVATAR_GROUP`` (1: rendered, unlike the hidden proxy in group 5),
never collide, and use the materials ``skin`` and ``sleeve``. Poses are computed, not
simulated: :func:`hand_quat` builds the hand rotation from a pointing direction and a
knuckle direction (Gram-Schmidt), :func:`wrist_from_grip` places the wrist so that the grip
point ``g_H`` (where a handle sits inside the curled fingers) lands on a world point p:

    R = [x_H y_H z_H],   wrist = p - R g_H.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from ag2jax.scenes import builder as B

AVATAR_GROUP = 1
AVATAR_BODY = "avatar"
SKIN_RGBA = (0.88, 0.66, 0.53, 1.0)
SLEEVE_RGBA = (0.20, 0.30, 0.55, 1.0)
FINGER_X = (-0.03, -0.01, 0.01, 0.03)  # knuckle positions along x_H (m)


@dataclasses.dataclass(frozen=True)
class AvatarGeometry:
    """Sizes of the avatar (m); ``scale`` multiplies all of them."""

    scale: float = 1.0
    forearm_len: float = 0.26
    forearm_r: float = 0.032
    sleeve_len: float = 0.34
    sleeve_r: float = 0.044
    palm_half: tuple[float, float, float] = (0.043, 0.014, 0.048)
    finger_r: float = 0.0105
    phalanx: tuple[float, float] = (0.045, 0.035)

    def grip_point(self, style: str) -> np.ndarray:
        """g_H: inside the curled fingers ('wrap') or just past the straight fingertips ('poke')."""
        s = self.scale
        z_base = 2 * self.palm_half[2]
        if style == "wrap":
            return np.array([0.0, 0.035, z_base + 0.025]) * s
        if style == "poke":
            return np.array([0.0, 0.0, z_base + sum(self.phalanx) + self.finger_r]) * s
        raise ValueError(f"unknown grip style {style!r}; valid: 'wrap', 'poke'")


def add_avatar(spec: mujoco.MjSpec, geo: AvatarGeometry = AvatarGeometry()) -> list[str]:
    """Adds the avatar (mocap body + finger bodies) to ``spec``; returns its joint names in
    qpos order (all hinges; set them with :func:`curl_qpos`)."""
    for name, rgba in (("skin", SKIN_RGBA), ("sleeve", SLEEVE_RGBA)):
        B.set_material(spec, name, rgba)
    s = geo.scale
    g = dict(group=AVATAR_GROUP)
    root = spec.worldbody.add_body(name=AVATAR_BODY, pos=[0, 0, 3.0], mocap=True)
    B.capsule(
        root,
        "avatar_forearm",
        (0, 0, -0.01 * s),
        (0, 0, -geo.forearm_len * s),
        geo.forearm_r * s,
        "skin",
        **g,
    )
    z0 = -0.6 * geo.forearm_len * s
    B.capsule(
        root,
        "avatar_sleeve",
        (0, 0, z0),
        (0, 0, z0 - geo.sleeve_len * s),
        geo.sleeve_r * s,
        "sleeve",
        **g,
    )
    ph = tuple(h * s for h in geo.palm_half)
    B.box(root, "avatar_palm", (0, 0, ph[2]), ph, "skin", **g)
    joints: list[str] = []
    r = geo.finger_r * s
    l1, l2 = (length * s for length in geo.phalanx)
    for i, x in enumerate(FINGER_X):
        # the outer fingers are a little shorter
        k = 0.85 if i in (0, 3) else 1.0
        f1 = root.add_body(name=f"avatar_f{i}a", pos=[x * s, 0, 2 * ph[2]])
        f1.add_joint(name=f"avatar_f{i}a", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[-1, 0, 0])
        B.capsule(f1, f"avatar_f{i}a", (0, 0, 0), (0, 0, k * l1), r, "skin", **g)
        f2 = f1.add_body(name=f"avatar_f{i}b", pos=[0, 0, k * l1])
        f2.add_joint(name=f"avatar_f{i}b", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[-1, 0, 0])
        B.capsule(f2, f"avatar_f{i}b", (0, 0, 0), (0, 0, k * l2), 0.9 * r, "skin", **g)
        joints += [f"avatar_f{i}a", f"avatar_f{i}b"]
    th = root.add_body(name="avatar_thumb", pos=[ph[0], 0.4 * ph[1], 0.6 * ph[2]])
    th.add_joint(name="avatar_thumb", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    B.capsule(th, "avatar_thumb", (0, 0, 0), (0.025 * s, 0.03 * s, 0.045 * s), 1.1 * r, "skin", **g)
    joints.append("avatar_thumb")
    return joints


def avatar_geom_ids(m: mujoco.MjModel) -> np.ndarray:
    """Ids of every geom in ``AVATAR_GROUP`` (the mask's positive class)."""
    ids = np.nonzero(m.geom_group == AVATAR_GROUP)[0]
    if ids.size == 0:
        raise ValueError("model has no avatar geoms (group 1); build it with add_avatar")
    return ids.astype(np.int32)


def curl_qpos(curl: jnp.ndarray, n_joints: int) -> jnp.ndarray:
    """[..., n_joints] joint angles for curl ``c`` [...]: fingers c, the thumb 0.6 c."""
    c = jnp.asarray(curl)[..., None]
    w = jnp.concatenate([jnp.ones(n_joints - 1), jnp.array([0.6])])
    return c * w


def hand_rotation(point_dir: jnp.ndarray, knuckle_dir: jnp.ndarray) -> jnp.ndarray:
    """R = [x_H y_H z_H] with z_H = point_dir/|.| and x_H = knuckle_dir made orthogonal to it.

    Works on batches [..., 3]; if the two are (nearly) parallel a fallback axis is used.
    """
    z = point_dir / jnp.linalg.norm(point_dir, axis=-1, keepdims=True)

    def ortho(v):
        v = v - jnp.sum(v * z, -1, keepdims=True) * z
        return v, jnp.linalg.norm(v, axis=-1, keepdims=True)

    x, n = ortho(knuckle_dir)
    alt, n_alt = ortho(jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0]), z.shape))
    x = jnp.where(n > 1e-3, x / jnp.maximum(n, 1e-9), alt / jnp.maximum(n_alt, 1e-9))
    y = jnp.cross(z, x)
    return jnp.stack([x, y, z], axis=-1)


def mat_to_quat(R: jnp.ndarray) -> jnp.ndarray:
    """Rotation matrices [..., 3, 3] -> unit quaternions (w, x, y, z), branch-free.

    |q_i| from the diagonal: w = sqrt(max(0, 1 + tr))/2,
    x = sqrt(max(0, 1 + R00 - R11 - R22))/2, ...
    with signs from the off-diagonal differences (copysign), which is exact for proper rotations.
    """
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    w = 0.5 * jnp.sqrt(jnp.maximum(0.0, 1 + r00 + r11 + r22))
    x = 0.5 * jnp.sqrt(jnp.maximum(0.0, 1 + r00 - r11 - r22))
    y = 0.5 * jnp.sqrt(jnp.maximum(0.0, 1 - r00 + r11 - r22))
    z = 0.5 * jnp.sqrt(jnp.maximum(0.0, 1 - r00 - r11 + r22))
    x = jnp.copysign(x, R[..., 2, 1] - R[..., 1, 2])
    y = jnp.copysign(y, R[..., 0, 2] - R[..., 2, 0])
    z = jnp.copysign(z, R[..., 1, 0] - R[..., 0, 1])
    q = jnp.stack([w, x, y, z], -1)
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def wrist_from_grip(grip_world: jnp.ndarray, R: jnp.ndarray, grip_local: np.ndarray) -> jnp.ndarray:
    """wrist = p - R g_H (batched over leading axes)."""
    return grip_world - jnp.einsum("...ij,j->...i", R, jnp.asarray(grip_local, jnp.float32))
