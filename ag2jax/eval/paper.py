"""The Ag2Manip paper's numbers that our tables are printed beside (not reproduced here).

Table I: success rate (%) of the trained policy, per suite (only for "Ours") and overall, over
3 seeds x 3 cameras per task. Table II: overall Spearman task-progress consistency of each
visual encoder (`ag2jax.eval.progress`). Table III: real-robot imitation successes out of 10
(`ag2jax.imitation.table`).
"""

from __future__ import annotations

SUITES = ("frankakitchen", "maniskill", "partmanip")
SUITE_TITLES = {
    "frankakitchen": "FrankaKitchen",
    "maniskill": "ManiSkill",
    "partmanip": "PartManip",
}

# Table I rows: (method, {suite: success %}, overall success %).
TABLE1 = [
    ("Ours (paper)", {"frankakitchen": 88.9, "maniskill": 65.3, "partmanip": 79.6}, 78.7),
    ("Ours (Proxy) (paper)", {}, 85.7),
    ("w/o Rew.Shp. (paper)", {}, 67.6),
    ("w/o Act.Repr. (paper)", {}, 43.5),
    ("R3M (paper)", {}, 11.1),
    ("VIP (paper)", {}, 12.0),
    ("Eureka (paper)", {}, 18.5),
]

# Table II, overall Spearman correlation of their encoders.
TABLE2_OVERALL = {
    "Ag2Manip (Ours)": 0.740,
    "ResNet50 (ImageNet)": 0.418,
    "CLIP": 0.490,
    "R3M": 0.474,
    "VIP": 0.401,
}

# Table III (real-robot few-shot imitation by AWR, 20 demonstrations per task): successes out
# of 10 per task, in the order of TABLE3_TASKS.
TABLE3_TASKS = ("PushDrawer", "CloseCabinet", "PickBag", "MoveBasket")
TABLE3 = {"Ours": (7, 8, 8, 8), "VIP": (6, 6, 2, 6), "R3M": (4, 5, 4, 3)}
