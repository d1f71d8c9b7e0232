"""Defaults every agent shares (the seed's optimiser, batch, discount and target rate; two critics; layer-normed
actors) and the task overrides every agent shares; configs/<agent>.py adds its own values on top of each."""

DEFAULTS = dict(
    lr=3e-4,
    batch_size=256,
    discount=0.99,
    tau=0.005,
    num_critics=2,
    actor_layer_norm=True,
)

TASK_OVERRIDES = {
    "antsoccer-arena": dict(discount=0.995),
}
