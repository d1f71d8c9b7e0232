"""Throughput of cube play-data generation (transitions/s); writes results/cube-data-speed-<card>.json.

`--backend mjx` (default): the JAX oracle collector (`envs.manipspace.oracle`), one jitted call of `--steps`
steps for each scene, physics backend (`--physics jax,warp`) and batch size, compiled ahead of time: compile
time, transitions/s of the call, peak device memory. `--backend ogbench-cpu`: OGBench's own oracle in its CPU
env, 1 worker and `--workers` workers, through `mjx_o2o.data.generate.collect_ogbench_cpu` (process start and env build included).

    python benchmarks/cube_data_speed.py                       # on the GPU
    python benchmarks/cube_data_speed.py --backend ogbench-cpu  # on a CPU box

Results are written after every measurement, so a run cut short keeps what it measured.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", "--xla_gpu_triton_gemm_any=true")

import jax  # noqa: E402
import mujoco  # noqa: E402

import envs  # noqa: E402
from envs.manipspace import oracle  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def mjx_throughput(scene: str, batch: int, steps: int, physics: str) -> dict:
    env = envs.make(scene, **envs.physics_options(scene, physics, batch))
    collect = oracle.batch_collector(env, steps)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    started = time.time()
    compiled = collect.lower(keys).compile()
    compile_s = time.time() - started
    started = time.time()
    jax.block_until_ready(compiled(keys))
    elapsed = time.time() - started
    stats = jax.devices()[0].memory_stats() or {}
    return {"backend": "mjx", "physics": physics, "scene": scene, "batch": batch, "steps": steps,
            "transitions_per_s": batch * steps / elapsed, "call_s": elapsed,
            "compile_s": compile_s, "peak_memory_gb": stats.get("peak_bytes_in_use", 0) / 2**30}


def cpu_throughput(scene: str, workers: int, episodes: int, steps: int) -> dict:
    from mjx_o2o.data.generate import OGBENCH_CPU_FAMILIES, collect_ogbench_cpu

    started = time.time()
    collect_ogbench_cpu(OGBENCH_CPU_FAMILIES[scene], episodes, steps, seed=0, workers=workers, desc=scene)
    elapsed = time.time() - started
    return {"backend": "ogbench-cpu", "scene": scene, "workers": workers, "episodes": episodes, "steps": steps,
            "transitions_per_s": episodes * steps / elapsed, "transitions_per_s_per_worker":
            episodes * steps / elapsed / workers, "wall_s": elapsed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backend", choices=("mjx", "ogbench-cpu"), default="mjx")
    parser.add_argument("--scenes", default="cube-single,cube-double")
    parser.add_argument("--batches", default="1024,4096", help="mjx: episodes per jitted call")
    parser.add_argument("--physics", default="jax", help="mjx: MJX backends to measure, comma-separated (jax, warp)")
    parser.add_argument("--steps", type=int, default=None, help="steps per episode (mjx 50, ogbench-cpu 1001)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="ogbench-cpu: the multi-worker run")
    parser.add_argument("--episodes", type=int, default=4, help="ogbench-cpu: episodes per worker")
    parser.add_argument("--out", default=None, help="result file (default results/cube-data-speed-<card>.json)")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()

    if args.backend == "mjx":
        card = jax.devices()[0].device_kind
        steps = args.steps or 50
    else:
        card = f"cpu-{os.cpu_count()}core"
        steps = args.steps or 1001
    out = Path(args.out) if args.out else RESULTS / f"cube-data-speed-{card.replace(' ', '-')}.json"
    if out.exists() and not args.overwrite:
        sys.exit(f"error: {out} exists; pass --overwrite to replace it or --out another file.")
    report = {"card": card, "date": datetime.datetime.now().isoformat(timespec="seconds"),
              "command": " ".join(["python"] + sys.argv), "jax": jax.__version__, "mujoco": mujoco.__version__,
              "platform": platform.platform(), "results": []}
    for scene in args.scenes.split(","):
        if args.backend == "mjx":
            runs = [lambda b=int(b), p=p: mjx_throughput(scene, b, steps, p)
                    for p in args.physics.split(",") for b in args.batches.split(",")]
        else:
            runs = [lambda w=w: cpu_throughput(scene, w, args.episodes * w, steps) for w in sorted({1, args.workers})]
        for run in runs:
            result = run()
            print(json.dumps(result), flush=True)
            report["results"].append(result)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
