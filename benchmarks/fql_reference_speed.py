"""Offline FQL updates/s of this trainer beside the public FQL reference implementation's own `agent.update`
(github.com/seohongpark/fql, `agents/fql.py`), in one process, on one device, with the cube-double shapes
(obs 37, action 5, 4x512 MLPs, batch 256, 10 Euler flow steps, 2 critics, alpha 300), under whatever
`XLA_FLAGS` the process was started with.

The reference is not part of this repository: clone it (`git clone https://github.com/seohongpark/fql .ref/fql`,
a git-ignored path) and pass `--ref-dir`. Its `utils/networks.py` imports distrax for the Gaussian actors of its
other agents; where distrax is not installed an empty stand-in module takes its place (FQL's networks and update
never touch it).

Cases (`--cases`, comma-separated, run in the given order; each writes its JSON line as soon as it is measured):
- `ours/<runs>`: this trainer's offline phase as a run executes it (`trainer.offline_updates`: `lax.scan` over
  updates with batches sampled on the device, scan unroll as `RunConfig`'s default), `<runs>` runs vmapped as
  one program; with the parameters' SHA-256 after one call, for bit-identity checks across flag sets;
- `ref-host`: the reference as its `main.py` drives the offline phase: `Dataset` / `ReplayBuffer` on the host,
  `batch = train_dataset.sample(256)` (numpy), `agent, info = agent.update(batch)`, one jitted update per step
  (its tqdm bar and logging left out);
- `ref-device`: the reference's `agent.update` fed batches already on the device (64 batches sampled once and
  cycled), so the host's sampling and transfer are out and only its update and dispatch remain;
- `ours-loop`: this trainer's update driven as `ref-host` drives the reference's (`train_speed.bench_offline_loop`).

    python benchmarks/fql_reference_speed.py --ref-dir .ref/fql --label default --out results.jsonl \\
        --cases ours/1,ref-host,ref-device,ours/8

Appends one JSON line per case (label, XLA_FLAGS, card, date, versions, commits, command, numbers).
"""

from __future__ import annotations

import argparse
import datetime
import functools
import importlib.util
import json
import os
import subprocess
import sys
import time
import types
from pathlib import Path

import jax
import numpy as np

from mjx_o2o.data import buffer as replay
from mjx_o2o.train.config import RunConfig

from fql_speed_levers import measure
from train_speed import CUBE_DOUBLE, bench_offline_loop, synthetic_data

REF_BUFFER_SIZE = 2_000_000  # main.py's --buffer_size default: the dataset is copied into a buffer this large
DEVICE_BATCHES = 64


def import_reference(ref_dir: Path):
    """The reference's FQLAgent class and get_config, imported from its checkout."""
    if "distrax" not in sys.modules and importlib.util.find_spec("distrax") is None:
        stand_in = types.ModuleType("distrax")
        stand_in.__getattr__ = lambda name: type(name, (), {})
        sys.modules["distrax"] = stand_in
    if str(ref_dir.resolve()) not in sys.path:
        sys.path.insert(0, str(ref_dir.resolve()))
    from agents.fql import FQLAgent, get_config  # noqa: E402  (the reference's own modules)
    from utils.datasets import Dataset, ReplayBuffer  # noqa: E402
    return FQLAgent, get_config, Dataset, ReplayBuffer


@functools.cache
def reference_agent(ref_dir: Path, dataset_size: int, hidden_dims: tuple[int, ...]):
    """The reference agent and its training buffer, set up as its `main.py` sets them up for cube-double
    (`--agent.alpha=300`), on random transitions of the cube-double shapes."""
    FQLAgent, get_config, Dataset, ReplayBuffer = import_reference(ref_dir)
    np.random.seed(0)
    data = synthetic_data(CUBE_DOUBLE["obs_size"], CUBE_DOUBLE["action_size"], dataset_size)
    train_dataset = Dataset.create(**data)
    train_dataset = ReplayBuffer.create_from_initial_dataset(
        dict(train_dataset), size=max(min(REF_BUFFER_SIZE, 2 * dataset_size), train_dataset.size + 1))
    config = get_config()
    config.alpha = CUBE_DOUBLE["alpha"]
    config.actor_hidden_dims = config.value_hidden_dims = tuple(hidden_dims)
    example_batch = train_dataset.sample(1)
    agent = FQLAgent.create(0, example_batch["observations"], example_batch["actions"], config)
    return agent, train_dataset, config["batch_size"]


def time_reference(agent, next_batch, steps: int, repeats: int) -> dict:
    """Compile (the first update), then the best of `repeats` timed blocks of `steps` updates, each block ended by
    waiting for the device."""
    t = time.perf_counter()
    agent, info = agent.update(next_batch())
    jax.block_until_ready(agent)
    compile_s = time.perf_counter() - t
    for _ in range(20):
        agent, info = agent.update(next_batch())
    jax.block_until_ready(agent)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(steps):
            agent, info = agent.update(next_batch())
        jax.block_until_ready(agent)
        best = min(best, time.perf_counter() - t)
    return {"runs": 1, "steps": steps, "compile_s": round(compile_s, 2), "seconds_per_update": best / steps,
            "updates_per_s_per_run": round(steps / best, 1), "updates_per_s_total": round(steps / best, 1)}


