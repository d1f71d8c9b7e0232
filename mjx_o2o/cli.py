"""`mjx-o2o`: train / sweep (offline → online → eval), eval (MJX or OGBench CPU env), data generate, experts train.
The course's flag names are accepted as aliases."""

from __future__ import annotations

import ast
import sys
from typing import Optional

import typer

from mjx_o2o import compile_cache

app = typer.Typer(add_completion=False, no_args_is_help=False, pretty_exceptions_enable=False,
                  help="Offline-to-online RL on OGBench-style MJX tasks, end to end on one accelerator.")
data_app = typer.Typer(add_completion=False, help="Generate OGBench-format datasets.")
app.add_typer(data_app, name="data")
experts_app = typer.Typer(add_completion=False, help="Train the antsoccer experts behind the navigate dataset.")
app.add_typer(experts_app, name="experts")

# Agent hyper-parameter flags of the course, and the agents they belong to.
AGENT_FLAGS = {"alpha": ("sacbc", "fql", "qsm"), "expectile": ("ifql",), "inv_temp": ("qsm",),
               "noise_scale": ("dsrl",)}


def _parse_seeds(seed: Optional[int], seeds: Optional[str]) -> Optional[tuple[int, ...]]:
    if seeds is not None:
        try:
            return tuple(int(s) for s in seeds.split(",") if s.strip())
        except ValueError:
            raise typer.BadParameter(f"--seeds takes comma-separated integers such as 0,1, not {seeds!r}.")
    return None if seed is None else (seed,)


def _parse_set(pairs: list[str]) -> dict:
    """`--set hidden_dims=(256,256) --set lr=1e-4` → agent config overrides (Python literals)."""
    values = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep:
            raise typer.BadParameter(f"--set takes key=value, not {pair!r}.")
        try:
            values[key.strip()] = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            values[key.strip()] = raw
    return values


