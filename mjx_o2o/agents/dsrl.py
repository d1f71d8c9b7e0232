"""DSRL: Wagenmaker et al. 2025, "Steering Your Diffusion Policy with Latent Space Reinforcement Learning".

As the QAM code (Li and Levine 2026) implements it: RL in the noise space of a BC flow that is itself trained.
Networks: an action critic Q (ensemble), a latent critic Q^z(s, w) over flow noise w, a flow-matching BC policy
with an EMA target π̄^BC (rate `tau`), and a tanh-Gaussian latent policy π^z(s) with a learned entropy
coefficient. The latent policy's output z ∈ [−1, 1]^|A| is scaled by σ_z = `noise_scale` before it reaches
the flow, as in the course's final-project handout and QAM's code: w = σ_z·z and a = π̄^BC(s, w).
- Q: y = r + γ·mask·mean_j Q̄_j(s', π̄^BC(s', σ_z z')), z' ~ π^z(s').
- Q^z: regressed on w ~ N(0, I) to mean_j Q_j(s, π̄^BC(s, w)), so Q^z(s, w) ≈ Q(s, flow(s, w)) on the flow's
  own noise distribution, and π^z is judged at the same input w = σ_z z it feeds the flow.
- π^z: SAC primal min E[β log π^z − mean_i Q^z_i(s, σ_z z)] (reparameterised); dual on β toward the target
  entropy −`target_entropy_scale`·|A|.
Actions (acting and backups) come from the target flow π̄^BC, as QAM does; it is scored with sampled latents, as
QAM evaluates it.

Deliberate deviations from QAM's code (agents/dsrl.py):
- LayerNorm sits before the activation (Dense → LayerNorm → GELU) in every network, actors included, as the
  course's document has it; QAM puts it after the activation, and in the critics only.
- The target entropy is −0.5·|A| (`target_entropy_scale`), QAM's value; the course's text says −|A|.
- Every latent critic Q^z_i regresses on the *mean* of the action critics at (s, π̄^BC(s, w)); QAM regresses
  each Q^z_i on its own Q_i. The mean is the noise-space value the latent actor maximises (the mean of Q^z, as
  QAM's actor), so each member is fitted to it directly rather than through a pairing of members.
- The backup is the mean of two target critics (q_agg 'mean'), the FQL paper's setting; QAM backs up
  mean − 0.5·std of 10 (q_agg 'mean-std', num_critics 10: docs/references.md).
- The critic losses are summed over the ensemble (QAM averages them), so every agent here weighs its critics
  the same way; Adam's step does not depend on a loss's scale (up to its ε), so the two train alike.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from mjx_o2o.agents.common import (AgentState, BaseConfig, aggregate, create_state, ensemble_td_loss, example_inputs,
                                   gradient_step, init_networks, td_target, update_targets)
from mjx_o2o.agents.networks import (Ensemble, TanhGaussian, VectorField, euler_flow, flow_matching_loss,
                                     tanh_gaussian_sample)


@dataclasses.dataclass(frozen=True)
class Config(BaseConfig):
    hidden_dims: tuple[int, ...] = (512, 512, 512, 512)
    noise_scale: float = 1.0  # σ_z: latent action z ∈ [−1, 1]^|A| enters the flow as σ_z·z; QAM's on cube-double
    flow_steps: int = 10
    target_entropy_scale: float = 0.5  # target entropy = −scale·|A|: 0.5 as QAM's code; the course's text says 1.0
    q_agg: str = "mean"  # the backup over target critics; 'mean-std' is QAM's pessimistic one
    init_entropy_coef: float = 1.0
    sweepable: ClassVar[tuple[str, ...]] = ("noise_scale",)


def _networks(config: Config, action_dim: int):
    return {
        "critic": Ensemble(config.hidden_dims, config.num_critics),
        "latent_critic": Ensemble(config.hidden_dims, config.num_critics),
        "bc_flow": VectorField(config.hidden_dims, action_dim, config.actor_layer_norm),
        "latent_actor": TanhGaussian(config.hidden_dims, action_dim, config.actor_layer_norm),
    }


def init(rng: jax.Array, obs_size: int, action_size: int, config: Config) -> AgentState:
    obs, act, t = example_inputs(obs_size, action_size)
    params = init_networks(rng, _networks(config, action_size), {
        "critic": (obs, act), "latent_critic": (obs, act), "bc_flow": (obs, act, t), "latent_actor": (obs,)})
    params["log_entropy_coef"] = jnp.log(jnp.asarray(config.init_entropy_coef, jnp.float32))
    return create_state(config, params, target_keys=("critic", "bc_flow"), action_size=action_size)


def target_entropy(state: AgentState) -> float:
    return -state.config.target_entropy_scale * state.action_size


def _flow_actions(state: AgentState, obs: jax.Array, flow_noise: jax.Array) -> jax.Array:
    """π̄^BC(s, w): the EMA flow integrated from noise w."""
    flow_net = _networks(state.config, state.action_size)["bc_flow"]
    flow = lambda o, x, t: flow_net.apply(state.target_params["bc_flow"], o, x, t)
    return euler_flow(flow, obs, flow_noise, state.config.flow_steps)


def update(state: AgentState, batch: dict, rng: jax.Array) -> tuple[AgentState, dict]:
    config = state.config
    nets = _networks(config, state.action_size)
    next_rng, distill_rng, flow_rng, pi_rng = jax.random.split(rng, 4)
    obs, actions, next_obs = batch["observations"], batch["actions"], batch["next_observations"]
    noise_scale = state.hparams["noise_scale"]

    next_latent, _ = tanh_gaussian_sample(*nets["latent_actor"].apply(state.params["latent_actor"], next_obs),
                                          next_rng)
    next_actions = _flow_actions(state, next_obs, noise_scale * next_latent)
    next_q = aggregate(nets["critic"].apply(state.target_params["critic"], next_obs, next_actions), config.q_agg,
                       config.q_std_coef)
    target_q = td_target(batch, config.discount, next_q)

    distill_noise = jax.random.normal(distill_rng, actions.shape)
    distill_actions = _flow_actions(state, obs, distill_noise)

    def loss_fn(params):
        qs = nets["critic"].apply(params["critic"], obs, actions)
        critic_loss = ensemble_td_loss(qs, target_q)

        distill_target = aggregate(nets["critic"].apply(jax.lax.stop_gradient(params["critic"]), obs,
                                                        distill_actions), "mean")
        latent_qs = nets["latent_critic"].apply(params["latent_critic"], obs, distill_noise)
        latent_critic_loss = jnp.sum(jnp.mean((latent_qs - distill_target) ** 2, axis=-1))

        bc_flow_loss = flow_matching_loss(lambda o, x, t: nets["bc_flow"].apply(params["bc_flow"], o, x, t),
                                          obs, actions, flow_rng)

        latent, log_prob = tanh_gaussian_sample(*nets["latent_actor"].apply(params["latent_actor"], obs), pi_rng)
        q_latent = aggregate(nets["latent_critic"].apply(jax.lax.stop_gradient(params["latent_critic"]), obs,
                                                         noise_scale * latent), "mean")
        entropy_coef = jnp.exp(params["log_entropy_coef"])
        latent_actor_loss = jnp.mean(jax.lax.stop_gradient(entropy_coef) * log_prob - q_latent)
        entropy_loss = entropy_coef * jax.lax.stop_gradient(-log_prob.mean() - target_entropy(state))
        metrics = {"critic/loss": critic_loss, "critic/q_mean": qs.mean(), "critic/target_q": target_q.mean(),
                   "latent_critic/loss": latent_critic_loss, "latent_critic/q_mean": latent_qs.mean(),
                   "actor/bc_flow_loss": bc_flow_loss, "actor/loss": latent_actor_loss,
                   "actor/q_latent": q_latent.mean(), "actor/entropy": -log_prob.mean(),
                   "entropy/coef": entropy_coef, "entropy/loss": entropy_loss}
        return critic_loss + latent_critic_loss + bc_flow_loss + latent_actor_loss + entropy_loss, metrics

    state, metrics = gradient_step(state, loss_fn)
    state = update_targets(state, config.tau)
    return state, metrics


def act(state: AgentState, obs: jax.Array, rng: jax.Array, deterministic: bool = False) -> jax.Array:
    """π̄^BC(s, σ_z z) with z = tanh(mean) when deterministic, z ~ π^z(s) otherwise."""
    mean, log_std = _networks(state.config, state.action_size)["latent_actor"].apply(state.params["latent_actor"],
                                                                                      obs)
    latent = jnp.tanh(mean) if deterministic else tanh_gaussian_sample(mean, log_std, rng)[0]
    return _flow_actions(state, obs, state.hparams["noise_scale"] * latent)
