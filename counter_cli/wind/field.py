"""The runtime wind field: ``field(t_s, pos_enu_m (n, 3)) -> (n, 3)`` wind velocity ENU m/s.

Implementations: :class:`NoWind`, :class:`UniformWind` (test fields), the background profiles
(:class:`~counter_cli.wind.profile.BackgroundProfile` is a field too), :class:`GridWind` (the
CFD grid with a background outside it) and :class:`~counter_cli.wind.dryden.DrydenTurbulence`
(a mean field plus turbulence).

GridWind, per point p (one compiled loop, numba; threaded for calls of >= PARALLEL_MIN_POINTS
points, with the same bits):

* z < 0 (below the ground datum): zero (still air).
* inside the grid box: trilinear interpolation of the eight surrounding nodes; exact at nodes,
  exact for any field linear in x, y and z. Nodes inside buildings hold zero velocity, so the
  wind falls to zero toward walls.
* outside the box: let q be p clamped onto the box and d = |p - q| the distance to the box.
  With s = smoothstep(d / blend_m) = 3 r^2 - 2 r^3 (r = min(d / blend_m, 1)),
  ``wind(p) = (1 - s) * grid(q) + s * background(p)``. At the box surface (d = 0) this is the
  grid value, so the field is continuous across the boundary; beyond ``blend_m`` it is the
  background profile. The weight's slope is zero at both ends of the blend.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from counter_cli.wind.grid import WindGrid, is_uniform
from counter_cli.wind.profile import (
    DEFAULT_BLEND_M,
    N_PARAMS,
    P_COS,
    P_SIN,
    ZERO,
    BackgroundProfile,
)
from counter_cli.wind.profile_kernels import profile_speed

# Calls with at least this many points use the threaded kernel. Measured on 2 idle cores
# (100^3 grid, random points), serial vs threaded: 10 points 0.6 vs 2.2 us, 128: 4.2 vs 3.9 us,
# 1024: 31 vs 20 us, 2048: 97 vs 43 us. The threshold sits well above the ~150-point crossover
# because threads that must share busy cores gain less; the simulation's calls (a few points
# per step) stay on the serial kernel.
PARALLEL_MIN_POINTS = 1024


@runtime_checkable
class WindField(Protocol):
    """A wind field: velocity ENU m/s (n, 3) at time ``t_s`` and positions (n, 3) ENU m."""

    def __call__(self, t_s: float, pos_enu_m: np.ndarray) -> np.ndarray: ...


class NoWind:
    """Still air everywhere."""

    def __call__(self, t_s: float, pos_enu_m: np.ndarray) -> np.ndarray:
        return np.zeros((np.shape(pos_enu_m)[0], 3))


class UniformWind:
    """The same velocity ``vel_enu_mps`` (3,) everywhere and always (a test field)."""

    def __init__(self, vel_enu_mps: np.ndarray | tuple[float, float, float]) -> None:
        self.vel_enu_mps = np.asarray(vel_enu_mps, dtype=np.float64).reshape(3)

    def __call__(self, t_s: float, pos_enu_m: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.vel_enu_mps, (np.shape(pos_enu_m)[0], 3)).copy()


# Packed grid geometry read by the kernels: origin (3), spacing (3), node counts (3), blend.
_G_ORIGIN, _G_SPACING, _G_COUNT, _G_BLEND = 0, 3, 6, 9
_N_GEOM = 10


@numba.njit(cache=True, inline="always")
def _interp_point(p, pos, flat, geom, prof, out):
    """Interpolate ``flat`` (the (nz, ny, nx, 3) float32 grid, raveled) at point ``pos[p]``
    into ``out[p]`` (see the module docstring for the rules)."""
    nx = int(geom[_G_COUNT])
    ny = int(geom[_G_COUNT + 1])
    nz = int(geom[_G_COUNT + 2])
    x, y, z = pos[p, 0], pos[p, 1], pos[p, 2]
    if x != x or y != y or z != z:  # NaN in, NaN out (and never a NaN index)
        out[p, 0] = math.nan
        out[p, 1] = math.nan
        out[p, 2] = math.nan
        return
    if z < 0.0:  # below ground: still air
        out[p, 0] = 0.0
        out[p, 1] = 0.0
        out[p, 2] = 0.0
        return
    dx, dy, dz = geom[_G_SPACING], geom[_G_SPACING + 1], geom[_G_SPACING + 2]
    fx = (x - geom[_G_ORIGIN]) / dx
    fy = (y - geom[_G_ORIGIN + 1]) / dy
    fz = (z - geom[_G_ORIGIN + 2]) / dz
    cx = min(max(fx, 0.0), nx - 1.0)
    cy = min(max(fy, 0.0), ny - 1.0)
    cz = min(max(fz, 0.0), nz - 1.0)
    i = min(int(cx), nx - 2)
    j = min(int(cy), ny - 2)
    k = min(int(cz), nz - 2)
    tx = cx - i
    ty = cy - j
    tz = cz - k
    sx = 1.0 - tx
    w00 = (1.0 - ty) * (1.0 - tz)
    w10 = ty * (1.0 - tz)
    w01 = (1.0 - ty) * tz
    w11 = ty * tz
    # Explicit offsets into the flat array: on a grid larger than the CPU caches the cost is
    # the four cache lines each point touches, and this form lets the CPU fetch them at once.
    sj = nx * 3
    b00 = k * (nx * ny * 3) + j * sj + i * 3
    b10 = b00 + sj
    b01 = b00 + nx * ny * 3
    b11 = b01 + sj
    u = (flat[b00] * sx + flat[b00 + 3] * tx) * w00
    u += (flat[b10] * sx + flat[b10 + 3] * tx) * w10
    u += (flat[b01] * sx + flat[b01 + 3] * tx) * w01
    u += (flat[b11] * sx + flat[b11 + 3] * tx) * w11
    v = (flat[b00 + 1] * sx + flat[b00 + 4] * tx) * w00
    v += (flat[b10 + 1] * sx + flat[b10 + 4] * tx) * w10
    v += (flat[b01 + 1] * sx + flat[b01 + 4] * tx) * w01
    v += (flat[b11 + 1] * sx + flat[b11 + 4] * tx) * w11
    w = (flat[b00 + 2] * sx + flat[b00 + 5] * tx) * w00
    w += (flat[b10 + 2] * sx + flat[b10 + 5] * tx) * w10
    w += (flat[b01 + 2] * sx + flat[b01 + 5] * tx) * w01
    w += (flat[b11 + 2] * sx + flat[b11 + 5] * tx) * w11
    if fx != cx or fy != cy or fz != cz:  # outside the box: blend into the background
        ox = (fx - cx) * dx
        oy = (fy - cy) * dy
        oz = (fz - cz) * dz
        blend = geom[_G_BLEND]
        r = math.sqrt(ox * ox + oy * oy + oz * oz) / blend if blend > 0.0 else 1.0
        wg = 0.0 if r >= 1.0 else 1.0 - r * r * (3.0 - 2.0 * r)
        s = (1.0 - wg) * profile_speed(prof, z)
        u = wg * u - s * prof[P_SIN]
        v = wg * v - s * prof[P_COS]
        w = wg * w
    out[p, 0] = u
    out[p, 1] = v
    out[p, 2] = w


@numba.njit(cache=True)
def _grid_kernel(
    pos: np.ndarray, flat: np.ndarray, geom: np.ndarray, prof: np.ndarray, out: np.ndarray
) -> None:
    """:func:`_interp_point` for every point: ``pos`` (n, 3) float64 ENU m, ``geom`` the
    packed geometry (``_G_*``), ``prof`` the packed background profile, ``out`` (n, 3) m/s.
    One thread: the simulation's path (a few points per step, where waking threads would
    cost more than the work)."""
    for p in range(pos.shape[0]):
        _interp_point(p, pos, flat, geom, prof, out)


@numba.njit(cache=True, parallel=True)
def _grid_kernel_threaded(
    pos: np.ndarray, flat: np.ndarray, geom: np.ndarray, prof: np.ndarray, out: np.ndarray
) -> None:
    """:func:`_grid_kernel` with the points split over numba's threads (``prange``).

    The same per-point function, so the same bits. Used only for calls with at least
    ``PARALLEL_MIN_POINTS`` points (bulk sampling, plots, the benchmark). The cost is memory
    latency (random points into a grid larger than the caches); two threads on two cores give
    each its own L2 cache and TLB and overlap the misses: 2-5x at 1e5 points here.

    Threading layer: numba picks it on the first parallel call (``numba.threading_layer()``
    tells which; ``omp`` in this project's venv, GNU libgomp; ``workqueue`` where no OpenMP or
    TBB runtime loads). Per numba's "The Threading Layers" documentation: ``omp`` is thread
    safe but on Linux not fork safe (libgomp is not; a child forked after a parallel call is
    detected and terminated with a message), ``workqueue`` is fork safe but not thread safe
    (concurrent parallel calls from several Python threads abort), ``tbb`` is both.
    counter_cli forks no worker processes (Monte Carlo studies run their seeds serially in one
    process; pytest-xdist starts its workers as fresh subprocesses through execnet, not by
    forking) and calls kernels from one thread, so any layer is safe for it. A program that
    forks after a large call, or calls from several threads, selects a safe layer with
    ``NUMBA_THREADING_LAYER=forksafe`` / ``threadsafe`` / ``safe``, or keeps every call on the
    serial kernel by setting ``GridWind.parallel_min_points`` above its batch sizes.
    """
    for p in numba.prange(pos.shape[0]):
        _interp_point(p, pos, flat, geom, prof, out)


class GridWind:
    """The CFD wind grid, trilinearly interpolated, with a background profile outside it.

    Args:
        grid: the wind grid (at least 2 nodes along each axis, uniform spacing).
        background: the profile used outside the grid (default: still air).
        blend_m: distance over which the grid's boundary value blends into the background
            (0: switch at the boundary; the field is then discontinuous there).

    Calls with at least ``parallel_min_points`` points (default ``PARALLEL_MIN_POINTS``; a
    class attribute, settable per instance) run on numba's threads, smaller ones (the
    simulation's few points per step) on one; both give the same bits (see
    :func:`_grid_kernel_threaded` for the threading layer and fork safety).
    """

    parallel_min_points: int = PARALLEL_MIN_POINTS

    def __init__(
        self,
        grid: WindGrid,
        background: BackgroundProfile | None = None,
        blend_m: float = DEFAULT_BLEND_M,
    ) -> None:
        if min(grid.shape_zyx) < 2:
            raise ValueError(f"GridWind needs >= 2 nodes per axis, grid is {grid.shape_zyx}")
        if not all(is_uniform(c) for c in (grid.x_m, grid.y_m, grid.z_m)):
            raise ValueError("GridWind needs uniformly spaced grid coordinates")
        if not (blend_m >= 0 and math.isfinite(blend_m)):
            raise ValueError(f"blend_m must be >= 0, got {blend_m}")
        self.grid = grid
        self.background = background or ZERO
        self.blend_m = float(blend_m)
        self._vel = np.ascontiguousarray(grid.velocity_zyx3(), dtype=np.float32).ravel()
        self._solid: np.ndarray | None = None  # built on the first fluid_fraction call
        geom = np.zeros(_N_GEOM)
        geom[_G_ORIGIN : _G_ORIGIN + 3] = grid.origin_m
        geom[_G_SPACING : _G_SPACING + 3] = grid.spacing_m
        geom[_G_COUNT : _G_COUNT + 3] = (len(grid.x_m), len(grid.y_m), len(grid.z_m))
        geom[_G_BLEND] = self.blend_m
        self._geom = geom
        self._prof = self.background.packed
        assert self._prof.shape == (N_PARAMS,)

    def __call__(self, t_s: float, pos_enu_m: np.ndarray) -> np.ndarray:
        """Velocity ENU m/s (n, 3) at positions (n, 3) ENU m; steady (``t_s`` unused)."""
        pos = np.ascontiguousarray(pos_enu_m, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"positions must have shape (n, 3), got {pos.shape}")
        out = np.empty_like(pos)
        # Inline choice (no helper call): this is the simulation's per-step path.
        if pos.shape[0] >= self.parallel_min_points:
            _grid_kernel_threaded(pos, self._vel, self._geom, self._prof, out)
        else:
            _grid_kernel(pos, self._vel, self._geom, self._prof, out)
        return out

    def solid_packed(self) -> np.ndarray:
        """The solid mask as the kernels read it: float32, (nz, ny, nx, 3) raveled (1 in
        buildings; built once)."""
        if self._solid is None:
            solid = (self.grid.solid != 0).astype(np.float32)
            self._solid = np.repeat(solid[..., None], 3, axis=-1).ravel()
        return self._solid

    def fluid_fraction(self, pos_enu_m: np.ndarray) -> np.ndarray:
        """(n,) in [0, 1]: 1 minus the interpolated solid mask (the mask blends to 0 outside).

        0 inside buildings and below ground, 1 in open air; used to fade turbulence out
        inside solids.
        """
        pos = np.ascontiguousarray(pos_enu_m, dtype=np.float64)
        out = np.empty_like(pos)
        kernel = _grid_kernel_threaded if len(pos) >= self.parallel_min_points else _grid_kernel
        kernel(pos, self.solid_packed(), self._geom, ZERO.packed, out)
        frac = 1.0 - out[:, 0]
        frac[pos[:, 2] < 0.0] = 0.0
        return frac
