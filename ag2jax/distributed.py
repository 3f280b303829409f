"""Multi-process (multi-host) JAX set-up driven by environment variables.

A job of ``N`` processes (one per host, or several on one host) is formed by starting the same
command in every process with:

``AG2JAX_COORDINATOR``
    ``host:port`` of process 0's coordination service (reachable from every process).
``AG2JAX_NUM_PROCESSES``
    total number of processes ``N``.
``AG2JAX_PROCESS_ID``
    this process's index in ``[0, N)``; process 0 hosts the coordinator and writes run artefacts.
``AG2JAX_LOCAL_DEVICE_IDS`` (optional)
    comma-separated local accelerator ids this process drives (e.g. ``0,1``); default: all.

With none of the three required variables set, :func:`initialize_from_env` does nothing and the
run is single-process (using every local device).  Setting only some of them is an error.  On
CPU, cross-process collectives (gloo over TCP) are switched on so that CPU-only jobs - CI - run
real multi-process computations.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping

import jax

ENV_COORDINATOR = "AG2JAX_COORDINATOR"
ENV_NUM_PROCESSES = "AG2JAX_NUM_PROCESSES"
ENV_PROCESS_ID = "AG2JAX_PROCESS_ID"
ENV_LOCAL_DEVICE_IDS = "AG2JAX_LOCAL_DEVICE_IDS"
REQUIRED_VARS = (ENV_COORDINATOR, ENV_NUM_PROCESSES, ENV_PROCESS_ID)

_INITIALIZED_BY_US = False


@dataclasses.dataclass(frozen=True)
class DistInfo:
    """Where this process stands in the JAX job."""

    process_index: int
    process_count: int
    local_device_count: int
    device_count: int
    coordinator: str | None  # None for a single-process run

    @property
    def is_primary(self) -> bool:
        """True on the process that writes checkpoints, logs and final artefacts (process 0)."""
        return self.process_index == 0

    @property
    def multi_process(self) -> bool:
        return self.process_count > 1


@dataclasses.dataclass(frozen=True)
class DistSpec:
    """The parsed environment: arguments for ``jax.distributed.initialize``."""

    coordinator_address: str
    num_processes: int
    process_id: int
    local_device_ids: tuple[int, ...] | None


def _parse_int(name: str, value: str) -> int:
    try:
        return int(value.strip())
    except ValueError:
        raise ValueError(f"{name}={value!r} must be an integer") from None


def parse_env(environ: Mapping[str, str] | None = None) -> DistSpec | None:
    """The multi-process spec from ``environ`` (default ``os.environ``); ``None`` if none of
    it is set.

    Raises ``ValueError`` naming the missing variables when only some of the required ones are set,
    and on malformed values.
    """
    env = os.environ if environ is None else environ
    present = {k: env[k] for k in REQUIRED_VARS if env.get(k, "").strip()}
    if not present:
        if env.get(ENV_LOCAL_DEVICE_IDS, "").strip():
            raise ValueError(
                f"{ENV_LOCAL_DEVICE_IDS} is set but {', '.join(REQUIRED_VARS)} are not; set all "
                "three to run multi-process, or unset it"
            )
        return None
    missing = [k for k in REQUIRED_VARS if k not in present]
    if missing:
        raise ValueError(
            f"multi-process run requested ({', '.join(sorted(present))} set) but "
            f"{', '.join(missing)} {'is' if len(missing) == 1 else 'are'} missing; "
            f"set all of {', '.join(REQUIRED_VARS)} or none"
        )
    coord = present[ENV_COORDINATOR].strip()
    host, sep, port = coord.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{ENV_COORDINATOR}={coord!r} must be host:port (e.g. 10.0.0.1:12355)")
    n = _parse_int(ENV_NUM_PROCESSES, present[ENV_NUM_PROCESSES])
    pid = _parse_int(ENV_PROCESS_ID, present[ENV_PROCESS_ID])
    if n < 1:
        raise ValueError(f"{ENV_NUM_PROCESSES}={n} must be >= 1")
    if not 0 <= pid < n:
        raise ValueError(f"{ENV_PROCESS_ID}={pid} must lie in [0, {ENV_NUM_PROCESSES}={n})")
    ids_raw = env.get(ENV_LOCAL_DEVICE_IDS, "").strip()
    ids = (
        tuple(_parse_int(ENV_LOCAL_DEVICE_IDS, s) for s in ids_raw.split(",") if s.strip())
        if ids_raw
        else None
    )
    if ids is not None and (len(set(ids)) != len(ids) or min(ids) < 0):
        raise ValueError(
            f"{ENV_LOCAL_DEVICE_IDS}={ids_raw!r} must be distinct non-negative integers"
        )
    return DistSpec(coord, n, pid, ids)


def _jax_distributed_initialized() -> bool:
    fn = getattr(jax.distributed, "is_initialized", None)
    return bool(fn()) if fn is not None else _INITIALIZED_BY_US


def _enable_cpu_collectives() -> None:
    """Cross-process collectives on the CPU backend (gloo) unless a choice was already made."""
    name = "jax_cpu_collectives_implementation"
    if name in getattr(jax.config, "values", {}) and jax.config.values[name] in (None, "", "none"):
        jax.config.update(name, "gloo")


def current_info(coordinator: str | None = None) -> DistInfo:
    """:class:`DistInfo` of the running JAX job (initialises the backend)."""
    return DistInfo(
        process_index=jax.process_index(),
        process_count=jax.process_count(),
        local_device_count=jax.local_device_count(),
        device_count=jax.device_count(),
        coordinator=coordinator,
    )


def initialize_from_env(environ: Mapping[str, str] | None = None) -> DistInfo:
    """Join the multi-process job described by the ``AG2JAX_*`` variables, if any; idempotent.

    Must run before anything touches a JAX backend (``jax.devices()``, array creation, ...), as
    ``jax.distributed.initialize`` requires.  Without the variables nothing is initialised and
    the returned info describes the single-process run.
    """
    global _INITIALIZED_BY_US
    spec = parse_env(environ)
    if spec is None:
        return current_info()
    if _INITIALIZED_BY_US or _jax_distributed_initialized():
        info = current_info(spec.coordinator_address)
        if (info.process_count, info.process_index) != (spec.num_processes, spec.process_id):
            raise RuntimeError(
                f"jax.distributed is already initialised as process {info.process_index} of "
                f"{info.process_count}, but the environment asks for process {spec.process_id} "
                f"of {spec.num_processes}"
            )
        return info
    _enable_cpu_collectives()
    try:
        jax.distributed.initialize(
            coordinator_address=spec.coordinator_address,
            num_processes=spec.num_processes,
            process_id=spec.process_id,
            local_device_ids=list(spec.local_device_ids) if spec.local_device_ids else None,
        )
    except RuntimeError as e:
        raise RuntimeError(
            f"jax.distributed.initialize failed for process {spec.process_id}/{spec.num_processes} "
            f"(coordinator {spec.coordinator_address}): {e}. It must run before any JAX "
            "computation or jax.devices() call in this process."
        ) from e
    _INITIALIZED_BY_US = True
    info = current_info(spec.coordinator_address)
    if info.process_count != spec.num_processes:
        raise RuntimeError(
            f"JAX reports {info.process_count} processes after initialisation, expected "
            f"{spec.num_processes}"
        )
    return info


def is_primary() -> bool:
    """True on process 0 (the only one that writes run artefacts)."""
    return jax.process_index() == 0


def barrier(name: str) -> None:
    """Wait until every process reaches ``barrier(name)``; a no-op in a single-process run."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def data_parallel_device_count(max_devices_per_host: int | None = None) -> int:
    """Devices a brax-PPO style data-parallel run uses: local devices (capped) times processes."""
    local = jax.local_device_count()
    if max_devices_per_host:
        local = min(local, int(max_devices_per_host))
    return local * jax.process_count()


def check_num_envs(num_envs: int, max_devices_per_host: int | None = None) -> int:
    """Validate that ``num_envs`` splits evenly over the data-parallel devices; returns envs
    per device.

    brax's ``ppo.train`` pmaps the env batch over ``local devices x processes`` and only asserts;
    this raises a ``ValueError`` that names the numbers instead.
    """
    n = data_parallel_device_count(max_devices_per_host)
    if num_envs % n:
        where = (
            f"{n // jax.process_count()} local device(s) x {jax.process_count()} process(es)"
            if jax.process_count() > 1
            else f"{n} local device(s)"
        )
        lo, hi = (num_envs // n) * n, (num_envs // n + 1) * n
        raise ValueError(
            f"num_envs={num_envs} must be divisible by the {n} devices used for data parallelism "
            f"({where}); use e.g. {lo or hi} or {hi}"
        )
    return num_envs // n
