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
import datetime
import functools
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.locomotion.antsoccer import AntSoccerEnv  # noqa: E402

STEPS_PER_CALL = 10
RESET_STATES = 256


@functools.cache
def initial_states(env: AntSoccerEnv, num_states: int = RESET_STATES):
    """A pool of fresh resets, tiled to each batch size so that reset compiles once per variant."""
    return jax.block_until_ready(jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), num_states)))


def throughput(env: AntSoccerEnv, batch: int, repeats: int, budget_s: float) -> dict:
    """Steady-state speed from at most `repeats` timed calls, fewer if they would take over `budget_s`."""
    def rollout(state, rng):
        def body(state, rng):
            action = jax.random.uniform(rng, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(state, action), None

        return jax.lax.scan(body, state, jax.random.split(rng, STEPS_PER_CALL))[0]

    state = jax.tree.map(lambda x: x[jnp.arange(batch) % x.shape[0]], initial_states(env))
    started = time.time()
    compiled = jax.jit(rollout).lower(state, jax.random.PRNGKey(1)).compile()
    compile_s = time.time() - started
    started = time.time()
    state = jax.block_until_ready(compiled(state, jax.random.PRNGKey(1)))
    repeats = max(1, min(repeats, int(budget_s / max(time.time() - started, 1e-6))))
    started = time.time()
    for i in range(repeats):
        state = compiled(state, jax.random.PRNGKey(2 + i))
    jax.block_until_ready(state)
    elapsed = time.time() - started
    stats = jax.devices()[0].memory_stats() or {}
    return {"batch": batch, "env_steps_per_s": batch * STEPS_PER_CALL * repeats / elapsed, "timed_calls": repeats,
            "step_compile_s": compile_s,
            "peak_memory_gb": stats.get("peak_bytes_in_use", 0) / 2**30,
            "finite": bool(jnp.all(jnp.isfinite(state.obs)))}


def variant_drift(env: AntSoccerEnv, reference: dict) -> dict:
    """Max and median |qpos_MJX − qpos_CPU| after 1, 10 and the last step of the reference rollouts."""

    @jax.jit
    def rollout(qpos, qvel, actions):
        state = jax.vmap(env.reset_to)(jax.random.split(jax.random.PRNGKey(0), qpos.shape[0]), qpos, qvel)

        def body(state, action):
            state = jax.vmap(env.step)(state, action)
            return state, state.obs

        return jax.lax.scan(body, state, jnp.swapaxes(actions, 0, 1))[1]

    ours = np.swapaxes(np.asarray(rollout(*(jnp.asarray(reference[k], jnp.float32)
                                            for k in ("qpos", "qvel", "actions")))), 0, 1)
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
    device = jax.devices()[0]
    card = getattr(device, "device_kind", device.platform).replace(" ", "-")
    out = args.out_dir / f"antsoccer-speed-{card}.json"
    results = {"card": device.device_kind, "date": datetime.datetime.now().isoformat(timespec="seconds"),
               "command": " ".join(sys.argv), "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__},
               "steps_per_call": STEPS_PER_CALL, "runs": []}
    reference = dict(np.load(args.reference)) if args.reference else None

    def record(run):
        results["runs"].append(run)
        print(json.dumps(run), flush=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(results, indent=1))

    for index, variant in enumerate(args.variants.split(",")):
        walls, iterations, ls_iterations = variant.split("/")
        env = AntSoccerEnv(1, iterations=int(iterations), ls_iterations=int(ls_iterations), walls=walls)
        if reference is not None:
            record({"variant": variant, "drift_vs_ogbench_cpu": variant_drift(env, reference)})
        batches = [int(b) for b in args.batches.split(",")] if index == 0 else [args.variant_batch]
        for batch in batches:
            record({"variant": variant, **throughput(env, batch, args.repeats, args.budget_s)})
    print("wrote", out)


if __name__ == "__main__":
    main()
