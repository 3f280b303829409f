"""Every file ag2jax writes or re-reads goes through here: PNG, mp4, CSV, strict JSON, curves.

Rules shared by all writers:

* Every file is written atomically (temporary file ``.<name>.<pid>.tmp`` in the same folder,
  then ``os.replace``), so a run killed mid-write leaves the previous file, never a torn one;
  videos are the exception (OpenCV's writer streams them to their final name).
* JSON is strict (RFC 8259): a non-finite float (a skipped or failed measurement, NaN or
  +-inf) is written as ``null``, never as the bare ``NaN``/``Infinity`` tokens Python's
  ``json`` emits by default and strict parsers (``jq``, browsers, pandas' C parser) reject.
* CSV keeps Python's float text (``nan`` stays ``nan``), so a missing value stays in its
  column and the row count matches the JSON's.
* Images are RGB uint8 ``[H, W, 3]`` (or ``[H, W]`` grey) in memory; OpenCV's BGR order is
  handled here and nowhere else. A PNG/JPEG read back (:func:`read_image_rgb`) is checked
  for truncation first: OpenCV decodes a cut-short file without an error (grey rows).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pathlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

PathLike = str | os.PathLike


# ----------------------------------------------------------------------------- text files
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


def _tmp_path(path: pathlib.Path) -> pathlib.Path:
    """The temporary sibling of ``path`` (same folder: ``os.replace`` is atomic there)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def atomic_write_bytes(path: PathLike, data: bytes) -> pathlib.Path:
    """Writes ``data`` to ``path`` through a temporary file and ``os.replace``."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_path(path)
    try:
        with open(tmp, "wb") as f:  # normal permissions (umask)
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: PathLike, text: str) -> pathlib.Path:
    """Writes ``text`` (UTF-8) to ``path`` through a temporary file and ``os.replace``."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: PathLike, obj: Any, indent: int = 2) -> pathlib.Path:
    """Write ``obj`` as strict JSON (non-finite floats -> ``null``); returns the path."""
    return atomic_write_text(
        path, json.dumps(json_safe(obj), indent=indent, allow_nan=False) + "\n"
    )


def write_csv(
    path: PathLike, rows: Sequence[Mapping[str, Any]], fields: Iterable[str] | None = None
) -> pathlib.Path:
    """Write ``rows`` as CSV with header ``fields`` (default: the first row's keys).

    A row missing a field gets an empty cell; a key not in ``fields`` is an error unless
    ``fields`` was given explicitly, in which case extra keys are left out of the CSV (the
    JSON written beside it keeps them). With explicit ``fields`` an empty ``rows`` writes
    the header alone.
    """
    path = pathlib.Path(path)
    explicit = fields is not None
    if not rows and not explicit:
        raise ValueError(f"no rows to write to {path}")
    fields = list(fields) if explicit else list(rows[0])
    buf = io.StringIO()
    w = csv.DictWriter(
        buf, fieldnames=fields, restval="", extrasaction="ignore" if explicit else "raise"
    )
    w.writeheader()
    w.writerows(rows)
    return atomic_write_text(path, buf.getvalue())


def markdown_table(header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> str:
    """A GitHub markdown table: the ``header`` cells, a rule, one line per row (cells as
    ``str``)."""
    lines = ["| " + " | ".join(map(str, header)) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(map(str, r)) + " |" for r in rows])


