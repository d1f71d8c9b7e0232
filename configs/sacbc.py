"""SAC+BC: the course's settings (4×256 nets, mean of 2 target Qs, target entropy −|A|/2); α from {30,100,300,1000}."""

DEFAULTS = dict(
    hidden_dims=(256, 256, 256, 256),
    alpha=100.0,
    q_agg="mean",
    target_entropy_scale=0.5,
    init_entropy_coef=1.0,
)

TASK_OVERRIDES = {
    "cube-single": dict(alpha=100.0),
    "cube-double": dict(alpha=100.0),
    "antsoccer-arena": dict(alpha=30.0),
    "pointmass": dict(alpha=3.0),
}
