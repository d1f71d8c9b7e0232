"""Where an offline FQL update's time goes on one device, and which levers move it.

One process measures, under whatever `XLA_FLAGS` it was started with (so a driver can compare flag sets, e.g.
CUDA-graph command buffers around the whole `lax.scan`):
- scanned updates/s as the run executes them (`trainer.offline_updates`; cube-double shapes: obs 37, action 5,
  4x512, alpha 300) for 1 and 8 vmapped runs, with the scan unrolled 1x and 4x, and for batch sizes 256 / 1024
  / 4096;
- Adam on one raveled parameter vector (the agents' `common.make_optimizer`, one fused update) against Adam per
  parameter array (`optax.adam`), the `leaf` option of a case;
- the 10-step Euler flow of the distillation target as a nested device loop or unrolled (the `flow` option);
- XLA's own cost analysis of one update: FLOPs and bytes accessed, hence the time one update would take at
  the card's peak FLOP rate and memory bandwidth (the floor), against the measured time;
- a SHA-256 of the parameters after one call, so two flag sets can be compared for bit-identical updates, not
  only for speed;
- with the `prof` option, a profiler trace of one timed call: kernels per update, the device's busy time per
  update against the wall time, and the kernels that take the most time.

    XLA_FLAGS=... python benchmarks/fql_speed_levers.py --label default --out benchmarks/results/fql-levers.jsonl

Appends one JSON line per measurement (label, XLA_FLAGS, card, date, numbers), so a cut-short run keeps what
it measured.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np
import optax

import configs
from mjx_o2o.agents import common, fql, get_agent, networks
from mjx_o2o.data import buffer as replay
from mjx_o2o.train.trainer import offline_updates

from train_speed import CUBE_DOUBLE, synthetic_data, timed, update_cost

RAVELED_ADAM = common.make_optimizer  # the agents' optimiser; the `leaf` cases swap in per-array Adam
CASE_OPTIONS = {"leaf", "flow", "prof"}

# Dense fp32 (TF32 tensor-core) peak and HBM bandwidth of the cards the device tool lends.
CARD_PEAKS = {"NVIDIA H100 80GB HBM3": {"tf32_flops": 494e12, "fp32_flops": 67e12, "hbm_bytes_s": 3.35e12},
              "NVIDIA H200": {"tf32_flops": 494e12, "fp32_flops": 67e12, "hbm_bytes_s": 4.8e12}}


def kernel_profile(compiled, args, updates: int) -> dict:
    """Where one call's time on the device goes, from a `jax.profiler` trace of it: kernels per update, the busy
    time of the device streams per update against the wall time, and the kernels that take the most time."""
    with tempfile.TemporaryDirectory() as trace_dir:
        jax.profiler.start_trace(trace_dir)
        started = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        wall = time.perf_counter() - started
        jax.profiler.stop_trace()
        traces = sorted(Path(trace_dir).rglob("*.xplane.pb"))
        if not traces:
            return {"profile_error": "the trace wrote no .xplane.pb"}
        profile = jax.profiler.ProfileData.from_file(str(traces[-1]))
    lines, kernels = {}, {}
    for plane in profile.planes:
        if not plane.name.startswith("/device:"):
            continue
        for line in plane.lines:
            events = [(event.name, event.duration_ns) for event in line.events]
            lines[f"{plane.name} {line.name}"] = len(events)
            if "stream" not in line.name.lower():
                continue
            for name, duration in events:
                count, total = kernels.get(name, (0, 0.0))
                kernels[name] = (count + 1, total + duration)
    busy_ns = sum(total for _, total in kernels.values())
    launches = sum(count for count, _ in kernels.values())
    top = sorted(kernels.items(), key=lambda item: -item[1][1])[:15]
    return {"profile_lines": lines, "profile_wall_s_per_update": wall / updates,
            "kernels_per_update": launches / updates, "device_busy_s_per_update": busy_ns * 1e-9 / updates,
            "mean_kernel_us": busy_ns * 1e-3 / max(launches, 1),
            "top_kernels": [{"name": name[:120], "per_update": count / updates, "us_per_update": total * 1e-3 / updates}
                            for name, (count, total) in top]}


def parameters_fingerprint(compiled, args) -> str:
    """SHA-256 of every parameter after one call of `compiled` (the first 16 hex digits): equal under two flag
    sets exactly when their updates are bit-identical."""
    (states, _), _ = compiled(*args)
    digest = hashlib.sha256()
    for leaf in jax.tree.leaves(states.params):
        digest.update(np.asarray(leaf).tobytes())
    return digest.hexdigest()[:16]


def measure(num_runs: int, batch_size: int, unroll: int, options: set[str], updates: int, data,
            repeats: int, cost: bool = True) -> dict:
    """One case's scanned updates/s and parameter hash; with `cost`, XLA's FLOPs and bytes of one update (one more
    compile)."""
    common.make_optimizer = optax.adam if "leaf" in options else RAVELED_ADAM
    fql.euler_flow = functools.partial(networks.euler_flow, unroll="flow" in options)
    agent = get_agent("fql")
    config = configs.agent_config("fql", "cube-double", overrides={
        "hidden_dims": CUBE_DOUBLE["hidden_dims"], "batch_size": batch_size})
    keys = jax.random.split(jax.random.PRNGKey(0), num_runs)
    states = jax.vmap(lambda k: agent.init(k, CUBE_DOUBLE["obs_size"], CUBE_DOUBLE["action_size"], config))(keys)
    chunk = jax.jit(jax.vmap(lambda s, r, d: offline_updates(agent, s, r, d, batch_size, updates, unroll),
                             in_axes=(0, 0, None)))
    compile_s, best, compiled = timed(chunk, states, keys, data, repeats=repeats)
    single = update_cost(jax.jit(agent.update).lower(
        jax.tree.map(lambda x: x[0], states),
        replay.sample(data, keys[0], batch_size), keys[0]).compile()) if cost else {}
    entry = {"runs": num_runs, "batch_size": batch_size, "unroll": unroll, "flat_adam": "leaf" not in options,
             "flow_unrolled": "flow" in options, "updates_per_call": updates,
             "compile_s": round(compile_s, 2), "seconds_per_update_per_run": best / updates,
             "updates_per_s_per_run": round(updates / best, 1),
             "updates_per_s_total": round(num_runs * updates / best, 1),
             **{k: single[k] for k in ("flops_per_update", "bytes_per_update") if k in single},
             "params_sha256": parameters_fingerprint(compiled, (states, keys, data))}
    if "prof" in options:
        entry.update(kernel_profile(compiled, (states, keys, data), updates))
    return entry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--label", required=True, help="name of this XLA_FLAGS setting")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--quick", action="store_true", help="tiny sizes, to check the script on a CPU")
    parser.add_argument("--cases", default="1/256/1/leaf,1/256/1,1/256/4,8/256/4,1/1024/4,1/4096/4",
                        help="runs/batch/unroll[/option...] cases; options: leaf (per-array Adam), flow (the Euler "
                             "flow's steps unrolled), prof (a profiler trace of one call)")
    args = parser.parse_args()
    if args.quick:
        CUBE_DOUBLE["hidden_dims"] = (32, 32)
    cases = [case.split("/") for case in args.cases.split(",")]
    for fields in cases:
        if len(fields) < 3 or not all(v.isdigit() for v in fields[:3]) or set(fields[3:]) - CASE_OPTIONS:
            parser.error(f"case {'/'.join(fields)!r}: runs/batch/unroll, optionally followed by /leaf, /flow, /prof")
    updates, repeats, size = (20, 1, 10_000) if args.quick else (1000, 3, 1_000_000)
    data = replay.from_arrays(synthetic_data(CUBE_DOUBLE["obs_size"], CUBE_DOUBLE["action_size"], size))
    card = jax.devices()[0].device_kind
    peaks = CARD_PEAKS.get(card)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for fields in cases:
        runs, batch, unroll = (int(v) for v in fields[:3])
        entry = measure(runs, batch, unroll, set(fields[3:]), updates, data, repeats)
        if peaks:
            entry["floor_s_tf32"] = entry["flops_per_update"] / peaks["tf32_flops"]
            entry["floor_s_fp32"] = entry["flops_per_update"] / peaks["fp32_flops"]
            entry["floor_s_hbm"] = entry["bytes_per_update"] / peaks["hbm_bytes_s"]
        entry.update(label=args.label, xla_flags=os.environ.get("XLA_FLAGS", ""), card=card,
                     jax=jax.__version__, date=datetime.datetime.now().isoformat(timespec="seconds"),
                     command=" ".join(["python"] + sys.argv))
        print(json.dumps(entry), flush=True)
        with args.out.open("a") as f:
            f.write(json.dumps(entry) + "\n")


if __name__ == "__main__":
    main()
