"""IFQL, the FQL paper's IFQL baseline (Park, Li, Levine 2025, "Flow Q-Learning"): flow IQL, rejection sampling.

Q_i(s, a) regresses to r + γ·mask·V(s'); V(s) is the `expectile` of min_i Q̄_i(s, a) over data actions (target
Qs), so no policy action ever enters a backup. The actor is plain flow-matching BC (no one-step policy); acting
draws `num_samples` candidates from its 10-step Euler flow and keeps the one with the largest min_i Q_i. The
course's final-project handout ("Offline-to-Online Reinforcement Learning") applies rejection sampling at test
time; we use it for every action (evaluation and online collection), since the unfiltered BC flow is not the
policy the critic describes.

Deliberate deviation from the FQL code (agents/ifql.py), faithful otherwise in every loss term (its critic loss
is summed over the two critics, as ours): LayerNorm sits before the activation (Dense → LayerNorm → GELU) in every
network, the flow included, as the course's document has it; the FQL code puts it after the activation, and in
the critic and value networks only.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from mjx_o2o.agents.common import (AgentState, BaseConfig, aggregate, create_state, ensemble_td_loss, example_inputs,
                                   gradient_step, init_networks, td_target, update_targets)
from mjx_o2o.agents.networks import MLP, Ensemble, VectorField, euler_flow, flow_matching_loss


@dataclasses.dataclass(frozen=True)
class Config(BaseConfig):
    hidden_dims: tuple[int, ...] = (512, 512, 512, 512)  # the FQL reference's nets
    expectile: float = 0.9  # τ of the expectile loss on V, in [0.5, 1); from the course's grid {0.85, 0.9, 0.95}
    num_samples: int = 32  # N candidates of best-of-N sampling: the FQL paper's IFQL on cube
    flow_steps: int = 10
    sweepable: ClassVar[tuple[str, ...]] = ("expectile",)


def _networks(config: Config, action_dim: int):
    return {
        "critic": Ensemble(config.hidden_dims, config.num_critics),
        "value": MLP(config.hidden_dims, 1),
        "bc_flow": VectorField(config.hidden_dims, action_dim, config.actor_layer_norm),
    }


def init(rng: jax.Array, obs_size: int, action_size: int, config: Config) -> AgentState:
    obs, act, t = example_inputs(obs_size, action_size)
    params = init_networks(rng, _networks(config, action_size),
                           {"critic": (obs, act), "value": (obs,), "bc_flow": (obs, act, t)})
    return create_state(config, params, target_keys=("critic",), action_size=action_size)


def expectile_loss(diff: jax.Array, expectile: jax.Array) -> jax.Array:
    """ℓ₂^τ(x) = |τ − 1(x > 0)|·x² with x = V − Q̄ (seed eq. 11): V under Q̄ weighs τ, V over it 1 − τ."""
    weight = jnp.where(diff > 0, 1.0 - expectile, expectile)
    return jnp.mean(weight * diff**2)


def update(state: AgentState, batch: dict, rng: jax.Array) -> tuple[AgentState, dict]:
    config = state.config
    nets = _networks(config, state.action_size)
    obs, actions = batch["observations"], batch["actions"]

    target_q_data = aggregate(nets["critic"].apply(state.target_params["critic"], obs, actions), "min")

    def loss_fn(params):
        next_v = nets["value"].apply(jax.lax.stop_gradient(params["value"]), batch["next_observations"])[..., 0]
        target_q = td_target(batch, config.discount, next_v)
        qs = nets["critic"].apply(params["critic"], obs, actions)
        critic_loss = ensemble_td_loss(qs, target_q)

        v = nets["value"].apply(params["value"], obs)[..., 0]
        value_loss = expectile_loss(v - target_q_data, state.hparams["expectile"])

        bc_flow_loss = flow_matching_loss(lambda o, x, t: nets["bc_flow"].apply(params["bc_flow"], o, x, t),
                                          obs, actions, rng)
        metrics = {"critic/loss": critic_loss, "critic/q_mean": qs.mean(), "critic/target_q": target_q.mean(),
                   "value/loss": value_loss, "value/v_mean": v.mean(), "actor/bc_flow_loss": bc_flow_loss}
        return critic_loss + value_loss + bc_flow_loss, metrics

    state, metrics = gradient_step(state, loss_fn)
    state = update_targets(state, config.tau)
    return state, metrics


def candidate_actions(state: AgentState, obs: jax.Array, rng: jax.Array) -> jax.Array:
    """`num_samples` BC-flow actions per observation: shape obs.shape[:-1] + (N, |A|)."""
    config = state.config
    flow_net = _networks(config, state.action_size)["bc_flow"]
    repeated = jnp.broadcast_to(obs[..., None, :], obs.shape[:-1] + (config.num_samples, obs.shape[-1]))
    noise = jax.random.normal(rng, repeated.shape[:-1] + (state.action_size,))
    flow = lambda o, x, t: flow_net.apply(state.params["bc_flow"], o, x, t)
    return euler_flow(flow, repeated, noise, config.flow_steps)


def best_of_n(state: AgentState, obs: jax.Array, candidates: jax.Array) -> jax.Array:
    """The candidate (axis −2) with the largest min_i Q_i(s, a) (seed Algorithm 1)."""
    repeated = jnp.broadcast_to(obs[..., None, :], candidates.shape[:-1] + (obs.shape[-1],))
    critic = _networks(state.config, state.action_size)["critic"]
    scores = aggregate(critic.apply(state.params["critic"], repeated, candidates), "min")
    best = jnp.argmax(scores, axis=-1)
    return jnp.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]


def act(state: AgentState, obs: jax.Array, rng: jax.Array, deterministic: bool = False) -> jax.Array:
    """Best-of-N in both modes: the argmax over sampled candidates is already the greedy choice."""
    return best_of_n(state, obs, candidate_actions(state, obs, rng))