def bench_reference(ref_dir: Path, on_device: bool, dataset_size: int, steps: int, repeats: int) -> dict:
    agent, train_dataset, batch_size = reference_agent(ref_dir, dataset_size, CUBE_DOUBLE["hidden_dims"])
    if on_device:
        batches = [jax.device_put(train_dataset.sample(batch_size)) for _ in range(DEVICE_BATCHES)]
        jax.block_until_ready(batches)
        counter = iter(range(10**12))
        next_batch = lambda: batches[next(counter) % DEVICE_BATCHES]
    else:
        next_batch = lambda: train_dataset.sample(batch_size)
    entry = time_reference(agent, next_batch, steps, repeats)
    parameters = sum(leaf.size for leaf in jax.tree.leaves(agent.network.params))
    return {"case": "ref-device" if on_device else "ref-host", **entry, "parameters_incl_target": int(parameters)}


def git_commit(path: Path) -> str | None:
    """HEAD of the git checkout whose top level is `path` (not of a repository that merely contains it)."""
    try:
        top, head = subprocess.run(["git", "-C", str(path), "rev-parse", "--show-toplevel", "HEAD"],
                                   capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError, ValueError):
        return None
    return head if Path(top).resolve() == path.resolve() else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ref-dir", type=Path, required=True, help="a checkout of github.com/seohongpark/fql")
    parser.add_argument("--label", required=True, help="name of this XLA_FLAGS setting")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--cases", default="ours/1,ref-host,ref-device,ours/8")
    parser.add_argument("--updates", type=int, default=1000, help="updates per timed call or block")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--commit", help="this repository's commit, where the tree carries no .git")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, to check the script on a CPU")
    args = parser.parse_args()
    cases = args.cases.split(",")
    for case in cases:
        runs = case.removeprefix("ours/")
        if case not in ("ref-host", "ref-device", "ours-loop") and not (case.startswith("ours/") and runs.isdigit()
                                                                           and int(runs) > 0):
            parser.error(f"case {case!r}: give ours/<runs>, ref-host, ref-device or ours-loop")
    if not (args.ref_dir / "agents" / "fql.py").is_file() and any(c.startswith("ref") for c in cases):
        parser.error(f"--ref-dir {args.ref_dir}: no agents/fql.py there; git clone "
                     "https://github.com/seohongpark/fql into it")
    if args.updates < 1 or args.repeats < 1:
        parser.error("--updates and --repeats must be at least 1")
    if args.quick:
        CUBE_DOUBLE["hidden_dims"] = (32, 32)
    dataset_size = 10_000 if args.quick else 1_000_000
    ref_commit_file = args.ref_dir / "COMMIT"  # where the checkout travels without its .git
    ref_commit = git_commit(args.ref_dir) or (ref_commit_file.read_text().strip() if ref_commit_file.is_file()
                                              else None)
    import flax
    import optax
    common = {"label": args.label, "xla_flags": os.environ.get("XLA_FLAGS", ""),
              "card": jax.devices()[0].device_kind, "backend": jax.default_backend(),
              "versions": {"jax": jax.__version__, "flax": flax.__version__, "optax": optax.__version__},
              "commit": args.commit or git_commit(Path(__file__).resolve().parents[1]), "reference_commit": ref_commit,
              "shapes": {**CUBE_DOUBLE, "hidden_dims": list(CUBE_DOUBLE["hidden_dims"]), "flow_steps": 10,
                         "dataset_size": dataset_size},
              "command": " ".join(["python"] + sys.argv), "quick": args.quick}
    data = None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for case in cases:
        if case.startswith("ours/"):
            if data is None:
                data = replay.from_arrays(synthetic_data(CUBE_DOUBLE["obs_size"], CUBE_DOUBLE["action_size"],
                                                         dataset_size))
            entry = {"case": "ours", **measure(int(case.removeprefix("ours/")), CUBE_DOUBLE["batch_size"],
                                               RunConfig().scan_unroll, set(), args.updates, data, args.repeats,
                                               cost=False)}
        elif case == "ours-loop":
            entry = {"case": case, **bench_offline_loop(1, args.updates, dataset_size)}
        else:
            entry = bench_reference(args.ref_dir, case == "ref-device", dataset_size, args.updates, args.repeats)
        entry.update(common, date=datetime.datetime.now().isoformat(timespec="seconds"))
        print(json.dumps(entry), flush=True)
        with args.out.open("a") as f:
            f.write(json.dumps(entry) + "\n")


if __name__ == "__main__":
    main()
