"""The segment test visits only the grid cells a segment passes through, and answers exactly
as testing every building does (the reference here: no grid at all)."""

from __future__ import annotations

import numba
import numpy as np
import trimesh
from shapely.geometry import box

from counter_cli.city.model import Building, City
from counter_cli.sensors.los import LineOfSight, _hits_building, _segments_blocked


@numba.njit
def _any_building(o, d, t_lo, tri, bx, start):
    for b in range(bx.shape[0]):
        if _hits_building(o[0], o[1], o[2], d[0], d[1], d[2], t_lo, 1.0 - t_lo, tri, bx, start,
                          b):
            return True
    return False


def every_building_blocked(org, end, tri, bx, start, tol):
    """The answer without any grid: every building's slab and triangle test (the cells only
    choose which buildings need the test); segments within twice ``tol`` are never blocked."""
    d = end - org
    length = np.sqrt((d * d).sum(axis=1))
    return np.array([bool(n > 2.0 * tol) and _any_building(o, v, tol / n, tri, bx, start)
                     for o, v, n in zip(org, d, length, strict=True)])


def dense_city(rng: np.random.Generator) -> City:
    """A block grid of buildings (some sharing walls) on a 25 m lattice."""
    blds = []
    for i in range(-12, 12):
        for j in range(-12, 12):
            if rng.random() < 0.35:
                continue
            x0, y0 = 25.0 * i + rng.choice([0.0, 2.0]), 25.0 * j + rng.choice([0.0, 3.0])
            x1, y1 = x0 + rng.choice([12.5, 20.0, 25.0]), y0 + rng.choice([10.0, 20.0, 25.0])
            h = float(rng.choice([6.0, 12.0, 30.0]))
            m = trimesh.creation.box(bounds=[[x0, y0, 0.0], [x1, y1, h]])
            blds.append(Building(f"B{i}_{j}", np.asarray(m.vertices, float),
                                 np.asarray(m.faces, np.int64), box(x0, y0, x1, y1), 0.0, h))
    return City(buildings=tuple(blds), ground=())


def segments(rng: np.random.Generator, corners: np.ndarray, grid: np.ndarray, k: int):
    """Random, long, axis-aligned, grid-line and corner-grazing segments."""
    lo, hi = -320.0, 320.0
    org = np.column_stack([rng.uniform(lo, hi, (k, 2)), rng.uniform(0.5, 40, k)])
    end = np.column_stack([rng.uniform(lo, hi, (k, 2)), rng.uniform(0.5, 40, k)])
    q = k // 6
    end[:q, 0] = org[:q, 0]  # north-south
    end[q:2 * q, 1] = org[q:2 * q, 1]  # east-west
    # on grid lines and on building corners (the cell borders the margin must cover)
    x0, y0, cell = grid[0], grid[1], grid[2]
    lines = x0 + cell * rng.integers(0, int(grid[3]), 2 * q)
    org[2 * q:3 * q, 0] = end[2 * q:3 * q, 0] = lines[:q]
    org[3 * q:4 * q, 1] = end[3 * q:4 * q, 1] = y0 + (lines[q:] - x0)
    pick = rng.integers(0, len(corners), (2, q))
    org[4 * q:5 * q, :2] = corners[pick[0]]
    end[4 * q:5 * q, :2] = corners[pick[1]]
    end[5 * q:, :2] = org[5 * q:, :2] + rng.normal(0, 3000, (k - 5 * q, 2))  # leaving the city
    return np.ascontiguousarray(org), np.ascontiguousarray(end)


def test_cells_on_the_path_answer_as_every_building():
    rng = np.random.default_rng(11)
    city = dense_city(rng)
    los = LineOfSight(city, backend="numba")
    grid, cell_start, cell_items = los._grid
    corners = np.concatenate([np.asarray(b.footprint.exterior.coords)[:4] for b in
                              city.buildings])
    org, end = segments(rng, corners, grid, 12_000)
    got = np.zeros(len(org), np.bool_)
    _segments_blocked(org, end, los._tri, los._box, los._start, grid, cell_start, cell_items,
                      los.tol_m, got)
    want = every_building_blocked(org, end, los._tri, los._box, los._start, los.tol_m)
    assert 0.2 < want.mean() < 0.9  # both answers occur
    assert np.array_equal(got, want)
    # and through the public entry point (the roof shortcut first)
    assert np.array_equal(los.visible_segments(org, end), ~want | _clear(los, org, end))


def _clear(los: LineOfSight, org: np.ndarray, end: np.ndarray) -> np.ndarray:
    from counter_cli.sensors.los import _above_roofs

    out = np.zeros(len(org), np.bool_)
    _above_roofs(org, end, los._grid[0], los._cell_top, out)
    return out
