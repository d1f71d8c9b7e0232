"""Cube play data of the two backends side by side; writes results/cube-data-compare.json.

Both backends run the same settings (scene, episodes, steps per episode): `mjx` is our JAX port of the
oracle in the MJX env (`envs.manipspace.oracle.collect_dataset`), `ogbench-cpu` the `ogbench` package's own
oracle in its CPU env (`collect_reference`, the reference). `--reference-episodes` adds a larger
ogbench-cpu sample (cheap on CPU) to show how much the small matched sample's statistics scatter.

Statistics (`oracle.dataset_statistics`, which `mjx-o2o data generate` also writes into each manifest), from the
stored observations and the oracle's targets:
- action mean / std per dimension, and the fraction of clipped (|a| >= 0.999) entries;
- sub-tasks: how many start per episode, their length, and the completion rate (target cube within 4 cm of
  its target when the plan ends), with its binomial standard error;
- cube displacement per episode: path length and start-to-end distance, per cube;
- fraction of time grasping: right-pad contact observation >= 0.2 (10 N) with a cube centre within 3 cm of
  the pinch point.

    python benchmarks/cube_data_compare.py --episodes 4 --steps 250 --reference-episodes 50

`--manifests NAME=PATH ...` compares full-size datasets instead, with no rollout: the statistics that
`mjx-o2o data generate` wrote into each manifest (e.g. the ogbench-cpu reference made on a workstation and the
mjx dataset a GPU run made), for one scene. Either way the report ends with a markdown table per scene.

    python benchmarks/cube_data_compare.py --manifests ogbench-cpu=ref/cube-double-play-v0.manifest.json \
        mjx=gpu/cube-double-play-v0.manifest.json --out benchmarks/results/cube-data-compare-full.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import jax

import envs
from envs.manipspace import oracle

RESULTS = Path(__file__).resolve().parent / "results"
def run_mjx(scene: str, episodes: int, steps: int, seed: int) -> tuple[dict, float]:
    env = envs.make(scene)
    started = time.time()
    data = oracle.collect_dataset(env, jax.random.PRNGKey(seed), episodes, steps, with_statistics=True)
    return data, time.time() - started


def run_reference(num_cubes: int, episodes: int, steps: int, seed: int) -> tuple[dict, float]:
    started = time.time()
    data = oracle.collect_reference(num_cubes, [(seed, i) for i in range(episodes)], steps, with_statistics=True)
    return data, time.time() - started


TABLE_ROWS = (("action mean (x, y, z, yaw, grip)", "action_mean"), ("action std", "action_std"),
              ("clipped fraction", "action_clipped_fraction"), ("sub-tasks per episode",
                                                                 "subtasks_completed_per_episode"),
              ("sub-task length (steps)", "subtask_length_mean"), ("sub-task completion", "subtask_completion_rate"),
              ("completion std. error", "subtask_completion_stderr"),
              ("steps with a stacking target", "stack_target_fraction"),
              ("cube path length / episode (m)", "cube_path_length_per_episode"),
              ("cube net displacement / episode (m)", "cube_net_displacement_per_episode"),
              ("time grasping", "grasping_fraction"))


def markdown_table(entry: dict) -> str:
    """One scene's statistics, a column per source, as the tables in docs/datasets.md."""
    def cell(value) -> str:
        if isinstance(value, list):
            return ", ".join(f"{v:.3f}" for v in value)
        return "n/a" if value is None else f"{value:.3f}"

    names = list(entry)
    lines = ["| statistic | " + " | ".join(f"{n} ({entry[n]['episodes']} × {entry[n]['steps_per_episode']})"
                                           for n in names) + " |",
             "|---|" + "---|" * len(names)]
    lines += [f"| {label} | " + " | ".join(cell(entry[n].get(key)) for n in names) + " |" for label, key in TABLE_ROWS]
    return "\n".join(lines)


def read_manifests(pairs: list[str]) -> tuple[str, dict]:
    """`NAME=PATH` manifests of one dataset -> (its name, {NAME: statistics + where they came from})."""
    entry, datasets = {}, set()
    for pair in pairs:
        name, sep, path = pair.partition("=")
        if not sep or not name:
            sys.exit(f"error: --manifests takes NAME=PATH pairs, got {pair!r}.")
        try:
            manifest = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as err:
            sys.exit(f"error: cannot read the manifest {path}: {err}.")
        if "statistics" not in manifest:
            sys.exit(f"error: {path} has no statistics: it was written before `data generate` recorded them, or "
                     "by a collector without them; regenerate that dataset with this version.")
        datasets.add(manifest["dataset"])
        source = {k: manifest.get(k) for k in ("backend", "physics", "seed", "config_hash", "workers", "version")}
        entry[name] = {**manifest["statistics"], "wall_s": manifest["timing"]["collect_s"],
                       "resumed_episodes": manifest["timing"].get("resumed_episodes"), "manifest": path, **source}
    if len(datasets) != 1:
        sys.exit(f"error: the manifests are of different datasets ({', '.join(sorted(datasets))}); compare one.")
    return datasets.pop(), entry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default="cube-single,cube-double")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--reference-episodes", type=int, default=50,
                        help="episodes of the larger ogbench-cpu sample (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--manifests", nargs="+", metavar="NAME=PATH",
                        help="compare these datasets' manifest statistics; no rollout")
    parser.add_argument("--out", default=str(RESULTS / "cube-data-compare.json"))
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        sys.exit(f"error: {out} exists; pass --overwrite to replace it or --out another file.")
    report = {"date": datetime.datetime.now().isoformat(timespec="seconds"),
              "command": " ".join(["python"] + sys.argv)}
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.manifests:  # nothing runs here: the numbers are the manifests'
        dataset, entry = read_manifests(args.manifests)
        report["scenes"] = {dataset.removesuffix("-play-v0"): entry}
        out.write_text(json.dumps(report, indent=2))
    else:
        report.update(device=jax.devices()[0].device_kind, jax=jax.__version__, scenes={})
        for scene in args.scenes.split(","):
            num_cubes = envs.make(scene).num_cubes
            entry = report["scenes"][scene] = {}
            runs = [("ogbench-cpu", lambda: run_reference(num_cubes, args.episodes, args.steps, args.seed)),
                    ("mjx", lambda: run_mjx(scene, args.episodes, args.steps, args.seed))]
            if args.reference_episodes:
                runs.append(("ogbench-cpu-large", lambda: run_reference(num_cubes, args.reference_episodes,
                                                                        args.steps, args.seed + 1)))
            for name, run in runs:
                data, seconds = run()
                episodes = len(data["terminals"]) // args.steps
                entry[name] = {**oracle.dataset_statistics(data, episodes, args.steps), "wall_s": round(seconds, 1)}
                print(scene, name, json.dumps(entry[name]), flush=True)
                out.write_text(json.dumps(report, indent=2))  # after every run: a long command keeps what it did
    for scene, entry in report["scenes"].items():
        print(f"\n**{scene}** ({out})\n\n{markdown_table(entry)}")

if __name__ == "__main__":
    main()
