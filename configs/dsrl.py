"""DSRL: the Config's values (σ_z = 1.0, QAM's on cube-double, from the course's grid {0.8, 1.0, 1.2}) serve every
task."""

TASK_OVERRIDES = {}
