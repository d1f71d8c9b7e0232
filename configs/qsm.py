"""QSM: the Config's values serve every task: η = 1 and α = 10, QAM's tuned values on cube-double (QAM uses η = 10
on most of its other tasks; the course's grid for η is {10, 30, 100}, so η = 1 lies below it, while α = 10 is the
start of the course's grid for α)."""

TASK_OVERRIDES = {}
