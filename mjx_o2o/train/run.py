"""One experiment end to end: dataset → offline phase → bridge → online phase → evaluation, for one or more
seeds (and sweep points) as one vmapped program, with logs, plots and resumable checkpoints."""

from __future__ import annotations

import dataclasses
import itertools
import platform
import shutil
import time
from pathlib import Path

import jax
import numpy as np
from tqdm.auto import tqdm

import configs
import envs
from mjx_o2o import __version__, distributed
from mjx_o2o.agents import get_agent
from mjx_o2o.checkpoint import Checkpointer, CheckpointError
from mjx_o2o.data.datasets import load_for_env, stand_in_dataset
from mjx_o2o.logging import CsvLog, write_json
from mjx_o2o.plots import plot_success
from mjx_o2o.train.config import RunConfig
from mjx_o2o.train.trainer import RunState, Trainer

# Not settings of the run: how this session drives it, and the name that picks its directory (a run started
# without --run-name, or renamed fql-2 because fql existed, resumes with --run-name <its directory name>).
RESUME_IGNORED = ("resume", "progress", "time_limit_s", "run_name", "online_from")
# What an online phase started from another run's offline phase (--online-from) must share with that run: the
# rest (online steps, envs, O2O options, evaluation) is the new run's own.
OFFLINE_PHASE_SETTINGS = ("env_name", "agent", "offline_steps", "log_interval", "scan_unroll")


def make_env(config: RunConfig, num_runs: int):
    """The run's env on its physics backend; Warp's worlds cover every batch the program steps at once (all runs'
    training envs, or all runs' evaluation episodes)."""
    worlds = num_runs * max(config.num_envs, config.eval_episodes)
    return envs.make(config.env_name, **envs.physics_options(config.env_name, config.physics, worlds))


@dataclasses.dataclass
class RunOutputs:
    run_dirs: list[Path]
    checkpoint_dir: Path
    final_eval: list[dict]
    timing: dict


