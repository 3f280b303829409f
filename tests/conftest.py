"""Shared pytest set-up: JAX on CPU with a persistent compilation cache (compiles dominate
CI time)."""

import os
import pathlib

_ROOT = pathlib.Path(__file__).resolve().parents[1]
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_ROOT / ".cache" / "jax"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update(
    "jax_persistent_cache_min_compile_time_secs",
    float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]),
)


def pytest_collection_modifyitems(config, items):
    """Files with the most ``slow`` tests run first: ``make test`` spreads whole files over
    two workers in this order (``-n 2 --dist loadfile --no-loadscope-reorder``), and a long
    file started last would finish alone."""
    slow: dict = {}
    for it in items:
        if it.get_closest_marker("slow"):
            slow[it.path] = slow.get(it.path, 0) + 1
    items.sort(key=lambda it: -slow.get(it.path, 0))  # stable: file order kept otherwise
