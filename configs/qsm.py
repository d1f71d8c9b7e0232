"""QSM with a DDPM loss (QAM's variant): 4×512 nets, T = 10, the seed's cosine schedule, min of 2 target Qs in the
backup; η = 1, α = 10 (QAM, cube-double) as the start of the seed's grid η, α ∈ {10, 30, 100}."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    lr=3e-4,
    batch_size=256,
    discount=0.99,
    tau=0.005,
    inv_temp=1.0,
    alpha=10.0,
    diffusion_steps=10,
    beta_schedule="cosine",
    q_grad_at="noisy",
    clip_sampler=True,
    num_critics=2,
    q_agg="min",
    actor_layer_norm=True,
)

TASK_OVERRIDES = {
    "cube-single": dict(inv_temp=1.0, alpha=10.0),
    "cube-double": dict(inv_temp=1.0, alpha=10.0),
    "antsoccer-arena": dict(inv_temp=1.0, alpha=10.0, discount=0.995),
    "pointmass": dict(inv_temp=1.0, alpha=10.0),
}
