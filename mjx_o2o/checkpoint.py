"""Orbax checkpoints of the whole run state (agent with optimiser and targets, replay buffer, env states, rngs,
counters) plus a JSON record of the phase and the flags, so `--resume` continues exactly where a run stopped."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt, or belongs to a different configuration."""


def _is_stored(leaf) -> bool:
    return getattr(leaf, "size", 1) > 0


def _stored_leaves(tree) -> list:
    """The tree's non-empty leaves in order: Orbax cannot store zero-size arrays (mjx.Data has several), and the
    tree structure itself comes back from the freshly initialised state on restore."""
    return [x for x in jax.tree.leaves(tree) if _is_stored(x)]


def _restore_target(leaf) -> jax.ShapeDtypeStruct:
    """The leaf's shape, dtype and placement: a shape-only leaf (`jax.eval_shape`) lands on this process's first
    device, so a checkpoint saved elsewhere (a GPU run evaluated on a laptop) restores instead of asking for the
    saving machine's devices."""
    target = ocp.utils.to_shape_dtype_struct(leaf)
    if getattr(target, "sharding", None) is None:
        target = jax.ShapeDtypeStruct(target.shape, target.dtype,
                                      sharding=jax.sharding.SingleDeviceSharding(jax.local_devices()[0]))
    return target


class Checkpointer:
    def __init__(self, directory: str | Path, max_to_keep: int = 3):
        self.directory = Path(directory).absolute()
        self._manager = ocp.CheckpointManager(
            self.directory, options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True))

    def save(self, step: int, state: Any, meta: dict) -> None:
        self._manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(_stored_leaves(state)),
                                                         meta=ocp.args.JsonSave(meta)), force=True)
        self._manager.wait_until_finished()

    def latest_step(self) -> int | None:
        return self._manager.latest_step()

    def restore(self, like: Any, step: int | None = None) -> tuple[Any, dict]:
        """Restore into the structure of `like` (a freshly initialised run state of the same config)."""
        step = self.latest_step() if step is None else step
        if step is None:
            raise CheckpointError(f"No checkpoint in {self.directory}; start without --resume.")
        abstract = [_restore_target(x) for x in _stored_leaves(like)]
        try:
            restored = self._manager.restore(step, args=ocp.args.Composite(
                state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
        except Exception as err:  # orbax raises many types for truncated files and mismatched trees
            raise CheckpointError(
                f"Checkpoint {self.directory}/{step} cannot be restored ({type(err).__name__}: "
                f"{str(err).splitlines()[0][:200]}); it is corrupt or from another configuration. Resume with the "
                "flags it was made with, or start a new run without --resume.") from err
        leaves, treedef = jax.tree.flatten(like)
        stored = iter(restored["state"])
        leaves = [next(stored) if _is_stored(x) else x for x in leaves]
        return jax.tree.unflatten(treedef, leaves), restored["meta"]

    def close(self) -> None:
        self._manager.close()
