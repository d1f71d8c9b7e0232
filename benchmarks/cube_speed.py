"""Env-steps/s of the MJX cube envs vs batch size and solver settings; writes cube-speed-<card>.json.

For each variant (Newton iterations / line-search iterations / integrator) and batch size: compile time,
steady-state env-steps/s of a jitted `lax.scan` of `STEPS_PER_CALL` vmapped env steps (random actions), and
peak device memory. With `--reference` (npz from `cube_fidelity.py --write-reference`, CPU-env oracle
segments), each variant also reports its drift from OGBench's CPU env over 50 env steps, so speed and
agreement are measured together on the same card.

    XLA_FLAGS=--xla_gpu_triton_gemm_any=true python benchmarks/cube_speed.py --reference .fidelity_ref/segments.npz
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.cube_fidelity import HORIZON, drift_summary  # noqa: E402
from envs.manipspace.cube_env import CubeEnv  # noqa: E402

STEPS_PER_CALL = 10


def throughput(env: CubeEnv, batch: int, repeats: int) -> dict:
    def rollout(state, rng):
        def body(state, rng):
            action = jax.random.uniform(rng, (batch, 5), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(state, action), None

        state, _ = jax.lax.scan(body, state, jax.random.split(rng, STEPS_PER_CALL))
        return state

    reset = jax.jit(jax.vmap(env.reset))
    started = time.time()
    state = jax.block_until_ready(reset(jax.random.split(jax.random.PRNGKey(0), batch)))
    reset_compile = time.time() - started
    run = jax.jit(rollout)
    started = time.time()
    compiled = run.lower(state, jax.random.PRNGKey(1)).compile()
    compile_s = time.time() - started
    state = jax.block_until_ready(compiled(state, jax.random.PRNGKey(1)))
    started = time.time()
    for i in range(repeats):
        state = compiled(state, jax.random.PRNGKey(2 + i))
    jax.block_until_ready(state)
    elapsed = time.time() - started
    stats = jax.devices()[0].memory_stats() or {}
    return {"batch": batch, "env_steps_per_s": batch * STEPS_PER_CALL * repeats / elapsed,
            "step_compile_s": compile_s, "reset_compile_s": reset_compile,
            "peak_memory_gb": stats.get("peak_bytes_in_use", 0) / 2**30,
            "finite": bool(jnp.all(jnp.isfinite(state.obs)))}


def variant_drift(env: CubeEnv, reference: dict) -> dict:
    key = f"cube{env.num_cubes}"
    qpos, qvel = reference[f"{key}_qpos"], reference[f"{key}_qvel"]
    actions = jnp.asarray(reference[f"{key}_actions"], jnp.float32)

    @jax.jit
    def rollout(qpos, qvel, actions):
        state = jax.vmap(env.reset_to)(jax.random.split(jax.random.PRNGKey(0), qpos.shape[0]), qpos, qvel)

        def body(state, action):
            state = jax.vmap(env.step)(state, action)
            return state, state.obs

        return jax.lax.scan(body, state, jnp.swapaxes(actions, 0, 1))[1]

    ours = np.swapaxes(np.asarray(rollout(jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32), actions)), 0, 1)
    summary = drift_summary(ours, reference[f"{key}_obs"][:, :HORIZON], env.num_cubes)
    return {k: (v if not isinstance(v, list) else {"step1": v[0], "step10": v[9], "step50": v[49]})
            for k, v in summary.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", default="1,64,512,4096,16384")
    parser.add_argument("--variant-batch", type=int, default=4096, help="batch for the solver-variant sweep")
    parser.add_argument("--variants", default="100/50/implicitfast,10/10/implicitfast,4/8/implicitfast",
                        help="iterations/ls_iterations/integrator, comma-separated; the first scene's first variant gets all "
                             "batches, its other variants --variant-batch; later scenes the first variant only")
    parser.add_argument("--scenes", default="2,1")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--reference", type=Path)
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    device = jax.devices()[0]
    card = getattr(device, "device_kind", device.platform).replace(" ", "-")
    out = args.out_dir / f"cube-speed-{card}.json"
    results = {"card": device.device_kind, "date": datetime.datetime.now().isoformat(timespec="seconds"),
               "command": " ".join(sys.argv), "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__},
               "steps_per_call": STEPS_PER_CALL, "runs": []}
    reference = dict(np.load(args.reference)) if args.reference else None
    variants = args.variants.split(",")
    for scene_index, num_cubes in enumerate(int(s) for s in args.scenes.split(",")):
        for index, variant in enumerate(variants if scene_index == 0 else variants[:1]):
            iterations, ls_iterations, integrator = variant.split("/")
            env = CubeEnv(num_cubes, 1, solver_iterations=int(iterations), ls_iterations=int(ls_iterations),
                          integrator=integrator)
            first = index == 0 and scene_index == 0
            batches = [int(b) for b in args.batches.split(",")] if first else [args.variant_batch]
            for batch in batches:
                run = {"scene": f"cube-{'single' if num_cubes == 1 else 'double'}", "variant": variant,
                       **throughput(env, batch, args.repeats)}
                results["runs"].append(run)
                print(json.dumps(run), flush=True)
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text(json.dumps(results, indent=1))
            if reference is not None and scene_index == 0:
                run = {"scene": f"cube-{'single' if num_cubes == 1 else 'double'}", "variant": variant,
                       "drift_vs_ogbench_cpu": variant_drift(env, reference)}
                results["runs"].append(run)
                print(json.dumps(run), flush=True)
                out.write_text(json.dumps(results, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
