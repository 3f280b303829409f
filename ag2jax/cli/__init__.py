"""``python -m ag2jax <command>``: each command module registers itself with
``add_subcommand(subparsers)`` and sets ``func(args) -> int``."""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that provide add_subcommand(subparsers); imported lazily so `--help` is quick.
COMMAND_MODULES = (
    "ag2jax.cli.train",
    "ag2jax.cli.goal_images",
    "ag2jax.cli.preprocess",
    "ag2jax.cli.demos",
    "ag2jax.cli.retarget",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ag2jax", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_subcommand(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    # Multi-host: join the jax.distributed job named by AG2JAX_COORDINATOR / AG2JAX_NUM_PROCESSES /
    # AG2JAX_PROCESS_ID before any command module can touch a JAX backend (no-op when unset).
    from ag2jax.distributed import initialize_from_env, parse_env

    try:
        if parse_env() is not None:  # single-process runs leave the backend untouched here
            initialize_from_env()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, FileExistsError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
