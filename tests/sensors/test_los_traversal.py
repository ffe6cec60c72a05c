"""The segment test visits only the grid cells a segment passes through, and answers exactly
as visiting every cell of its bounding box did (the reference, kept here)."""

from __future__ import annotations

import numba
import numpy as np
import trimesh
from shapely.geometry import box

from counter_cli.city.model import Building, City
from counter_cli.sensors.los import LineOfSight, _hits_building, _segments_blocked


@numba.njit
def bbox_blocked(org, end, tri, bx, start, grid, cell_start, cell_items, tol, out):
    """The former traversal: every cell of the segment's x-y bounding box."""
    x0, y0, cell = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    stamp = np.full(bx.shape[0], -1, np.int64)
    for r in range(org.shape[0]):
        ox, oy, oz = org[r, 0], org[r, 1], org[r, 2]
        dx, dy, dz = end[r, 0] - ox, end[r, 1] - oy, end[r, 2] - oz
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        out[r] = False
        if length <= 2.0 * tol:
            continue
        t_lo = tol / length
        t_hi = 1.0 - t_lo
        i0 = max(int(np.floor((min(ox, ox + dx) - x0) / cell)), 0)
        i1 = min(int(np.floor((max(ox, ox + dx) - x0) / cell)), nx - 1)
        j0 = max(int(np.floor((min(oy, oy + dy) - y0) / cell)), 0)
        j1 = min(int(np.floor((max(oy, oy + dy) - y0) / cell)), ny - 1)
        blocked = False
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                for s in range(cell_start[c], cell_start[c + 1]):
                    b = cell_items[s]
                    if stamp[b] == r:
                        continue
                    stamp[b] = r
                    if _hits_building(ox, oy, oz, dx, dy, dz, t_lo, t_hi, tri, bx, start, b):
                        blocked = True
                        break
                if blocked:
                    break
            if blocked:
                break
        out[r] = blocked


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


def test_cells_on_the_path_answer_as_the_bounding_box():
    rng = np.random.default_rng(11)
    city = dense_city(rng)
    los = LineOfSight(city, backend="numba")
    grid, cell_start, cell_items = los._grid
    corners = np.concatenate([np.asarray(b.footprint.exterior.coords)[:4] for b in
                              city.buildings])
    org, end = segments(rng, corners, grid, 12_000)
    got = np.zeros(len(org), np.bool_)
    want = np.zeros(len(org), np.bool_)
    args = (los._tri, los._box, los._start, grid, cell_start, cell_items, los.tol_m)
    _segments_blocked(org, end, *args, got)
    bbox_blocked(org, end, *args, want)
    assert 0.2 < want.mean() < 0.9  # both answers occur
    assert np.array_equal(got, want)
    # and through the public entry point (the roof shortcut first)
    assert np.array_equal(los.visible_segments(org, end), ~want | _clear(los, org, end))


def _clear(los: LineOfSight, org: np.ndarray, end: np.ndarray) -> np.ndarray:
    from counter_cli.sensors.los import _above_roofs

    out = np.zeros(len(org), np.bool_)
    _above_roofs(org, end, los._grid[0], los._cell_top, out)
    return out
