"""The scene families of the tasks added after the first ten: the real FrankaKitchen
(:mod:`ag2jax.scenes.kitchen`), the ManiSkill / PartManip scenes
(:mod:`ag2jax.scenes.maniskill_objects`, :mod:`ag2jax.scenes.partmanip_objects`) and a
user's own MJCF (``mjcf``, :mod:`ag2jax.scenes.user_scene`), registered in
:data:`ag2jax.scenes.objects.FAMILIES`."""

from __future__ import annotations

from collections.abc import Callable

import mujoco

from ag2jax.scenes import kitchen, maniskill_objects, partmanip_objects, user_scene

FAMILIES: dict[str, tuple[type, Callable[[mujoco.MjSpec, object], None]]] = {
    "kitchen": (kitchen.KitchenParams, kitchen.build_kitchen),
    **maniskill_objects.FAMILIES,
    **partmanip_objects.FAMILIES,
    "mjcf": (user_scene.MjcfParams, user_scene.build_mjcf),
}
