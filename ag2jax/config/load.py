"""Reading ``experiments/*.json``: a task's resolved `TrainConfig` and a profile's
`DemoProfile` (see ``ag2jax.config`` for the layout and the resolution order)."""

from __future__ import annotations

import dataclasses
import json
import pathlib
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ag2jax import tasks as tasks_lib
from ag2jax.config.train import TrainConfig, check_profile
from ag2jax.tasks.config import TaskConfig

if TYPE_CHECKING:
    from ag2jax.vision.resnet import EncoderConfig

EXPERIMENTS_DIR = pathlib.Path(__file__).resolve().parents[2] / "experiments"
DEFAULTS_FILE = "defaults.json"
_CHAIN_SECTIONS = ("demos", "pretrain")  # profile sections that are not training fields


def _merge(base: dict, upd: Mapping[str, Any]) -> dict:
    out = dict(base)
    for k, v in upd.items():
        if k.startswith("_"):
            continue
        out[k] = _merge(out.get(k, {}), v) if isinstance(v, Mapping) else v
    return out


def _read_json(path: pathlib.Path) -> dict:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None


def _read_layer(
    path: pathlib.Path, profile: str, sections: tuple[str, ...] = (), top: tuple[str, ...] = ()
) -> dict:
    """``common`` merged with ``profiles[profile]`` of one experiments file, without the
    profile's chain ``sections`` (``demos``/``pretrain``: not training fields); ``top``: other
    top-level keys the file may hold."""
    data = _read_json(path)
    valid = {"common", "profiles", *top}
    bad = sorted(k for k in set(data) - valid if not k.startswith("_"))
    if bad:
        raise ValueError(f"{path}: unknown top-level key(s) {bad}; valid: {sorted(valid)}")
    prof = {k: v for k, v in data.get("profiles", {}).get(profile, {}).items() if k not in sections}
    return _merge(data.get("common", {}), prof)


def _defaults_file(experiments_dir: str | pathlib.Path | None) -> pathlib.Path:
    path = pathlib.Path(experiments_dir or EXPERIMENTS_DIR) / DEFAULTS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"the profile defaults {path} do not exist")
    return path


def read_settings(path: str | pathlib.Path) -> dict[str, Any]:
    """The flat ``settings`` of a settings file (e.g. ``experiments/ppo_code.json``): TrainConfig /
    PPO fields applied like ``--set KEY=VALUE`` (``--set @FILE``); unknown keys fail later, in
    ``TrainConfig.replace``, with the valid ones."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"settings file {path} does not exist")
    data = _read_json(path)
    bad = sorted(k for k in data if k != "settings" and not k.startswith("_"))
    if bad or not isinstance(data.get("settings"), Mapping):
        raise ValueError(
            f"{path}: a settings file holds one mapping 'settings' (and _doc), got {bad}"
        )
    return dict(data["settings"])


def smoke_overrides(experiments_dir: str | pathlib.Path | None = None) -> dict[str, Any]:
    """The ``smoke`` section of ``defaults.json``: overrides (flat TrainConfig/PPOConfig
    fields, for :func:`load_config` on the 'cpu' profile) of benchmark ``--quick`` runs."""
    return dict(_read_json(_defaults_file(experiments_dir)).get("smoke", {}))


def load_config(
    task: str | TaskConfig,
    profile: str = "cpu",
    overrides: Mapping[str, Any] | None = None,
    experiments_dir: str | pathlib.Path | None = None,
) -> TrainConfig:
    """The resolved :class:`TrainConfig` of ``task`` for ``profile`` ('cpu' or 'gpu')."""
    check_profile(profile)
    task_cfg = tasks_lib.get(task) if isinstance(task, str) else task
    default = _defaults_file(experiments_dir)
    d = _read_layer(default, profile, _CHAIN_SECTIONS, top=("smoke",))
    task_file = default.parent / f"{task_cfg.name}.json"
    if task_file.is_file():
        d = _merge(d, _read_layer(task_file, profile))
    cfg = TrainConfig.from_dict({**d, "task": task_cfg, "profile": profile})
    return cfg.replace(**dict(overrides or {}))


@dataclasses.dataclass(frozen=True)
class DemoProfile:
    """The default encoder's data and pretraining of one profile (``demos`` + ``pretrain``
    sections of ``experiments/defaults.json``): demo ``clips`` x ``frames`` at
    ``resolution`` px, then ``pretrain_steps`` updates of a ResNet-``encoder_depth`` (stem
    width ``encoder_width``) -> ``embed_dim`` on ``batch_clips`` clips at
    ``pretrain_resolution`` px in ``dtype``."""

    clips: int
    frames: int
    resolution: int
    encoder_depth: int
    pretrain_resolution: int
    pretrain_steps: int
    batch_clips: int
    embed_dim: int
    dtype: str
    encoder_width: int = 64

    def encoder_config(self) -> EncoderConfig:
        """The default encoder's ``EncoderConfig``."""
        from ag2jax.vision.resnet import EncoderConfig

        return EncoderConfig(
            depth=self.encoder_depth,
            embed_dim=self.embed_dim,
            dtype=self.dtype,
            width=self.encoder_width,
        )


# experiments/defaults.json key -> DemoProfile field, per section
_DEMO_KEYS = {
    "demos": {"clips": "clips", "frames": "frames", "resolution": "resolution"},
    "pretrain": {
        "encoder_depth": "encoder_depth",
        "encoder_width": "encoder_width",
        "resolution": "pretrain_resolution",
        "steps": "pretrain_steps",
        "batch_clips": "batch_clips",
        "embed_dim": "embed_dim",
        "dtype": "dtype",
    },
}


def demo_profile(
    profile: str, experiments_dir: str | pathlib.Path | None = None, **overrides: Any
) -> DemoProfile:
    """The :class:`DemoProfile` of ``profile``; ``overrides`` (DemoProfile fields) that are
    not None replace its values."""
    check_profile(profile)
    path = _defaults_file(experiments_dir)
    prof = _read_json(path).get("profiles", {}).get(profile, {})
    values = {}
    for section, keys in _DEMO_KEYS.items():
        sec = prof.get(section, {})
        bad = sorted(set(sec) - set(keys))
        if bad:
            raise ValueError(
                f"{path}: profiles.{profile}.{section}: unknown key(s) {bad}; valid: {sorted(keys)}"
            )
        values.update({keys[k]: v for k, v in sec.items()})
    required = {f.name for f in dataclasses.fields(DemoProfile) if f.default is dataclasses.MISSING}
    missing = sorted(required - set(values))
    if missing:
        raise ValueError(f"{path}: profiles.{profile} lacks demos/pretrain value(s) {missing}")
    return dataclasses.replace(
        DemoProfile(**values), **{k: v for k, v in overrides.items() if v is not None}
    )


def check_default_architecture(encoder_dir: pathlib.Path, profile: str) -> None:
    """ValueError (one line) if the encoder at ``encoder_dir`` is not the architecture the
    profile's default encoder has now (e.g. one built before the profile changed): it is
    never used or replaced silently."""
    from ag2jax.vision.encoder_artifact import read_encoder_config

    have, want = read_encoder_config(encoder_dir), demo_profile(profile).encoder_config()
    if have != want:
        raise ValueError(
            f"the default '{profile}' encoder at {encoder_dir} is {have}, but the profile's "
            f"default encoder is now {want}: move that directory away to rebuild it, or pass "
            f"--encoder {encoder_dir} to keep using it"
        )
