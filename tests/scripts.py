"""The benchmark scripts (``benchmarks/NAME.py``, not a package) loaded as modules for tests."""

import importlib.util
import pathlib
import types

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load(name: str) -> types.ModuleType:
    """``benchmarks/<name>.py`` as a fresh module (its ``main`` callable with an argv list)."""
    spec = importlib.util.spec_from_file_location(
        f"bench_{name}", ROOT / "benchmarks" / f"{name}.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
