"""Named benchmark stages run one after another under one wall-clock budget.

Each stage is one or more commands (subprocesses, so a crash or an out-of-memory error ends
that stage only) with its output in ``OUT/<stage>/``. With ``d`` the deadline (start + budget),
``t`` now and ``E_s`` a stage's estimate (an upper bound of the time it needs for a useful
result):

* a stage starts only if ``t + E_s <= d``; otherwise it is skipped and the next one is tried;
* it may run for ``max(E_s, d - t - sum of E of the stages after it that are still to run)``,
  so one long stage (a table of training runs) cannot starve the cheap ones after it; past
  that it is stopped (SIGTERM to its process group, SIGKILL 10 s later).

After every stage ``OUT/summary.{csv,json,md}`` is rewritten, and every event is appended to
``OUT/run_all.log``, so a session cut short still says what ran. Ctrl-C / SIGTERM stops the
running stage the same way and writes the summary.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ag2jax.eval.bench import write_table
from ag2jax.io import format_duration

GRACE_S = 10  # between SIGTERM and SIGKILL: time for a child to flush what it measured


class Skip(Exception):
    """Raised by a stage's command builder: nothing to run (the message says why)."""


@dataclasses.dataclass(frozen=True)
class Stage:
    """``commands(stage_dir)`` returns the argv lists to run in order (or raises `Skip`);
    it is called when the stage starts, so it can use what earlier stages wrote."""

    name: str
    estimate_s: float
    commands: Callable[[pathlib.Path], Sequence[Sequence[str]]]
    env: Mapping[str, str] = dataclasses.field(default_factory=dict)


class _Stop(Exception):
    pass


def _raise_stop(signum: int, frame: Any) -> None:
    raise _Stop(signal.Signals(signum).name)


def _run(
    argv: Sequence[str], log_path: pathlib.Path, env: Mapping[str, str], timeout: float
) -> int | None:
    """Runs ``argv`` in its own process group, output appended to ``log_path``; returns the
    exit code, or None if it was stopped at ``timeout`` seconds."""
    with open(log_path, "a") as f:
        f.write(f"$ {' '.join(map(str, argv))}\n")
        f.flush()
        p = subprocess.Popen(
            [str(a) for a in argv],
            stdout=f,
            stderr=subprocess.STDOUT,
            env={**os.environ, **env},
            start_new_session=True,  # its own group: stopping it stops its workers too
        )
        try:
            return p.wait(timeout=max(timeout, 1.0))
        except (subprocess.TimeoutExpired, _Stop, KeyboardInterrupt) as e:
            _stop(p)
            if isinstance(e, subprocess.TimeoutExpired):
                return None
            raise


def _stop(p: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, GRACE_S), (signal.SIGKILL, 5)):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            return
        try:
            p.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


class Runner:
    """Runs `Stage`s into ``out`` before ``budget_s`` seconds have passed (module docstring)."""

    def __init__(self, out: str | pathlib.Path, budget_s: float, echo: bool = True):
        self.out = pathlib.Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.t0 = time.monotonic()
        self.deadline = self.t0 + budget_s
        self.echo = echo
        self.rows: list[dict[str, Any]] = []

    def log(self, msg: str) -> None:
        line = f"[run_all +{time.monotonic() - self.t0:.0f}s] {msg}"
        with open(self.out / "run_all.log", "a") as f:
            f.write(line + "\n")
        if self.echo:
            print(line, flush=True)

    def left(self) -> float:
        return self.deadline - time.monotonic()

    def run(self, stages: Sequence[Stage]) -> list[dict[str, Any]]:
        """Runs ``stages`` in order; returns (and writes) the summary rows."""
        old = signal.signal(signal.SIGTERM, _raise_stop)
        try:
            for i, st in enumerate(stages):
                later = sum(s.estimate_s for s in stages[i + 1 :] if s.estimate_s <= self.left())
                self.rows.append(self._stage(st, later))
                self.write_summary()
        except (_Stop, KeyboardInterrupt) as e:
            self.log(f"stopped ({type(e).__name__} {e}); later stages not run")
            self.rows.append({"stage": "(stopped)", "status": "stopped", "seconds": 0.0})
        finally:
            signal.signal(signal.SIGTERM, old)
            self.write_summary()
        return self.rows

    def _stage(self, st: Stage, later_s: float) -> dict[str, Any]:
        d = self.out / st.name
        row = {"stage": st.name, "status": "", "rc": "", "seconds": 0.0, "out": str(d), "note": ""}
        if st.estimate_s > self.left():
            row["status"] = "skipped"
            row["note"] = f"needs ~{st.estimate_s:.0f}s, {max(self.left(), 0):.0f}s left"
            self.log(f"skip {st.name}: {row['note']}")
            return row
        d.mkdir(parents=True, exist_ok=True)
        try:
            commands = st.commands(d)
        except Skip as e:
            row.update(status="skipped", note=str(e))
            self.log(f"skip {st.name}: {e}")
            return row
        except Exception as e:  # noqa: BLE001 - a broken stage must not end the session
            row.update(status="failed", note=f"{type(e).__name__}: {e}")
            self.log(f"fail {st.name}: {row['note']}")
            return row
        t = time.monotonic()
        limit = max(st.estimate_s, self.left() - later_s)
        self.log(f"start {st.name} (may run {format_duration(limit)})")
        rc = 0
        try:
            for argv in commands:
                self.log(f"  {st.name}: {' '.join(map(str, argv))}")
                rc = _run(argv, d / "stage.log", st.env, limit - (time.monotonic() - t))
                if rc != 0:
                    break
        except OSError as e:  # the command could not be started
            rc, row["note"] = -1, f"{type(e).__name__}: {e}"
        finally:
            row["seconds"] = round(time.monotonic() - t, 1)
        row["rc"] = "" if rc is None else rc
        row["status"] = "ok" if rc == 0 else ("timeout" if rc is None else "failed")
        self.log(f"end {st.name}: {row['status']} rc={row['rc']} {row['seconds']:.0f}s")
        return row

    def write_summary(self) -> None:
        if self.rows:
            fields = ("stage", "status", "rc", "seconds", "out", "note")
            write_table(self.out / "summary", self.rows, fields=fields, markdown=summary(self.rows))


def summary(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: one line per stage (status, exit code, wall time, output folder or note)."""
    lines = ["| stage | status | rc | time | output / note |", "|---|---|---|---|---|"]
    for r in rows:
        where = r.get("note") or pathlib.Path(r.get("out", "")).name
        took = format_duration(r.get("seconds", 0.0))
        lines.append(f"| {r['stage']} | {r['status']} | {r.get('rc', '')} | {took} | {where} |")
    return "\n".join(lines)


def device_info(env: Mapping[str, str]) -> str:
    """The GPU (``nvidia-smi``) and the JAX devices a stage run with ``env`` would see."""
    parts = []
    try:
        q = "--query-gpu=name,memory.total,driver_version"
        smi = subprocess.run(["nvidia-smi", q, "--format=csv,noheader"], capture_output=True)
        parts.append(smi.stdout.decode().strip() or "nvidia-smi: no GPU")
    except FileNotFoundError:
        parts.append("no nvidia-smi")
    code = "import jax; print('jax', jax.__version__, jax.devices())"
    py = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, env={**os.environ, **env}
    )
    said = (py.stdout or py.stderr).decode().strip().splitlines()
    parts.append(said[-1] if said else f"python -c 'import jax' exited {py.returncode}")
    return "\n".join(parts)
