"""Point-in-footprint kernels over vehicles x targets (compiled with numba).

Each kernel fills an ``(n, m)`` bool array for n footprints and m ground points, skipping
footprints whose sensor is off. They are the hot path of the mission's visibility test, so
they are compiled loops rather than numpy broadcasts (no (n, m) temporaries). numba is imported
and the kernels are loaded on first use, so commands that only draw footprints start fast.
"""

from __future__ import annotations

import numpy as np

_KERNELS = None


def _kernels():
    global _KERNELS
    if _KERNELS is None:
        from counter_cli.sensors import _kernels as k

        _KERNELS = (k._in_polygons, k._in_focal, k._in_conics)
    return _KERNELS


def _prep(on: np.ndarray, pts_xy: np.ndarray, n: int):
    pts = np.asarray(pts_xy, dtype=np.float64).reshape(-1, 2)
    out = np.zeros((n, len(pts)), dtype=np.bool_)
    px, py = np.ascontiguousarray(pts.T)  # x and y rows, each contiguous
    return np.ascontiguousarray(on, dtype=np.bool_), px, py, out


def points_in_polygons(poly_xy: np.ndarray, on: np.ndarray, pts_xy: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon: ``(n, k, 2)`` polygons, ``(n,)`` on mask, ``(m, 2)`` points
    -> ``(n, m)`` bool (False wherever ``on`` is False)."""
    poly = np.ascontiguousarray(poly_xy, dtype=np.float64)
    on_, px, py, out = _prep(on, pts_xy, poly.shape[0])
    _kernels()[0](poly, on_, px, py, out)
    return out


def points_in_focal_ellipses(
    f1_xy: np.ndarray, f2_xy: np.ndarray, major_m: np.ndarray, on: np.ndarray, pts_xy: np.ndarray
) -> np.ndarray:
    """Paper eq. 1: inside when ``|T - f1| + |T - f2| <= a`` (a the full major axis).

    ``f1_xy, f2_xy``: (n, 2) foci; ``major_m``: (n,); ``pts_xy``: (m, 2) -> (n, m) bool.
    """
    f1 = np.ascontiguousarray(f1_xy, dtype=np.float64)
    f2 = np.ascontiguousarray(f2_xy, dtype=np.float64)
    a = np.ascontiguousarray(np.broadcast_to(major_m, (len(f1),)), dtype=np.float64)
    on_, px, py, out = _prep(on, pts_xy, len(f1))
    _kernels()[1](f1, f2, a, on_, px, py, out)
    return out


def points_in_conics(
    origin_xy: np.ndarray, tilt_rad: np.ndarray, coef: np.ndarray, on: np.ndarray,
    pts_xy: np.ndarray,
) -> np.ndarray:
    """Paper eqs. 6-8: rotate ``pts - origin`` by ``tilt`` and test
    ``X^2 + A Y^2 + B X + C Y + D <= 0``; ``coef`` (n, 4) = A, B, C, D -> (n, m) bool."""
    origin = np.ascontiguousarray(origin_xy, dtype=np.float64)
    t = np.asarray(tilt_rad, dtype=np.float64)
    cf = np.ascontiguousarray(coef, dtype=np.float64)
    on_, px, py, out = _prep(on, pts_xy, len(origin))
    _kernels()[2](origin, np.cos(t), np.sin(t), cf, on_, px, py, out)
    return out
