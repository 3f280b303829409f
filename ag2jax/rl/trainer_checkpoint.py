"""Checkpoints of :class:`ag2jax.rl.trainer.TrainState`: one msgpack file (flax serialization)
with every field but the env state: normaliser, policy and value params, the optimiser state
(Adam's moments and step count), the PRNG key and the env-step count; stacked (multi-run)
states too. A restored state continues with the same Adam moments and the same keys.

The env state is not saved: :func:`restore` keeps the template's (freshly reset) envs. The
proxy env's reset is deterministic and ``AutoResetTrainingWrapper`` restarts every episode from
that start state, so when an epoch ends on an episode boundary (steps per env per epoch a
multiple of the episode length; the 'cpu' profile's 300 = 4 x 75) the resumed run is
bit-identical to an uninterrupted one; otherwise the unfinished episodes restart.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env
from flax import serialization

from ag2jax.config import PPOConfig
from ag2jax.rl import trainer

FORMAT = "ag2jax.trainer/1"
_FIELDS = ("normalizer_params", "params", "optimizer_state", "key", "env_steps")


def save(
    path: str | pathlib.Path,
    state: trainer.TrainState,
    cfg: PPOConfig | None = None,
    metrics: dict[str, float] | None = None,
) -> None:
    """Writes ``state`` (all but ``env_state``) to ``path`` atomically (a temporary file, then
    a rename). ``cfg`` and the epoch's ``metrics`` are stored alongside (``read_meta``)."""
    path = pathlib.Path(path)
    meta: dict[str, Any] = {"format": FORMAT, "env_steps": _env_steps(state.env_steps)}
    if cfg is not None:
        meta["ppo"] = {k: getattr(cfg, k) for k in cfg.__dataclass_fields__}
    if metrics is not None:
        meta["metrics"] = {k: float(v) for k, v in metrics.items()}
    blob = {
        "meta": json.dumps(meta),
        "state": {f: serialization.to_state_dict(getattr(state, f)) for f in _FIELDS},
    }
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(serialization.msgpack_serialize(jax.device_get(blob)))
    os.replace(tmp, path)


def read_meta(path: str | pathlib.Path) -> dict[str, Any]:
    """The checkpoint's ``meta`` entry: ``format``, ``env_steps`` (per run), ``ppo`` and
    ``metrics`` (when saved with them)."""
    return json.loads(_read(path)["meta"])


def restore(path: str | pathlib.Path, template: trainer.TrainState) -> trainer.TrainState:
    """``template`` with every field but ``env_state`` read from ``path``.

    ``template`` is a state of the same config (and run count), e.g. ``trainer.init``'s; a
    ValueError names the first leaf whose shape or dtype differs (another network size,
    another number of runs).
    """
    stored = _read(path)["state"]
    fields = {}
    for f in _FIELDS:
        target = getattr(template, f)
        try:
            value = serialization.from_state_dict(target, stored[f])
        except (KeyError, ValueError, TypeError) as e:
            raise ValueError(f"checkpoint {path}: {f} does not match this config ({e})") from e
        _check_like(path, f, target, value)
        fields[f] = jax.tree.map(jnp.asarray, value)
    return template.replace(**fields)


def resume(path: str | pathlib.Path, env: Env, cfg: PPOConfig, seed: int = 0) -> trainer.TrainState:
    """A single-run state restored from ``path`` with freshly reset envs (``init``'s for
    ``seed``; the proxy env's reset ignores the key)."""
    return restore(path, trainer.init(env, cfg, seed))


# ------------------------------------------------------------------------------ helpers
def _read(path: str | pathlib.Path) -> dict[str, Any]:
    blob = serialization.msgpack_restore(pathlib.Path(path).read_bytes())
    if not isinstance(blob, dict) or json.loads(blob.get("meta", "{}")).get("format") != FORMAT:
        raise ValueError(f"{path} is not an {FORMAT} checkpoint")
    return blob


def _check_like(path, field: str, target: Any, value: Any) -> None:
    t_leaves = jax.tree_util.tree_leaves_with_path(target)
    v_leaves = jax.tree.leaves(value)
    if len(t_leaves) != len(v_leaves):
        raise ValueError(
            f"checkpoint {path}: {field} has {len(v_leaves)} arrays, expected {len(t_leaves)}"
        )
    for (kp, t), v in zip(t_leaves, v_leaves, strict=True):
        t, v = np.asarray(t), np.asarray(v)
        if t.shape != v.shape or t.dtype != v.dtype:
            raise ValueError(
                f"checkpoint {path}: {field}{jax.tree_util.keystr(kp)} is {v.dtype}{list(v.shape)}"
                f", this config's is {t.dtype}{list(t.shape)}"
            )


def _env_steps(u: Any) -> int | list[int]:
    hi, lo = np.asarray(u.hi, np.uint64), np.asarray(u.lo, np.uint64)
    steps = (hi << np.uint64(32)) + lo
    return int(steps) if steps.ndim == 0 else [int(s) for s in steps]
