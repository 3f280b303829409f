"""Table I's rows, defined once: each a set of TrainConfig overrides (agent, reward,
retarget, reward_sees_agent), an encoder source and a measure; and the config of each cell.

Measures: 'policy', the trained policy's deterministic evaluation episode
(``summary['success']``), or 'robot', that episode retargeted to the Panda and replayed
(``summary['retarget']['robot_success']``). Rows with the same overrides and encoder
("Ours" and "Ours (Proxy)") measure the same run (:func:`siblings`). Encoder sources:
'default' (the profile's out-of-domain TCN encoder), 'in_domain' (TCN on demos of the
evaluated families), 'agent_aware' (TCN with the agent kept in the frames: our R3M analog,
whose reward also sees the agent, as Ag2Manip's code runs R3M), 'vip' (VIP loss on the
agent-removed demos; the reward hides the agent, as for ours), 'random' (a random-init ResNet
of the profile's architecture), None (the state-oracle reward: a privileged upper bound in
place of Eureka, which needs an LLM). Every encoder but the in-domain one must never have
seen the task's object family (`ag2jax.eval.encoders`).
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable, Mapping
from typing import Any

from ag2jax.eval.cells import CellKey
from ag2jax.eval.encoders import CHECKED

_PROXY = (("agent", "proxy"), ("reward", "shaped"), ("retarget", False))
_HIDDEN = (("reward_sees_agent", False),)
_OURS = (("agent", "proxy"), ("reward", "shaped"), ("retarget", True), *_HIDDEN)


@dataclasses.dataclass(frozen=True)
class Row:
    """One Table I row (module docstring); ``paper``: the paper's row printed beside it."""

    key: str
    label: str
    overrides: tuple[tuple[str, Any], ...]
    encoder: str | None
    measure: str = "policy"
    paper: str | None = None
    demos: tuple[str, ...] = CHECKED

    @property
    def method(self) -> str:
        from ag2jax.eval.tables import method_of

        o = dict(self.overrides)
        return method_of(o["agent"], o["reward"])


ROWS = (
    Row("ours", "Ours (Panda, retargeted)", _OURS, "default", "robot", "Ours (paper)"),
    Row("ours_proxy", "Ours (Proxy)", _OURS, "default", "policy", "Ours (Proxy) (paper)"),
    Row(
        "wo_act_repr",
        "w/o Act.Repr. (native Franka)",
        (("agent", "franka"), ("reward", "shaped"), ("retarget", False), *_HIDDEN),
        "default",
        paper="w/o Act.Repr. (paper)",
    ),
    Row(
        "wo_rew_shp",
        "w/o Rew.Shp. (similarity reward, proxy)",
        (("agent", "proxy"), ("reward", "similarity"), ("retarget", False), *_HIDDEN),
        "default",
        paper="w/o Rew.Shp. (paper)",
    ),
    Row(
        "in_domain",
        "In-domain demo encoder",
        (*_PROXY, *_HIDDEN),
        "in_domain",
        demos=("in-domain",),
    ),
    Row(
        "agent_aware",
        "Agent-aware TCN (R3M analog)",
        (*_PROXY, ("reward_sees_agent", True)),
        "agent_aware",
        paper="R3M (paper)",
    ),
    Row("vip", "VIP-loss encoder", (*_PROXY, *_HIDDEN), "vip", paper="VIP (paper)"),
    Row("random_init", "Random-init ResNet", (*_PROXY, *_HIDDEN), "random"),
    Row(
        "oracle",
        "State-oracle reward (upper bound; not Eureka)",
        (("agent", "proxy"), ("reward", "oracle"), ("retarget", False), *_HIDDEN),
        None,
        paper="Eureka (paper)",
        demos=("",),
    ),
)
ROW_KEYS = tuple(r.key for r in ROWS)
# set per row or per cell: never by --set
FIXED = frozenset(
    {k for r in ROWS for k, _ in r.overrides}
    | {"encoder", "camera", "seed", "out_dir", "run_name", "goal_image", "goal_state"}
)


def select_rows(spec: str | None) -> list[Row]:
    """The rows named in ``spec`` ('ours,vip'; None: all), in table order."""
    want = ROW_KEYS if not spec else tuple(s for s in spec.split(",") if s)
    bad = [w for w in want if w not in ROW_KEYS]
    if bad:
        raise ValueError(f"unknown row(s) {bad}; valid: {', '.join(ROW_KEYS)}")
    return [r for r in ROWS if r.key in want]


def siblings(row: Row) -> list[Row]:
    """The rows measured on the same run as ``row`` (same overrides and encoder source)."""
    return [r for r in ROWS if (r.overrides, r.encoder) == (row.overrides, row.encoder)]


def check_cell(row: Row, cell: Mapping[str, Any]) -> None:
    """A ValueError unless the stored ``cell`` measured ``row`` (its overrides and encoder
    source in the cell's config): a cell of another row never lands in this one."""
    cfg = cell.get("config", {})
    got = [(k, cfg.get(k), v) for k, v in row.overrides if cfg.get(k) != v]
    source = (cfg.get("encoder") or {}).get("source")
    if source != row.encoder:
        got.append(("encoder source", source, row.encoder))
    if got:
        k, have, want = got[0]
        raise ValueError(
            f"stored cell {cell['row']}/{cell['task']}/{cell['camera']}/s{cell['seed']} has "
            f"{k} {have!r}, not row {row.key}'s {want!r}: it is not a cell of that row"
        )


