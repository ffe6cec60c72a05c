"""The compiled point-in-footprint loops (numba); imported on first use by ``inside``."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _roll_within(q, limit_deg, out):
    """``out[i] = |roll of q[i]| <= limit_deg`` for attitudes ``q (n, 4)`` (q_ned_from_frd)."""
    for i in range(q.shape[0]):
        w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        # The 3-2-1 roll of frames.euler321_from_quat (without the yaw and pitch).
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        out[i] = abs(math.degrees(roll)) <= limit_deg


@numba.njit(cache=True)
def _in_polygons(poly, on, px, py, out):
    n, k = poly.shape[0], poly.shape[1]
    m = px.shape[0]
    for i in range(n):
        if not on[i]:
            continue
        for j in range(m):
            x = px[j]
            y = py[j]
            inside = False
            # Even-odd crossing rule: works for the non-convex quads clamping can make.
            for e in range(k):
                ax = poly[i, e, 0]
                ay = poly[i, e, 1]
                bx = poly[i, (e + 1) % k, 0]
                by = poly[i, (e + 1) % k, 1]
                if (ay > y) != (by > y):
                    if x < ax + (y - ay) * (bx - ax) / (by - ay):
                        inside = not inside
            out[i, j] = inside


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
