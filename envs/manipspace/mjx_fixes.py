"""A fix to MJX's elliptic-cone line search, which in float32 loses whole constraint solves to a NaN.

mujoco-mjx 3.17's line search (`solver._LSPoint.create`) evaluates each elliptic contact's squared tangential
residual along the search line expanded, Tsqr = UU + alpha*(2*UV + alpha*VV), and takes its square root. A
contact at rest (sticking) has a tiny tangential residual that the Newton step cancels exactly, so at
alpha ≈ 1 float32 rounds Tsqr to a tiny negative number (e.g. 4.9e-14 - 2*4.9e-14 + 4.9e-14 -> -4.4e-21):
sqrt gives NaN, the zone masks multiply it by zero and keep it (0 * NaN = NaN), the line-search cost is NaN,
and the solve stops at its warm start with a gradient far from zero (or takes the NaN end's step).
C MuJoCo's line search (`CGeval`, engine_solver.c) takes the root only where Tsqr > 0 and treats Tsqr <= 0 as
no tangential force. In cube-double the second cube resting on the floor supplies such contacts at every
physics step of a grasp, so grasps failed there (benchmarks/cube_data.md, "cube-double grasps"). Clamping Tsqr at
zero gives C's semantics; nothing changes where Tsqr > 0.
"""

from __future__ import annotations

import inspect
import textwrap

from mujoco.mjx._src import solver

_EXPANDED_TSQR = "tsqr = uu + alpha * (2 * uv + alpha * vv)"
_CLAMPED_TSQR = "tsqr = jp.maximum(uu + alpha * (2 * uv + alpha * vv), 0.0)"


def install_elliptic_linesearch_fix() -> None:
    """Replace `_LSPoint.create` by the same source with Tsqr clamped at zero; idempotent, takes effect at the
    next trace. Raises if the installed MJX's line search no longer has the expanded Tsqr (recheck the fix)."""
    create = solver._LSPoint.create.__func__
    if getattr(create, "clamps_tsqr", False):
        return
    source = textwrap.dedent(inspect.getsource(create))
    if source.count(_EXPANDED_TSQR) != 1:
        raise RuntimeError("mujoco-mjx's elliptic line search changed; recheck envs/manipspace/mjx_fixes.py.")
    source = source.replace("@classmethod\n", "", 1).replace(_EXPANDED_TSQR, _CLAMPED_TSQR)
    namespace: dict = {}
    exec(compile(source, "<mjx_fixes: _LSPoint.create>", "exec"), vars(solver), namespace)  # noqa: S102
    namespace["create"].clamps_tsqr = True
    solver._LSPoint.create = classmethod(namespace["create"])