def check_sets(sets: Mapping[str, Any]) -> None:
    """A ValueError if ``--set`` touches a field that a row or a cell sets."""
    bad = sorted(set(sets) & FIXED)
    if bad:
        raise ValueError(f"--set {bad}: set by the rows / cells (choose rows with --rows)")


# ----------------------------------------------------------------------------- encoders
SOURCES = {  # source -> (pipeline variant, demo set, pretrain flags)
    "default": ("ours", "out_of_domain", ""),
    "in_domain": ("ours", "in_domain", " --demo-set in_domain"),
    "agent_aware": ("agent_aware", "out_of_domain", " --variant agent_aware"),
    "vip": ("vip", "out_of_domain", " --variant vip"),
}


def random_encoder(profile: str) -> pathlib.Path:
    """A random-init ResNet of ``profile``'s architecture (``PRNGKey(0)``, the batch-norm
    statistics as initialised) in ``<home>/random-init-<profile>/encoder``, made if missing;
    its provenance records no demo family."""
    import jax

    from ag2jax.config import check_default_architecture, demo_profile
    from ag2jax.eval.encoders import write_provenance
    from ag2jax.pipeline import ag2jax_home, has_encoder
    from ag2jax.vision.encoder_artifact import save_encoder
    from ag2jax.vision.resnet import init_encoder

    path = ag2jax_home() / f"random-init-{profile}" / "encoder"
    if has_encoder(path):
        check_default_architecture(path, profile)
    else:
        p = demo_profile(profile)
        cfg = p.encoder_config()
        save_encoder(path, init_encoder(cfg, jax.random.PRNGKey(0), p.pretrain_resolution), cfg)
        write_provenance(path, "none (random init)", [], init="PRNGKey(0)")
    return path


def source_encoder(source: str, profile: str, build: bool, log: Callable) -> pathlib.Path:
    """The encoder directory of ``source`` for ``profile``; pretrained first if missing and
    ``build``, else a ValueError naming the command that builds it."""
    from ag2jax import pipeline
    from ag2jax.config import check_default_architecture

    if source == "random":
        return random_encoder(profile)
    variant, demo_set, flags = SOURCES[source]
    path = pipeline.default_paths(profile, variant, demo_set=demo_set)["encoder"]
    if pipeline.has_encoder(path):
        check_default_architecture(path, profile)
        return path
    if not build:
        raise ValueError(
            f"no {source!r} encoder at {path}: build it with `python -m ag2jax pretrain "
            f"--profile {profile}{flags}` or pass --build-encoders"
        )
    return pipeline.pretrain_encoder(profile, log=log, variant=variant, demo_set=demo_set)


def task_encoder(row: Row, task: str, template: str) -> pathlib.Path:
    """``row``'s encoder for ``task`` from ``template`` ('{family}' filled in): one that never
    saw the task's family (``demos`` label in ``row.demos``, `ag2jax.eval.encoders`), except
    for the in-domain row, which must have seen it; else a ValueError saying what to do."""
    from ag2jax.eval.encoders import PROVENANCE, task_demos, task_path

    path = task_path(template, task)
    label = task_demos(task, path)
    if label not in row.demos:
        fix = (
            "pretrain it with the task's family left in (--demo-set in_domain)"
            if row.demos != CHECKED
            else "pretrain one without the task's family (--exclude-families)"
        )
        what = f"no {PROVENANCE}" if label == "unknown" else f"{label!r} demos"
        raise ValueError(
            f"row {row.key}: encoder {path} has {what} for {task}, the row needs "
            f"{' or '.join(row.demos)}: {fix}, or give --encoder {row.key}=PATH"
        )
    return path


def encoder_resolver(
    profile: str,
    templates: Mapping[str, str],
    build: bool = False,
    quick_dir: pathlib.Path | None = None,
    log: Callable[[str], None] = print,
) -> Callable[[Row, str], pathlib.Path | None]:
    """``(row, task) -> encoder`` (None for the oracle row): ``templates[row.key]`` if given,
    else the row's source (:func:`source_encoder`), checked per task (:func:`task_encoder`);
    with ``quick_dir`` every row gets the random ResNet18 smoke encoder there (no result)."""
    from ag2jax.eval.tables import quick_encoder

    sources: dict[str, str] = {}

    def of(row: Row, task: str) -> pathlib.Path | None:
        if row.encoder is None:
            return None
        if quick_dir is not None:
            return quick_encoder(quick_dir)
        if row.key not in templates and row.encoder not in sources:
            sources[row.encoder] = str(source_encoder(row.encoder, profile, build, log))
        return task_encoder(row, task, templates.get(row.key) or sources[row.encoder])

    return of


def config_maker(
    profile: str,
    base: Mapping[str, Any],
    runs_dir: pathlib.Path,
    encoder_of: Callable[[Row, str], pathlib.Path | None],
) -> Callable[[Row, CellKey], Any]:
    """``(row, cell) -> TrainConfig``: the profile's config of the task with ``base`` (e.g.
    ``--steps``, ``--set``), the row's overrides, the cell's camera and seed and the row's
    encoder; runs go to ``runs_dir``."""
    from ag2jax.config import load_config

    def make(row: Row, key: CellKey) -> Any:
        over = {**base, **dict(row.overrides), "camera": key.camera, "seed": key.seed}
        over["out_dir"] = str(runs_dir)
        over["run_name"] = f"{key.task}-{key.camera}-s{key.seed}-{siblings(row)[0].key}"
        enc = encoder_of(row, key.task)
        if enc is not None:
            over["encoder"] = str(enc)
        return load_config(key.task, profile, over)

    return make
