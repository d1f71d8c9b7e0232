"""Env-steps/s of the MJX cube envs vs batch size and solver settings; writes cube-speed-<card>.json.

For each variant (Newton iterations / line-search iterations / integrator) and batch size: compile time,
steady-state env-steps/s of a jitted `lax.scan` of `STEPS_PER_CALL` vmapped env steps (random actions), and
peak device memory. With `--reference` (npz from `cube_fidelity.py --write-reference`, CPU-env oracle
segments), each variant also reports its drift from OGBench's CPU env over 50 env steps, so speed and
agreement are measured together on the same card.

    XLA_FLAGS=--xla_gpu_triton_gemm_any=true python benchmarks/cube_speed.py --reference .fidelity_ref/segments.npz

`--impl warp` measures MJX's MuJoCo Warp backend instead (needs warp-lang 1.18.0): one env per batch size, its
shared contact pool sized `--warp-nconmax` contacts per world; each run then also reports the Warp overflow
flags raised in any world (a contact or constraint overflow drops contacts: the speed is then not comparable),
the most contacts in the pool, and the Warp solver's iteration count. Peak memory counts XLA's buffers only.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np

from envs.manipspace.cube_env import CubeEnv

from cube_fidelity import HORIZON, drift_summary
from env_speed import record, replay_observations, results_file, throughput


def warp_stats(state) -> dict:
    """Overflow flags (OR over worlds; sticky in MuJoCo Warp), pool contacts and solver iterations of a warp state."""
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType

    impl = state.data._impl
    flags = int(np.bitwise_or.reduce(np.asarray(impl.overflow).ravel()))
    bits = [f for f in OverflowType if f.value and f.value & (f.value - 1) == 0]  # single flags, not ALL
    return {"warp_overflow": [f.name for f in bits if flags & f.value],
            "warp_nacon": int(np.asarray(impl.nacon).max()), "warp_naconmax": int(impl.naconmax),
            "warp_solver_niter_max": int(np.asarray(impl.solver_niter).max())}


def throughput_from_reset(env: CubeEnv, batch: int, repeats: int) -> dict:
    """`throughput` from `batch` fresh resets, with the compile time of the batched reset."""
    reset = jax.jit(jax.vmap(env.reset))
    started = time.time()
    state = jax.block_until_ready(reset(jax.random.split(jax.random.PRNGKey(0), batch)))
    reset_compile = time.time() - started
    stats = warp_stats if env.impl == "warp" else None
    return {**throughput(env, state, repeats, final_stats=stats), "reset_compile_s": reset_compile}


def variant_drift(env: CubeEnv, reference: dict) -> dict:
    key = f"cube{env.num_cubes}"
    ours = replay_observations(env, reference[f"{key}_qpos"], reference[f"{key}_qvel"], reference[f"{key}_actions"])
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
    parser.add_argument("--impl", choices=("jax", "warp"), default="jax", help="MJX backend")
    parser.add_argument("--warp-nconmax", type=int, default=48, help="warp: contact-pool slots per world")
    parser.add_argument("--warp-njmax", type=int, default=128, help="warp: constraint rows per world")
    args = parser.parse_args()
    out, results = results_file(args.out_dir, "cube-speed" if args.impl == "jax" else f"cube-speed-{args.impl}")
    reference = dict(np.load(args.reference)) if args.reference else None
    variants = args.variants.split(",")
    for scene_index, num_cubes in enumerate(int(s) for s in args.scenes.split(",")):
        for index, variant in enumerate(variants if scene_index == 0 else variants[:1]):
            iterations, ls_iterations, integrator = variant.split("/")
            def make_env(worlds: int) -> CubeEnv:
                warp = {"impl": "warp", "warp_worlds": worlds, "warp_nconmax": args.warp_nconmax,
                        "warp_njmax": args.warp_njmax} if args.impl == "warp" else {}
                return CubeEnv(num_cubes, 1, solver_iterations=int(iterations), ls_iterations=int(ls_iterations),
                               integrator=integrator, **warp)

            first = index == 0 and scene_index == 0
            batches = [int(b) for b in args.batches.split(",")] if first else [args.variant_batch]
            scene = f"cube-{'single' if num_cubes == 1 else 'double'}"
            env = make_env(1)
            for batch in batches:
                env = make_env(batch) if args.impl == "warp" else env
                record(out, results, {"scene": scene, "variant": variant, "impl": args.impl,
                                      **throughput_from_reset(env, batch, args.repeats)})
            if reference is not None and scene_index == 0:
                episodes = len(reference[f"cube{num_cubes}_qpos"])
                drift_env = make_env(episodes) if args.impl == "warp" else env
                record(out, results, {"scene": scene, "variant": variant, "impl": args.impl,
                                      "drift_vs_ogbench_cpu": variant_drift(drift_env, reference)})
    print("wrote", out)


if __name__ == "__main__":
    main()
