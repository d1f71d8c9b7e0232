"""Success rate against steps, with the offline/online boundary marked."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_success(curves: dict[str, list[dict]], offline_steps: int, path: Path, title: str) -> None:
    """One line per run (label → eval.csv rows), plus the mean when several runs share the plot."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    series = []
    for label, rows in curves.items():
        steps = np.array([float(r["step"]) for r in rows])
        success = np.array([float(r["eval/success_rate"]) for r in rows])
        ax.plot(steps, success, marker="o", ms=3, alpha=0.5 if len(curves) > 1 else 1.0, label=label)
        series.append((steps, success))
    if len(series) > 1 and all(len(s[0]) == len(series[0][0]) for s in series):
        ax.plot(series[0][0], np.mean([s[1] for s in series], axis=0), color="k", lw=2, label="mean")
    _finish(fig, ax, offline_steps, path, title)


def plot_mean_curves(methods: dict[str, list[list[dict]]], offline_steps: int, path: Path, title: str) -> None:
    """One line per method: the mean success over its seeds (± one std shaded), on the steps all seeds share."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for label, seeds in methods.items():
        common = sorted(set.intersection(*[{int(r["step"]) for r in rows} for rows in seeds]))
        success = np.array([[float(r["eval/success_rate"]) for r in rows if int(r["step"]) in common]
                            for rows in seeds])
        mean, std = success.mean(0), success.std(0)
        line, = ax.plot(common, mean, marker="o", ms=3, label=f"{label} (n={len(seeds)})")
        ax.fill_between(common, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    _finish(fig, ax, offline_steps, path, title)


def _finish(fig, ax, offline_steps: int, path: Path, title: str) -> None:
    """The offline/online boundary, axes and legend every success plot shares; saved and closed."""
    ax.axvline(offline_steps, color="grey", ls="--", lw=1)
    ax.text(offline_steps, 1.02, " online →", color="grey", va="bottom", fontsize=8)
    ax.set(xlabel="step (offline updates, then + online env steps)", ylabel="success rate", ylim=(-0.02, 1.05),
           title=title)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
