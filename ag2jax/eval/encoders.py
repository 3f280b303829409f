"""Which demo families an encoder saw, and, per evaluated task, an encoder that never saw the
task's family (the paper's premise: the representation is learned on other scenes).

An encoder made by the chain (``ag2jax.pipeline.pretrain_encoder``) records its demo set and
families in ``<encoder>/demo_families.json`` (``PROVENANCE``). For a task of family F and an
encoder that saw the families E, the row label ``demos`` is

    'out-of-domain'     E holds no evaluated family
    'leave-family-out'  F not in E, but other evaluated families are
    'in-domain'         F in E (an ablation: the encoder saw the evaluated scene's family)
    'unknown'           no provenance file (e.g. a user's own encoder)

Tables pick an encoder per task from a path template that may hold ``{family}``
(``.../pretrain-gpu-in-domain-without-{family}/encoder``) and refuse, in one line, an
encoder that saw the task's family or whose provenance is unknown, unless the caller allows
it (then the rows say 'in-domain' / 'unknown').
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Iterable

PROVENANCE = "demo_families.json"
CHECKED = ("out-of-domain", "leave-family-out")  # labels a leave-family-out table accepts


def write_provenance(
    encoder_dir: str | pathlib.Path, demo_set: str, families: Iterable[str], **extra: str
) -> None:
    """Records the demo set and families an encoder was pretrained on (``extra``: e.g. the
    source folder of a user's videos, whose families are none of ours); a demo set the chain
    generates (``DEMO_SETS``) also records the generator's ``DEMO_VERSION``, the version of
    the demos the chain pretrains on (it refuses a demo folder of another)."""
    from ag2jax.data.demo_scenes import DEMO_SETS, DEMO_VERSION
    from ag2jax.io import atomic_write_text

    d = {"demo_set": demo_set, "families": sorted(families), **extra}
    if demo_set in DEMO_SETS:
        d["demo_version"] = DEMO_VERSION
    atomic_write_text(pathlib.Path(encoder_dir) / PROVENANCE, json.dumps(d, indent=1) + "\n")


def read_provenance(encoder_dir: str | pathlib.Path) -> dict | None:
    """``<encoder_dir>/demo_families.json`` (demo set, families); None without one."""
    path = pathlib.Path(encoder_dir) / PROVENANCE
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        tuple(record["families"])
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a demo-family record ({e})") from None
    return record


def seen_families(encoder_dir: str | pathlib.Path) -> tuple[str, ...] | None:
    """The demo families ``encoder_dir`` was pretrained on; None without a provenance file."""
    record = read_provenance(encoder_dir)
    return None if record is None else tuple(record["families"])


def check_default_encoder(path: pathlib.Path, profile: str) -> None:
    """A ValueError unless the default encoder at ``path`` records the default (out-of-domain)
    demo set of today's generator (``DEMO_VERSION``): a folder pretrained before demo sets
    holds the in-domain encoder, one before the version's last change other demos."""
    from ag2jax.data.demo_scenes import DEFAULT_DEMO_SET, DEMO_VERSION

    record = read_provenance(path) or {}
    got, version = record.get("demo_set"), record.get("demo_version", 1)
    if got == DEFAULT_DEMO_SET and version != DEMO_VERSION:
        raise ValueError(
            f"the default '{profile}' encoder {path} was pretrained on demos of generator "
            f"version {version}, not {DEMO_VERSION}: move its folder {path.parent} and its "
            f"demos aside and rerun `python -m ag2jax pretrain --profile {profile}`"
        )
    if got != DEFAULT_DEMO_SET:
        what = (
            f"has no {PROVENANCE} (made before demo sets, on the evaluated families)"
            if got is None
            else f"records demo set {got!r}"
        )
        raise ValueError(
            f"the default '{profile}' encoder {path} {what}, not {DEFAULT_DEMO_SET!r}: move "
            f"its folder {path.parent} aside (rename it with -in-domain to keep it as the "
            f"ablation) and rerun `python -m ag2jax pretrain --profile {profile}`"
        )


def evaluated_families() -> frozenset[str]:
    """The object families of the registered (evaluated) tasks."""
    from ag2jax.tasks import registry

    return frozenset(registry.get(n).family for n in registry.names())


def demos_label(family: str, seen: Iterable[str] | None) -> str:
    """The ``demos`` label of the module docstring for a task of ``family``."""
    if seen is None:
        return "unknown"
    seen = set(seen)
    if family in seen:
        return "in-domain"
    return "leave-family-out" if seen & evaluated_families() else "out-of-domain"


def task_demos(task: str, encoder_dir: str | pathlib.Path) -> str:
    """The :func:`demos_label` of ``encoder_dir`` for the registered task ``task``."""
    from ag2jax.tasks import registry

    return demos_label(registry.get(task).family, seen_families(encoder_dir))


def task_path(template: str, task: str) -> pathlib.Path:
    """``template`` with ``{family}`` replaced by ``task``'s family, as an absolute path."""
    from ag2jax.tasks import registry

    family = registry.get(task).family
    return pathlib.Path(template.replace("{family}", family)).expanduser().resolve()


def encoder_for_task(task: str, template: str, allow_seen: bool = False) -> pathlib.Path:
    """The encoder of ``template`` (``{family}`` filled with the task's family) for ``task``;
    ValueError if it saw that family or has no provenance, unless ``allow_seen``."""
    from ag2jax.tasks import registry

    family = registry.get(task).family
    path = task_path(template, task)
    label = task_demos(task, path)
    if not allow_seen and label not in CHECKED:
        why = (
            f"saw the {family!r} family of {task}"
            if label == "in-domain"
            else f"has no {PROVENANCE} (demo families unknown)"
        )
        raise ValueError(
            f"encoder {path} {why}: use an out-of-domain / leave-family-out encoder "
            f"(pretrain --exclude-families {family}) or allow it (--allow-seen-families) "
            "as a labelled ablation row"
        )
    return path


def task_specs(spec: str | None, tasks: list[str], allow_seen: bool) -> dict[str, str]:
    """Per task, the ``name=path,...`` spec of its encoders: ``{family}`` filled in, each
    checked by :func:`encoder_for_task` (a ValueError naming the encoder)."""
    items = [s.split("=", 1) for s in (spec or "").split(",") if s]
    if any(len(i) != 2 for i in items):
        raise ValueError(f"encoders must be given as name=path,..., got {spec!r}")
    return {
        t: ",".join(f"{n}={encoder_for_task(t, p, allow_seen)}" for n, p in items) for t in tasks
    }


def spec_paths(spec: str) -> dict[str, str]:
    """name -> path of a checked ``name=path,...`` spec (one of :func:`task_specs`)."""
    return dict(s.split("=", 1) for s in spec.split(",") if s)


def spec_demos(spec: str, name: str, task: str) -> str:
    """The :func:`demos_label` of encoder ``name`` of ``spec`` on ``task`` ('' for one not in
    ``spec``, e.g. the random-init baseline)."""
    paths = spec_paths(spec)
    return task_demos(task, paths[name]) if name in paths else ""  # 'random': no demos