def read_float_csv(
    path: PathLike, upto_step: float | None = None, warn: Callable[[str], None] | None = None
) -> list[dict[str, float]]:
    """Rows of a numeric CSV (every cell a float), optionally only those with
    ``step <= upto_step``; ``[]`` if the file does not exist.

    A torn last row (a write cut short: missing or unparsable cells) is dropped, saying so
    through ``warn``; a bad row before the last is a ValueError naming the file and line.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        raw = list(csv.DictReader(f))
    rows = []
    for i, r in enumerate(raw):
        try:
            rows.append({k: float(v) for k, v in r.items()})
        except (TypeError, ValueError):
            if i < len(raw) - 1:
                raise ValueError(f"{path}: line {i + 2} is not a row of numbers: {r}") from None
            if warn:
                warn(f"warning: {path}: dropped a torn last row (line {i + 2}): {r}")
    return rows if upto_step is None else [r for r in rows if r["step"] <= upto_step]


# ----------------------------------------------------------------------------- images, video
def write_png(
    path: PathLike, image: np.ndarray, overwrite: bool = True, compression: int | None = None
) -> pathlib.Path:
    """Writes an RGB ``[H, W, 3]`` or grey ``[H, W]`` uint8 image as PNG (atomically).

    ``overwrite=False`` refuses to replace an existing file (``FileExistsError``).
    ``compression``: PNG compression level 0-9 (None: OpenCV's default).
    """
    import cv2

    path = pathlib.Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    img = np.asarray(image, np.uint8)
    img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
    params = [] if compression is None else [cv2.IMWRITE_PNG_COMPRESSION, int(compression)]
    ok, buf = cv2.imencode(".png", img, params)
    if not ok:
        raise OSError(f"could not encode {path} as PNG (image of shape {img.shape})")
    return atomic_write_bytes(path, buf.tobytes())


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI, _JPEG_EOI = b"\xff\xd8\xff", b"\xff\xd9"


def png_is_complete(data: bytes) -> bool:
    """Whether PNG bytes hold every chunk up to ``IEND`` (walking the chunk lengths)."""
    pos = len(_PNG_SIGNATURE)
    while pos + 8 <= len(data):
        length = int.from_bytes(data[pos : pos + 4], "big")
        kind = data[pos + 4 : pos + 8]
        pos += 12 + length  # length, type, data, CRC
        if pos > len(data):
            return False
        if kind == b"IEND":
            return True
    return False


def jpeg_is_complete(data: bytes) -> bool:
    """Whether JPEG bytes end with the end-of-image marker ``FFD9`` (NUL/whitespace padding
    after it allowed). A JPEG cut short has none there; bytes appended after the marker by
    some cameras are refused too (re-save such a file)."""
    return data.rstrip(b"\x00\r\n\t ").endswith(_JPEG_EOI)


def image_file_problem(data: bytes) -> str | None:
    """Why ``data`` is not a complete PNG or JPEG file (None when it is one)."""
    if not data:
        return "is empty (0 bytes)"
    if data.startswith(_PNG_SIGNATURE):
        if not png_is_complete(data):
            return "is truncated: its PNG chunks stop before the IEND chunk"
        return None
    if data.startswith(_JPEG_SOI):
        if not jpeg_is_complete(data):
            return "is truncated: it does not end with the JPEG end-of-image marker FFD9"
        return None
    return f"could not be read as an image: not a PNG or JPEG file (starts with {data[:8]!r})"


def read_image_rgb(path: PathLike, what: str = "image") -> np.ndarray:
    """A PNG/JPEG file as RGB uint8 ``[H, W, 3]`` (grey and RGBA files converted, alpha
    dropped). A missing file is a FileNotFoundError; an unreadable, empty, truncated (checked
    before decoding) or undecodable one a ValueError: one line naming ``what`` and the file."""
    import cv2

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ValueError(f"{what} {path} cannot be read ({e.strerror or e})") from None
    problem = image_file_problem(data)
    if problem:
        raise ValueError(f"{what} {path} {problem}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None or img.size == 0:
        raise ValueError(f"{what} {path} could not be read as an image (corrupt PNG/JPEG data)")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def file_sha256(path: PathLike) -> str:
    """Hex SHA-256 of a file's bytes (what a run records of a user-supplied input)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_video(path: PathLike, frames: np.ndarray, fps: int = 30) -> pathlib.Path:
    """Writes RGB uint8 frames ``[T, H, W, 3]`` as an mp4 (OpenCV's mp4v codec)."""
    import cv2

    path = pathlib.Path(path)
    h, w = frames.shape[1:3]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not vw.isOpened():
        raise OSError(f"could not open {path} for writing (cv2 mp4v)")
    for f in frames:
        vw.write(cv2.cvtColor(np.asarray(f, np.uint8), cv2.COLOR_RGB2BGR))
    vw.release()
    return path


def plot_training_curve(rows: Sequence[Mapping[str, float]], path: PathLike, title: str) -> None:
    """``curve.png`` of a run (written atomically): training reward, and eval/training
    success, vs env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.2))
    a.plot(steps, [r["reward"] for r in rows], marker="o")
    a.set(xlabel="env steps", ylabel="training episode reward", title=title)
    b.plot(steps, [r["success"] for r in rows], marker="o", color="tab:green", label="eval")
    b.plot(
        steps, [r["train_success"] for r in rows], marker=".", color="tab:gray", label="training"
    )
    b.set(xlabel="env steps", ylabel="success rate", ylim=(-0.05, 1.05))
    b.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


# ----------------------------------------------------------------------------- log text
def summary_writer(logdir: PathLike, **kwargs: Any) -> Any:
    """A ``tensorboardX.SummaryWriter`` for ``logdir``.

    tensorboardX imports torch at its own import when torch is installed, only to recognise
    torch tensors (never logged here), and importing torch takes seconds. So unless torch is
    loaded already, tensorboardX is imported with torch hidden; a later ``import torch``
    works as usual."""
    import sys

    if "tensorboardX.writer" not in sys.modules and "torch" not in sys.modules:
        sys.modules["torch"] = None  # type: ignore[assignment]  # `import torch` -> ImportError
        try:
            import tensorboardX  # noqa: F401
        finally:
            del sys.modules["torch"]
    from tensorboardX import SummaryWriter

    return SummaryWriter(str(logdir), **kwargs)


def format_duration(seconds: float) -> str:
    """``1h02m`` from an hour on, else ``3m07s``; ``?`` if not finite."""
    if not math.isfinite(seconds):
        return "?"
    seconds = max(0, int(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds // 60 % 60:02d}m"
    return f"{seconds // 60}m{seconds % 60:02d}s"
