"""The background profiles' formulas compiled (counter_cli.wind.profile's module docstring):
``profile_speed`` for the grid interpolation kernels, ``profile_kernel`` for a profile's own
calls. Apart from :mod:`counter_cli.wind.profile` so that parsing a profile needs no numba."""

from __future__ import annotations

import math

import numba
import numpy as np

from counter_cli.wind.profile import P_COS, P_EXP, P_KIND, P_SHEAR, P_SIN, P_SPEED, P_Z0, P_ZREF


@numba.njit(cache=True)
def profile_speed(p: np.ndarray, z: float) -> float:
    """V(z) in m/s for packed profile parameters ``p`` (see module docstring)."""
    if z < 0.0:
        return 0.0
    kind = int(p[P_KIND])
    v_ref = p[P_SPEED]
    if kind == 0:
        return v_ref
    if kind == 1:
        return v_ref * (z / p[P_ZREF]) ** p[P_EXP]
    if kind == 2:
        z0 = p[P_Z0]
        if z <= z0:
            return 0.0
        return v_ref * math.log(z / z0) / math.log(p[P_ZREF] / z0)
    return max(0.0, v_ref + p[P_SHEAR] * (z - p[P_ZREF]))


@numba.njit(cache=True)
def profile_kernel(p: np.ndarray, pos: np.ndarray, out: np.ndarray) -> None:
    """Velocity ENU m/s into ``out (n, 3)`` at positions ``pos (n, 3)``."""
    for i in range(pos.shape[0]):
        s = profile_speed(p, pos[i, 2])
        out[i, 0] = -s * p[P_SIN]
        out[i, 1] = -s * p[P_COS]
        out[i, 2] = 0.0
