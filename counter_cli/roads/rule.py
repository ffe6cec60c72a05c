"""The paper's same-road rule (figure 14): a target on a road is seen only from that road.

Buildings line the streets, so a vehicle over one street cannot see a target standing on
another. The flowchart asks, for each vehicle-target pair: is the target on a road? If not, the
target may be seen (the sensor-footprint test, done elsewhere, decides). If it is, the vehicle
must be over the same road.
"""

from __future__ import annotations

import numpy as np

from counter_cli.roads.lookup import RoadIndex


def same_road_visible(
    index: RoadIndex, vehicle_xy: np.ndarray, target_xy: np.ndarray,
    target_road: np.ndarray | None = None,
) -> np.ndarray:
    """Which vehicle-target pairs the same-road rule allows.

    Args:
        index: the road lookup.
        vehicle_xy: (n, 2) vehicle positions, ENU metres (x east, y north; altitude ignored).
        target_xy: (m, 2) target positions, ENU metres.
        target_road: (m,) the targets' road indices (-1 off road) when the caller already
            has them (targets that do not move: a mission looks them up once).

    Returns:
        (n, m) bool: ``True`` where the target is off every road, or where the vehicle is over
        the road the target is on. A vehicle over no road sees no on-road target.
    """
    v = np.asarray(vehicle_xy, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(target_xy, dtype=np.float64).reshape(-1, 2)
    v_road = index.road_at(v[:, 0], v[:, 1])
    t_road = index.road_at(t[:, 0], t[:, 1]) if target_road is None else target_road
    return (t_road == -1)[None, :] | (v_road[:, None] == t_road[None, :])
