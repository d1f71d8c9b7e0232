"""QSM: Psenka et al. 2024, "Learning a Diffusion Model Policy from Rewards via Q-Score Matching".

Q-score matching with a DDPM loss, as QAM's QSM baseline (Li and Levine 2026). The policy is a T-step DDPM
ε-network ε(s, ã_t, t) with ã_t = √ᾱ_t a + √(1 − ᾱ_t) z. Its loss is
    mean‖ε(s, ã_t, t) − (−η ∇_a Q̄(s, ã_t))‖² + α·mean‖ε(s, ã_t, t) − z‖²   (means over action dimensions).
Sign: ε predicts the noise, i.e. ε ≈ −√(1 − ᾱ_t)·∇ log p_t, and the sampler *subtracts* ε, so aligning the
score with +η∇Q means regressing ε on −η∇Q. The course's final-project handout ("Offline-to-Online
Reinforcement Learning") prints `ε − η∇Q`; with its own sampler that would descend Q, so we follow QAM's code
(`−inv_temp · q_grad`). ∇_a Q̄ is the gradient of the *mean* of the target critic ensemble, taken at the noisy
action ã_t (QAM: score matching needs the field at the point the network sees; `q_grad_at = "data"` takes it at
the data action a instead, as the handout's text reads). The critic backs up min_i Q̄_i(s', a') with a' from the
DDPM sampler (the handout's Algorithm 2). The noise schedule is the cosine schedule of Nichol & Dhariwal with
s = 0.008 over T = `diffusion_steps` steps (the handout prints s = 0.08 and T = 1; the paper's s is 0.008 and
t/T runs over the diffusion steps), or QAM's default 'vp'. The gradient of all networks is clipped to global
norm 1 before Adam (`clip_grad_norm`), as QAM's optimiser does: ∇_a Q can be large early on, and the QSM target
grows with it.

Deliberate deviations from QAM's code (agents/dcgql.py, its QSM), each with the option that restores QAM's:
- The sampler is the course's Algorithm 2: the DDPM posterior mean and posterior variance β̂_t, on the cosine
  schedule. QAM jumps to the predicted clean action x̂_0 = (x_t − √(1 − ᾱ_t)·ε)/√ᾱ_t and adds √β_t·z, on its
  'vp' schedule (`sampler="qam"`, `beta_schedule="vp"`).
- The backup is the min over two target critics (q_agg 'min', the course's); QAM backs up mean − 0.5·std of 10
  (q_agg 'mean-std', num_critics 10).
- LayerNorm sits before the activation (Dense → LayerNorm → GELU) in every network, the ε-network included, as
  the course's document has it; QAM's ε-network is an MLP with Mish activations and Fourier time features and
  no LayerNorm, its critics put LayerNorm after the activation. No option restores these.
- The critic loss is summed over the ensemble (QAM averages it); with the gradient clipped, this weighs the
  critic's share of the norm more.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from mjx_o2o.agents.common import (AgentState, BaseConfig, aggregate, create_state, ensemble_td_loss, example_inputs,
                                   gradient_step, init_networks, td_target, update_targets)
from mjx_o2o.agents.networks import Ensemble, VectorField

COSINE_OFFSET = 0.008
MAX_BETA = 0.999
SAMPLERS = ("posterior", "qam")


@dataclasses.dataclass(frozen=True)
class Config(BaseConfig):
    hidden_dims: tuple[int, ...] = (512, 512, 512, 512)
    # η: the score is matched to η∇_a Q. 1 is QAM's tuned value on cube-double (its other tasks mostly use 10);
    # the course's grid {10, 30, 100} starts above it.
    inv_temp: float = 1.0
    alpha: float = 10.0  # weight of the plain DDPM (BC) loss; QAM's on cube-double
    clip_grad_norm: float = 1.0  # QAM's clip_by_global_norm(1.0) before Adam; 0: no clipping
    diffusion_steps: int = 10  # T
    beta_schedule: str = "cosine"  # 'cosine' (the course's) or 'vp' (QAM's default)
    sampler: str = "posterior"  # 'posterior' (the course's Algorithm 2) or 'qam' (jump to x̂_0, add √β_t·z)
    q_grad_at: str = "noisy"  # 'noisy' (∇Q at ã_t, QAM) or 'data' (∇Q at a)
    clip_sampler: bool = True  # clip each intermediate x_t to [−1, 1] while sampling
    q_agg: str = "min"  # critic backup over target Qs: 'min' as the course's
    sweepable: ClassVar[tuple[str, ...]] = ("inv_temp", "alpha")


@dataclasses.dataclass(frozen=True)
class Schedule:
    """Index t = 0..T; entry 0 is the clean data (β_0 = 0, ᾱ_0 = 1)."""

    betas: jax.Array
    alphas: jax.Array
    alpha_bars: jax.Array
    posterior_variances: jax.Array  # β̂_t = (1 − ᾱ_{t−1}) / (1 − ᾱ_t) · β_t


def ddpm_schedule(name: str, num_steps: int) -> Schedule:
    """β_1..β_T of the cosine (ᾱ_t = f(t)/f(0), f(t) = cos²((t/T + s)/(1 + s)·π/2)) or the VP schedule."""
    if name == "cosine":
        t = np.arange(num_steps + 1) / num_steps
        f = np.cos((t + COSINE_OFFSET) / (1 + COSINE_OFFSET) * np.pi / 2) ** 2
        alpha_bars = f / f[0]
        betas = np.clip(1.0 - alpha_bars[1:] / alpha_bars[:-1], 0.0, MAX_BETA)
    elif name == "vp":
        t = np.arange(1, num_steps + 1)
        beta_min, beta_max = 0.1, 10.0
        betas = 1.0 - np.exp(-beta_min / num_steps - 0.5 * (beta_max - beta_min) * (2 * t - 1) / num_steps**2)
    else:
        raise ValueError(f"beta_schedule must be 'cosine' or 'vp', not {name!r}.")
    betas = np.concatenate([[0.0], betas])
    alphas = 1.0 - betas
    alpha_bars = np.cumprod(alphas)
    posterior = np.concatenate([[0.0], (1.0 - alpha_bars[:-1]) / (1.0 - alpha_bars[1:]) * betas[1:]])
    return Schedule(*(jnp.asarray(x, jnp.float32) for x in (betas, alphas, alpha_bars, posterior)))


def _networks(config: Config, action_dim: int):
    return {"critic": Ensemble(config.hidden_dims, config.num_critics),
            "eps": VectorField(config.hidden_dims, action_dim, config.actor_layer_norm)}


def init(rng: jax.Array, obs_size: int, action_size: int, config: Config) -> AgentState:
    ddpm_schedule(config.beta_schedule, config.diffusion_steps)  # validates the name
    if config.sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, not {config.sampler!r}.")
    if config.q_grad_at not in ("noisy", "data"):
        raise ValueError(f"q_grad_at must be 'noisy' or 'data', not {config.q_grad_at!r}.")
    obs, act, t = example_inputs(obs_size, action_size)
    params = init_networks(rng, _networks(config, action_size), {"critic": (obs, act), "eps": (obs, act, t)})
    return create_state(config, params, target_keys=("critic",), action_size=action_size)


def _eps(state: AgentState, eps_params, obs: jax.Array, x: jax.Array, t: jax.Array) -> jax.Array:
    """ε(s, x_t, t), with the integer step t fed as t/T."""
    eps_net = _networks(state.config, state.action_size)["eps"]
    return eps_net.apply(eps_params, obs, x, t / state.config.diffusion_steps)


def ddpm_sample(state: AgentState, eps_params, obs: jax.Array, rng: jax.Array) -> jax.Array:
    """x_T ~ N(0, I), then T steps down to x_0, z = 0 at t = 1. 'posterior' (seed Algorithm 2):
    x_{t−1} = (x_t − β_t/√(1 − ᾱ_t)·ε)/√α_t + √β̂_t·z; 'qam': x_{t−1} = (x_t − √(1 − ᾱ_t)·ε)/√ᾱ_t + √β_t·z."""
    config = state.config
    schedule = ddpm_schedule(config.beta_schedule, config.diffusion_steps)
    init_rng, step_rng = jax.random.split(rng)
    shape = obs.shape[:-1] + (state.action_size,)

    def step(x, inputs):
        t, key = inputs
        eps = _eps(state, eps_params, obs, x, jnp.full(shape[:-1] + (1,), t, jnp.float32))
        noise = jnp.where(t > 1, jax.random.normal(key, shape), 0.0)
        if config.sampler == "qam":
            clean = (x - jnp.sqrt(1.0 - schedule.alpha_bars[t]) * eps) / jnp.sqrt(schedule.alpha_bars[t])
            x = clean + jnp.sqrt(schedule.betas[t]) * noise
        else:
            mean = (x - schedule.betas[t] / jnp.sqrt(1.0 - schedule.alpha_bars[t]) * eps) / jnp.sqrt(schedule.alphas[t])
            x = mean + jnp.sqrt(schedule.posterior_variances[t]) * noise
        return (jnp.clip(x, -1.0, 1.0) if config.clip_sampler else x), None

    steps = jnp.arange(config.diffusion_steps, 0, -1)
    actions, _ = jax.lax.scan(step, jax.random.normal(init_rng, shape),
                              (steps, jax.random.split(step_rng, config.diffusion_steps)))
    return jnp.clip(actions, -1.0, 1.0)


def eps_target(state: AgentState, obs: jax.Array, actions: jax.Array) -> jax.Array:
    """−η ∇_a mean_i Q̄_i(s, a): what ε regresses on, so that the sampler's step x − c·ε climbs Q."""
    critic = _networks(state.config, state.action_size)["critic"]
    q_sum = lambda a: aggregate(critic.apply(state.target_params["critic"], obs, a), "mean").sum()
    return -state.hparams["inv_temp"] * jax.grad(q_sum)(actions)


