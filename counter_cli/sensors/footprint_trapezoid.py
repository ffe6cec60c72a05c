"""The state-dependent trapezoidal footprint (paper section V.B.1, eqs. 2-4).

Four rays through the corners of the rectangular sensor face are turned by the full vehicle
attitude (or by the heading only, for a stabilised gimbal) and intersected with the ground
z = 0 (counter_cli.sensors.camera). Corner order: far-left, far-right, near-right, near-left
(far = the upper edge of the face, depression gamma - lambda).

:func:`closed_form_corners` is the paper's closed form, for checking: eqs. 2-3 at level wings
(any pitch), with eq. 4 for the bank at zero pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from counter_cli.sensors._kernels import _in_polygons, _roll_within
from counter_cli.sensors.camera import mount_directions
from counter_cli.sensors.inside import points_in_polygons
from counter_cli.sensors.model import Camera


def corner_angles(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Mount-frame depressions and sweeps ``(alpha (4,), beta (4,))`` of the four corner rays,
    radians, in the order far-left, far-right, near-right, near-left."""
    g = np.radians(camera.depression_deg)
    lam = np.radians(camera.half_vertical_deg)
    b = np.radians(camera.half_horizontal_deg)
    return np.array([g - lam, g - lam, g + lam, g + lam]), np.array([-b, b, b, -b])


@dataclass(frozen=True, eq=False)
class TrapezoidFootprint:
    """Trapezoids of n vehicles.

    Attributes:
        corners_enu_m: (n, 4, 2) ground corners (far-left, far-right, near-right, near-left).
        hit: (n, 4) bool, the corner ray met the ground within range (False: clamped).
        camera_enu_m: (n, 3) camera positions.
        on: (n,) bool, the sensor is on (roll within the limit, camera above the ground).
    """

    corners_enu_m: np.ndarray
    hit: np.ndarray
    camera_enu_m: np.ndarray
    on: np.ndarray
    kind = "trapezoid"

    def contains(self, pts_xy: np.ndarray) -> np.ndarray:
        """(m, 2) ground points -> (n, m) bool: inside the trapezoid and the sensor on."""
        return points_in_polygons(self.corners_enu_m, self.on, pts_xy)

    def boundary(self) -> np.ndarray:
        """(n, 4, 2) the polygon (the corners)."""
        return self.corners_enu_m


