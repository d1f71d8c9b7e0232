"""The CLI's persistent compilation cache: a command's compiled programs land in MJX_O2O_COMPILE_CACHE, a second
process finds them there, and `off`, Warp physics or the user's own JAX setting keep it out of the way. Each case
runs in a fresh process: JAX decides once per process whether the cache is in use."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

PROGRAM = """
import sys, jax, jax.numpy as jnp
from mjx_o2o import compile_cache
hits = []
jax.monitoring.register_event_listener(lambda event, **kw: hits.append(event) if event.endswith("cache_hits") else None)
folder = compile_cache.enable(sys.argv[1] or None)
jax.jit(lambda x: jnp.sin(x) @ x.T + 1.0)(jnp.ones((8, 8))).block_until_ready()
print(folder, len(hits))
"""


def _run(tmp_path, cache: str | None, physics: str = "", jax_dir: str | None = None) -> tuple[str, int]:
    env = {k: v for k, v in os.environ.items() if k not in ("MJX_O2O_COMPILE_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    env.update(JAX_PLATFORMS="cpu", JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
               PYTHONPATH=str(Path(__file__).parents[1]), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    if cache is not None:
        env["MJX_O2O_COMPILE_CACHE"] = cache
    if jax_dir is not None:
        env["JAX_COMPILATION_CACHE_DIR"] = jax_dir
    out = subprocess.run([sys.executable, "-c", PROGRAM, physics], env=env, check=True, capture_output=True,
                         text=True, timeout=300).stdout.split()
    return out[0], int(out[1])


def test_second_process_loads_the_compiled_program(tmp_path):
    folder = tmp_path / "cache"
    assert _run(tmp_path, str(folder)) == (str(folder), 0)
    assert any(folder.iterdir())
    again, hits = _run(tmp_path, str(folder))
    assert again == str(folder) and hits > 0


def test_default_folder_is_beside_the_datasets(tmp_path):
    folder, _ = _run(tmp_path, None)
    assert folder == str(tmp_path / "xdg" / "mjx_o2o" / "jax") and any(Path(folder).iterdir())


@pytest.mark.parametrize("cache, physics", [("off", ""), (None, "warp")])
def test_off_and_warp_compile_without_the_cache(tmp_path, cache, physics):
    assert _run(tmp_path, cache, physics) == ("None", 0)
    assert not (tmp_path / "xdg").exists()


def test_users_own_jax_cache_wins(tmp_path):
    own = tmp_path / "own"
    assert _run(tmp_path, str(tmp_path / "ours"), jax_dir=str(own)) == (str(own), 0)
    assert any(own.iterdir()) and not (tmp_path / "ours").exists()
