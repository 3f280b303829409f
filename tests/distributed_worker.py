"""One process of the 2-process pretraining job of ``tests/test_distributed.py`` (not a test
module).

Joins the job from the ``AG2JAX_*`` variables, runs :func:`pretrain` on the shared ``out_dir`` and
prints one JSON line: process index/count, device count, logged losses and a parameter checksum.
Usage: ``python tests/distributed_worker.py OUT_DIR``.
"""

import json
import os
import sys

os.environ.setdefault("JAX_PLATFORMS", "cpu")

from ag2jax.distributed import check_num_envs, initialize_from_env  # noqa: E402  (must run before any JAX computation)

INFO = initialize_from_env()

import jax  # noqa: E402
import numpy as np  # noqa: E402

from ag2jax.data.clips import InMemoryClips, moving_bar_clips  # noqa: E402
from ag2jax.vision.pretrain import pretrain  # noqa: E402
from ag2jax.vision.pretrain_config import PretrainConfig  # noqa: E402
from ag2jax.vision.resnet import EncoderConfig  # noqa: E402

# Shared with the single-process reference in tests/test_distributed.py.
CFG = PretrainConfig(
    encoder=EncoderConfig(depth=18, embed_dim=16, dtype="float32"),
    batch_clips=4,
    lr=1e-3,
    resolution=32,
    num_steps=2,
    log_every=1,
    ckpt_every=2,
    num_negatives=3,
    seed=3,
)


def make_dataset() -> InMemoryClips:
    return InMemoryClips(moving_bar_clips(num_clips=8, length=10, size=32, seed=1))


def checksum(variables) -> float:
    return float(
        sum(np.abs(np.asarray(x, np.float64)).sum() for x in jax.tree.leaves(variables["params"]))
    )


def main(out_dir: str) -> None:
    result = pretrain(CFG, make_dataset(), out_dir, progress=True)
    try:
        check_num_envs(3)
        num_envs_error = None
    except ValueError as e:
        num_envs_error = str(e)
    print(
        json.dumps(
            {
                "process_index": jax.process_index(),
                "process_count": jax.process_count(),
                "device_count": jax.device_count(),
                "info_process_count": INFO.process_count,
                "losses": [m["loss"] for m in result.metrics],
                "final_step": result.final_step,
                "checksum": checksum(result.variables),
                "envs_per_device_4": check_num_envs(4),
                "num_envs_error": num_envs_error,
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main(sys.argv[1])
