"""What ends flying vehicles after a major step's dynamics, in one compiled call.

After :meth:`~counter_cli.vehicles.fly.Simulation.advance` the loop (1) moves stowed vehicles
with their carriers, then ends, in this order, (2) vehicles the integrator stopped on the
ground, (3) vehicles whose flown segment (last step's position to this one) crosses a building
and (4) vehicles whose battery is spent. :func:`after_dynamics` does (1) and decides (2)-(4)
for every row at once; the loop then ends the vehicles it names (events, Python) in that
order. The building test is :meth:`~counter_cli.sensors.los.LineOfSight.visible_segments`:
the roof-height shortcut, then the compiled segment test for the rest -- unless there are at
least ``embree_min`` of those, which that method would send to Embree; then nothing is decided
(returns -1) and the loop takes its numpy path.
"""

from __future__ import annotations

import numba

from counter_cli.sensors.los import _above_roofs, _segments_blocked_stamped

GROUND, BUILDING, BATTERY = 1, 2, 3  # why a row ends (0: it flies on)


@numba.njit(cache=True)
def after_dynamics(y, phase, carrier, crashed, prev_pos, prev_vel, t_s, t_launch_s,
                   endurance_s, flying_code, stowed_code, has_scene, tri, box, tstart, grid,
                   cell_start, cell_items, cell_top, tol, embree_min, seg_org, seg_end,
                   seg_row, seg_out, stamp, stamp_base, why):
    """Stowed rows take their carrier's state ``y (n, 13)`` (in row order); ``why (n,)`` gets
    GROUND, BUILDING, BATTERY or 0 for each row. Returns the number of rows to end; when it is
    0, ``prev_pos (n, 3)`` and ``prev_vel (n, 3)`` are updated to this step's state (else the
    caller does it after ending them: ending a row restores its velocity from prev_vel).
    Returns -1 (rows moved, nothing decided) when the building test needs Embree.

    Args:
        phase: (n,) phase codes; carrier: (n,) carrier rows of stowed rows; crashed: (n,) the
            integrator's ground-contact flags; t_s: now, s; t_launch_s, endurance_s: (n,) s.
        has_scene, tri ... tol: the building scene (LineOfSight's tables).
        seg_org, seg_end: (n, 3), seg_row: (n,), seg_out: (n,) scratch; stamp: (buildings,)
            int64 and stamp_base: (1,) int64, the building test's marks, reused from call to
            call (each call marks past the last: no clearing, no allocation).
    """
    n = y.shape[0]
    for i in range(n):
        if phase[i] == stowed_code:
            y[i, :] = y[carrier[i], :]
    p = 0
    for i in range(n):
        why[i] = 0
        if phase[i] != flying_code:
            continue
        if crashed[i]:
            why[i] = GROUND
            continue
        for c in range(3):
            seg_org[p, c] = prev_pos[i, c]
            seg_end[p, c] = y[i, c]
        seg_row[p] = i
        p += 1
    if has_scene and p > 0:
        _above_roofs(seg_org[:p], seg_end[:p], grid, cell_top, seg_out[:p])
        k = 0
        for s in range(p):
            if not seg_out[s]:
                seg_org[k] = seg_org[s]
                seg_end[k] = seg_end[s]
                seg_row[k] = seg_row[s]
                k += 1
        if k >= embree_min:
            return -1
        if k > 0:
            _segments_blocked_stamped(seg_org[:k], seg_end[:k], tri, box, tstart, grid,
                                      cell_start, cell_items, tol, seg_out[:k], stamp,
                                      stamp_base[0])
            stamp_base[0] += k
            for s in range(k):
                if seg_out[s]:
                    why[seg_row[s]] = BUILDING
    ends = 0
    for i in range(n):
        if phase[i] == flying_code and why[i] == 0 and t_s - t_launch_s[i] >= endurance_s[i]:
            why[i] = BATTERY
        ends += why[i] != 0
    if ends == 0:
        for i in range(n):
            for c in range(3):
                prev_pos[i, c] = y[i, c]
                prev_vel[i, c] = y[i, 3 + c]
    return ends
