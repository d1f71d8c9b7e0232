"""Orbax checkpoints of the whole run state (agent with optimiser and targets, replay buffer, env states, rngs,
counters) plus a JSON record of the phase and the flags, so `--resume` continues exactly where a run stopped."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt, or belongs to a different configuration."""


class StorageError(CheckpointError):
    """A run's checkpoint or log could not be written (a full disk, a vanished directory); the message names the
    last complete checkpoint, which `--resume` goes on from."""


def last_complete(directory: Path) -> str:
    """Where a run can go on from, in words, for a message about a failed write: read from the directory, which
    may have changed under Orbax's manager (or vanished)."""
    steps = sorted(int(p.name) for p in directory.iterdir() if p.is_dir() and p.name.isdigit()) \
        if directory.is_dir() else []
    if not steps:
        return f"no complete checkpoint in {directory}, so start the run again"
    return (f"the last complete checkpoint is step {steps[-1]} in {directory}: fix the cause and continue with the "
            f"same flags and --resume --run-name {directory.name}")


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
        """Orbax writes the step into a temporary folder and renames it when complete, so a save that fails (or a
        process killed mid-save) leaves the steps before it as they were."""
        try:
            self._manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(_stored_leaves(state)),
                                                             meta=ocp.args.JsonSave(meta)), force=True)
            self._manager.wait_until_finished()
        except Exception as err:  # OSError from Python's writes, other types from tensorstore's
            raise StorageError(f"Checkpoint step {step} could not be written to {self.directory} "
                               f"({_first_line(err)}); {last_complete(self.directory)}.") from err

    def latest_step(self) -> int | None:
        return self._manager.latest_step()

    def restore(self, like: Any, step: int | None = None) -> tuple[Any, dict]:
        """Restore into the structure of `like` (a freshly initialised run state of the same config). Without a
        `step`, the latest checkpoint that restores: a corrupt or half-written latest one (a copy cut short, a
        disk that filled) gives way to the one before it, with a warning, and is deleted so the run can write
        its step again."""
        if step is not None:
            return self._restore_step(like, step)
        steps = sorted(self._manager.all_steps(), reverse=True)
        if not steps:
            raise CheckpointError(f"No checkpoint in {self.directory}; start without --resume.")
        try:
            return self._restore_step(like, steps[0])
        except CheckpointError as latest_error:
            for previous in steps[1:]:
                try:
                    restored = self._restore_step(like, previous)
                except CheckpointError:
                    continue
                cause = _first_line(latest_error.__cause__ or latest_error)
                print(f"warning: checkpoint step {steps[0]} in {self.directory} cannot be restored ({cause}); going "
                      f"on from step {previous}, the previous complete one, and deleting the steps after it.",
                      file=sys.stderr)
                for bad in steps[:steps.index(previous)]:
                    self._manager.delete(bad)
                return restored
            raise

    def _restore_step(self, like: Any, step: int) -> tuple[Any, dict]:
        abstract = [_restore_target(x) for x in _stored_leaves(like)]
        try:
            restored = self._manager.restore(step, args=ocp.args.Composite(
                state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
        except Exception as err:  # orbax raises many types for truncated files and mismatched trees
            raise CheckpointError(
                f"Checkpoint {self.directory}/{step} cannot be restored ({_first_line(err)}); it is corrupt or from "
                "another configuration. Resume with the flags it was made with, or start a new run without "
                "--resume.") from err
        leaves, treedef = jax.tree.flatten(like)
        stored = iter(restored["state"])
        leaves = [next(stored) if _is_stored(x) else x for x in leaves]
        return jax.tree.unflatten(treedef, leaves), restored["meta"]

    def close(self) -> None:
        self._manager.close()


def _first_line(err: BaseException) -> str:
    lines = str(err).splitlines()
    return f"{type(err).__name__}: {lines[0][:200] if lines else ''}"
