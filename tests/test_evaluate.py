"""`mjx-o2o eval`: the MJX path reproduces the run's own evaluation from its checkpoint, the ogbench path rolls
episodes in ogbench's CPU env over worker processes, and bad input ends in one clear error."""

import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
import pytest
from typer.testing import CliRunner

import configs
from mjx_o2o.agents import get_agent
from mjx_o2o.cli import app
from mjx_o2o.data.datasets import DatasetError
from mjx_o2o.evaluate import RESULTS_FILE, evaluate_ogbench, evaluate_run
from mjx_o2o.train.config import RunConfig
from mjx_o2o.train.run import train
from mjx_o2o.train.run_dirs import EvalError, build_trainer, load_agent_state, locate_run


@pytest.fixture(scope="module")
def pointmass_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("eval")
    config = RunConfig.from_flags(preset="test", env_name="pointmass", agent="fql", offline_steps=500, online_steps=0,
                                  eval_interval=500, save_interval=500, exp_dir=str(tmp / "exp"),
                                  checkpoint_dir=str(tmp / "ckpt"), progress=False)
    return train(config)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_loads_exactly_the_final_checkpointed_parameters(pointmass_run):
    """The parameters `mjx-o2o eval` loads are the arrays stored on disk at that step, read here by Orbax alone
    (no template, no Checkpointer): the stored leaves are the run state's non-empty leaves in order."""
    ref = locate_run(pointmass_run.run_dirs[0])
    assert ref.checkpoint_dir == pointmass_run.checkpoint_dir and ref.label == "seed0"
    trainer = build_trainer(ref)
    loaded = load_agent_state(trainer, ref, 500)
    manager = ocp.CheckpointManager(ref.checkpoint_dir)
    stored = manager.restore(500, args=ocp.args.Composite(state=ocp.args.StandardRestore()))["state"]
    manager.close()
    shapes = jax.tree_util.tree_flatten_with_path(jax.eval_shape(trainer.init_states, np.zeros(1, np.int32)))[0]
    on_disk = {jax.tree_util.keystr(path): array for (path, _), array in
               zip([leaf for leaf in shapes if leaf[1].size > 0], stored)}
    params = jax.tree_util.tree_flatten_with_path(loaded.params)[0]
    assert params
    for path, value in params:
        stored_value = on_disk[".agent.params" + jax.tree_util.keystr(path)]
        np.testing.assert_array_equal(np.asarray(value), np.asarray(stored_value)[0])
    initial = jax.tree.leaves(trainer.init_states([0]).agent.params)
    assert not all(np.allclose(a, np.asarray(b)[0]) for a, b in zip(jax.tree.leaves(loaded.params), initial))


def test_mjx_eval_reproduces_the_runs_final_eval_and_appends_rows(pointmass_run):
    run_dir = pointmass_run.run_dirs[0]
    final = _rows(run_dir / "eval.csv")[-1]
    first = evaluate_run(run_dir, sim="mjx")
    for name in ("success_rate", "episode_return", "episode_length"):
        assert first[name] == pytest.approx(float(final[f"eval/{name}"]), abs=1e-6)
    evaluate_run(pointmass_run.checkpoint_dir, sim="mjx", episodes=4, step=500)
    rows = _rows(run_dir / RESULTS_FILE)
    assert [(r["sim"], r["step"], r["episodes"]) for r in rows] == [("mjx", "500", "16"), ("mjx", "500", "4")]


def test_evaluates_without_the_dataset_wherever_its_size_is_known(tmp_path, monkeypatch):
    """A policy trained elsewhere evaluates without its (large) dataset: a retaining run's flags record the size
    that shapes its online buffer; a run without that record (made before it) still needs the dataset, and says so."""
    config = RunConfig.from_flags(preset="test", env_name="pointmass", agent="fql", offline_steps=500, online_steps=500,
                                  offline_data=300, num_envs=2, eval_interval=1000, save_interval=1000,
                                  exp_dir=str(tmp_path / "exp"), checkpoint_dir=str(tmp_path / "ckpt"), progress=False)
    outputs = train(config)
    run_dir = outputs.run_dirs[0]
    final = _rows(run_dir / "eval.csv")[-1]
    flags = json.loads((run_dir / "flags.json").read_text())
    assert flags["dataset_transitions"] > 300
    monkeypatch.setenv("MJX_O2O_DATA", str(tmp_path / "no-data-here"))
    monkeypatch.setattr("mjx_o2o.data.datasets.OGBENCH_DATA_DIR", tmp_path / "no-ogbench-data")
    (run_dir / "flags.json").write_text(json.dumps({**flags, "dataset_path": str(tmp_path / "moved.npz")}))
    row = evaluate_run(run_dir, sim="mjx")
    assert row["success_rate"] == pytest.approx(float(final["eval/success_rate"]), abs=1e-6)
    assert row["episode_return"] == pytest.approx(float(final["eval/episode_return"]), abs=1e-5)
    del flags["dataset_transitions"]
    (run_dir / "flags.json").write_text(json.dumps({**flags, "dataset_path": str(tmp_path / "moved.npz")}))
    with pytest.raises(DatasetError, match="run `mjx-o2o data generate --env pointmass"):
        evaluate_run(run_dir, sim="mjx")


