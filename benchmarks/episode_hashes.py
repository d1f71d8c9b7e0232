"""One SHA-256 per episode of an OGBench-format dataset file: a cheap check that two machines made the same data.

The ogbench-cpu backend seeds episode i from (seed, i), so the first N episodes of any run with the same seed
must be byte-identical wherever C MuJoCo runs; compare the hash lists of two files (or of a short run against
a full dataset) instead of moving hundreds of MB.

    python benchmarks/episode_hashes.py data/cube-double-play-v0.npz --episodes 480 > hashes.json
    python benchmarks/episode_hashes.py data/cube-double-play-v0.npz --compare other-hashes.json

`--replay 0,1,287,288` plays those episodes again with OGBench's oracle (ogbench-cpu datasets only; episodes
past the training split are the `-val` file's) and checks they equal the file's: e.g. that a dataset made
across an interruption (`timing.resumed_episodes`) is the one an uninterrupted run makes.

    python benchmarks/episode_hashes.py data/cube-double-play-v0.npz --replay 0,287,288,1099
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

KEYS = ("observations", "actions", "terminals", "qpos", "qvel")


def read_dataset(path: str) -> dict[str, np.ndarray]:
    """The file's arrays, validated by the project's loader (a missing or corrupt file exits naming the fix)."""
    from mjx_o2o.data.datasets import DatasetError, read_npz

    try:
        arrays = read_npz(path)
    except DatasetError as err:
        sys.exit(f"error: {err}")
    missing = [k for k in KEYS if k not in arrays]
    if missing:
        sys.exit(f"error: {path} lacks {', '.join(missing)}; the hashes cover the stored states too, so pass a file "
                 "that has them (both backends write them).")
    return arrays


def episode_hashes(path: str, episodes: int | None = None) -> list[str]:
    """Hash of each episode's rows of every array, episode boundaries from `terminals`."""
    arrays = read_dataset(path)
    ends = np.flatnonzero(arrays["terminals"]) + 1
    starts = np.r_[0, ends[:-1]]
    hashes = []
    for start, end in list(zip(starts, ends))[:episodes]:
        digest = hashlib.sha256()
        for key in KEYS:
            digest.update(np.ascontiguousarray(arrays[key][start:end]).tobytes())
        hashes.append(digest.hexdigest())
    return hashes


def replay_matches(path: str, episode_ids: list[int], seed: int) -> dict[int, bool]:
    """Play `episode_ids` of an ogbench-cpu dataset again (episode i is seeded (seed, i)) and compare each."""
    from envs.manipspace import oracle

    files = [read_dataset(path), read_dataset(path.removesuffix(".npz") + "-val.npz")]
    steps = int(np.flatnonzero(files[0]["terminals"])[0]) + 1
    train_episodes = len(files[0]["terminals"]) // steps
    num_cubes = (files[0]["observations"].shape[1] - oracle.CUBE_OBS) // oracle.CUBE_OBS_STRIDE
    played = oracle.collect_reference(num_cubes, [(seed, i) for i in episode_ids], steps)
    matches = {}
    for j, episode in enumerate(episode_ids):
        file, row = (files[0], episode) if episode < train_episodes else (files[1], episode - train_episodes)
        matches[episode] = all(np.array_equal(played[k][j * steps:(j + 1) * steps],
                                              file[k][row * steps:(row + 1) * steps]) for k in KEYS)
    return matches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("path")
    parser.add_argument("--episodes", type=int, help="only the first N episodes")
    parser.add_argument("--compare", help="a JSON hash list (this script's output) to check against")
    parser.add_argument("--replay", help="comma-separated episode indices to play again and compare")
    parser.add_argument("--seed", type=int, default=0, help="the dataset's seed (its manifest's), for --replay")
    args = parser.parse_args()
    if args.replay:
        started = time.time()
        matches = replay_matches(args.path, [int(i) for i in args.replay.split(",")], args.seed)
        print(json.dumps({"identical": {str(k): v for k, v in matches.items()},
                          "replay_s": round(time.time() - started, 1)}))
        sys.exit(0 if all(matches.values()) else 1)
    if not args.compare:
        print(json.dumps({"path": args.path, "hashes": episode_hashes(args.path, args.episodes)}))
        return
    theirs = json.loads(Path(args.compare).read_text())["hashes"]
    ours = episode_hashes(args.path, args.episodes or len(theirs))
    count = min(len(ours), len(theirs))
    differ = [i for i in range(count) if ours[i] != theirs[i]]
    print(json.dumps({"compared": count, "identical": count - len(differ), "first_differing": differ[:10]}))
    sys.exit(1 if differ or count == 0 else 0)


if __name__ == "__main__":
    main()
