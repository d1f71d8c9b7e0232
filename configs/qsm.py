"""QSM: the Config's values (η = 1, α = 10, QAM's on cube-double, the start of the course's grid η, α ∈ {10, 30,
100}) serve every task."""

TASK_OVERRIDES = {}
