"""Plot how our speed scales on one card, from the result files the GPU benchmarks wrote:
offline FQL updates/s against batch size (`fql_speed_levers.py` lines), and cube-double env-steps/s against the
number of parallel envs for each MJX backend (`cube_speed.py` files).

    python benchmarks/speed_plot.py --card "NVIDIA H200" [--out benchmarks/results/scaling-NVIDIA-H200.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def update_rates(card: str) -> dict[int, float]:
    """Batch size -> updates/s of one run with the run's defaults (scan unrolled 4x, raveled Adam, rolled flow);
    the newest line wins."""
    rates = {}
    for line in (RESULTS / "fql-levers.jsonl").read_text().splitlines():
        entry = json.loads(line)
        default = entry["unroll"] == 4 and entry.get("flat_adam", True) and not entry.get("flow_unrolled", False)
        if entry["card"] == card and entry["runs"] == 1 and default:
            rates[entry["batch_size"]] = entry["updates_per_s_per_run"]
    return dict(sorted(rates.items()))


def env_rates(card: str) -> dict[str, dict[int, float]]:
    """Backend -> {num_envs: env-steps/s} of cube-double at OGBench's solver settings (Newton 100 / 50)."""
    slug = card.replace(" ", "-")
    curves = {}
    for impl, name in (("jax", f"cube-speed-{slug}.json"), ("warp", f"cube-speed-warp-{slug}.json")):
        path = RESULTS / name
        if not path.exists():
            continue
        runs = [r for r in json.loads(path.read_text())["runs"]
                if r.get("scene") == "cube-double" and r.get("variant") == "100/50/implicitfast" and "batch" in r
                and not r.get("warp_overflow")]
        if runs:
            curves[impl] = dict(sorted((r["batch"], r["env_steps_per_s"]) for r in runs))
    return curves


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--card", required=True, help="device_kind as the result files name it")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    updates, envs = update_rates(args.card), env_rates(args.card)
    if not updates and not envs:
        raise SystemExit(f"no results for card {args.card!r} in {RESULTS}")
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    if updates:
        batches = list(updates)
        left.plot(batches, list(updates.values()), marker="o", label="updates/s")
        left.plot(batches, [b * r for b, r in updates.items()], marker="s", label="samples/s (batch × updates/s)")
        left.set(xscale="log", yscale="log", xlabel="batch size", title="offline FQL, cube-double shapes, 1 run")
        left.set_xticks(batches, [str(b) for b in batches], minor=False)
        left.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        left.legend()
    for impl, curve in envs.items():
        right.plot(list(curve), list(curve.values()), marker="o", label=f"MJX {impl}")
    right.set(xscale="log", yscale="log", xlabel="parallel envs", ylabel="env-steps/s",
              title="cube-double, Newton 100 / 50, random actions")
    if envs:
        right.legend()
    for ax in (left, right):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(args.card)
    fig.tight_layout()
    out = args.out or RESULTS / f"scaling-{args.card.replace(' ', '-')}.png"
    out = out if out.suffix else out.with_suffix(".png")  # matplotlib would add it; say the real path
    fig.savefig(out, dpi=120)
    print("wrote", out)


if __name__ == "__main__":
    main()