@app.command()
def train(
    agent: str = typer.Option("fql", "--agent", "--base_config", "--base-config", help="sacbc, fql, ifql, dsrl, qsm"),
    env: str = typer.Option("cube-single-play-singletask-task1-v0", "--env", "--env_name", "--env-name"),
    seed: Optional[int] = typer.Option(None, "--seed"),
    seeds: Optional[str] = typer.Option(None, "--seeds", help="comma-separated; run as one vmapped program"),
    run_group: Optional[str] = typer.Option(None, "--run-group", "--run_group"),
    run_name: Optional[str] = typer.Option(None, "--run-name", "--run_name"),
    offline_steps: Optional[int] = typer.Option(None, "--offline-steps", "--offline_training_steps"),
    online_steps: Optional[int] = typer.Option(None, "--online-steps", "--online_training_steps"),
    log_interval: Optional[int] = typer.Option(None, "--log-interval", "--log_interval"),
    eval_interval: Optional[int] = typer.Option(None, "--eval-interval", "--eval_interval"),
    eval_episodes: Optional[int] = typer.Option(None, "--eval-episodes", "--num_eval_trajectories"),
    eval_deterministic: Optional[bool] = typer.Option(None, "--eval-deterministic/--eval-stochastic"),
    save_interval: Optional[int] = typer.Option(None, "--save-interval", "--save_interval"),
    num_envs: Optional[int] = typer.Option(None, "--num-envs", "--num_envs"),
    utd: Optional[int] = typer.Option(None, "--utd", help="updates per online env transition"),
    scan_unroll: Optional[int] = typer.Option(None, "--scan-unroll", help="unroll of the scanned update loops (speed)"),
    physics: Optional[str] = typer.Option(None, "--physics", help="MJX backend: jax, or warp (MuJoCo Warp, cube envs, "
                                          'needs `pip install "mujoco-mjx\\[warp]"`; ~25x the env-steps/s on a GPU)'),
    buffer_capacity: Optional[int] = typer.Option(None, "--replay-buffer-capacity", "--replay_buffer_capacity"),
    offline_data: Optional[int] = typer.Option(None, "--offline-data", "--offline_data"),
    offline_ratio: Optional[float] = typer.Option(None, "--offline-ratio", "--offline_ratio"),
    wsrl_steps: Optional[int] = typer.Option(None, "--wsrl-steps", "--wsrl_steps"),
    alpha: Optional[str] = typer.Option(None, "--alpha", help="a value, or comma-separated values to sweep"),
    expectile: Optional[str] = typer.Option(None, "--expectile"),
    inv_temp: Optional[str] = typer.Option(None, "--inv-temp", "--inv_temp"),
    noise_scale: Optional[str] = typer.Option(None, "--noise-scale", "--noise_scale"),
    agent_set: list[str] = typer.Option([], "--set", help="agent config override key=value (repeatable)"),
    dataset_path: Optional[str] = typer.Option(None, "--dataset-path", "--dataset_path"),
    preset: Optional[str] = typer.Option(None, "--preset", help="'test': CPU-scale nets and phases"),
    exp_dir: Optional[str] = typer.Option(None, "--exp-dir"),
    checkpoint_dir: Optional[str] = typer.Option(None, "--checkpoint-dir"),
    resume: bool = typer.Option(False, "--resume", help="continue the run named --run-name from its checkpoint"),
    online_from: Optional[str] = typer.Option(None, "--online-from", help="start the online phase from another "
                                              "run's finished offline phase (its checkpoint dir), same flags for "
                                              "that phase; its logs are copied: O2O variants share one offline run"),
    time_limit_s: Optional[float] = typer.Option(None, "--time-limit-s", help="checkpoint and stop before the "
                                                 "chunk (and evaluation) that would pass this wall time "
                                                 "(then --resume)"),
    progress: bool = typer.Option(True, "--progress/--no-progress"),
    distributed: bool = typer.Option(False, "--distributed", help="one program over several processes or hosts "
                                     "(jax.distributed; SLURM, Open MPI and Cloud TPU are detected): run the same "
                                     "command in each; process 0 writes the run directories"),
    coordinator: Optional[str] = typer.Option(None, "--coordinator", help="--distributed on a manual cluster: "
                                              "process 0's host:port (with --num-processes, --process-id)"),
    num_processes: Optional[int] = typer.Option(None, "--num-processes", help="--distributed: processes in all"),
    process_id: Optional[int] = typer.Option(None, "--process-id", help="--distributed: this one's, 0 to N-1"),
):
    """Run one experiment end to end: offline phase, online phase, evaluations, logs, plot, checkpoints.

    Comma-separated values of --alpha/--expectile/--inv_temp/--noise_scale, times --seeds, run as one vmapped
    program with one output directory per run (`mjx-o2o sweep` is the same command)."""
    from mjx_o2o.distributed import initialize, is_main

    if distributed:
        initialize(coordinator, num_processes, process_id)  # before anything computes: the devices become global
    elif (coordinator, num_processes, process_id) != (None, None, None):
        raise typer.BadParameter("--coordinator, --num-processes and --process-id take effect with --distributed.")
    import configs
    from mjx_o2o.train.run import train as run_train

    agent_overrides, sweep = _parse_set(agent_set), {}
    for name, value in (("alpha", alpha), ("expectile", expectile), ("inv_temp", inv_temp),
                        ("noise_scale", noise_scale)):
        if value is not None:
            if agent not in AGENT_FLAGS[name]:
                raise typer.BadParameter(f"--{name} applies to {', '.join(AGENT_FLAGS[name])}, not {agent}.")
            try:
                values = [float(v) for v in value.split(",") if v.strip()]
            except ValueError:
                raise typer.BadParameter(f"--{name} takes numbers (comma-separated to sweep), not {value!r}.")
            if len(values) == 1:
                agent_overrides[name] = values[0]
            else:
                sweep[name] = values
    config = configs.run_config(
        preset=preset, env_name=env, agent=agent, seeds=_parse_seeds(seed, seeds), run_group=run_group,
        run_name=run_name, offline_steps=offline_steps, online_steps=online_steps, log_interval=log_interval,
        eval_interval=eval_interval, eval_episodes=eval_episodes, eval_deterministic=eval_deterministic,
        save_interval=save_interval, num_envs=num_envs, utd=utd, scan_unroll=scan_unroll, physics=physics,
        buffer_capacity=buffer_capacity, offline_data=offline_data, offline_ratio=offline_ratio,
        wsrl_steps=wsrl_steps, dataset_path=dataset_path, exp_dir=exp_dir, checkpoint_dir=checkpoint_dir,
        resume=resume, progress=progress, time_limit_s=time_limit_s, online_from=online_from)
    compile_cache.enable(config.physics)
    outputs = run_train(config, agent_overrides, sweep)
    if not is_main():
        return
    for run_dir, row in zip(outputs.run_dirs, outputs.final_eval):
        typer.echo(f"{run_dir}: final success {float(row['eval/success_rate']):.3f}")
    if not outputs.final_eval:
        typer.echo(f"stopped at the --time-limit-s; continue with the same flags and --resume --run-name "
                   f"{outputs.checkpoint_dir.name}")
    typer.echo(f"checkpoints: {outputs.checkpoint_dir}")


