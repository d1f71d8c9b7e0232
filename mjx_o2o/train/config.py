"""The run's own settings (everything that is not an agent hyper-parameter), with the course's defaults."""

from __future__ import annotations

import dataclasses

from envs.registry import PHYSICS


@dataclasses.dataclass(frozen=True)
class RunConfig:
    env_name: str = "cube-single-play-singletask-task1-v0"
    agent: str = "fql"
    seeds: tuple[int, ...] = (0,)
    run_group: str = "default"
    run_name: str | None = None  # default: "<agent>"
    offline_steps: int = 500_000
    online_steps: int = 100_000  # env transitions, summed over the parallel envs
    log_interval: int = 5_000
    eval_interval: int = 100_000
    eval_episodes: int = 25
    eval_deterministic: bool = False  # FQL/OGBench evaluate with sampled actions
    save_interval: int = 100_000
    num_envs: int = 1
    utd: int = 1  # gradient updates per env transition in the online phase
    scan_unroll: int = 4  # unroll of the scanned update loops: 1.3x the updates/s of 1 on an H100 (speed.md)
    physics: str = "jax"  # MJX's backend: "jax", or "warp" (MuJoCo Warp; cube envs; ~25x the env-steps/s on a GPU)
    buffer_capacity: int = 1_000_000
    offline_data: int = 0  # offline transitions copied into the online buffer (-1: all)
    offline_ratio: float = 0.0  # fraction of each online batch drawn from the offline data (RLPD-style)
    wsrl_steps: int = 0  # online steps collected with the offline policy before any update (WSRL)
    dataset_path: str | None = None
    exp_dir: str = "exp"
    checkpoint_dir: str = "checkpoints"
    preset: str | None = None
    resume: bool = False
    progress: bool = True
    time_limit_s: float | None = None  # checkpoint and stop before a chunk (+ eval) would pass this wall time
    online_from: str | None = None  # checkpoint dir of a run whose offline phase this one's online phase goes on from

    def validate(self) -> None:
        """Static shapes need the phases to split into whole log chunks; say which flag to change."""
        checks = [
            (self.log_interval > 0, "--log-interval must be positive"),
            (self.offline_steps % self.log_interval == 0, "--offline-steps must be a multiple of --log-interval"),
            (self.online_steps % self.log_interval == 0, "--online-steps must be a multiple of --log-interval"),
            (self.eval_interval % self.log_interval == 0, "--eval-interval must be a multiple of --log-interval"),
            (self.save_interval % self.log_interval == 0, "--save-interval must be a multiple of --log-interval"),
            (self.log_interval % self.num_envs == 0, self._num_envs_hint()),
            (self.wsrl_steps % self.log_interval == 0, "--wsrl-steps must be a multiple of --log-interval"),
            (self.wsrl_steps <= self.online_steps,
             f"--wsrl-steps ({self.wsrl_steps}) exceeds --online-steps ({self.online_steps}): the warm-up would "
             "take the whole online phase, which then makes no update"),
            (0.0 <= self.offline_ratio < 1.0, "--offline-ratio must lie in [0, 1)"),
            (self.offline_data >= -1, "--offline-data must be -1 (all) or a count >= 0"),
            (len(self.seeds) == len(set(self.seeds)) and self.seeds, "--seeds must be distinct and non-empty"),
            (self.eval_episodes > 0, "--eval-episodes must be positive"),
            (self.scan_unroll >= 1, "--scan-unroll must be at least 1"),
            (self.time_limit_s is None or self.time_limit_s > 0, "--time-limit-s must be positive"),
            (self.physics in PHYSICS, f"--physics must be one of {', '.join(PHYSICS)}, not {self.physics!r}"),
            (self.online_from is None or self.online_steps > 0,
             "--online-from starts the online phase from another run's offline one: give --online-steps > 0"),
        ]
        problems = [message for ok, message in checks if not ok]
        if problems:
            raise ValueError("; ".join(problems) + ".")

    def _num_envs_hint(self) -> str:
        """Each log chunk steps every env the same number of times, so --num-envs must divide the chunk."""
        fitting = [n for n in range(1, self.log_interval + 1) if self.log_interval % n == 0]
        below = [n for n in fitting if n < self.num_envs][-1:]
        above = [n for n in fitting if n > self.num_envs][:1]
        return (f"--log-interval ({self.log_interval}) must be a multiple of --num-envs ({self.num_envs}): "
                f"try --num-envs {' or '.join(map(str, below + above))}, or a --log-interval that --num-envs "
                "divides and that divides the phase lengths")

    @property
    def name(self) -> str:
        return self.run_name or self.agent
