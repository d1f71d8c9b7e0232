"""Flow Q-learning: Park, Li, Levine 2025, "Flow Q-Learning" (its eq. 5-9).

A flow-matching BC policy v(s, x, t) models the data; a one-step policy π_ω(s, z) is distilled from its 10-step
Euler flow while maximising Q, so Q maximisation never backpropagates through the flow. The critic backs up
the mean of the target ensemble at the clipped one-step action.

Deliberate deviations from the FQL code (agents/fql.py), faithful otherwise in every loss term:
- LayerNorm sits before the activation (Dense → LayerNorm → GELU) in every network, actors included, as the
  course's document has it; the FQL code puts it after the activation, and in the critics only.
- The critic loss is summed over the ensemble, the FQL code averages it: Adam's step does not depend on a loss's
  scale (up to its ε), so the two train alike, and every agent here weighs its critics the same way.
- q_agg 'mean-std' (mean − ρ·std, QAM's pessimistic backup) applies to the backup only: the actor maximises the
  ensemble mean, as QAM's FQL does.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from mjx_o2o.agents.common import (AgentState, BaseConfig, aggregate, create_state, ensemble_td_loss, example_inputs,
                                   gradient_step, init_networks, td_target, update_targets)
from mjx_o2o.agents.networks import Ensemble, VectorField, euler_flow, flow_matching_loss


@dataclasses.dataclass(frozen=True)
class Config(BaseConfig):
    hidden_dims: tuple[int, ...] = (512, 512, 512, 512)  # the FQL reference's nets
    alpha: float = 300.0  # distillation weight: the FQL paper's on cube
    flow_steps: int = 10  # Euler steps of the BC flow
    q_agg: str = "mean"
    normalize_q_loss: bool = False  # scale the Q term by 1 / mean|Q| (stop-gradient), as the FQL reference's option
    sweepable: ClassVar[tuple[str, ...]] = ("alpha",)


def _networks(config: Config, action_dim: int):
    return {
        "critic": Ensemble(config.hidden_dims, config.num_critics),
        "bc_flow": VectorField(config.hidden_dims, action_dim, config.actor_layer_norm),
        "onestep": VectorField(config.hidden_dims, action_dim, config.actor_layer_norm),
    }


def init(rng: jax.Array, obs_size: int, action_size: int, config: Config) -> AgentState:
    obs, act, t = example_inputs(obs_size, action_size)
    params = init_networks(rng, _networks(config, action_size),
                           {"critic": (obs, act), "bc_flow": (obs, act, t), "onestep": (obs, act)})
    return create_state(config, params, target_keys=("critic",), action_size=action_size)


def _onestep_actions(state: AgentState, params: dict, obs: jax.Array, noise: jax.Array) -> jax.Array:
    nets = _networks(state.config, state.action_size)
    return jnp.clip(nets["onestep"].apply(params["onestep"], obs, noise), -1.0, 1.0)


def _noise(state: AgentState, obs: jax.Array, rng: jax.Array) -> jax.Array:
    return jax.random.normal(rng, obs.shape[:-1] + (state.action_size,))


def update(state: AgentState, batch: dict, rng: jax.Array) -> tuple[AgentState, dict]:
    config = state.config
    nets = _networks(config, state.action_size)
    next_rng, flow_rng, noise_rng = jax.random.split(rng, 3)
    obs, actions = batch["observations"], batch["actions"]

    next_obs = batch["next_observations"]
    next_actions = _onestep_actions(state, state.params, next_obs, _noise(state, next_obs, next_rng))
    next_q = aggregate(nets["critic"].apply(state.target_params["critic"], next_obs, next_actions),
                       config.q_agg, config.q_std_coef)
    actor_q_agg = "mean" if config.q_agg == "mean-std" else config.q_agg
    target_q = td_target(batch, config.discount, next_q)

    noise = jax.random.normal(noise_rng, actions.shape)
    flow = lambda o, x, t: nets["bc_flow"].apply(state.params["bc_flow"], o, x, t)
    flow_actions = jax.lax.stop_gradient(euler_flow(flow, obs, noise, config.flow_steps))

    def loss_fn(params):
        qs = nets["critic"].apply(params["critic"], obs, actions)
        critic_loss = ensemble_td_loss(qs, target_q)

        bc_flow_loss = flow_matching_loss(lambda o, x, t: nets["bc_flow"].apply(params["bc_flow"], o, x, t),
                                          obs, actions, flow_rng)
        onestep = nets["onestep"].apply(params["onestep"], obs, noise)
        distill_loss = jnp.mean((onestep - flow_actions) ** 2)
        q_pi = aggregate(nets["critic"].apply(jax.lax.stop_gradient(params["critic"]), obs,
                                              jnp.clip(onestep, -1.0, 1.0)), actor_q_agg)
        q_loss = -q_pi.mean()
        if config.normalize_q_loss:
            q_loss = q_loss / jax.lax.stop_gradient(jnp.abs(q_pi).mean() + 1e-6)
        actor_loss = bc_flow_loss + state.hparams["alpha"] * distill_loss + q_loss
        metrics = {"critic/loss": critic_loss, "critic/q_mean": qs.mean(), "critic/target_q": target_q.mean(),
                   "actor/loss": actor_loss, "actor/bc_flow_loss": bc_flow_loss, "actor/distill_loss": distill_loss,
                   "actor/q_loss": q_loss, "actor/q_pi": q_pi.mean()}
        return critic_loss + actor_loss, metrics

    state, metrics = gradient_step(state, loss_fn)
    state = update_targets(state, config.tau)
    return state, metrics


def act(state: AgentState, obs: jax.Array, rng: jax.Array, deterministic: bool = False) -> jax.Array:
    """One-step policy. Deterministic acting feeds z = 0 (the noise mode); otherwise z ~ N(0, I), as FQL evaluates."""
    noise = jnp.zeros(obs.shape[:-1] + (state.action_size,)) if deterministic else _noise(state, obs, rng)
    return _onestep_actions(state, state.params, obs, noise)