@lru_cache(maxsize=64)
def _camera_rays(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Body-FRD corner-ray directions ``(4, 3)`` and the mount offset ``(3,)`` (read-only)."""
    alpha, beta = corner_angles(camera)
    dirs = np.ascontiguousarray(mount_directions(alpha, beta, camera.azimuth_deg))
    offset = np.ascontiguousarray(camera.mount_offset_m, dtype=np.float64).reshape(3)
    dirs.setflags(write=False)
    offset.setflags(write=False)
    return dirs, offset


@numba.njit(cache=True, inline="always")
def _rotate(w, x, y, z, v0, v1, v2):
    # v' = v + 2 w (u x v) + 2 u x (u x v) for the unit quaternion (w, u): frames.quat_rotate.
    t0 = 2.0 * (y * v2 - z * v1)
    t1 = 2.0 * (z * v0 - x * v2)
    t2 = 2.0 * (x * v1 - y * v0)
    return (v0 + w * t0 + (y * t2 - z * t1), v1 + w * t1 + (z * t0 - x * t2),
            v2 + w * t2 + (x * t1 - y * t0))


@numba.njit(cache=True, inline="always")
def _trapezoid_row(i, pos, q, offset_b, stabilized, dirs_b, max_range, on, corners, hit, cam):
    """Row i of :func:`_trapezoid_kernel` (compiled into callers that work row by row)."""
    w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
    # Camera position: the body-FRD mount offset rotated to NED, then NED -> ENU.
    n_, e_, d_ = _rotate(w, x, y, z, offset_b[0], offset_b[1], offset_b[2])
    cx, cy, cz = pos[i, 0] + e_, pos[i, 1] + n_, pos[i, 2] - d_
    cam[i, 0], cam[i, 1], cam[i, 2] = cx, cy, cz
    if stabilized:  # a level-holding gimbal: the rays turn with the heading only
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        w, x, y, z = math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)
    for k in range(dirs_b.shape[0]):
        n_, e_, d_ = _rotate(w, x, y, z, dirs_b[k, 0], dirs_b[k, 1], dirs_b[k, 2])
        norm = math.sqrt(e_ * e_ + n_ * n_ + d_ * d_)
        de, dn, du = e_ / norm, n_ / norm, -d_ / norm
        down = -du
        t = cz / down if down > 0.0 else math.inf
        ok = t <= max_range and t >= 0.0
        if not ok:
            t = max_range
        hit[i, k] = ok
        corners[i, k, 0] = cx + t * de
        corners[i, k, 1] = cy + t * dn
    on[i] = on[i] and cz > 0.0


@numba.njit(cache=True)
def _trapezoid_kernel(pos, q, offset_b, stabilized, dirs_b, max_range, on, corners, hit, cam):
    """Camera positions, the four corner rays' ground points and the on flags, per vehicle:
    camera.camera_pose then camera.ground_points in one loop (the same arithmetic)."""
    for i in range(pos.shape[0]):
        _trapezoid_row(i, pos, q, offset_b, stabilized, dirs_b, max_range, on, corners, hit,
                       cam)


@numba.njit(cache=True)
def _footprint_and_inside(pos, q, offset_b, stabilized, dirs_b, max_range, roll_limit_deg, px,
                          py, on, corners, hit, cam, inside):
    """The roll limit, :func:`_trapezoid_kernel` and the even-odd test of points ``(px, py)``
    in one compiled call (compute_footprint then contains)."""
    _roll_within(q, roll_limit_deg, on)
    _trapezoid_kernel(pos, q, offset_b, stabilized, dirs_b, max_range, on, corners, hit, cam)
    _in_polygons(corners, on, px, py, inside)


def trapezoid_footprint_and_inside(sensor, pos_enu_m: np.ndarray, q_ned_from_frd: np.ndarray,
                                   pts_xy: np.ndarray) -> tuple[TrapezoidFootprint, np.ndarray]:
    """``compute_footprint(sensor, ...)`` of a trapezoid sensor and its ``contains(pts_xy)``
    (``(n, m)`` bool) in one compiled call: what the visibility test asks every step."""
    pos = np.ascontiguousarray(pos_enu_m, dtype=np.float64).reshape(-1, 3)
    q = np.ascontiguousarray(q_ned_from_frd, dtype=np.float64).reshape(-1, 4)
    if len(pos) != len(q):
        raise ValueError(f"{len(pos)} positions but {len(q)} attitudes")
    pts = np.asarray(pts_xy, dtype=np.float64).reshape(-1, 2)
    px, py = np.ascontiguousarray(pts.T)
    n = len(pos)
    dirs, offset = _camera_rays(sensor.camera)
    on = np.empty(n, dtype=np.bool_)
    corners = np.empty((n, 4, 2))
    hit = np.empty((n, 4), dtype=np.bool_)
    cam = np.empty((n, 3))
    inside = np.zeros((n, len(pts)), dtype=np.bool_)
    _footprint_and_inside(pos, q, offset, bool(sensor.camera.stabilized), dirs,
                          float(sensor.max_range_m), float(sensor.roll_limit_deg), px, py, on,
                          corners, hit, cam, inside)
    return TrapezoidFootprint(corners, hit, cam, on), inside


def trapezoid_footprint(
    camera: Camera, pos_enu_m: np.ndarray, q_ned_from_frd: np.ndarray, on: np.ndarray,
    max_range_m: float,
) -> TrapezoidFootprint:
    """Trapezoids for n poses: ``pos_enu_m (n, 3)``, ``q_ned_from_frd (n, 4)``, ``on (n,)``.

    The rays of :func:`~counter_cli.sensors.camera.ground_points` from the pose of
    :func:`~counter_cli.sensors.camera.camera_pose`, in one compiled loop (the mission asks
    every 0.1 s for a handful of vehicles, where numpy's per-call overhead dominates).
    """
    pos = np.ascontiguousarray(pos_enu_m, dtype=np.float64).reshape(-1, 3)
    q = np.ascontiguousarray(q_ned_from_frd, dtype=np.float64).reshape(-1, 4)
    n = len(pos)
    dirs, offset = _camera_rays(camera)
    on_out = np.array(on, dtype=np.bool_).reshape(n)  # a copy: the kernel narrows it
    corners = np.empty((n, 4, 2))
    hit = np.empty((n, 4), dtype=np.bool_)
    cam = np.empty((n, 3))
    _trapezoid_kernel(pos, q, offset, bool(camera.stabilized), dirs, float(max_range_m), on_out,
                      corners, hit, cam)
    return TrapezoidFootprint(corners, hit, cam, on_out)


def closed_form_corners(
    alt_m: float, camera: Camera, pitch_deg: float = 0.0, roll_deg: float = 0.0
) -> np.ndarray:
    """The paper's closed form: corners ``(4, 2)`` as (forward, right) metres from the point
    below the camera, in the heading frame, for a camera at the centre of gravity, azimuth 0.

    Level wings (``roll_deg = 0``), any pitch: the effective depression of each edge is
    ``alpha = gamma -+ lambda - theta`` (theta positive nose up; the paper adds the pitch with
    its own sign convention) and eqs. 2-3 give ``forward = Z / tan(alpha)``,
    ``right = +-Z csc(alpha) tan(beta)``.

    Bank at zero pitch (eq. 4): a corner ray's angle in the body y-z plane, measured from
    straight down toward the right wing, is ``beta_yz = atan(tan(beta) / sin(alpha))``; a bank
    phi (right wing down positive) turns it to ``beta_yz - phi`` and the ray's depression in
    the vertical plane to ``alpha'``; eq. 4, ``beta' = atan(tan(beta_yz) sin(alpha') /
    cos(theta))``, then eqs. 2-3 with ``alpha', beta'``.

    Raises:
        ValueError: when both pitch and roll are non-zero (the paper derives no such case;
            the general ray intersection covers it).
    """
    if pitch_deg != 0.0 and roll_deg != 0.0:
        raise ValueError("the closed form covers level wings or zero pitch, not both non-zero")
    alpha, beta = corner_angles(camera)
    z = float(alt_m)
    theta = np.radians(pitch_deg)
    phi = np.radians(roll_deg)
    if roll_deg == 0.0:
        a_eff = alpha - theta
        return np.stack([z / np.tan(a_eff), z * np.tan(beta) / np.sin(a_eff)], axis=-1)
    # Bank: the ray (cos a, tan b, sin a) in the body; the roll turns its (y, z) part by -phi
    # in the y-z plane angle measured from down toward the right.
    r_yz = np.hypot(np.tan(beta), np.sin(alpha))
    beta_yz = np.arctan2(np.tan(beta), np.sin(alpha)) - phi
    z_part = r_yz * np.cos(beta_yz)
    a_eff = np.arctan2(z_part, np.cos(alpha))
    b_eff = np.arctan(np.tan(beta_yz) * np.sin(a_eff) / np.cos(theta))  # eq. 4
    return np.stack([z / np.tan(a_eff), z * np.tan(b_eff) / np.sin(a_eff)], axis=-1)
