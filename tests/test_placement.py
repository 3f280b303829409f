"""Base placements of the retargeted Panda (`ag2jax.retarget.placement`)."""

from ag2jax import tasks
from ag2jax.retarget import placement as P
from ag2jax.retarget.collide import pose_contact


def test_a_base_whose_ready_pose_is_in_the_scene_is_no_placement():
    """pick_up_cube's side base (reach 0.2, drop 0.5, side 0.4) put link 1 into a table leg at
    the ready pose, and an H200 Table I replay (2026-12-24, seed 1) failed at robot step 0: it
    is no candidate, with the contact as its reason; every placement offered has a ready pose
    clear of the scene."""
    task = tasks.get("pick_up_cube")
    pl, why = P._key_poses_reachable(task, 0.2, 0.5, 0.4, 0.08, True)
    assert pl is None and "ready pose" in why and "table_leg" in why, why
    offered = list(P.reachable_placements(task, from_above=True))
    assert offered
    for pl in offered:
        m = P.scene_model(task, pl)
        assert pose_contact(m, P.ready_hand(m, task)[0]) is None, pl
