"""QSM with a DDPM loss (QAM's variant): 4×512 nets, T = 10, the seed's cosine schedule, min of 2 target Qs in the
backup; η = 1, α = 10 (QAM, cube-double) as the start of the seed's grid η, α ∈ {10, 30, 100}."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    inv_temp=1.0,
    alpha=10.0,
    diffusion_steps=10,
    beta_schedule="cosine",
    q_grad_at="noisy",
    clip_sampler=True,
    q_agg="min",
)

TASK_OVERRIDES = {
    "cube-single": dict(inv_temp=1.0, alpha=10.0),
    "cube-double": dict(inv_temp=1.0, alpha=10.0),
    "antsoccer-arena": dict(inv_temp=1.0, alpha=10.0),
    "pointmass": dict(inv_temp=1.0, alpha=10.0),
}
