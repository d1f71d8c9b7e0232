"""Two fixes that make MJX's cube physics C MuJoCo's: the elliptic-cone line search, and the implicit
integrator's actuator damping at the force limit.

**Line search.** In float32, MJX loses whole constraint solves to a NaN here.

mujoco-mjx 3.17's line search (`solver._LSPoint.create`) evaluates each elliptic contact's squared tangential
residual along the search line expanded, Tsqr = UU + alpha*(2*UV + alpha*VV), and takes its square root. A
contact at rest (sticking) has a tiny tangential residual that the Newton step cancels exactly, so at
alpha ≈ 1 float32 rounds Tsqr to a tiny negative number (e.g. 4.9e-14 - 2*4.9e-14 + 4.9e-14 -> -4.4e-21):
sqrt gives NaN, the zone masks multiply it by zero and keep it (0 * NaN = NaN), the line-search cost is NaN,
and the solve stops at its warm start with a gradient far from zero (or takes the NaN end's step).
C MuJoCo's line search (`CGeval`, engine_solver.c) takes the root only where Tsqr > 0 and treats Tsqr <= 0 as
no tangential force. In cube-double the second cube resting on the floor supplies such contacts at every
physics step of a grasp, so grasps failed there (docs/fidelity.md, the cube-double grasp fix). Clamping Tsqr at
zero gives C's semantics; nothing changes where Tsqr > 0.

**Actuator damping at the force limit.** `implicitfast` puts the velocity derivative of the actuator forces
(a position servo's -kv) into the implicit mass matrix. C MuJoCo (`mjd_actuator_vel`, engine_derivative.c)
skips an actuator whose force sits at its `forcerange` bound: that force no longer depends on velocity.
mujoco-mjx 3.17's `derivative.deriv_smooth_vel` adds every actuator's term. The cube scenes' gripper servo
(force range ±5 N at kv 10) saturates whenever it closes, and the arm servos (±150 / ±28 N) do in fast moves.
There, MJX damps the joints that C leaves free and the fingers close on a cube ~6 mm higher; in one paired
cube-single oracle episode the cube rotated out of the grasp in MJX only (docs/fidelity.md). Zeroing the
term of saturated actuators gives C's semantics.
"""

from __future__ import annotations

import inspect
import textwrap

from mujoco.mjx._src import derivative, solver

_EXPANDED_TSQR = "tsqr = uu + alpha * (2 * uv + alpha * vv)"
_CLAMPED_TSQR = "tsqr = jp.maximum(uu + alpha * (2 * uv + alpha * vv), 0.0)"
_ACTUATOR_VEL = "vel = bias_vel + gain_vel * ctrl"
_UNSATURATED_ACTUATOR_VEL = (
    "vel = jp.where(m.actuator_forcelimited & ((d.actuator_force <= m.actuator_forcerange[:, 0])"
    " | (d.actuator_force >= m.actuator_forcerange[:, 1])), 0.0, bias_vel + gain_vel * ctrl)")


def _rewritten(function, module, old: str, new: str, what: str):
    """`function` recompiled in `module`'s namespace with its one line `old` replaced by `new`, marked as fixed
    (`function.mjx_o2o_fixed`); a `@classmethod` decorator is dropped for the caller to reapply. Raises if the
    installed MJX's source no longer holds `old` exactly once: `what` changed and the fix must be rechecked."""
    source = textwrap.dedent(inspect.getsource(function))
    if source.count(old) != 1:
        raise RuntimeError(f"mujoco-mjx's {what} changed; recheck envs/manipspace/mjx_fixes.py.")
    source = source.replace("@classmethod\n", "", 1).replace(old, new)
    namespace: dict = {}
    exec(compile(source, f"<mjx_fixes: {function.__qualname__}>", "exec"), vars(module), namespace)  # noqa: S102
    fixed = namespace[function.__name__]
    fixed.mjx_o2o_fixed = True
    return fixed


def install_elliptic_linesearch_fix() -> None:
    """Replace `_LSPoint.create` by the same source with Tsqr clamped at zero; idempotent, takes effect at the
    next trace. Raises if the installed MJX's line search no longer has the expanded Tsqr (recheck the fix)."""
    create = solver._LSPoint.create.__func__
    if not getattr(create, "mjx_o2o_fixed", False):
        solver._LSPoint.create = classmethod(
            _rewritten(create, solver, _EXPANDED_TSQR, _CLAMPED_TSQR, "elliptic line search"))


def install_saturated_actuator_derivative_fix() -> None:
    """Replace `derivative.deriv_smooth_vel` (which MJX's forward and inverse dynamics call through the module)
    by the same source with the terms of force-saturated actuators zeroed; idempotent, takes effect at the next
    trace. Raises if the installed MJX no longer computes the actuator term that way (recheck the fix)."""
    if not getattr(derivative.deriv_smooth_vel, "mjx_o2o_fixed", False):
        derivative.deriv_smooth_vel = _rewritten(derivative.deriv_smooth_vel, derivative, _ACTUATOR_VEL,
                                                 _UNSATURATED_ACTUATOR_VEL, "actuator velocity derivative")
