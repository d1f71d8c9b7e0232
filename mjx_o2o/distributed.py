"""One program over several processes (hosts) with `jax.distributed`: every process runs the same Python on the
same host values (seeds, dataset, config) and drives its own devices; `jax.devices()` then lists every host's,
so a mesh over them spans hosts. Process 0 alone writes files; checkpoints are saved by all (Orbax's protocol)."""

from __future__ import annotations

import jax
import numpy as np
from jax.experimental import multihost_utils


def initialize(coordinator: str | None = None, num_processes: int | None = None,
               process_id: int | None = None) -> None:
    """Join the other processes before any JAX computation. Without arguments JAX detects SLURM, Open MPI or a
    Cloud TPU pod; a manual cluster names the coordinator (process 0's host:port), the count and this process."""
    given = [coordinator is not None, num_processes is not None, process_id is not None]
    if any(given) and not all(given):
        raise ValueError("--coordinator, --num-processes and --process-id go together: give all three for a manual "
                         "cluster, or none to detect SLURM / Open MPI / Cloud TPU.")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes, process_id=process_id)


def is_main() -> bool:
    """Whether this process writes the run's files (directories, logs, plots)."""
    return jax.process_index() == 0


def _spans_processes(x) -> bool:
    return isinstance(x, jax.Array) and not x.is_fully_addressable


def put(tree, sharding: jax.sharding.Sharding):
    """`tree` placed on `sharding`. Across processes each one fills its own devices' shards from its copy of the
    value (every process holds the same one), with no cross-process check of the whole value."""
    if jax.process_count() == 1:
        return jax.device_put(tree, sharding)

    def place(x):
        if _spans_processes(x):
            return jax.device_put(x, sharding)
        return jax.make_array_from_callback(np.shape(x), sharding, lambda index: x[index])

    return jax.tree.map(place, tree)


def to_host(tree):
    """NumPy values of every leaf, whole even where a leaf's shards live on other processes (then a collective:
    every process must call it at the same point)."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    return jax.tree.map(lambda x: multihost_utils.process_allgather(x, tiled=True) if _spans_processes(x)
                        else np.asarray(x), tree)


def from_main(value: int | bool) -> int | bool:
    """Process 0's value of a host scalar on every process: a choice made from a host's own clock or file system
    (stop at the time limit, a free run name) must be the same everywhere, or the processes' collectives part."""
    if jax.process_count() == 1:
        return value
    return type(value)(multihost_utils.broadcast_one_to_all(np.asarray(int(value), np.int32)).item())
