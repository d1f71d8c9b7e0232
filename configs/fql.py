"""FQL's α per task: the FQL paper's (the Config's 300 on cube)."""

TASK_OVERRIDES = {
    "antsoccer-arena": dict(alpha=10.0),
    "pointmass": dict(alpha=3.0),
}
