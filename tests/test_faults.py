"""Faults on the point-mass env: a run SIGKILLed at any point, a corrupt latest checkpoint, a full disk, a vanished
run dir, two runs started at once under one name. Whatever happened, `--resume` ends as the uninterrupted run."""

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest
from orbax.checkpoint._src.handlers.json_checkpoint_handler import JsonCheckpointHandler

from mjx_o2o import cli
from mjx_o2o.checkpoint import Checkpointer, CheckpointError
from mjx_o2o.train import run as run_module
from mjx_o2o.train.config import RunConfig
from mjx_o2o.train.run import Run
from mjx_o2o.train.run_dirs import checkpoint_steps

SCRIPT = Path(__file__).parent / "scripts" / "killed_run.py"
# Relative dirs, so a run's files can be copied to another directory and resumed there. Checkpoints at steps 500
# and 1000 (offline), 1500 (the bridge), 2000 and 2500 (online); evaluations at 0, 1000, 1500 and 2500.
FLAGS = dict(preset="test", env_name="pointmass", agent="sacbc", offline_steps=1500, online_steps=1000,
             save_interval=500, eval_interval=1000, eval_episodes=4, exp_dir="exp", checkpoint_dir="ckpt",
             progress=False)
CLI_FLAGS = [f"--{k.replace('_', '-')}={v}" for k, v in FLAGS.items() if k != "progress"] + ["--no-progress"]


def _config(**given) -> RunConfig:
    return RunConfig.from_flags(**{**FLAGS, **given})


def _final_leaves(checkpoint_dir: Path) -> list[np.ndarray]:
    """Every array of the run state in the run's last checkpoint (the final step's), read as stored: without a
    state to restore into, which would cost the env's tracing once more."""
    assert checkpoint_steps(checkpoint_dir)[-1] == FLAGS["offline_steps"] + FLAGS["online_steps"]
    manager = ocp.CheckpointManager(checkpoint_dir.absolute())
    try:
        stored = manager.restore(manager.latest_step(), args=ocp.args.Composite(state=ocp.args.StandardRestore()))
    finally:
        manager.close()
    return [np.asarray(x) for x in jax.tree.leaves(stored["state"])]


def _eval_log(run: Run) -> list[str]:
    """eval.csv's lines as written, less the wall time (the one column that differs between sessions)."""
    lines = (run.run_dirs[0] / "eval.csv").read_text().splitlines()
    wall_time = lines[0].split(",").index("wall_time")
    return [",".join(field for i, field in enumerate(line.split(",")) if i != wall_time) for line in lines]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The run done whole, once for the module: its directory, final run state and eval.csv."""
    tmp, cwd = tmp_path_factory.mktemp("uninterrupted"), os.getcwd()
    os.chdir(tmp)
    try:
        run = Run(_config())
        run.run()
        return tmp, _final_leaves(run.checkpoint_dir), _eval_log(run)
    finally:
        os.chdir(cwd)


def _assert_same_as_uninterrupted(run: Run, uninterrupted) -> None:
    _, leaves, eval_log = uninterrupted
    got = _final_leaves(run.checkpoint_dir)
    assert len(got) == len(leaves)
    for expected, leaf in zip(leaves, got):
        np.testing.assert_array_equal(expected, leaf)
    assert _eval_log(run) == eval_log


@pytest.mark.parametrize("point, last_complete", [
    ("row:1000", 500),  # the offline phase, between checkpoints
    ("bridge", 1000),  # building the online buffer, before the bridge's checkpoint
    ("row:2500", 2000),  # the online phase's last chunk
    ("commit:2000", 1500),  # a checkpoint write: its files written, not yet renamed into place
])
def test_a_killed_run_resumes_to_the_uninterrupted_result(point, last_complete, uninterrupted, tmp_path,
                                                          monkeypatch):
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(Path(__file__).parents[1]))
    killed = subprocess.run([sys.executable, str(SCRIPT), point, json.dumps(FLAGS)], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=600)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-3000:]
    (checkpoint_dir,) = tmp_path.glob("ckpt/*/*/sacbc")
    assert checkpoint_steps(checkpoint_dir)[-1] == last_complete
    if point.startswith("commit"):
        assert [p.name.split(".")[0] for p in checkpoint_dir.iterdir() if "tmp" in p.name] == ["2000"]
    monkeypatch.chdir(tmp_path)
    resumed = Run(_config(resume=True))
    resumed.run()
    _assert_same_as_uninterrupted(resumed, uninterrupted)


def test_a_corrupt_latest_checkpoint_gives_way_to_the_one_before(uninterrupted, tmp_path, monkeypatch, capsys):
    shutil.copytree(uninterrupted[0], tmp_path, dirs_exist_ok=True)
    (checkpoint_dir,) = tmp_path.glob("ckpt/*/*/sacbc")
    for data in (checkpoint_dir / "2500" / "state").rglob("*"):
        if data.is_file() and data.stat().st_size > 100:  # the arrays' data, cut short as by a full disk
            data.write_bytes(data.read_bytes()[:data.stat().st_size // 2])
    monkeypatch.chdir(tmp_path)
    resumed = Run(_config(resume=True))
    resumed.run()
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "step 2500" in warnings[0] and "from step 2000" in warnings[0], warnings
    _assert_same_as_uninterrupted(resumed, uninterrupted)


def _train_in_cli(monkeypatch, capsys, tmp_path) -> list[str]:
    """`mjx-o2o train` with the module's flags in `tmp_path`; its exit code must be 2; returns its error lines."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["mjx-o2o", "train", *CLI_FLAGS])
    with pytest.raises(SystemExit) as stop:
        cli.main()
    assert stop.value.code == 2
    return [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]


