"""The compiled point-in-footprint loops (numba); imported on first use by ``inside``."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _roll_ok(w, x, y, z, limit_deg):
    """``|roll| <= limit_deg`` of the attitude ``(w, x, y, z)`` (q_ned_from_frd)."""
    # The 3-2-1 roll of frames.euler321_from_quat (without the yaw and pitch).
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return abs(math.degrees(roll)) <= limit_deg


@numba.njit(cache=True)
def _roll_within(q, limit_deg, out):
    """``out[i] = |roll of q[i]| <= limit_deg`` for attitudes ``q (n, 4)`` (q_ned_from_frd)."""
    for i in range(q.shape[0]):
        out[i] = _roll_ok(q[i, 0], q[i, 1], q[i, 2], q[i, 3], limit_deg)


@numba.njit(cache=True, inline="always")
def _in_polygon_row(poly, i, px, py, out):
    """``out[i, j]``: point j inside polygon ``poly[i] (k, 2)``, for every point j."""
    k = poly.shape[1]
    # A point crosses an edge only when one end is above it and the other is not; below the
    # lowest corner or at or above the highest, no edge is, so the point is outside (the
    # answer of the full test, found with two comparisons). Not used with NaN corners.
    by_range = k > 0
    y_lo = y_hi = poly[i, 0, 1] if by_range else 0.0
    for e in range(k):
        v = poly[i, e, 1]
        by_range = by_range and v == v
        if v < y_lo:
            y_lo = v
        if v > y_hi:
            y_hi = v
    for j in range(px.shape[0]):
        x = px[j]
        y = py[j]
        if by_range and not (y_lo <= y and y < y_hi):
            out[i, j] = False
            continue
        inside = False
        # Even-odd crossing rule: works for the non-convex quads clamping can make.
        for e in range(k):
            f = e + 1 if e + 1 < k else 0
            ax = poly[i, e, 0]
            ay = poly[i, e, 1]
            bx = poly[i, f, 0]
            by = poly[i, f, 1]
            if (ay > y) != (by > y):
                if x < ax + (y - ay) * (bx - ax) / (by - ay):
                    inside = not inside
        out[i, j] = inside


@numba.njit(cache=True)
def _in_polygons(poly, on, px, py, out):
    for i in range(poly.shape[0]):
        if on[i]:
            _in_polygon_row(poly, i, px, py, out)


@numba.njit(cache=True)
def _in_focal(f1, f2, major, on, px, py, out):
    n = f1.shape[0]
    m = px.shape[0]
    for i in range(n):
        if not on[i]:
            continue
        a = major[i]
        for j in range(m):
            d1 = np.hypot(px[j] - f1[i, 0], py[j] - f1[i, 1])
            d2 = np.hypot(px[j] - f2[i, 0], py[j] - f2[i, 1])
            out[i, j] = d1 + d2 <= a


@numba.njit(cache=True)
def _in_conics(origin, cos_t, sin_t, coef, on, px, py, out):
    n = origin.shape[0]
    m = px.shape[0]
    for i in range(n):
        if not on[i]:
            continue
        c = cos_t[i]
        s = sin_t[i]
        a_, b_, c_, d_ = coef[i, 0], coef[i, 1], coef[i, 2], coef[i, 3]
        for j in range(m):
            x = px[j] - origin[i, 0]
            y = py[j] - origin[i, 1]
            xr = x * c - y * s  # paper eq. 6
            yr = x * s + y * c  # paper eq. 7
            out[i, j] = xr * xr + a_ * yr * yr + b_ * xr + c_ * yr + d_ <= 0.0  # eq. 8
