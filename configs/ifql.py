"""IFQL: FQL-reference nets (4×512, 10 Euler steps, 2 critics); τ from the seed's grid {0.85, 0.9, 0.95}; best-of-N
with N = 32 on cube and 64 on antsoccer (the FQL paper's IFQL settings)."""

DEFAULTS = dict(
    hidden_dims=(512, 512, 512, 512),
    expectile=0.9,
    num_samples=32,
    flow_steps=10,
)

TASK_OVERRIDES = {
    "cube-single": dict(num_samples=32),
    "cube-double": dict(num_samples=32),
    "antsoccer-arena": dict(num_samples=64),
    "pointmass": dict(num_samples=32),
}
