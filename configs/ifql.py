"""IFQL's best-of-N per task: the FQL paper's IFQL settings, N = 64 on antsoccer (the Config's 32 on cube)."""

TASK_OVERRIDES = {
    "antsoccer-arena": dict(num_samples=64),
}
