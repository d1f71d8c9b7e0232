"""Statistics and throughput of the antsoccer navigate collector with the experts in $MJX_O2O_EXPERTS.

    python benchmarks/navigate_stats.py --episodes 256 --steps 1001 --out results/navigate-stats.json

Runs `navigate.rollout_episodes` twice (compile + run, then run alone) and writes the dataset statistics of the
second rollout (ball displacement per episode, goals per episode, fraction of steps touching the ball, time in
each acting mode) with the collector's transitions/s, the card and the date; after the first rollout it writes
that one's statistics (no rate yet). It will not overwrite an --out that existed before it started.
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
from envs.locomotion import navigate
from mjx_o2o.experts import experts_dir, load_experts


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=256)
    parser.add_argument("--steps", type=int, default=1001, help="steps per episode (OGBench's navigate: 1001)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.out.exists():
        sys.exit(f"{args.out} exists; pick another --out.")
    env = envs.make("antsoccer-arena")
    experts = load_experts()
    apply_fns = tuple(experts[name][0] for name in ("walker", "dribbler"))
    params = tuple(experts[name][1] for name in ("walker", "dribbler"))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    timings = []
    for repeat in range(2):
        started = time.perf_counter()
        steps = navigate.rollout_episodes(env, apply_fns, params, jax.random.PRNGKey(args.seed + repeat),
                                          args.episodes, args.steps)
        jax.block_until_ready(steps)
        timings.append(time.perf_counter() - started)
        # written after each rollout: a call cut short after the first still returns its statistics
        result = {"command": " ".join(sys.argv), "device": jax.devices()[0].device_kind,
                  "date": datetime.date.today().isoformat(), "jax": jax.__version__, "experts": str(experts_dir()),
                  "episodes": args.episodes, "steps_per_episode": args.steps,
                  "first_call_s": round(timings[0], 2), "second_call_s": round(timings[-1], 2) if repeat else None,
                  "transitions_per_s": round(args.episodes * args.steps / timings[-1], 1) if repeat else None,
                  "statistics_of_call": repeat + 1, **navigate.navigate_statistics(steps)}
        args.out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
