"""Background wind profiles: the mean wind outside the CFD grid, as a function of height.

All profiles blow horizontally toward ``from_deg + 180`` (``from_deg``: where the wind comes
from, degrees clockwise from north, meteorological convention), with speed V(z), z in metres
above the ground datum (z = 0), and are zero below ground::

    uniform   V(z) = V_ref
    power     V(z) = V_ref * (z / z_ref) ** alpha                      (alpha = exponent)
    log       V(z) = V_ref * ln(z / z0) / ln(z_ref / z0) for z > z0, else 0  (z0 = roughness)
    linear    V(z) = max(0, V_ref + shear * (z - z_ref))    (shear default V_ref / z_ref,
                                                            i.e. zero at the ground)

velocity_enu = V(z) * (-sin(from), -cos(from), 0).

The same formulas are compiled with numba (``profile_speed`` in
:mod:`counter_cli.wind.profile_kernels`) for use inside the grid interpolation kernel;
``packed`` packs a profile into the float array that kernel reads. This module itself does
not import numba: a mission file's ``[wind]`` is parsed into a profile without it (a study's
driver reads every cell's mission and flies none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from counter_cli.errors import ParameterError

KINDS = ("uniform", "power", "log", "linear")
# The default distance (m) over which a CFD grid's boundary values blend into the profile
# (counter_cli.wind.field.GridWind, a mission's [wind] blend_m).
DEFAULT_BLEND_M = 20.0
# Layout of the packed parameter array read by the numba kernels.
P_KIND, P_SPEED, P_ZREF, P_SIN, P_COS, P_EXP, P_Z0, P_SHEAR = range(8)
N_PARAMS = 8


@dataclass(frozen=True)
class BackgroundProfile:
    """A horizontal mean-wind profile V(z) from a fixed direction; a ``WindField`` itself.

    Attributes:
        kind: "uniform", "power", "log" or "linear".
        speed_mps: reference speed V_ref at ``ref_height_m``.
        ref_height_m: reference height z_ref (> 0).
        from_deg: direction the wind comes from, degrees clockwise from north.
        exponent: power-law exponent alpha (1/7 is the classic open-terrain value; urban
            terrain is nearer 0.3).
        roughness_m: log-law roughness length z0 (0 < z0 < z_ref; about 1 m for a city).
        shear_per_s: linear profile dV/dz in 1/s; None means V_ref / z_ref.
    """

    kind: str = "uniform"
    speed_mps: float = 0.0
    ref_height_m: float = 10.0
    from_deg: float = 270.0
    exponent: float = 1.0 / 7.0
    roughness_m: float = 1.0
    shear_per_s: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError(f"profile kind must be one of {', '.join(KINDS)}: {self.kind!r}")
        if not (self.ref_height_m > 0 and math.isfinite(self.ref_height_m)):
            raise ParameterError(f"profile reference height must be > 0 m: {self.ref_height_m}")
        if not (math.isfinite(self.speed_mps) and self.speed_mps >= 0):
            raise ParameterError(f"profile speed must be >= 0 m/s: {self.speed_mps}")
        if self.kind == "log" and not (0 < self.roughness_m < self.ref_height_m):
            raise ParameterError(
                f"log profile needs 0 < roughness ({self.roughness_m} m) < reference height "
                f"({self.ref_height_m} m)"
            )

    @cached_property
    def packed(self) -> np.ndarray:
        """Packed float64 parameters for the numba kernels (computed once; do not modify)."""
        p = np.zeros(N_PARAMS)
        p[P_KIND] = KINDS.index(self.kind)
        p[P_SPEED] = self.speed_mps
        p[P_ZREF] = self.ref_height_m
        rad = math.radians(self.from_deg)
        # exact zeros at the cardinal directions (cos(270 deg) is -1.8e-16 otherwise)
        p[P_SIN], p[P_COS] = (0.0 if abs(v) < 1e-15 else v for v in (math.sin(rad), math.cos(rad)))
        p[P_EXP] = self.exponent
        p[P_Z0] = self.roughness_m
        shear = self.speed_mps / self.ref_height_m if self.shear_per_s is None else self.shear_per_s
        p[P_SHEAR] = shear
        return p

    def speed(self, z_m: np.ndarray | float) -> np.ndarray:
        """V(z) in m/s, any shape."""
        z = np.asarray(z_m, dtype=np.float64)
        pos = np.zeros((z.size, 3))
        pos[:, 2] = z.ravel()
        out = np.empty((z.size, 3))
        from counter_cli.wind.profile_kernels import profile_kernel

        profile_kernel(self.packed, pos, out)
        return np.hypot(out[:, 0], out[:, 1]).reshape(z.shape)

    def __call__(self, t_s: float, pos_enu_m: np.ndarray) -> np.ndarray:
        """Velocity ENU m/s (n, 3) at positions (n, 3); steady, so ``t_s`` is unused."""
        pos = np.ascontiguousarray(pos_enu_m, dtype=np.float64)
        out = np.empty_like(pos)
        from counter_cli.wind.profile_kernels import profile_kernel

        profile_kernel(self.packed, pos, out)
        return out


ZERO = BackgroundProfile()