def test_bad_input_gets_one_line_errors(pointmass_run, tmp_path):
    run_dir = pointmass_run.run_dirs[0]
    cases = [(dict(path=run_dir, sim="ogbench"), "no ogbench counterpart; evaluate it with --sim mjx"),
             (dict(path=tmp_path / "missing"), "is not a directory"),
             (dict(path=tmp_path), "neither flags.json"),
             (dict(path=run_dir, step="123"), r"steps \[500\]"),
             (dict(path=run_dir, sim="brax"), "choose one of mjx, ogbench"),
             (dict(path=locate_run(run_dir), run_label="not-this-run"), "differs from the located run"),
             (dict(path=run_dir, run_label="not-this-run"), "not --run not-this-run; drop --run")]
    for kwargs, message in cases:
        with pytest.raises(EvalError, match=message) as err:
            evaluate_run(**kwargs)
        assert "\n" not in str(err.value)


def test_cli_eval_prints_the_result(pointmass_run):
    result = CliRunner().invoke(app, ["eval", str(pointmass_run.run_dirs[0]), "--episodes", "2", "--deterministic"])
    assert result.exit_code == 0, result.output
    assert "mjx step 500: success" in result.output and RESULTS_FILE in result.output


def test_ogbench_workers_roll_cube_episodes_with_a_fresh_policy():
    agent = get_agent("fql")
    agent_config = configs.agent_config("fql", "cube-single", preset="test")
    state = agent.init(jax.random.PRNGKey(0), 28, 5, agent_config)
    stats = evaluate_ogbench("cube-single-play-singletask-task1-v0", "fql", state, observation_size=28,
                             episodes=3, workers=2, seed=0, deterministic=False, max_steps=5)
    assert stats["episodes"] == 3
    # the same three episodes rolled here, in one process: episode i resets with the seed drawn from (seed, i) and
    # samples step t's action with fold_in(fold_in(PRNGKey(seed), i), t)
    import ogbench

    env = ogbench.make_env_and_datasets("cube-single-play-singletask-task1-v0", env_only=True)
    act = jax.jit(lambda obs, key: agent.act(state, obs[None], key, False)[0])
    returns, successes, lengths = [], [], []
    for episode in range(3):
        obs, _ = env.reset(seed=int(np.random.SeedSequence([0, episode]).generate_state(1)[0]))
        key, total, t, done = jax.random.fold_in(jax.random.PRNGKey(0), episode), 0.0, 0, False
        while not done:
            action = np.clip(np.asarray(act(jnp.asarray(obs, jnp.float32), jax.random.fold_in(key, t))), -1, 1)
            obs, reward, terminated, truncated, info = env.step(action)
            total, t = total + float(reward), t + 1
            done = terminated or truncated or t == 5
        returns.append(total), successes.append(float(info["success"])), lengths.append(t)
    assert stats["success_rate"] == pytest.approx(np.mean(successes))
    assert stats["episode_return"] == pytest.approx(np.mean(returns))
    assert stats["episode_length"] == pytest.approx(np.mean(lengths))


def test_transfer_result_pairs_each_seeds_newest_ogbench_row_with_its_mjx_eval(tmp_path, run_benchmark):
    """benchmarks/transfer_result.py: per seed, the newest ogbench row of the asked episode count, the run's own
    MJX success at that step beside it, mean and std across seeds; a run dir never re-scored is an error."""
    header = "date,sim,step,episodes,deterministic,success_rate,episode_return,episode_length,workers,checkpoint_dir\n"
    dirs = []
    for seed, (mjx, cpu) in enumerate([(0.72, 0.79), (0.64, 0.76)]):
        run_dir = tmp_path / f"fql_seed{seed}"
        run_dir.mkdir()
        (run_dir / "eval.csv").write_text("step,phase,offline_step,online_step,wall_time,eval/success_rate\n"
                                          f"0,offline,0,0,1.0,0.0\n500,offline,500,0,2.0,{mjx}\n")
        (run_dir / RESULTS_FILE).write_text(header + f"2026-12-16T11:00:00,ogbench,500,200,False,{cpu},-1,2,2,c\n"
                                            "2026-12-16T11:05:00,ogbench,500,4,False,0.25,-1,2,2,c\n"
                                            "2026-12-16T11:06:00,mjx,500,200,False,0.5,-1,2,1,c\n")
        dirs.append(run_dir)
    out = tmp_path / "transfer.json"
    common = ["--checkpoint", "two seeds", "--command", "mjx-o2o eval ...", "--date", "2026-12-16", "--out", out]
    done = run_benchmark("transfer_result.py", "--run-dir", *dirs, "--episodes", 200, *common)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    assert [(r["seed"], r["success_rate"], r["mjx_success_rate_same_step"]) for r in result["rows"]] == [
        (0, 0.79, 0.72), (1, 0.76, 0.64)]
    assert result["across_seeds"]["success_mean"] == pytest.approx(0.775)
    assert result["across_seeds"]["success_std"] == pytest.approx(0.015)
    newest = run_benchmark("transfer_result.py", "--run-dir", dirs[0], *common)
    assert newest.returncode == 0 and json.loads(out.read_text())["rows"][0]["success_rate"] == 0.25
    (dirs[1] / RESULTS_FILE).unlink()
    missing = run_benchmark("transfer_result.py", "--run-dir", *dirs, *common)
    assert missing.returncode != 0 and "mjx-o2o eval --sim ogbench" in missing.stderr
