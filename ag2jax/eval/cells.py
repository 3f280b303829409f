"""Table I's persistent store: one small JSON per finished cell, never recomputed or overwritten.

A cell is one measured (row, task, camera, seed) of `ag2jax.eval.table1`: one training run
scored by its row's measure. It lives at ``<store>/<row>/<task>/<camera>-s<seed>.json`` and
records what was measured: row, task, camera, seed, env steps, success (the row's measure),
the policy's own success and the Panda's where there is one, the encoder (path, sha256 of its
weights, demo provenance), the card, the date, the run's wall time, its success-vs-steps
curve (from the run's ``metrics.csv``) and the config it measured with that config's hash.

What a cell measured is the run's :class:`~ag2jax.config.TrainConfig` with the fields that do
not change the measurement dropped (``out_dir``, ``run_name``), the whole task definition
added, and the encoder path replaced by its recipe (:func:`encoder_recipe`: architecture,
demo provenance, pretraining config; not the weights, so an encoder re-pretrained by the same
recipe on a fresh machine measures the same row). Its hash is

    h = sha256(canonical JSON of that record)[:16]

A stored cell whose hash differs from the requested one is refused in one line naming the
differing fields (:func:`check_same_config`), never mixed into the table or overwritten; the
one exception is a field the code gained after the cell was measured (absent from the stored
record) requested at its neutral value (None, false, empty), which is accepted and named.
A run that was started but not finished is remembered in ``<store>/_pending/<h>.json`` (its
run directory) so that ``--resume`` continues it from its newest checkpoint.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import hashlib
import json
import pathlib
from collections.abc import Mapping
from typing import Any

from ag2jax.io import file_sha256, read_float_csv, write_json
from ag2jax.runs import METRICS_FILE

DROPPED = ("out_dir", "run_name")  # where a run is written, not what it measures
PENDING = "_pending"


@dataclasses.dataclass(frozen=True, order=True)
class CellKey:
    """One cell of the table: a row of `ag2jax.eval.table1.ROWS` on (task, camera, seed)."""

    row: str
    task: str
    camera: str
    seed: int

    @property
    def rel(self) -> pathlib.Path:
        return pathlib.Path(self.row, self.task, f"{self.camera}-s{self.seed}.json")

    def __str__(self) -> str:
        return f"{self.row}/{self.task}/{self.camera}/s{self.seed}"


# ----------------------------------------------------------------------------- what is measured
def encoder_recipe(path: pathlib.Path | None, source: str | None) -> dict[str, Any] | None:
    """How the encoder at ``path`` was made: ``source`` (the row's encoder source), its
    architecture (``encoder_config.json``), demo provenance (``demo_families.json``) and the
    pretraining config beside it (``../pretrain_config.json``, if any); None without one."""
    from ag2jax.eval.encoders import read_provenance

    if path is None:
        return None
    path = pathlib.Path(path)
    pre = path.parent / "pretrain_config.json"
    return {
        "source": source,
        "encoder_config": json.loads((path / "encoder_config.json").read_text()).get("config"),
        "provenance": read_provenance(path),
        "pretrain": json.loads(pre.read_text()) if pre.is_file() else None,
    }


def config_record(cfg: Any, encoder_source: str | None) -> dict[str, Any]:
    """What a run of ``cfg`` (a TrainConfig) measures (module docstring)."""
    from ag2jax.tasks.config import task_to_dict

    d = {k: v for k, v in cfg.to_dict().items() if k not in DROPPED}
    d["task_definition"] = task_to_dict(cfg.task)
    d["encoder"] = encoder_recipe(cfg.encoder and pathlib.Path(cfg.encoder), encoder_source)
    return json.loads(json.dumps(d, sort_keys=True))  # plain JSON types (tuples -> lists)


def config_hash(record: Mapping[str, Any]) -> str:
    """``sha256`` of the canonical JSON of ``record``, first 16 hex digits."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_MISSING = object()


def differences(a: Any, b: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """``(key path, a's value, b's value)`` of every leaf where the nested records ``a`` and
    ``b`` differ; a key one of them lacks has the value ``_MISSING`` there."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = []
        for k in sorted(set(a) | set(b)):
            out += differences(a.get(k, _MISSING), b.get(k, _MISSING), f"{prefix}{k}.")
        return out
    return [] if a == b else [(prefix.rstrip("."), a, b)]


def _neutral(v: Any) -> bool:
    return v is None or v is False or (isinstance(v, (list, dict, str)) and not v)


def _added(a: Any, b: Any) -> bool:
    """A field one record lacks, at a neutral value (None, false, empty) in the other: one
    added to (or dropped from) the code since, left at its neutral default."""
    return (a is _MISSING and _neutral(b)) or (b is _MISSING and _neutral(a))


def check_same_config(cell: Mapping[str, Any], record: Mapping[str, Any], where: str) -> list[str]:
    """A ValueError (one line naming the fields) unless the stored ``cell`` measured
    ``record``. Same hash, or differing only in fields added to the code after the cell was
    measured and requested at their neutral value (None, false, empty): those fields are
    returned, so the caller can say they were accepted."""
    if cell["config_hash"] == config_hash(record):
        return []
    diff = differences(cell.get("config", {}), record)
    real = [d for d in diff if not _added(d[1], d[2])]
    if not real:
        return [d[0] for d in diff]
    shown = "; ".join(
        f"{k}: {'(none)' if a is _MISSING else repr(a)} -> {'(none)' if b is _MISSING else repr(b)}"
        for k, a, b in real[:3]
    )
    shown += f"; ... ({len(real)} fields)" if len(real) > 3 else ""
    raise ValueError(
        f"stored cell {where} measured config {cell['config_hash']}, not the requested "
        f"{config_hash(record)} ({shown}): use another --store, or request that config"
    )


# ----------------------------------------------------------------------------- the cell
@functools.cache
def _weights_sha256(path: str) -> str:
    weights = pathlib.Path(path) / "variables.msgpack"
    return file_sha256(weights) if weights.is_file() else ""


def run_curve(run_dir: pathlib.Path) -> list[list[float]]:
    """``[[env steps, eval success rate], ...]`` of the run's ``metrics.csv`` (the brax
    evaluation episodes of the stochastic policy after every epoch)."""
    rows = read_float_csv(pathlib.Path(run_dir) / METRICS_FILE)
    return [[int(r["step"]), round(r["success"], 4)] for r in rows]


def make_cell(
    key: CellKey,
    success: int,
    summary: Mapping[str, Any],
    record: Mapping[str, Any],
    curve: list[list[float]],
) -> dict[str, Any]:
    """The stored record of ``key``: its row's measure ``success`` of the run ``summary``
    (``summary.json`` of `ag2jax.train`), the measured config ``record``, the run's curve."""
    from ag2jax.eval.encoders import read_provenance

    enc = summary.get("encoder")
    robot = (summary.get("retarget") or {}).get("robot_success")
    return {
        **dataclasses.asdict(key),
        "suite": summary["suite"],
        "steps": int(summary["steps"]),
        "success": int(success),
        "policy_success": int(summary["success"] > 0.5),
        "robot_success": None if robot is None else int(bool(robot)),
        "success_rate": summary["success_rate"],
        "encoder": enc,
        "encoder_sha256": _weights_sha256(enc) if enc else None,
        "provenance": read_provenance(enc) if enc else None,
        "card": summary.get("device", "?"),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "wall_s": summary.get("wall_s"),
        "run_dir": summary.get("run_dir"),
        "config_hash": config_hash(record),
        "config": dict(record),
        "curve": curve,
    }


# ----------------------------------------------------------------------------- the store
class Store:
    """The cells under ``root`` (module docstring)."""

    def __init__(self, root: str | pathlib.Path):
        self.root = pathlib.Path(root)

    def path(self, key: CellKey) -> pathlib.Path:
        return self.root / key.rel

    def read(self, key: CellKey) -> dict[str, Any] | None:
        """The stored cell of ``key`` (None if not stored); a ValueError naming the file
        if it is not a cell of ``key``."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            cell = json.loads(path.read_text())
            got = CellKey(cell["row"], cell["task"], cell["camera"], int(cell["seed"]))
            cell["config_hash"], cell["success"]  # noqa: B018 (required fields)
        except (ValueError, KeyError, TypeError) as e:
            raise ValueError(f"{path}: not a Table I cell ({e})") from None
        if got != key:
            raise ValueError(f"{path}: holds the cell {got}, not {key} (moved by hand?)")
        return cell

    def write(self, key: CellKey, cell: Mapping[str, Any]) -> pathlib.Path:
        """Stores a new cell (atomically); FileExistsError if ``key`` is stored already."""
        path = self.path(key)
        if path.exists():
            raise FileExistsError(f"{path}: cell {key} is stored already; it is never rewritten")
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_json(path, dict(cell), indent=1)

    def keys(self) -> list[CellKey]:
        """Every stored cell's key (sorted)."""
        out = []
        for f in self.root.glob("*/*/*-s*.json"):
            camera, _, seed = f.stem.rpartition("-s")
            out.append(CellKey(f.parts[-3], f.parts[-2], camera, int(seed)))
        return sorted(out)

    def merge(self, other: Store) -> tuple[list[CellKey], list[CellKey], list[str]]:
        """Copies ``other``'s cells into this store (another machine's or session's store):
        ``(added, already here with the same content, conflicts)``; a key stored here with
        other content is a conflict (one line each), never overwritten. Unfinished runs of
        ``other`` are not copied (their run directories are that machine's)."""
        added, same, conflicts = [], [], []
        for key in other.keys():
            cell, have = other.read(key), self.read(key)
            if have is None:
                self.write(key, cell)
                added.append(key)
            elif have == cell:
                same.append(key)
            else:
                diff = sorted({d[0].split(".")[0] for d in differences(have, cell)})
                conflicts.append(f"{key}: stored with other content ({', '.join(diff)}); kept")
        return added, same, conflicts

    # --------------------------------------------------------------- unfinished runs
    def pending(self, h: str) -> dict[str, Any] | None:
        """The unfinished run of config hash ``h`` (``{'run_dir', 'cells'}``), if any."""
        path = self.root / PENDING / f"{h}.json"
        return json.loads(path.read_text()) if path.is_file() else None

    def all_pending(self) -> list[str]:
        """The config hashes of every unfinished run."""
        return sorted(p.stem for p in (self.root / PENDING).glob("*.json"))

    def set_pending(self, h: str, run_dir: pathlib.Path, keys: list[CellKey]) -> None:
        (self.root / PENDING).mkdir(parents=True, exist_ok=True)
        record = {"run_dir": str(run_dir), "cells": [str(k) for k in keys]}
        write_json(self.root / PENDING / f"{h}.json", record)

    def clear_pending(self, h: str, keys: list[CellKey]) -> None:
        """Forgets the unfinished run ``h`` and any other one of the now stored ``keys`` (e.g.
        a run killed under a config the code has since changed)."""
        (self.root / PENDING / f"{h}.json").unlink(missing_ok=True)
        names = {str(k) for k in keys}
        for other in self.all_pending():
            if names & set((self.pending(other) or {}).get("cells", ())):
                (self.root / PENDING / f"{other}.json").unlink(missing_ok=True)
