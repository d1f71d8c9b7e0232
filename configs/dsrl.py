"""DSRL (QAM's variant): 4×512 nets, 10 Euler steps, 2 action and 2 latent critics; σ_z from the seed's grid
{0.8, 1.0, 1.2} (1.0 for cube-double, QAM); target entropy −0.5·|A| as QAM's code (the seed's text says −|A|,
i.e. target_entropy_scale = 1.0)."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    noise_scale=1.0,
    flow_steps=10,
    target_entropy_scale=0.5,
    init_entropy_coef=1.0,
)

TASK_OVERRIDES = {
    "cube-single": dict(noise_scale=1.0),
    "cube-double": dict(noise_scale=1.0),
    "antsoccer-arena": dict(noise_scale=1.0),
    "pointmass": dict(noise_scale=1.0),
}
