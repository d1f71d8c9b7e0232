"""Env-steps/s of the MJX antsoccer env vs batch size and model variant; writes antsoccer-speed-<card>.json.

For each variant (walls / Newton iterations / line-search iterations) and batch size: compile time, steady-state
env-steps/s of a jitted `lax.scan` of `STEPS_PER_CALL` vmapped env steps with uniform random actions, and peak
device memory. The first variant gets every batch size, the others `--variant-batch` only. With `--reference`
(npz from `antsoccer_fidelity.py`, OGBench CPU-env rollouts), each variant also reports its drift from the CPU
env on the same card.

    XLA_FLAGS=--xla_gpu_triton_gemm_any=true python benchmarks/antsoccer_speed.py \
        --reference benchmarks/results/antsoccer-fidelity-reference.npz
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from envs.locomotion.antsoccer import AntSoccerEnv

from env_speed import record, replay_observations, results_file, throughput

RESET_STATES = 256


@functools.cache
def initial_states(env: AntSoccerEnv, num_states: int = RESET_STATES):
    """A pool of fresh resets, tiled to each batch size so that reset compiles once per variant."""
    return jax.block_until_ready(jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_states)))


def pooled_states(env: AntSoccerEnv, batch: int):
    """`batch` env states, cycling through the reset pool."""
    return jax.tree.map(lambda x: x[jnp.arange(batch) % x.shape[0]], initial_states(env))


def variant_drift(env: AntSoccerEnv, reference: dict) -> dict:
    """Max and median |qpos_MJX − qpos_CPU| after 1, 10 and the last step of the reference rollouts."""
    ours = replay_observations(env, reference["qpos"], reference["qvel"], reference["actions"])
    gap = np.abs(ours[..., :22] - reference["obs"][..., :22]).max(axis=-1)
    steps = sorted({0, 9, gap.shape[1] - 1})
    return {f"step{s + 1}": {"qpos_max_abs": float(gap[:, s].max()), "qpos_median_abs": float(np.median(gap[:, s]))}
            for s in steps}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", default="1,64,512,4096,16384")
    parser.add_argument("--variant-batch", type=int, default=4096, help="batch for the other variants")
    parser.add_argument("--variants", default="planes/4/8,boxes/4/8,planes/100/50",
                        help="walls/iterations/ls_iterations, comma-separated; the first gets all batches")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--budget-s", type=float, default=5.0, help="timing budget per measurement")
    parser.add_argument("--reference", type=Path)
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    out, results = results_file(args.out_dir, "antsoccer-speed")
    reference = dict(np.load(args.reference)) if args.reference else None
    for index, variant in enumerate(args.variants.split(",")):
        walls, iterations, ls_iterations = variant.split("/")
        env = AntSoccerEnv(1, iterations=int(iterations), ls_iterations=int(ls_iterations), walls=walls)
        if reference is not None:
            record(out, results, {"variant": variant, "drift_vs_ogbench_cpu": variant_drift(env, reference)})
        batches = [int(b) for b in args.batches.split(",")] if index == 0 else [args.variant_batch]
        for batch in batches:
            record(out, results, {"variant": variant,
                                  **throughput(env, pooled_states(env, batch), args.repeats, args.budget_s)})
    print("wrote", out)


if __name__ == "__main__":
    main()