class Run:
    """Host driver: owns the output directories, the logs, the checkpointer and the progress bar."""

    def __init__(self, config: RunConfig, agent_overrides: dict | None = None,
                 sweep: dict[str, list[float]] | None = None):
        """`sweep` maps sweepable agent hyper-parameters to values; their grid × the seeds run as one program."""
        config.validate()
        self.env_name = envs.canonical_name(config.env_name)
        self.config = dataclasses.replace(config, env_name=self.env_name)
        self.agent_config = configs.agent_config(config.agent, self.env_name, config.preset, agent_overrides)
        self._plan_runs(sweep or {})
        self._choose_dirs()  # before the dataset: a wrong --resume name is refused before a long load or generation
        self.env = make_env(self.config, len(self.run_seeds))
        if self.reads_offline_data:
            dataset, self.dataset_path = load_for_env(self.env_name, self.env, self.config.dataset_path,
                                                      physics=self.config.physics)
            self.dataset_transitions = len(dataset["observations"])
        else:  # an online phase alone, without offline data: no dataset to find, load or generate
            dataset, self.dataset_path, self.dataset_transitions = stand_in_dataset(self.env, 1), None, 0
        self.trainer = Trainer(self.config, get_agent(config.agent), self.agent_config, self.env, dataset)
        if config.online_from and not config.resume:
            self._check_offline_source(Path(config.online_from))
        self.writes_files = distributed.is_main()  # one process writes the run's files; all save checkpoints
        for d in self.run_dirs if self.writes_files else ():  # after the dataset: a failed load leaves no empty dirs
            d.mkdir(parents=True, exist_ok=True)

    @property
    def reads_offline_data(self) -> bool:
        """Whether the run trains on the dataset: in an offline phase of its own (not one taken over with
        --online-from, or none at all), or as offline data in its online phase (--offline-data, --offline-ratio)."""
        cfg = self.config
        return (cfg.offline_steps > 0 and not cfg.online_from) or cfg.offline_data != 0 or cfg.offline_ratio > 0

    def _plan_runs(self, sweep: dict[str, list[float]]) -> None:
        """One run per (sweep point, seed): its seed, its hyper-parameters and its directory label."""
        sweepable = get_agent(self.config.agent).Config.sweepable
        unknown = sorted(set(sweep) - set(sweepable))
        if unknown:
            raise ValueError(f"{unknown} cannot be swept in one program for {self.config.agent} (sweepable: "
                             f"{', '.join(sweepable)}); run separate programs for shape-changing settings.")
        points = [dict(zip(sweep, values)) for values in itertools.product(*sweep.values())] or [{}]
        self.run_seeds = [seed for _ in points for seed in self.config.seeds]
        self.labels = ["_".join([f"{k}{v:g}" for k, v in point.items()] + [f"seed{seed}"])
                       for point in points for seed in self.config.seeds]
        self.hparams = ({name: np.asarray([point[name] for point in points for _ in self.config.seeds], np.float32)
                         for name in sweep} or None)
        self.run_points = [point for point in points for _ in self.config.seeds]

    # --- directories and records -------------------------------------------------------------------------------
    def _choose_dirs(self) -> None:
        """The run's name and its directories' paths; `__init__` creates them once the dataset has loaded."""
        root = Path(self.config.exp_dir) / self.config.run_group / self.env_name
        ckpt_root = Path(self.config.checkpoint_dir) / self.config.run_group / self.env_name
        numbered = lambda index: self.config.name if index == 1 else f"{self.config.name}-{index}"
        taken = lambda n: (ckpt_root / n).exists() or any((root / f"{n}_{label}").exists() for label in self.labels)
        index = 1
        if self.config.resume:
            if not taken(self.config.name):
                raise CheckpointError(f"--resume: no run named {self.config.name!r} in {root}; drop --resume to "
                                      "start it.")
        else:
            while taken(numbered(index)):
                index += 1
        name = numbered(distributed.from_main(index))  # process 0's view of the directories names it everywhere
        self.name = name
        self.run_dirs = [root / f"{name}_{label}" for label in self.labels]
        self.checkpoint_dir = ckpt_root / name

    def _flags(self) -> dict:
        return {"run": dataclasses.asdict(self.config), "agent": dataclasses.asdict(self.agent_config),
                "run_name": self.name, "runs": self.labels,
                "dataset_path": self.dataset_path and str(self.dataset_path),  # None: the run read no dataset
                "dataset_transitions": self.dataset_transitions, "version": __version__, "jax": jax.__version__,
                "device": str(jax.devices()[0].device_kind), "host": platform.node()}

    def _differing_settings(self, flags: dict, compared) -> list[str]:
        """The settings where a checkpoint's `flags` differ from this run's: the run settings `compared` keeps,
        every agent hyper-parameter, and the seeds/sweep. A run setting newer than the checkpoint (absent from its
        flags) ran as that setting's default does."""
        saved = {**dataclasses.asdict(RunConfig()), **flags["run"],
                 **{f"agent.{k}": v for k, v in flags["agent"].items()}}
        now = {**dataclasses.asdict(self.config), **{f"agent.{k}": v for k, v in
                                                    dataclasses.asdict(self.agent_config).items()}}
        differ = sorted(k for k in now if (k.startswith("agent.") or compared(k)) and
                        _jsonable(now[k]) != _jsonable(saved.get(k)))
        if flags.get("runs") != self.labels:
            differ.append("seeds/sweep")
        return differ

    def _check_resumable(self, meta: dict) -> None:
        differ = self._differing_settings(meta["flags"], lambda k: k not in RESUME_IGNORED)
        if differ:
            raise CheckpointError(f"--resume: the checkpoint in {self.checkpoint_dir} was made with other values of "
                                  f"{differ}; resume with the original flags or start a new run.")

    def _check_offline_source(self, checkpoint_dir: Path) -> None:
        """--online-from: that run has a checkpoint at the end of its offline phase, made with this run's settings
        for that phase; refused before any directory is made."""
        from mjx_o2o.evaluate import checkpoint_meta, checkpoint_steps

        cfg = self.config
        steps = checkpoint_steps(checkpoint_dir) if checkpoint_dir.is_dir() else []
        if cfg.offline_steps not in steps:
            raise CheckpointError(f"--online-from {checkpoint_dir}: no checkpoint at the end of its offline phase "
                                  f"(step {cfg.offline_steps}; it has {steps or 'none'}). Give a run's checkpoint "
                                  "dir (checkpoints/<group>/<env>/<name>) whose offline phase has finished.")
        source = checkpoint_meta(checkpoint_dir, cfg.offline_steps)["flags"]
        differ = self._differing_settings(source, lambda k: k in OFFLINE_PHASE_SETTINGS)
        if self.reads_offline_data and source.get("dataset_transitions", self.dataset_transitions) != \
                self.dataset_transitions:
            differ.append("dataset")
        if differ:
            raise CheckpointError(f"--online-from {checkpoint_dir}: that run's offline phase had other values of "
                                  f"{differ}; give the same flags for its offline phase.")
        self.offline_source = source

    def _offline_phase_of(self, checkpoint_dir: Path, states: RunState) -> RunState:
        """`states` with the agent, rng and offline step of another run's finished offline phase, and that run's
        logs up to there: the result of one run done whole, while O2O variants (retained data, WSRL, ...) share
        one offline phase."""
        from mjx_o2o.evaluate import EvalError, RunRef, build_trainer, locate_run

        ref = RunRef(None, checkpoint_dir, self.labels[0], 0, self.offline_source)
        like = jax.eval_shape(build_trainer(ref).init_states, np.zeros(len(self.labels), np.int32))
        checkpointer = Checkpointer(checkpoint_dir)
        try:
            offline, _ = checkpointer.restore(like, self.config.offline_steps)
        finally:
            checkpointer.close()
        for label, run_dir in zip(self.labels, self.run_dirs if self.writes_files else ()):
            try:
                source_dir = locate_run(checkpoint_dir, label).run_dir
            except EvalError as err:
                raise CheckpointError(f"--online-from {checkpoint_dir}: its logs are needed too. {err}") from err
            for log in ("train.csv", "eval.csv"):
                shutil.copyfile(source_dir / log, run_dir / log)
        return states.replace(agent=offline.agent, rng=offline.rng, offline_step=offline.offline_step)

    # --- the run -------------------------------------------------------------------------------------------------
    def run(self, stop_after: int | None = None) -> RunOutputs:
        """Run to the end, or return after the first checkpoint at or past step `stop_after` (a preemption), or
        before a chunk that would pass `--time-limit-s` (checkpointed there, so `--resume` goes on from it)."""
        cfg, trainer = self.config, self.trainer
        checkpointer = Checkpointer(self.checkpoint_dir)
        states = trainer.init_states(self.run_seeds, self.hparams)
        if cfg.online_from and not cfg.resume:
            states = self._offline_phase_of(Path(cfg.online_from), states)
        states = trainer.shard(states)  # a resume restores into these shardings
        bridged = False
        timing = {"compile_s": 0.0, "offline_s": 0.0, "online_s": 0.0, "eval_s": 0.0, "checkpoint_s": 0.0,
                  "host_s": 0.0, "total_s": 0.0, "sessions": 0}
        if cfg.resume:
            states, meta = checkpointer.restore(states)
            self._check_resumable(meta)
            bridged = meta["bridged"]
            timing.update(meta.get("timing", {}))  # the wall clock of the whole run, over all its sessions
        timing["sessions"] += 1
        step = sum(_steps(states))
        timing["devices"], timing["sharded_axis"] = trainer.num_shards, trainer.shard_axis
        train_logs, eval_logs = self._open_logs(states, truncate_after=step if cfg.resume or cfg.online_from else None)
        for d, seed, point in zip(self.run_dirs if self.writes_files else (), self.run_seeds, self.run_points):
            flags = self._flags()
            flags["seed"] = seed
            flags["agent"].update(point)
            write_json(d / "flags.json", flags)

        start = time.perf_counter()
        session = {k: timing[k] for k in timing if k.endswith("_s")}  # the sums before this session
        total = cfg.offline_steps + cfg.online_steps
        bar = tqdm(total=total, initial=step, disable=not (cfg.progress and self.writes_files), unit="step",
                   dynamic_ncols=True)
        last_success = None

        def close_timing(finished: bool | None = None) -> None:
            """Bring total and host time up to now; with `finished`, also write every run dir's timing.json."""
            elapsed = time.perf_counter() - start
            timing["total_s"] = session["total_s"] + elapsed
            timing["host_s"] = session["host_s"] + elapsed - sum(
                timing[k] - session[k] for k in session if k not in ("host_s", "total_s"))
            if finished is not None and self.writes_files:
                for d in self.run_dirs:
                    write_json(d / "timing.json", {**timing, "finished": finished})

        def save(states, bridged, force: bool = False) -> bool:
            """Checkpoint; True when the run should stop here (`stop_after` reached, or `force`)."""
            t = time.perf_counter()
            saved_step = sum(_steps(states))
            close_timing()  # stored with the checkpoint, so a resumed run goes on summing its wall clock
            checkpointer.save(saved_step, states, {"flags": self._flags(), "bridged": bridged, "timing": timing})
            timing["checkpoint_s"] += time.perf_counter() - t
            return force or (stop_after is not None and saved_step >= stop_after)

        recent = {"chunk_s": 0.0, "eval_s": 0.0}  # the durations of the last chunk and the last evaluation

        def out_of_time(next_evaluates: bool = False) -> bool:
            """Whether the next chunk, and the evaluation after it if one is due, would end past --time-limit-s at
            the pace of the last ones: a job's limit is then kept, not overrun by a chunk and an evaluation."""
            ahead = recent["chunk_s"] + (recent["eval_s"] if next_evaluates else 0.0)
            late = cfg.time_limit_s is not None and time.perf_counter() - start + ahead > cfg.time_limit_s
            return distributed.from_main(late)  # process 0's clock decides, so every process stops at the same chunk

        def evaluates(step: int, phase_steps: int) -> bool:
            return step % cfg.eval_interval == 0 or step == phase_steps

        def stopped() -> RunOutputs:
            bar.close()
            checkpointer.close()
            close_timing(finished=False)
            return RunOutputs(self.run_dirs, self.checkpoint_dir, [], timing)

        def evaluate(states, phase):
            nonlocal last_success
            t = time.perf_counter()
            offline, online = _steps(states)
            eval_key = lambda seed: jax.random.fold_in(jax.random.PRNGKey(seed), 10_000_019 + offline + online)
            keys = np.asarray(jax.vmap(eval_key)(np.asarray(self.run_seeds)))  # host values jit may place on any mesh
            results = distributed.to_host(trainer.evaluate(states.agent, keys))
            recent["eval_s"] = time.perf_counter() - t
            timing["eval_s"] += recent["eval_s"]
            rows = [{"step": offline + online, "phase": phase, "offline_step": offline, "online_step": online,
                     "wall_time": round(time.perf_counter() - start, 3), **{k: float(v[i]) for k, v in results.items()}}
                    for i in range(len(self.labels))]
            for log, row in zip(eval_logs, rows):
                log.write(row)
            last_success = float(np.mean(results["eval/success_rate"]))
            return rows

        compiled = {}

        def compiled_chunk(phase, fn, states):
            """Ahead-of-time compile each chunk once, so compile time is measured apart from run time."""
            if phase not in compiled:
                t = time.perf_counter()
                compiled[phase] = fn.lower(states, trainer.offline_buffer).compile()
                timing["compile_s"] += time.perf_counter() - t
            return compiled[phase]

        def advance(states, phase, fn):
            """One compiled chunk of `log_interval` steps, then the host's logging, NaN check and progress."""
            chunk = compiled_chunk(phase, fn, states)
            t = time.perf_counter()
            states, metrics = chunk(states, trainer.offline_buffer)
            metrics = distributed.to_host(metrics)
            elapsed = recent["chunk_s"] = time.perf_counter() - t
            timing[f"{'offline' if phase == 'offline' else 'online'}_s"] += elapsed
            step = sum(_steps(states))
            self._check_finite(metrics, step - cfg.log_interval, checkpointer)
            self._log_train(train_logs, metrics, step, phase, cfg.log_interval / elapsed, start)
            bar.update(cfg.log_interval)
            bar.set_postfix(phase=phase, success=last_success, refresh=False)
            return states

        if step == 0:
            evaluate(states, "offline")
        final_rows = None
        while _steps(states)[0] < cfg.offline_steps:
            states = advance(states, "offline", trainer.offline_chunk)
            step = _steps(states)[0]
            if evaluates(step, cfg.offline_steps):
                final_rows = evaluate(states, "offline")
            late = out_of_time(evaluates(step + cfg.log_interval, cfg.offline_steps))
            if step < cfg.offline_steps and (step % cfg.save_interval == 0 or late) and save(states, False, late):
                return stopped()

        if not bridged:
            states = trainer.shard(trainer.seed_online_buffer(states, self.run_seeds))
            bridged = True
            # out of time on the offline phase's last chunk: stop here, before the online phase compiles (an
            # offline-only run has none to compile, so it finishes instead)
            if save(states, True, cfg.online_steps > 0 and out_of_time()):
                return stopped()

        while _steps(states)[1] < cfg.online_steps:
            if _steps(states)[1] < cfg.wsrl_steps:
                states = advance(states, "warmup", trainer.warmup_chunk)
            else:
                states = advance(states, "online", trainer.online_chunk)
            online = _steps(states)[1]
            if evaluates(online, cfg.online_steps):
                final_rows = evaluate(states, "online")
            done, late = online == cfg.online_steps, out_of_time(evaluates(online + cfg.log_interval, cfg.online_steps))
            if (online % cfg.save_interval == 0 or done or late) and save(states, True, late) and not done:
                return stopped()
        bar.close()
        if final_rows is None:  # resumed a run that had already finished
            final_rows = [log.rows()[-1] for log in eval_logs]
        checkpointer.close()
        close_timing(finished=True)
        if self.writes_files:
            self._plot(eval_logs)
        return RunOutputs(self.run_dirs, self.checkpoint_dir, final_rows, timing)

    # --- helpers -----------------------------------------------------------------------------------------------
    def _metric_names(self, states: RunState) -> list[str]:
        batch = {k: jax.ShapeDtypeStruct((self.trainer.batch_size, *v.shape[1:]), v.dtype)
                 for k, v in self.trainer.offline_buffer.data.items()}
        one_agent = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), states.agent)
        shapes = jax.eval_shape(self.trainer.agent.update, one_agent, batch, jax.random.PRNGKey(0))[1]
        return sorted(shapes)

    def _open_logs(self, states: RunState, truncate_after: int | None):
        """Each run's train and eval CSVs; none on the processes that do not write files."""
        if not self.writes_files:
            return [], []
        columns = ["step", "phase", "wall_time", "steps_per_s"] + self._metric_names(states) + [
            "online/episode_success", "online/episodes"]
        eval_columns = ["step", "phase", "offline_step", "online_step", "wall_time", "eval/success_rate",
                        "eval/episode_return", "eval/episode_length"]
        train_logs = [CsvLog(d / "train.csv", columns) for d in self.run_dirs]
        eval_logs = [CsvLog(d / "eval.csv", eval_columns) for d in self.run_dirs]
        if truncate_after is not None:
            for log in train_logs + eval_logs:
                log.truncate_after(truncate_after)
        return train_logs, eval_logs

    def _log_train(self, logs, metrics: dict, step: int, phase: str, steps_per_s: float, start: float) -> None:
        episodes = metrics.pop("online/episodes", None)
        successes = metrics.pop("online/successes", None)
        for i, log in enumerate(logs):
            row = {"step": step, "phase": phase, "wall_time": round(time.perf_counter() - start, 3),
                   "steps_per_s": round(steps_per_s, 2), **{k: float(np.mean(v[i])) for k, v in metrics.items()}}
            if episodes is not None:
                count = float(episodes[i].sum())
                row["online/episodes"] = count
                row["online/episode_success"] = float(successes[i].sum()) / count if count else ""
            log.write(row)

    def _check_finite(self, metrics: dict, first_step: int, checkpointer: Checkpointer) -> None:
        for name, values in metrics.items():
            bad = ~np.isfinite(values)
            if bad.any():
                run, offset = np.argwhere(bad)[0][:2]
                raise FloatingPointError(
                    f"{name} became NaN/inf at step {first_step + int(offset) + 1} in run {self.labels[run]}; "
                    f"the last good checkpoint is step {checkpointer.latest_step()} in {self.checkpoint_dir}. "
                    "Lower the learning rate or alpha, or check the dataset.")

    def _plot(self, eval_logs) -> None:
        curves = {label: log.rows() for label, log in zip(self.labels, eval_logs)}
        for d, (label, rows) in zip(self.run_dirs, curves.items()):
            plot_success({label: rows}, self.config.offline_steps, d / "success.png",
                         f"{self.config.agent} on {self.env_name}")
        if len(curves) > 1:
            plot_success(curves, self.config.offline_steps, self.run_dirs[0].parent / f"{self.name}_success.png",
                         f"{self.config.agent} on {self.env_name}")


def _steps(states: RunState) -> tuple[int, int]:
    """The offline and online step counters (every run's are the same)."""
    offline, online = distributed.to_host((states.offline_step, states.online_step))
    return int(offline[0]), int(online[0])


def _jsonable(value):
    return list(value) if isinstance(value, tuple) else value


def train(config: RunConfig, agent_overrides: dict | None = None,
          sweep: dict[str, list[float]] | None = None) -> RunOutputs:
    return Run(config, agent_overrides, sweep).run()
