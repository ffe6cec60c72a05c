"""Row forms and shortcuts of the sensing kernels answer as the plain loops did."""

from __future__ import annotations

import numpy as np

from counter_cli.sensors._kernels import _in_polygons
from counter_cli.sensors.los import LineOfSight, _segments_blocked, _segments_blocked_stamped


def even_odd(poly, x, y):
    """The even-odd loop without the y-range shortcut (the kernel before it)."""
    inside = False
    k = len(poly)
    for e in range(k):
        ax, ay = poly[e]
        bx, by = poly[(e + 1) % k]
        if (ay > y) != (by > y):
            if x < ax + (y - ay) * (bx - ax) / (by - ay):
                inside = not inside
    return inside


def test_in_polygons_equals_the_plain_even_odd_loop_also_on_corner_heights():
    rng = np.random.default_rng(7)
    poly = rng.uniform(-10, 10, (200, 4, 2))
    poly[::7, 2, 1] = np.nan  # NaN corners: no shortcut
    poly[1::9, 1, 1] = poly[1::9, 0, 1]  # a level edge
    # rectangles: points on their bottom edge are inside, on the top edge outside
    poly[2::9] = [[-5.0, -2.0], [5.0, -2.0], [5.0, 3.0], [-5.0, 3.0]]
    # points on the corners' heights (the shortcut's bounds), on corners, and random
    pts = np.concatenate([rng.uniform(-12, 12, (60, 2)), poly[:10].reshape(-1, 2),
                          np.c_[rng.uniform(-12, 12, 40), poly[:10, :, 1].ravel()],
                          np.c_[rng.uniform(-4, 4, 10), np.full(10, -2.0)],
                          np.c_[rng.uniform(-4, 4, 10), np.full(10, 3.0)]])
    pts = pts[np.isfinite(pts).all(axis=1)]
    on = np.ones(len(poly), dtype=np.bool_)
    on[3] = False
    out = np.zeros((len(poly), len(pts)), dtype=np.bool_)
    _in_polygons(poly, on, np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]),
                 out)
    want = np.array([[on[i] and even_odd(poly[i], x, y) for x, y in pts]
                     for i in range(len(poly))])
    assert out.tolist() == want.tolist()
    assert 0 < out.sum() < out.size


def test_reused_stamps_give_the_answers_of_fresh_ones():
    import trimesh
    from shapely.geometry import box as sbox

    from counter_cli.city.model import Building
    rng = np.random.default_rng(3)
    blds = []
    for b in range(30):
        x0, y0 = rng.uniform(-100, 90, 2)
        x1, y1, h = x0 + rng.uniform(5, 20), y0 + rng.uniform(5, 20), rng.uniform(5, 30)
        m = trimesh.creation.box(bounds=[[x0, y0, 0.0], [x1, y1, h]])
        blds.append(Building(f"B{b}", np.asarray(m.vertices, float),
                             np.asarray(m.faces, np.int64), sbox(x0, y0, x1, y1), 0.0, h))
    los = LineOfSight(blds, backend="numba")
    tables = los.tables()
    tri, box, start, grid, cs, ci, _top, tol = tables[1:9]
    stamp = np.full(len(box), -1, np.int64)
    base = 0
    for _call in range(5):
        org = np.c_[rng.uniform(-120, 120, (40, 2)), rng.uniform(1, 40, 40)]
        end = np.c_[rng.uniform(-120, 120, (40, 2)), rng.uniform(0, 5, 40)]
        fresh = np.zeros(40, np.bool_)
        _segments_blocked(org, end, tri, box, start, grid, cs, ci, tol, fresh)
        reused = np.zeros(40, np.bool_)
        _segments_blocked_stamped(org, end, tri, box, start, grid, cs, ci, tol, reused, stamp,
                                  base)
        base += 40
        assert reused.tolist() == fresh.tolist()
        assert 0 < fresh.sum() < 40
