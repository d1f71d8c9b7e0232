"""JAX's persistent compilation cache for the CLI: a repeated command (another seed, a resume, `eval`, the same
config next week) loads its compiled programs from disk instead of compiling them again, which takes tens of
seconds per program on a GPU and minutes on a CPU.

`MJX_O2O_COMPILE_CACHE` names the folder (default `~/.cache/mjx_o2o/jax`, beside the datasets), or `off`. A JAX
cache the user configured already (`JAX_COMPILATION_CACHE_DIR`) is left as it is. Commands on MuJoCo Warp physics
run without it: Warp's JAX calls keep per-process launch state that is filled while tracing, and loading their
programs from a cache is untested.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

ENV_VAR = "MJX_O2O_COMPILE_CACHE"
MAX_BYTES = 4 << 30  # JAX evicts the least recently used programs beyond this
OFF = ("off", "0", "false", "no", "none")


def default_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mjx_o2o" / "jax"


def enable(physics: str | None = None) -> Path | None:
    """Point JAX's persistent cache at the configured folder; returns it, or None where the cache stays off.
    Call it before the command's first compile: JAX decides once per process whether the cache is in use."""
    import jax  # here, not at import: `mjx-o2o --help` should not wait for JAX

    setting = os.environ.get(ENV_VAR, "").strip()
    if jax.config.jax_compilation_cache_dir:
        return Path(jax.config.jax_compilation_cache_dir)
    if setting.lower() in OFF or physics == "warp" or importlib.util.find_spec("filelock") is None:
        return None  # JAX bounds the cache's size only with filelock (a dependency; bare device stacks lack it)
    path = Path(setting).expanduser() if setting else default_dir()
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    return path
