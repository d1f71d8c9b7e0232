"""One SHA-256 per episode of an OGBench-format dataset file: a cheap check that two machines made the same data.

The ogbench-cpu backend seeds episode i from (seed, i), so the first N episodes of any run with the same seed
must be byte-identical wherever C MuJoCo runs; compare the hash lists of two files (or of a short run against
a full dataset) instead of moving hundreds of MB.

    python benchmarks/episode_hashes.py data/cube-double-play-v0.npz --episodes 480 > hashes.json
    python benchmarks/episode_hashes.py data/cube-double-play-v0.npz --compare other-hashes.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

KEYS = ("observations", "actions", "terminals", "qpos", "qvel")


def episode_hashes(path: str, episodes: int | None = None) -> list[str]:
    """Hash of each episode's rows of every array, episode boundaries from `terminals`."""
    with np.load(path) as file:
        missing = [k for k in KEYS if k not in file.files]
        if missing:
            sys.exit(f"error: {path} lacks {', '.join(missing)}; is it an OGBench-format dataset file?")
        arrays = {k: file[k] for k in KEYS}
    ends = np.flatnonzero(arrays["terminals"]) + 1
    starts = np.r_[0, ends[:-1]]
    hashes = []
    for start, end in list(zip(starts, ends))[:episodes]:
        digest = hashlib.sha256()
        for key in KEYS:
            digest.update(np.ascontiguousarray(arrays[key][start:end]).tobytes())
        hashes.append(digest.hexdigest())
    return hashes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("path")
    parser.add_argument("--episodes", type=int, help="only the first N episodes")
    parser.add_argument("--compare", help="a JSON hash list (this script's output) to check against")
    args = parser.parse_args()
    if not args.compare:
        print(json.dumps({"path": args.path, "hashes": episode_hashes(args.path, args.episodes)}))
        return
    theirs = json.load(open(args.compare))["hashes"]
    ours = episode_hashes(args.path, args.episodes or len(theirs))
    count = min(len(ours), len(theirs))
    differ = [i for i in range(count) if ours[i] != theirs[i]]
    print(json.dumps({"compared": count, "identical": count - len(differ), "first_differing": differ[:10]}))
    sys.exit(1 if differ or count == 0 else 0)


if __name__ == "__main__":
    main()
