"""What a run reports as it goes, behind one callback in the shape of Brax's `progress_fn(step, metrics)`: the
`Progress` protocol `train/run.py` calls, and `RunReport`, its default (train.csv, eval.csv, a progress bar, the
success plots). Imported by `train/run.py`."""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm.auto import tqdm

from mjx_o2o.logging import CsvLog, read_rows
from mjx_o2o.plots import plot_success

EVAL_COLUMNS = ["step", "phase", "offline_step", "online_step", "wall_time", "eval/success_rate",
                "eval/episode_return", "eval/episode_length"]
ONLINE_COLUMNS = ["online/episode_success", "online/episodes"]


class Progress(Protocol):
    """Called with the run's total step after each chunk and each evaluation, and closed once at the end.

    `metrics` maps names to a value for every run (a list or an array over the program's runs; "" where a run has
    none, as a run that finished no episode in the chunk) or to one value for all (the phase, the wall time). An
    evaluation's metrics are the ones named `eval/...`."""

    def __call__(self, step: int, metrics: dict) -> None: ...

    def close(self, finished: bool) -> None: ...


def run_rows(step: int, metrics: dict, num_runs: int) -> list[dict]:
    """One row per run of a `Progress` call's metrics, as the CSV logs hold them."""
    def of_run(value, i):
        if isinstance(value, np.ndarray):
            return float(value[i])
        return value[i] if isinstance(value, list) else value
    return [{"step": step, **{k: of_run(v, i) for k, v in metrics.items()}} for i in range(num_runs)]


def is_evaluation(metrics: dict) -> bool:
    return any(name.startswith("eval/") for name in metrics)


class RunReport:
    """The default `Progress`: each run's train.csv and eval.csv in its run dir, a progress bar over the steps, and
    the success plots of a finished run (one per run dir, and one of all runs beside them when there are several).
    With no run dirs (the processes that write no files) it reports nothing."""

    def __init__(self, run_dirs: list[Path], labels: list[str], metric_names: list[str], *, truncate_after: int | None,
                 start_step: int, total_steps: int, bar: bool, offline_steps: int, title: str, summary_plot: Path,
                 eval_metrics: tuple[str, ...] = ()):
        """`truncate_after`: a resumed run (or one that took over another's offline phase) drops the rows logged
        after the step it goes on from; `eval_metrics`: evaluation columns beyond the default ones."""
        self.run_dirs, self.labels = run_dirs, labels
        self.train_logs = [CsvLog(d / "train.csv", ["step", "phase", "wall_time", "steps_per_s"] + metric_names +
                                  ONLINE_COLUMNS) for d in run_dirs]
        self.eval_logs = [CsvLog(d / "eval.csv", EVAL_COLUMNS + list(eval_metrics)) for d in run_dirs]
        if truncate_after is not None:
            for log in self.train_logs + self.eval_logs:
                log.truncate_after(truncate_after)
        self.bar = tqdm(total=total_steps, initial=start_step, disable=not bar, unit="step", dynamic_ncols=True)
        self.offline_steps, self.title, self.summary_plot = offline_steps, title, summary_plot
        self.last_success = None  # the mean success of the last evaluation, shown beside the bar

    def __call__(self, step: int, metrics: dict) -> None:
        evaluation = is_evaluation(metrics)
        for log, row in zip(self.eval_logs if evaluation else self.train_logs, run_rows(step, metrics,
                                                                                        len(self.run_dirs))):
            log.write(row)
        if evaluation:
            self.last_success = float(np.mean(metrics["eval/success_rate"]))
        else:
            self.bar.update(step - self.bar.n)
            self.bar.set_postfix(phase=metrics["phase"], success=self.last_success, refresh=False)

    def close(self, finished: bool) -> None:
        self.bar.close()
        if finished:
            self._plot()

    def _plot(self) -> None:
        curves = {label: read_rows(d / "eval.csv") for label, d in zip(self.labels, self.run_dirs)}
        for d, (label, rows) in zip(self.run_dirs, curves.items()):
            plot_success({label: rows}, self.offline_steps, d / "success.png", self.title)
        if len(curves) > 1:
            plot_success(curves, self.offline_steps, self.summary_plot, self.title)
