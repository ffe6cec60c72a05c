"""How much of each vehicle's flight was inside the CFD wind grid (issue #18, item 1).

The paper's point is the wind between buildings: a run whose MAVs fly outside the CFD grid
flies them in the ambient profile alone. The run summary's ``wind_grid_fraction`` says, per
vehicle, which fraction of its flying log rows (after its release, for a carried vehicle;
stowed, landed and crashed rows do not count) lay inside the grid's box, the region where
the grid's velocity is used unblended (counter_cli.wind.field.GridWind: beyond its faces the
field blends into the ``[wind]`` profile).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def grid_box_m(grid) -> tuple[float, float, float, float, float, float] | None:
    """``(x0, x1, y0, y1, z0, z1)`` ENU m of a :class:`~counter_cli.wind.grid.WindGrid`'s
    nodes, or None for a grid that lies wholly below the ground (the stand-in grid of a run
    in the ambient profile alone, counter_cli.mission.stage.ambient_everywhere)."""
    if grid is None or float(grid.z_m[-1]) <= 0.0:
        return None
    return (float(grid.x_m[0]), float(grid.x_m[-1]), float(grid.y_m[0]), float(grid.y_m[-1]),
            float(grid.z_m[0]), float(grid.z_m[-1]))


def grid_time_fraction(ids: list[str], x_m: np.ndarray, y_m: np.ndarray, z_m: np.ndarray,
                       flying: np.ndarray, box: tuple[float, ...]) -> dict[str, Any]:
    """``{vehicle id: fraction}`` of its flying rows inside ``box`` (None for a vehicle that
    never flew).

    Args:
        ids: the vehicles' ids, in column order.
        x_m, y_m, z_m: (time, vehicle) positions, ENU m.
        flying: (time, vehicle) bool, the rows the vehicle was flying.
        box: ``(x0, x1, y0, y1, z0, z1)`` ENU m (:func:`grid_box_m`).
    """
    x0, x1, y0, y1, z0, z1 = box
    inside = ((x_m >= x0) & (x_m <= x1) & (y_m >= y0) & (y_m <= y1) & (z_m >= z0)
              & (z_m <= z1) & flying)
    n = flying.sum(axis=0)
    k = inside.sum(axis=0)
    return {vid: (round(float(k[i] / n[i]), 6) if n[i] else None)
            for i, vid in enumerate(ids)}
