"""One process of the 2-process pretraining job of ``tests/test_distributed.py`` (not a test
module).

Joins the job from the ``AG2JAX_*`` variables, runs :func:`pretrain` on the shared ``out_dir``,
then one more update of the (cached) compiled train step from a fresh state, and prints one JSON
line: process index/count, device counts, logged losses, a parameter checksum, and that extra
update's loss and the devices its new state lives on.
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
from jax.sharding import NamedSharding, PartitionSpec  # noqa: E402

from ag2jax.data.clips import InMemoryClips, moving_bar_clips  # noqa: E402
from ag2jax.pipeline import pretrain_config  # noqa: E402
from ag2jax.vision.pretrain import pretrain  # noqa: E402
from ag2jax.vision.pretrain_data import global_batch, make_batch, process_rows  # noqa: E402
from ag2jax.vision.pretrain_step import (  # noqa: E402
    DATA_AXIS,
    init_state,
    make_mesh,
    make_train_step,
)

# The CPU profile's config (its narrow ResNet-18, float32, 32 px), 2 updates, checkpoint at 2:
# shared with the single-process reference and the user-videos run of tests/test_distributed.py,
# which then compile its init and train step once.
CFG = pretrain_config("cpu", 2)


def make_dataset() -> InMemoryClips:
    # exactly one batch of distinct clips
    return InMemoryClips(moving_bar_clips(num_clips=CFG.batch_clips, length=10, size=32, seed=1))


def checksum(variables) -> float:
    return float(
        sum(np.abs(np.asarray(x, np.float64)).sum() for x in jax.tree.leaves(variables["params"]))
    )


def extra_update(dataset: InMemoryClips) -> tuple[float, int, int]:
    """Update 0 again, from a fresh state, by the train step :func:`pretrain` compiled: its loss
    and the number of devices (all, local) the new state's head kernel is on."""
    mesh = make_mesh()
    sharding = NamedSharding(mesh, PartitionSpec(DATA_AXIS))
    rows = process_rows(sharding, CFG.batch_clips)
    batch = global_batch(make_batch(CFG, dataset, 0, rows), rows, CFG.batch_clips, sharding)
    state, metrics = make_train_step(CFG, mesh)(init_state(CFG, mesh), {"frames": batch})
    kernel = state.params["head"]["kernel"]
    return float(metrics["loss"]), len(kernel.sharding.device_set), len(kernel.addressable_shards)


def main(out_dir: str) -> None:
    dataset = make_dataset()
    result = pretrain(CFG, dataset, out_dir, progress=True)
    step_loss, state_devices, state_local = extra_update(dataset)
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
                "local_device_count": jax.local_device_count(),
                "info_process_count": INFO.process_count,
                "losses": [m["loss"] for m in result.metrics],
                "final_step": result.final_step,
                "checksum": checksum(result.variables),
                "extra_update_loss": step_loss,
                "state_devices": state_devices,
                "state_local_shards": state_local,
                "envs_per_device_8": check_num_envs(8),
                "num_envs_error": num_envs_error,
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main(sys.argv[1])
