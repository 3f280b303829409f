"""The encoder artifact: a directory ``variables.msgpack`` + ``encoder_config.json``.

``encoder_config.json`` holds ``{"format": "ag2jax-encoder-v1", "config": EncoderConfig}``;
``variables.msgpack`` the ``{'params', 'batch_stats'}`` tree (flax msgpack).  Writes are atomic
(a temporary sibling directory renamed into place) and loads check the tree against ``config``.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import tempfile
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from ag2jax.io import write_json
from ag2jax.vision.resnet import EncoderConfig, Variables, build_encoder

_WEIGHTS_FILE = "variables.msgpack"
_CONFIG_FILE = "encoder_config.json"
_FORMAT = "ag2jax-encoder-v1"


def _is_encoder_dir(path: pathlib.Path) -> bool:
    return path.is_dir() and (path / _CONFIG_FILE).is_file()


def save_encoder(
    path: str | os.PathLike,
    variables: Mapping[str, Any],
    cfg: EncoderConfig,
    overwrite: bool = False,
) -> pathlib.Path:
    """Write the encoder artifact: directory ``path`` with ``variables.msgpack`` +
    ``encoder_config.json``.

    Refuses (``FileExistsError``) when ``path`` exists unless ``overwrite=True``; even then only a
    previous encoder artifact is replaced, never an unrelated file or directory.  The write goes to
    a temporary sibling directory that is renamed into place, so a crash leaves no partial artifact.
    """
    path = pathlib.Path(path)
    if path.exists():
        if not overwrite:
            raise FileExistsError(
                f"encoder artifact {path} already exists; pass overwrite=True to replace it"
            )
        if not _is_encoder_dir(path):
            raise FileExistsError(
                f"{path} exists and is not an ag2jax encoder artifact; refusing to overwrite it"
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {"params": variables["params"], "batch_stats": variables["batch_stats"]}
    state = jax.tree.map(lambda a: np.asarray(jax.device_get(a)), state)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
    try:
        (tmp / _WEIGHTS_FILE).write_bytes(
            serialization.msgpack_serialize(serialization.to_state_dict(state))
        )
        meta = {"format": _FORMAT, "config": cfg.to_dict()}
        write_json(tmp / _CONFIG_FILE, meta)
        # move the old artifact aside first so one complete artifact always exists
        if path.exists():
            old = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
            path.rename(old / path.name)
            tmp.rename(path)
            shutil.rmtree(old)
        else:
            tmp.rename(path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def read_encoder_config(path: str | os.PathLike) -> EncoderConfig:
    """The :class:`EncoderConfig` of the artifact at ``path`` (its weights are not read)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"no encoder artifact at {path} (expected a directory written by save_encoder)"
        )
    if not _is_encoder_dir(path) or not (path / _WEIGHTS_FILE).is_file():
        raise FileNotFoundError(
            f"{path} is not an encoder artifact: expected {_CONFIG_FILE} and {_WEIGHTS_FILE} inside"
        )
    try:
        meta = json.loads((path / _CONFIG_FILE).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(
            f"{path / _CONFIG_FILE}: not valid JSON ({e}); the artifact is broken"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        meta = meta if isinstance(meta, dict) else {}
        raise ValueError(
            f"{path / _CONFIG_FILE}: unknown format {meta.get('format')!r}, expected {_FORMAT!r}"
        )
    try:
        return EncoderConfig.from_dict(meta["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path / _CONFIG_FILE}: no valid encoder config ({e})") from None


def load_encoder(path: str | os.PathLike) -> tuple[Variables, EncoderConfig]:
    """Read an artifact written by :func:`save_encoder`; returns ``(variables, cfg)``.

    The restored tree is checked against the structure and shapes implied by ``cfg``.
    """
    path = pathlib.Path(path)
    cfg = read_encoder_config(path)
    try:
        restored = serialization.msgpack_restore((path / _WEIGHTS_FILE).read_bytes())
    except Exception as e:  # msgpack raises its own types (e.g. "incomplete input")
        raise ValueError(
            f"{path / _WEIGHTS_FILE}: unreadable weights ({type(e).__name__}: {e}); the file "
            "is truncated or corrupt"
        ) from None
    dummy = jax.ShapeDtypeStruct((1, 32, 32, 3), jnp.uint8)
    expected = jax.eval_shape(lambda x: build_encoder(cfg).init(jax.random.PRNGKey(0), x), dummy)
    expected = {"params": expected["params"], "batch_stats": expected["batch_stats"]}
    exp_struct = jax.tree.structure(expected)
    if jax.tree.structure(restored) != exp_struct:
        raise ValueError(f"{path / _WEIGHTS_FILE}: variable tree does not match a {cfg} encoder")
    for got, want in zip(jax.tree.leaves(restored), jax.tree.leaves(expected)):
        if tuple(got.shape) != tuple(want.shape):
            raise ValueError(
                f"{path / _WEIGHTS_FILE}: array of shape {got.shape} where {cfg} needs {want.shape}"
            )
    variables = jax.device_put(restored)  # one transfer, no per-shape copy program
    return {"params": variables["params"], "batch_stats": variables["batch_stats"]}, cfg
