"""Per-family rules of the held-out variants (:mod:`ag2jax.tasks.variants`): which params
fields are sizes, which one places the scene, and which follow them so the scene stays valid.

Independent draws, in this order: every component of each field of ``SIZE_FIELDS[family]``
times ``U(0.85, 1.15)`` (field order; a field listed in ``SHARED_SCALE`` draws one factor for
some of its components), then the placement field ``POSITION_FIELDS[family]`` plus
``U(-0.03, 0.03)`` m per axis; then the fields of ``DEPENDENT[family]`` (and, where said, the
placement's z) are derived, never drawn. x_0 is the task's value, x the variant's:

- drawer, door, slide_cabinet: carcass, panel and handle half-extents; ``center``.
- switch: ``lever_half``; ``plate``.
- button (the dishwasher carcass with a button): ``body_half``, ``button_half``;
  ``body_center``, its z = its half height (it keeps standing on the floor).
- cube: ``cube_half``, ``table_half``; ``table_center``, its z such that the table top stays
  under the cube's bottom (the cube starts at the task's ``init``).
- dishwasher: ``body_half``, ``panel``, ``strip_h``, ``handle_half``; ``body_center``, its z
  = its half height (on the floor; the door's hinge stays on its bottom edge).
- pot: ``radius``, ``half_h``, ``knob_half``; ``pot_pos`` (all three axes: the table under
  the pot, which stands on the floor, is sized from the pot's bottom by the builder).
- faucet: ``column_radius``, ``column_half_h``, ``spout_length``, ``lever_half``; ``root``
  (the counter follows the column's foot in the builder).
- stack_cube: ``cube_half`` (both cubes), ``table_half``; ``table_center``, its z such that
  the table top stays under both cubes' bottoms (the moved cube starts at ``init``, the base
  cube stays at ``base_pos``: the goal on top of it is unchanged; gravity is off).
- clutter: ``mug_radius``, ``mug_half_h``, ``table_half``; ``table_center``, its z such
  that the table top stays under the mug's bottom (the mug starts at ``init``); the five
  other objects (sizes fixed in the builder) move by the table's dz (they keep standing on
  it) and the fork, the one object next to the mug, moves by -(r - r_0) in x (its gap to the
  mug's collider kept, so the start has no penetration).
- peg: ``peg_half`` (its length, and one factor for its square cross-section, components 1
  and 2), ``box_half`` (components 0 and 1 drawn; 2 derived); the box moves along the hole's
  axis a = (cos yaw, sin yaw, 0) (the box's local x), the one direction that keeps the
  task's goal (unchanged) in the hole, towards the peg: ``box_pos`` - t a, t ~ U(0, 0.03),
  its z kept (the goal's height). Away from the peg the goal would end up to 3 cm from the
  hole's mouth (the peg's tip 3.3 cm in, not 8.7 cm), where the expert's peg, slow near its
  goal, meets the mouth with up to 1 cm of lateral error: with t ~ U(-0.03, 0.03) the
  expert's peg missed the hole in 2 of 15 seeds (1 of them also the band); towards the
  peg it ends in the hole in 29 of 30 seeds and within the band in all 30.
  Derived: ``hole_half`` = hole_half_0 + (peg_yz - peg_yz_0) (the 1 cm clearance kept: the
  goal sits 7 mm off the hole's axis, so a clearance scaled down by 0.85 would leave the peg
  1 mm of play), ``table_center`` z so the table top stays under the peg's bottom (the peg
  starts at ``init``), ``box_half[2]`` = box z - table top (the box stands on the table with
  its hole at the goal's height; a factor in [0.97, 1.03]).
- kitchen (gymnasium-robotics' mesh MJCF): no size is scaled (its meshes, colliders, joint
  anchors and handle positions would all have to follow one factor; its slide travel would
  then no longer match the success band); the placement is ``offset``, the whole kitchen's
  shift, in x and y only (z 0: the kettle tasks' start, the task's ``init``, stays on the
  oven top; the other parts' proxy start and workspace, unchanged, still reach the handle).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ag2jax.scenes import builder as B
from ag2jax.scenes import kitchen

SIZE_SCALE = (0.85, 1.15)  # factor on every size component
SHIFT_M = 0.03  # object placement, +- per axis

SIZE_FIELDS: dict[str, tuple[str, ...]] = {
    "drawer": ("half", "panel", "handle_half"),
    "door": ("half", "panel", "handle_half"),
    "slide_cabinet": ("half", "panel", "handle_half"),
    "switch": ("lever_half",),
    "cube": ("cube_half", "table_half"),
    "button": ("body_half", "button_half"),
    "dishwasher": ("body_half", "panel", "strip_h", "handle_half"),
    "pot": ("radius", "half_h", "knob_half"),
    "faucet": ("column_radius", "column_half_h", "spout_length", "lever_half"),
    "stack_cube": ("cube_half", "table_half"),
    "clutter": ("mug_radius", "mug_half_h", "table_half"),
    "peg": ("peg_half", "box_half"),
    "kitchen": (),
}
POSITION_FIELDS: dict[str, str] = {
    "drawer": "center",
    "door": "center",
    "slide_cabinet": "center",
    "switch": "plate",
    "cube": "table_center",
    "button": "body_center",
    "dishwasher": "body_center",
    "pot": "pot_pos",
    "faucet": "root",
    "stack_cube": "table_center",
    "clutter": "table_center",
    "peg": "box_pos",
    "kitchen": "offset",
}
# field -> factor index per component (equal indices share one draw)
SHARED_SCALE: dict[tuple[str, str], tuple[int, ...]] = {("peg", "peg_half"): (0, 1, 1)}
# fields derived from the drawn ones (module docstring)
DEPENDENT: dict[str, tuple[str, ...]] = {
    "clutter": ("apple_pos", "fork_pos", "plate_pos", "sugar_pos", "can_pos"),
    "peg": ("hole_half", "table_center"),
}
_CLUTTER_OTHERS = DEPENDENT["clutter"]


def base_colors(family: str) -> dict[str, tuple[float, float, float, float]]:
    """The materials a variant of ``family`` re-tints and their task colours: the palette
    but the agent's (``builder.PALETTE``, in its order), the kitchen's own after it."""
    out = {m: rgba for m, rgba in B.PALETTE.items() if m != "agent"}
    return out | kitchen.kitchen_materials() if family == "kitchen" else out


def as_floats(v: np.ndarray) -> tuple[float, ...]:
    """``v`` as a tuple of Python floats (the params' field type)."""
    return tuple(float(x) for x in v)


def _scaled(family: str, field: str, v: object, rng: np.random.Generator) -> object:
    shared = SHARED_SCALE.get((family, field))
    if shared is None:
        scale = rng.uniform(*SIZE_SCALE, size=np.shape(v))
    else:
        scale = rng.uniform(*SIZE_SCALE, size=max(shared) + 1)[list(shared)]
    return float(v * scale) if np.ndim(v) == 0 else as_floats(np.asarray(v) * scale)


def perturb_params(family: str, p: object, rng: np.random.Generator) -> object:
    """``p`` (the task's params) with sizes scaled, the scene placed anew and the dependent
    fields derived (module docstring)."""
    new: dict[str, object] = {}
    for f in SIZE_FIELDS[family]:
        if (family, f) == ("peg", "box_half"):  # components 0, 1 drawn; 2 derived below
            new[f] = (*_scaled(family, f, np.asarray(p.box_half[:2]), rng), p.box_half[2])
        else:
            new[f] = _scaled(family, f, getattr(p, f), rng)
    pos_field = POSITION_FIELDS[family]
    pos = np.asarray(getattr(p, pos_field), dtype=np.float64)
    if family == "peg":  # along the hole's axis, towards the peg, only
        pos = pos - rng.uniform(0.0, SHIFT_M) * np.array([np.cos(p.yaw), np.sin(p.yaw), 0.0])
    else:
        pos = pos + rng.uniform(-SHIFT_M, SHIFT_M, size=3)
    if family in ("button", "dishwasher"):  # stands on the floor: bottom height kept
        pos[2] = p.body_center[2] - p.body_half[2] + new["body_half"][2]
    elif family in ("cube", "stack_cube"):  # the table top stays under the (resized) cube
        pos[2] = p.table_center[2] + p.cube_half - new["cube_half"]
    elif family == "clutter":  # ... under the mug, the other objects on it
        pos[2] = p.table_center[2] + p.mug_half_h - new["mug_half_h"]
        dz = pos[2] - p.table_center[2]
        for f in _CLUTTER_OTHERS:
            new[f] = as_floats(np.asarray(getattr(p, f)) + (0.0, 0.0, dz))
        dx = new["mug_radius"] - p.mug_radius
        new["fork_pos"] = (new["fork_pos"][0] - dx, *new["fork_pos"][1:])
    elif family == "peg":
        pos[2] = p.box_pos[2]
        grow = new["peg_half"][2] - p.peg_half[2]
        new["hole_half"] = p.hole_half + grow
        table_z = p.table_center[2] - grow  # its top under the peg's bottom
        new["table_center"] = (*p.table_center[:2], table_z)
        new["box_half"] = (*new["box_half"][:2], pos[2] - (table_z + 0.01))
    elif family == "kitchen":  # x, y only (module docstring)
        pos[2] = p.offset[2]
    new[pos_field] = as_floats(pos)
    return dataclasses.replace(p, **new)
