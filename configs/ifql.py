"""IFQL: FQL-reference nets (4×512, 10 Euler steps, 2 critics); τ from the seed's grid {0.85, 0.9, 0.95}; best-of-N
with N = 32 on cube and 64 on antsoccer (the FQL paper's IFQL settings)."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    lr=3e-4,
    batch_size=256,
    discount=0.99,
    tau=0.005,
    expectile=0.9,
    num_samples=32,
    flow_steps=10,
    num_critics=2,
    actor_layer_norm=True,
)

TASK_OVERRIDES = {
    "cube-single": dict(num_samples=32),
    "cube-double": dict(num_samples=32),
    "antsoccer-arena": dict(num_samples=64, discount=0.995),
    "pointmass": dict(num_samples=32),
}