def update(state: AgentState, batch: dict, rng: jax.Array) -> tuple[AgentState, dict]:
    config = state.config
    nets = _networks(config, state.action_size)
    schedule = ddpm_schedule(config.beta_schedule, config.diffusion_steps)
    next_rng, time_rng, noise_rng = jax.random.split(rng, 3)
    obs, actions, next_obs = batch["observations"], batch["actions"], batch["next_observations"]

    next_actions = ddpm_sample(state, state.params["eps"], next_obs, next_rng)
    next_q = aggregate(nets["critic"].apply(state.target_params["critic"], next_obs, next_actions), config.q_agg,
                       config.q_std_coef)
    target_q = td_target(batch, config.discount, next_q)

    t = jax.random.randint(time_rng, actions.shape[:-1] + (1,), 1, config.diffusion_steps + 1)
    noise = jax.random.normal(noise_rng, actions.shape)
    alpha_bar = schedule.alpha_bars[t]
    noisy_actions = jnp.sqrt(alpha_bar) * actions + jnp.sqrt(1.0 - alpha_bar) * noise
    qsm_target = eps_target(state, obs, noisy_actions if config.q_grad_at == "noisy" else actions)

    def loss_fn(params):
        qs = nets["critic"].apply(params["critic"], obs, actions)
        critic_loss = ensemble_td_loss(qs, target_q)

        eps = _eps(state, params["eps"], obs, noisy_actions, t.astype(jnp.float32))
        qsm_loss = jnp.mean((eps - qsm_target) ** 2)
        ddpm_loss = jnp.mean((eps - noise) ** 2)
        actor_loss = qsm_loss + state.hparams["alpha"] * ddpm_loss
        metrics = {"critic/loss": critic_loss, "critic/q_mean": qs.mean(), "critic/target_q": target_q.mean(),
                   "actor/loss": actor_loss, "actor/qsm_loss": qsm_loss, "actor/ddpm_loss": ddpm_loss,
                   "actor/qsm_target_norm": jnp.linalg.norm(qsm_target, axis=-1).mean()}
        return critic_loss + actor_loss, metrics

    state, metrics = gradient_step(state, loss_fn)
    state = update_targets(state, config.tau)
    return state, metrics


def act(state: AgentState, obs: jax.Array, rng: jax.Array, deterministic: bool = False) -> jax.Array:
    """A DDPM sample in both modes: the sampler's noise is part of the policy QSM trains (as QAM acts)."""
    return ddpm_sample(state, state.params["eps"], obs, rng)
