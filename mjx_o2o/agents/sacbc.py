"""SAC+BC, the FQL paper's SAC+BC baseline (Park, Li, Levine 2025, "Flow Q-Learning").

SAC with a behaviour-cloning term and no entropy in the backup. The critic backs up the *mean* of the two target
Qs at a' ~ π(s'); the actor maximises the mean Q, stays near the data action through α‖a − a^π‖²/|A|, and keeps
entropy through a learned coefficient β tuned by dual descent toward the target entropy −|A|/2. It is scored
with the mean action tanh(μ(s)), as the FQL code evaluates its Gaussian actors (temperature 0).

Deliberate deviations from the FQL code (agents/sac.py with its BC term):
- LayerNorm sits before the activation (Dense → LayerNorm → GELU) in every network, the actor included, as the
  course's document has it; the FQL code puts it after the activation, and in the critics only.
- The critic loss is summed over the ensemble, the FQL code averages it: Adam's step does not depend on a loss's
  scale (up to its ε), so the two train alike, and every agent here weighs its critics the same way.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from mjx_o2o.agents.common import (AgentState, BaseConfig, aggregate, create_state, ensemble_td_loss, example_inputs,
                                   gradient_step, init_networks, td_target, update_targets)
from mjx_o2o.agents.networks import Ensemble, TanhGaussian, tanh_gaussian_sample


@dataclasses.dataclass(frozen=True)
class Config(BaseConfig):
    hidden_dims: tuple[int, ...] = (256, 256, 256, 256)  # the course's nets
    alpha: float = 100.0  # BC weight, from the course's grid {30, 100, 300, 1000}
    q_agg: str = "mean"
    target_entropy_scale: float = 0.5  # target entropy = −scale·|A|
    init_entropy_coef: float = 1.0
    sweepable: ClassVar[tuple[str, ...]] = ("alpha",)
    eval_deterministic: ClassVar[bool] = True


def _networks(config: Config, action_dim: int):
    return {"critic": Ensemble(config.hidden_dims, config.num_critics),
            "actor": TanhGaussian(config.hidden_dims, action_dim, config.actor_layer_norm)}


def init(rng: jax.Array, obs_size: int, action_size: int, config: Config) -> AgentState:
    obs, act, _ = example_inputs(obs_size, action_size)
    params = init_networks(rng, _networks(config, action_size), {"critic": (obs, act), "actor": (obs,)})
    params["log_entropy_coef"] = jnp.log(jnp.asarray(config.init_entropy_coef, jnp.float32))
    return create_state(config, params, target_keys=("critic",), action_size=action_size)


def update(state: AgentState, batch: dict, rng: jax.Array) -> tuple[AgentState, dict]:
    config = state.config
    nets = _networks(config, state.action_size)
    next_rng, pi_rng = jax.random.split(rng)
    obs, actions = batch["observations"], batch["actions"]
    target_entropy = -config.target_entropy_scale * state.action_size

    next_actions, _ = tanh_gaussian_sample(*nets["actor"].apply(state.params["actor"], batch["next_observations"]),
                                           next_rng)
    next_q = aggregate(nets["critic"].apply(state.target_params["critic"], batch["next_observations"], next_actions),
                       config.q_agg, config.q_std_coef)
    target_q = td_target(batch, config.discount, next_q)

    def loss_fn(params):
        qs = nets["critic"].apply(params["critic"], obs, actions)
        critic_loss = ensemble_td_loss(qs, target_q)

        pi_actions, log_prob = tanh_gaussian_sample(*nets["actor"].apply(params["actor"], obs), pi_rng)
        q_pi = aggregate(nets["critic"].apply(jax.lax.stop_gradient(params["critic"]), obs, pi_actions), "mean")
        entropy_coef = jnp.exp(params["log_entropy_coef"])
        bc_loss = jnp.mean(jnp.sum((actions - pi_actions) ** 2, axis=-1)) / state.action_size
        actor_loss = (-q_pi.mean() + state.hparams["alpha"] * bc_loss
                      + jax.lax.stop_gradient(entropy_coef) * log_prob.mean())
        entropy_loss = entropy_coef * jax.lax.stop_gradient(-log_prob.mean() - target_entropy)
        metrics = {"critic/loss": critic_loss, "critic/q_mean": qs.mean(), "critic/target_q": target_q.mean(),
                   "actor/loss": actor_loss, "actor/bc_loss": bc_loss, "actor/q_pi": q_pi.mean(),
                   "actor/entropy": -log_prob.mean(), "entropy/coef": entropy_coef, "entropy/loss": entropy_loss}
        return critic_loss + actor_loss + entropy_loss, metrics

    state, metrics = gradient_step(state, loss_fn)
    state = update_targets(state, config.tau)
    return state, metrics


def act(state: AgentState, obs: jax.Array, rng: jax.Array, deterministic: bool = False) -> jax.Array:
    """tanh(mean) when deterministic, a tanh-Gaussian sample otherwise."""
    mean, log_std = _networks(state.config, state.action_size)["actor"].apply(state.params["actor"], obs)
    if deterministic:
        return jnp.tanh(mean)
    return tanh_gaussian_sample(mean, log_std, rng)[0]