app.command("sweep", help="Same as train; give comma-separated hyper-parameter values to sweep them.")(train)


@app.command("eval")
def eval_run(
    path: str = typer.Argument(..., help="a run dir (exp/<group>/<env>/<run>) or a checkpoint dir"),
    sim: str = typer.Option("mjx", "--sim", help="mjx: our env, the trainer's jitted evaluation; ogbench: the "
                            "ogbench package's own CPU env"),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="default: the run's --eval-episodes"),
    workers: Optional[int] = typer.Option(None, "--workers", help="ogbench processes (default: CPU cores)"),
    step: str = typer.Option("latest", "--step", help="latest, or a checkpointed step"),
    deterministic: Optional[bool] = typer.Option(None, "--deterministic/--stochastic",
                                                 help="default: as the run evaluated"),
    run: Optional[str] = typer.Option(None, "--run", help="run label (seed0, alpha0.3_seed1) in a checkpoint dir"),
):
    """Evaluate a trained policy again and append the result to the run dir's eval_ogbench.csv."""
    from mjx_o2o.evaluate import evaluate_run, locate_run

    ref = locate_run(path, run)
    compile_cache.enable(ref.flags["run"].get("physics"))
    row = evaluate_run(ref, sim=sim, episodes=episodes, workers=workers, step=step, deterministic=deterministic)
    typer.echo(f"{sim} step {row['step']}: success {row['success_rate']:.3f}, return {row['episode_return']:.2f}, "
               f"length {row['episode_length']:.1f} over {row['episodes']} episodes -> {row['results_file']}")


@data_app.command("generate")
def data_generate(
    env: str = typer.Option(..., "--env", "--env_name", help="a dataset name (cube-single-play-v0) or env name"),
    out: Optional[str] = typer.Option(None, "--out", help="directory (default $MJX_O2O_DATA)"),
    seed: int = typer.Option(0, "--seed"),
    num_episodes: Optional[int] = typer.Option(None, "--num-episodes"),
    steps_per_episode: Optional[int] = typer.Option(None, "--steps-per-episode"),
    overwrite: bool = typer.Option(False, "--overwrite"),
    backend: str = typer.Option("auto", "--backend", help="mjx (JAX collector), ogbench-cpu (ogbench's own oracle "
                                "in its CPU env, the reference), or auto: mjx on an accelerator, else ogbench-cpu "
                                "where the env has it"),
    workers: Optional[int] = typer.Option(None, "--workers", help="ogbench-cpu processes (default: CPU cores)"),
    physics: str = typer.Option("jax", "--physics", help="mjx backend's physics: jax, or warp (MuJoCo Warp, cube "
                                'envs, needs `pip install "mujoco-mjx\\[warp]"`)'),
    episodes_per_batch: int = typer.Option(256, "--episodes-per-batch", help="mjx backend: episodes per jitted "
                                           "call (more is faster on a GPU, up to its memory)"),
):
    """Write <dataset>.npz, <dataset>-val.npz and a manifest in OGBench's format."""
    from mjx_o2o.data.datasets import data_dir
    from mjx_o2o.data.generate import generate_dataset

    compile_cache.enable(physics)
    paths = generate_dataset(env, out or data_dir(), seed=seed, num_episodes=num_episodes,
                             steps_per_episode=steps_per_episode, overwrite=overwrite, backend=backend,
                             workers=workers, physics=physics, episodes_per_batch=episodes_per_batch)
    for path in paths:
        typer.echo(str(path))


