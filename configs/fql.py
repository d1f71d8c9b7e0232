"""FQL: the FQL reference's defaults (4×512 nets, 10 Euler steps, mean of 2 target Qs) and the paper's α per task."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    alpha=300.0,
    flow_steps=10,
    q_agg="mean",
    normalize_q_loss=False,
)

TASK_OVERRIDES = {
    "cube-single": dict(alpha=300.0),
    "cube-double": dict(alpha=300.0),
    "antsoccer-arena": dict(alpha=10.0),
    "pointmass": dict(alpha=3.0),
}
