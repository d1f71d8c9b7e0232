"""What the env-speed benchmarks (cube_speed.py, antsoccer_speed.py) share: the timed rollout of random actions,
the replay of reference CPU-env rollouts, and a result file rewritten after each measurement."""

from __future__ import annotations

import datetime
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

STEPS_PER_CALL = 10


def throughput(env, state, repeats: int, budget_s: float | None = None, final_stats=None) -> dict:
    """Steady-state env-steps/s of a jitted `lax.scan` of `STEPS_PER_CALL` vmapped steps from `state` (a batch of
    env states) with uniform random actions, over `repeats` timed calls after a warm-up call; with `budget_s`,
    fewer calls where the warm-up says they would take longer than that (`timed_calls` then says how many).
    `final_stats(state) -> dict` adds entries computed on the last state."""
    batch = state.obs.shape[0]

    def rollout(state, rng):
        def body(state, rng):
            action = jax.random.uniform(rng, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(state, action), None

        return jax.lax.scan(body, state, jax.random.split(rng, STEPS_PER_CALL))[0]

    started = time.time()
    compiled = jax.jit(rollout).lower(state, jax.random.PRNGKey(1)).compile()
    compile_s = time.time() - started
    started = time.time()
    state = jax.block_until_ready(compiled(state, jax.random.PRNGKey(1)))
    if budget_s is not None:
        repeats = max(1, min(repeats, int(budget_s / max(time.time() - started, 1e-6))))
    started = time.time()
    for i in range(repeats):
        state = compiled(state, jax.random.PRNGKey(2 + i))
    jax.block_until_ready(state)
    elapsed = time.time() - started
    stats = jax.devices()[0].memory_stats() or {}
    return {"batch": batch, "env_steps_per_s": batch * STEPS_PER_CALL * repeats / elapsed,
            **({"timed_calls": repeats} if budget_s is not None else {}),
            "step_compile_s": compile_s,
            "peak_memory_gb": stats.get("peak_bytes_in_use", 0) / 2**30,
            "finite": bool(jnp.all(jnp.isfinite(state.obs))),
            **(final_stats(state) if final_stats is not None else {})}


def replay_observations(env, qpos, qvel, actions) -> np.ndarray:
    """Observations [episode, step, obs] of `env` reset to each reference start (qpos, qvel) and stepped with its
    recorded actions [episode, step, action]: what a drift from the CPU env is measured on."""

    @jax.jit
    def rollout(qpos, qvel, actions):
        state = jax.vmap(env.reset_to)(jax.random.split(jax.random.PRNGKey(0), qpos.shape[0]), qpos, qvel)

        def body(state, action):
            state = jax.vmap(env.step)(state, action)
            return state, state.obs

        return jax.lax.scan(body, state, jnp.swapaxes(actions, 0, 1))[1]

    return np.swapaxes(np.asarray(rollout(*(jnp.asarray(x, jnp.float32) for x in (qpos, qvel, actions)))), 0, 1)


def results_file(out_dir: Path, name: str) -> tuple[Path, dict]:
    """The path <out_dir>/<name>-<card>.json and its results so far: which card, when, the command, versions."""
    device = jax.devices()[0]
    card = getattr(device, "device_kind", device.platform).replace(" ", "-")
    results = {"card": device.device_kind, "date": datetime.datetime.now().isoformat(timespec="seconds"),
               "command": " ".join(sys.argv), "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__},
               "steps_per_call": STEPS_PER_CALL, "runs": []}
    return out_dir / f"{name}-{card}.json", results


def record(out: Path, results: dict, run: dict) -> None:
    """Add one measurement, print it and rewrite the file, so a sweep cut short keeps what it measured."""
    results["runs"].append(run)
    print(json.dumps(run), flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
