"""Assemble the result file of an OGBench CPU re-scoring from the rows `mjx-o2o eval --sim ogbench` appended to
each seed's `eval_ogbench.csv`, next to the run's own MJX evaluation at the same step, so the transfer claim
is traceable to files the commands wrote.

    python benchmarks/transfer_result.py --run-dir exp/full/<env>/fql-warp_seed0 exp/full/<env>/fql-warp_seed1 \
        --checkpoint "FQL (alpha 300) at 500K ... (results/<run>.json)" --command "mjx-o2o eval --sim ogbench ..." \
        --date 2026-12-16 --out benchmarks/results/<run>-transfer-cpu.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
from importlib import metadata
from pathlib import Path

import numpy as np

from mjx_o2o.evaluate import RESULTS_FILE
from mjx_o2o.logging import read_rows


def _versions() -> dict:
    return {name: metadata.version(name) for name in ("jax", "mujoco", "mujoco-mjx", "ogbench")}


def _seed_of(run_dir: Path) -> int:
    match = re.search(r"seed(\d+)$", run_dir.name)
    if match is None:
        raise SystemExit(f"{run_dir}: a run dir's name ends in seed<N> (exp/<group>/<env>/<run>_seed0)")
    return int(match.group(1))


def _mjx_success_at(run_dir: Path, step: int) -> float | None:
    """The run's own evaluation (our MJX env) at the re-scored checkpoint's step, if it made one there."""
    rows = [r for r in read_rows(run_dir / "eval.csv") if int(float(r["step"])) == step]
    return float(rows[-1]["eval/success_rate"]) if rows else None


def seed_row(run_dir: Path, episodes: int | None) -> dict:
    """The newest OGBench re-scoring of one seed (with `episodes`, the newest of that many episodes)."""
    path = run_dir / RESULTS_FILE
    if not path.exists():
        raise SystemExit(f"{path} is missing: run `mjx-o2o eval --sim ogbench {run_dir}` first")
    rows = [r for r in read_rows(path) if r["sim"] == "ogbench"
            and (episodes is None or int(r["episodes"]) == episodes)]
    if not rows:
        raise SystemExit(f"{path} has no ogbench row{f' of {episodes} episodes' if episodes else ''}")
    row = rows[-1]
    step = int(row["step"])
    return {"seed": _seed_of(run_dir), "date": row["date"], "sim": "ogbench", "step": step,
            "episodes": int(row["episodes"]), "deterministic": row["deterministic"] == "True",
            "success_rate": float(row["success_rate"]), "episode_return": float(row["episode_return"]),
            "episode_length": float(row["episode_length"]), "workers": int(row["workers"]),
            "mjx_success_rate_same_step": _mjx_success_at(run_dir, step)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run-dir", type=Path, nargs="+", required=True, help="one run dir per seed")
    parser.add_argument("--checkpoint", required=True, help="what was re-scored, with its run's result file")
    parser.add_argument("--command", nargs="+", required=True, help="the eval command(s), with their wall clock")
    parser.add_argument("--episodes", type=int, default=None, help="take the newest row of this many episodes")
    parser.add_argument("--date", required=True)
    parser.add_argument("--note", default="")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = [seed_row(d, args.episodes) for d in args.run_dir]
    success = np.array([r["success_rate"] for r in rows])
    result = {"date": args.date, "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores",
              "versions": _versions(), "checkpoint": args.checkpoint, "commands": args.command,
              "note": args.note, "rows": rows,
              "across_seeds": {"success_mean": float(success.mean()), "success_std": float(success.std())}}
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}: ogbench success {success.tolist()}, mean {success.mean():.3f} ± {success.std():.3f}")


if __name__ == "__main__":
    main()
