"""Task values every agent shares; configs/<agent>.py adds the agent's own on top."""

TASK_OVERRIDES = {
    "antsoccer-arena": dict(discount=0.995),
}
