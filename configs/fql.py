"""FQL: the FQL reference's defaults (4×512 nets, 10 Euler steps, mean of 2 target Qs) and the paper's α per task."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    lr=3e-4,
    batch_size=256,
    discount=0.99,
    tau=0.005,
    alpha=300.0,
    flow_steps=10,
    num_critics=2,
    q_agg="mean",
    normalize_q_loss=False,
    actor_layer_norm=True,
)

TASK_OVERRIDES = {
    "cube-single": dict(alpha=300.0),
    "cube-double": dict(alpha=300.0),
    "antsoccer-arena": dict(alpha=10.0, discount=0.995),
    "pointmass": dict(alpha=3.0),
}
