"""One writer for benchmark and evaluation result files (CSV + strict JSON).

Every script under ``benchmarks/`` writes its table through these two functions, so all
result files follow the same rules:

* JSON is strict (RFC 8259): a non-finite float (a skipped or failed measurement, NaN or
  +-inf) is written as ``null``, never as the bare ``NaN``/``Infinity`` tokens Python's
  ``json`` emits by default and strict parsers (``jq``, browsers, pandas' C parser) reject.
  The same rule applies inside nested dicts, lists and tuples.
* CSV keeps Python's float text (``nan`` stays ``nan``) so spreadsheets see a missing value
  in the column and the row count matches the JSON's.
* Both files are written atomically (temporary file + rename), so a run killed mid-write
  leaves the previous table, not a truncated one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pathlib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by ``None`` (recursively).

    Dicts keep their keys; lists and tuples become lists; anything else is returned as is
    (``json.dumps`` will still reject objects it cannot serialise).
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def _atomic_write(path: pathlib.Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # same folder: os.replace is atomic
    try:
        with open(tmp, "w", newline="") as f:  # normal permissions (umask)
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: str | os.PathLike, obj: Any, indent: int = 2) -> pathlib.Path:
    """Write ``obj`` as strict JSON (non-finite floats -> ``null``); returns the path."""
    path = pathlib.Path(path)
    _atomic_write(path, json.dumps(json_safe(obj), indent=indent, allow_nan=False) + "\n")
    return path


def write_csv(
    path: str | os.PathLike, rows: Sequence[Mapping[str, Any]], fields: Iterable[str] | None = None
) -> pathlib.Path:
    """Write ``rows`` as CSV with header ``fields`` (default: the first row's keys).

    A row missing a field gets an empty cell; a key not in ``fields`` is an error unless
    ``fields`` was given explicitly, in which case extra keys are left out of the CSV (the
    JSON written beside it keeps them).
    """
    path = pathlib.Path(path)
    if not rows:
        raise ValueError(f"no rows to write to {path}")
    explicit = fields is not None
    fields = list(fields) if explicit else list(rows[0])
    buf = io.StringIO()
    w = csv.DictWriter(
        buf, fieldnames=fields, restval="", extrasaction="ignore" if explicit else "raise"
    )
    w.writeheader()
    w.writerows(rows)
    _atomic_write(path, buf.getvalue())
    return path
