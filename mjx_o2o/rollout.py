"""Episodes of a policy, and what an episode's success, goals, return and length are, written once for every
evaluator: the trainer's (`train/trainer.py`, in MJX), the antsoccer experts' (the same, and the MJX side of
`benchmarks/antsoccer_expert_transfer.py`) and the host-stepped loop in OGBench's CPU env (`evaluate.py`), so
their numbers agree by construction.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

# An episode's success: its final step's (OGBench's metric), or any step's (tasks that draw a new goal on each
# success, such as the antsoccer experts' tasks, where the final step rarely sits on a goal).
SUCCESS_MODES = ("final", "any")


@struct.dataclass
class Episodes:
    """Running totals per episode: arrays over a batch of episodes, or floats for one host-stepped episode."""

    ended: Any  # 1 once the episode has ended (terminated or truncated); its later steps count for nothing
    final_success: Any  # the success of its last step
    goals: Any  # its steps with success: the goals reached, in tasks that draw a new goal on success
    episode_return: Any
    length: Any


def no_steps(zero) -> Episodes:
    """Totals before the first step; `zero` is `jnp.zeros(batch)` for a batch, `0.0` for one host episode."""
    return Episodes(ended=zero, final_success=zero, goals=zero, episode_return=zero, length=zero)


def record_step(episodes: Episodes, reward, success, done) -> Episodes:
    """The totals after one more step (success and done are 0 or 1). Arithmetic only, so the same definition
    runs on jax arrays inside `jit` and on the floats of a host loop."""
    active = 1.0 - episodes.ended
    return Episodes(ended=episodes.ended + active * done,
                    final_success=episodes.ended * episodes.final_success + active * success,
                    goals=episodes.goals + active * success,
                    episode_return=episodes.episode_return + active * reward,
                    length=episodes.length + active)


def successes(episodes: Episodes, mode: str):
    """Per episode, 1 where it succeeded under `mode` (see SUCCESS_MODES), else 0."""
    if mode == "final":
        return episodes.final_success
    if mode == "any":
        return (episodes.goals > 0) * 1.0
    raise ValueError(f"success mode must be one of {', '.join(SUCCESS_MODES)}, not {mode!r}.")


def summary(episodes: Episodes, mode: str) -> dict:
    """Means over a batch of episodes (numpy or jax arrays); goals per episode where success is any step's."""
    means = {"success_rate": successes(episodes, mode).mean(), "episode_return": episodes.episode_return.mean(),
             "episode_length": episodes.length.mean()}
    if mode == "any":
        means["goals_per_episode"] = episodes.goals.mean()
    return means


def rollout(step: Callable, act: Callable, state, max_steps: int, axis_name: str | None = None):
    """Step a batch of episodes from `state` (batched `step(state, actions)`; `act(obs, t)` gives step t's
    actions) until each has ended or `max_steps` have passed: (last state, `Episodes`).

    The loop stops once every episode has ended, so a policy whose episodes end early is evaluated in fewer env
    steps; the totals are those of stepping to `max_steps`. Under a vmap named `axis_name` it stops once every
    member's episodes have: a per-member predicate would make JAX merge each member's carry leaf by leaf with
    `select`, which breaks Warp's shared contact pool (its Data merges only through mjx.Data.where)."""

    def running(carry):
        t, _, episodes = carry
        unfinished = jnp.sum(episodes.ended == 0)
        if axis_name is not None:
            unfinished = jax.lax.psum(unfinished, axis_name)
        return (t < max_steps) & (unfinished > 0)

    def body(carry):
        t, state, episodes = carry
        state = step(state, act(state.obs, t))
        return t + 1, state, record_step(episodes, state.reward, state.metrics["success"], state.done)

    episodes = no_steps(jnp.zeros(state.obs.shape[0]))
    _, state, episodes = jax.lax.while_loop(running, body, (jnp.int32(0), state, episodes))
    return state, episodes