@experts_app.command("train")
def experts_train(
    task: str = typer.Option(..., "--task", help="walker (reach an xy goal) or dribbler (ball to a goal)"),
    steps: int = typer.Option(5_000_000, "--steps", help="env steps in total (over all envs)"),
    num_envs: int = typer.Option(1024, "--num-envs", "--num_envs"),
    out: Optional[str] = typer.Option(None, "--out", help="experts dir (default $MJX_O2O_EXPERTS, else "
                                      "checkpoints/experts); writes <out>/<task>/"),
    steps_per_chunk: Optional[int] = typer.Option(None, "--steps-per-chunk", help="env steps per jitted call and "
                                                  "curve row (default 100 iterations)"),
    updates_per_iteration: int = typer.Option(32, "--updates-per-iteration", help="SAC updates per step of all envs"),
    random_steps: int = typer.Option(100_000, "--random-steps", help="uniform-random env steps before updates"),
    batch_size: int = typer.Option(1024, "--batch-size"),
    hidden_dims: str = typer.Option("256,256", "--hidden-dims"),
    buffer_capacity: int = typer.Option(1_000_000, "--replay-buffer-capacity"),
    save_interval: int = typer.Option(1_000_000, "--save-interval", help="env steps between checkpoints"),
    eval_episodes: int = typer.Option(256, "--eval-episodes", help="deterministic episodes at the end; 0 skips"),
    seed: int = typer.Option(0, "--seed"),
    resume: bool = typer.Option(False, "--resume", help="continue <out>/<task> to --steps with its stored config"),
    overwrite: bool = typer.Option(False, "--overwrite"),
    time_limit_s: Optional[float] = typer.Option(None, "--time-limit-s", help="checkpoint and stop before the "
                                                 "chunk that would pass this wall time (then --resume)"),
    progress: bool = typer.Option(True, "--progress/--no-progress"),
):
    """SAC on num_envs MJX envs inside jit: Orbax checkpoints, curve.csv and summary.json in <out>/<task>/."""
    from mjx_o2o.experts import ExpertConfig, experts_dir, train_expert

    compile_cache.enable()
    try:
        dims = tuple(int(d) for d in hidden_dims.split(",") if d.strip())
    except ValueError:
        raise typer.BadParameter(f"--hidden-dims takes comma-separated widths such as 256,256, not {hidden_dims!r}.")
    config = ExpertConfig(task=task, total_steps=steps, num_envs=num_envs,
                          steps_per_chunk=steps_per_chunk or 100 * num_envs, random_steps=random_steps,
                          updates_per_iteration=updates_per_iteration, buffer_capacity=buffer_capacity,
                          hidden_dims=dims, batch_size=batch_size, save_interval=save_interval,
                          eval_episodes=eval_episodes, seed=seed)
    summary = train_expert(config, experts_dir(out), resume=resume, overwrite=overwrite, time_limit_s=time_limit_s,
                           progress=progress)
    typer.echo(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in summary.items()))


def main() -> None:
    """Console entry point: bad input or a missing optional package ends with one line naming the problem (and
    the fix), not a traceback."""
    from mjx_o2o.checkpoint import CheckpointError
    from mjx_o2o.data.datasets import DatasetError

    try:
        app()
    except (ValueError, ImportError, FileExistsError, DatasetError, CheckpointError, FloatingPointError) as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
