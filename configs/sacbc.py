"""SAC+BC's α per task (the Config's 100 elsewhere), from the course's grid {30, 100, 300, 1000}."""

TASK_OVERRIDES = {
    "antsoccer-arena": dict(alpha=30.0),
    "pointmass": dict(alpha=3.0),
}