def _assert_intact(checkpoint_dir: Path, steps: list[int]) -> None:
    """Only the complete checkpoints are there, and the latest reads back whole."""
    assert checkpoint_steps(checkpoint_dir) == steps
    manager = ocp.CheckpointManager(checkpoint_dir.absolute())
    try:
        restored = manager.restore(steps[-1], args=ocp.args.Composite(state=ocp.args.StandardRestore(),
                                                                      meta=ocp.args.JsonRestore()))
    finally:
        manager.close()
    assert restored["meta"]["bridged"] is False and jax.tree.leaves(restored["state"])


def test_a_full_disk_ends_the_run_in_one_line_keeping_the_last_checkpoint(tmp_path, monkeypatch, capsys):
    save = JsonCheckpointHandler._save_fn

    async def disk_full_at_step_1000(self, x, directory):
        if directory.parent.name.startswith("1000."):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(directory / "metadata"))
        await save(self, x, directory)

    monkeypatch.setattr(JsonCheckpointHandler, "_save_fn", disk_full_at_step_1000)
    (error,) = _train_in_cli(monkeypatch, capsys, tmp_path)
    assert "Checkpoint step 1000 could not be written" in error and "No space left on device" in error
    assert "the last complete checkpoint is step 500" in error and "--resume --run-name sacbc" in error
    (checkpoint_dir,) = tmp_path.glob("ckpt/*/*/sacbc")
    _assert_intact(checkpoint_dir, [500])


def test_a_vanished_run_dir_ends_the_run_in_one_line_keeping_the_last_checkpoint(tmp_path, monkeypatch, capsys):
    save = Checkpointer.save

    def save_then_lose_the_run_dir(self, step, state, meta):
        save(self, step, state, meta)
        if step == 500:
            shutil.rmtree(tmp_path / "exp")

    monkeypatch.setattr(Checkpointer, "save", save_then_lose_the_run_dir)
    (error,) = _train_in_cli(monkeypatch, capsys, tmp_path)
    assert "train.csv: No such file or directory" in error and "the last complete checkpoint is step 500" in error
    (checkpoint_dir,) = tmp_path.glob("ckpt/*/*/sacbc")
    _assert_intact(checkpoint_dir, [500])


def test_two_runs_started_at_once_with_one_name_keep_apart(tmp_path, monkeypatch):
    """The second run starts while the first is loading its dataset, before either has made a directory: one
    keeps the name, the other takes the next; a --resume while a run holds its directories is refused."""
    monkeypatch.chdir(tmp_path)
    load, started = run_module.load_for_env, []

    def load_while_another_starts(*args, **kwargs):
        if not started:  # the first run's load: the second run starts (and loads) meanwhile
            started.append("second")
            started.append(Run(_config(run_name="same")))
        return load(*args, **kwargs)

    monkeypatch.setattr(run_module, "load_for_env", load_while_another_starts)
    first = Run(_config(run_name="same"))
    second = started[1]
    assert (second.name, first.name) == ("same", "same-2")
    assert not set(first.run_dirs) & set(second.run_dirs) and first.checkpoint_dir != second.checkpoint_dir
    with pytest.raises(CheckpointError, match="'same' is in use by another process"):
        Run(_config(run_name="same", resume=True))
