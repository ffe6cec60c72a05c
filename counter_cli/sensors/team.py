"""A team's sensing in one compiled call: footprints, visibility rules and resolution grades.

The mission asks every 0.1 s what each of a handful of vehicles sees. Through the numpy entry
points (:func:`~counter_cli.sensors.visibility.visibility`, then
:func:`~counter_cli.sensors.resolution.resolution_grades`, once per sensor group) that cost
well over a hundred microseconds a step, nearly all of it per-call overhead. :class:`TeamSensing`
answers for every row of the team at once, with the same arithmetic: the same compiled pieces
(the roll limit, the trapezoid kernel, the even-odd test, the road lookup, the line-of-sight
kernels) and the resolution formula in numpy's order of operations, so its answers are the
bits of the numpy path (tested on random scenes).

Scope: trapezoid footprints (every bundled sensor); :meth:`TeamSensing.supports` says whether a
team qualifies. One case is handed back to the caller: when a sensor group has at least
:attr:`~counter_cli.sensors.los.LineOfSight.small_batch` segments to cast past the roof-height
shortcut and the scene has an Embree backend, the numpy path would send them to Embree, whose
float32 answers may differ; :meth:`TeamSensing.sense` then returns -1 and computes nothing
(the caller takes the numpy path for that step).

Pair arrays hold answers only where they are defined: ``visible`` everywhere; ``can_detect``
and ``can_identify`` where ``visible`` (False elsewhere; the numpy path grades every pair of a
group that sees something, but only visible pairs are ever read).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from counter_cli.roads.lookup import RoadIndex, _query
from counter_cli.sensors._kernels import _in_polygons, _roll_within
from counter_cli.sensors.footprint_trapezoid import _camera_rays, _trapezoid_kernel
from counter_cli.sensors.los import LineOfSight, _above_roofs, _segments_blocked
from counter_cli.sensors.model import Sensor
from counter_cli.sensors.resolution import critical_dimension_m, ifov_rad

# Per-row sensor parameters, columns of ``TeamSensing.params``.
P_STAB, P_RANGE, P_ROLL, P_ROAD, P_LOS, P_AIM_Z, P_IFOV, P_DET, P_IDENT = range(9)
P_OFFSET = 9  # three columns: the camera mount offset, body FRD metres
N_PARAMS = 12
# Pair planes, first axis of ``TeamSensing.pairs``.
INSIDE, ROAD_OK, VISIBLE, CAN_DETECT, CAN_IDENT = range(5)
N_PLANES = 5
# Slots of the per-row buffers in the unpacked team (see _unpack_team).
ON, CORNERS, HIT, CAMERA, PAIRS = range(28, 33)


# --- packs: a few flat arrays instead of some forty arguments -------------------------------
# A compiled call pays for every array argument it unboxes (tens of nanoseconds each); the
# team's tables and buffers travel as three packs (float64, int64, bool) and a layout.
_KINDS = (np.float64, np.int64, np.bool_)


def pack(arrays: Sequence) -> tuple[tuple[np.ndarray, ...], list[np.ndarray]]:
    """Pack arrays (or scalars) by kind into ``(float64 (p,), int64 (q,), bool (r,), layout
    (k, 5))`` and return those with views of each item in its pack (same shape; buffers are
    then used through the views). Integers of any width become int64, bools stay bool, other
    numbers float64. Layout row k: ``(kind, start, d0, d1, d2)``."""
    parts: list[list[np.ndarray]] = [[], [], []]
    size = [0, 0, 0]
    layout = np.zeros((len(arrays), 5), dtype=np.int64)
    places = []
    for k, item in enumerate(arrays):
        a = np.asarray(item)
        kind = 2 if a.dtype == np.bool_ else 1 if np.issubdtype(a.dtype, np.integer) else 0
        flat = np.ascontiguousarray(a, dtype=_KINDS[kind]).ravel()
        dims = (list(a.shape) + [1, 1, 1])[:3]
        layout[k] = (kind, size[kind], *dims)
        places.append((kind, size[kind], a.shape))
        parts[kind].append(flat)
        size[kind] += flat.size
    packs = tuple(np.concatenate(p) if p else np.zeros(0, dtype=_KINDS[kind])
                  for kind, p in enumerate(parts))
    views = [packs[kind][start:start + int(np.prod(shape, dtype=np.int64))].reshape(shape)
             for kind, start, shape in places]
    return (*packs, layout), views


@numba.njit(cache=True, inline="always")
def _v1(p, lay, k):
    return p[lay[k, 1]:lay[k, 1] + lay[k, 2]]


@numba.njit(cache=True, inline="always")
def _v2(p, lay, k):
    s = lay[k, 1]
    return p[s:s + lay[k, 2] * lay[k, 3]].reshape((lay[k, 2], lay[k, 3]))


@numba.njit(cache=True, inline="always")
def _v3(p, lay, k):
    s = lay[k, 1]
    return p[s:s + lay[k, 2] * lay[k, 3] * lay[k, 4]].reshape((lay[k, 2], lay[k, 3],
                                                                 lay[k, 4]))


@numba.njit(cache=True)
def _footprint_row(i, pos, q_ned, prm, dirs, on, corners, hit, cam):
    """Row i's roll limit and trapezoid (the batch kernels on a one-row slice: the same
    arithmetic as a batch, rows being independent)."""
    _roll_within(q_ned[i:i + 1], prm[i, P_ROLL], on[i:i + 1])
    _trapezoid_kernel(pos[i:i + 1], q_ned[i:i + 1], prm[i, P_OFFSET:P_OFFSET + 3],
                      prm[i, P_STAB] != 0.0, dirs[i], prm[i, P_RANGE], on[i:i + 1],
                      corners[i:i + 1], hit[i:i + 1], cam[i:i + 1])


@numba.njit(cache=True)
def _road_rule_row(i, pos, pairs, t_road, road_f, road_i, raster, cell_slot, slot_road,
                   slot_inside, slot_edge, edges, side_s, samples, xy1, road1):
    """ROAD_OK of row i: in the footprint and the target off road or on the vehicle's road
    (:func:`counter_cli.roads.rule.same_road_visible`); the vehicle's road is looked up only
    when something is in the footprint, as the numpy path does."""
    m = pairs.shape[2]
    any_in = False
    for j in range(m):
        any_in = any_in or pairs[INSIDE, i, j]
    if not any_in:
        return
    xy1[0, 0] = pos[i, 0]
    xy1[1, 0] = pos[i, 1]
    _query(xy1[0], xy1[1], road_f[0], road_f[1], road_f[2], road_i[0], road_i[1], raster,
           cell_slot, slot_road, slot_inside, slot_edge, edges[0], edges[1], edges[2],
           edges[3], side_s, samples[0], samples[1], road1)
    v = road1[0]
    for j in range(m):
        pairs[ROAD_OK, i, j] = pairs[INSIDE, i, j] and (t_road[j] == -1 or v == t_road[j])


@numba.njit(cache=True)
def _cast(flying, group, n_groups, prm, px, py, pairs, cam, has_scene, tri, box, tstart,
          grid, cell_start, cell_items, cell_top, tol, embree_min, seg_org, seg_end, seg_pair,
          seg_out):
    """Line of sight for the pairs the cheaper tests allowed, of rows whose sensor asks for it
    (:meth:`LineOfSight.visible`: the roof-height shortcut, then the compiled segment test).
    Writes VISIBLE of those rows; returns False (and decides nothing) when a group has
    ``embree_min`` or more segments past the shortcut."""
    n, m = pairs.shape[1], pairs.shape[2]
    p = 0
    for i in range(n):
        if not (flying[i] and prm[i, P_LOS] != 0.0):
            continue
        for j in range(m):
            if not pairs[ROAD_OK, i, j]:
                continue
            pairs[VISIBLE, i, j] = True  # stays so without buildings or when the roofs clear it
            seg_org[p, 0], seg_org[p, 1], seg_org[p, 2] = cam[i, 0], cam[i, 1], cam[i, 2]
            seg_end[p, 0], seg_end[p, 1], seg_end[p, 2] = px[j], py[j], prm[i, P_AIM_Z]
            seg_pair[p] = i * m + j
            p += 1
    if p == 0 or not has_scene:
        return True
    _above_roofs(seg_org[:p], seg_end[:p], grid, cell_top, seg_out[:p])
    rest = np.zeros(n_groups, np.int64)
    k = 0
    for s in range(p):
        if not seg_out[s]:
            rest[group[seg_pair[s] // m]] += 1
            seg_org[k] = seg_org[s]
            seg_end[k] = seg_end[s]
            seg_pair[k] = seg_pair[s]
            k += 1
    if k == 0:
        return True
    for g in range(n_groups):
        if rest[g] >= embree_min:
            return False
    _segments_blocked(seg_org[:k], seg_end[:k], tri, box, tstart, grid, cell_start, cell_items,
                      tol, seg_out[:k])
    for s in range(k):
        if seg_out[s]:
            pairs[VISIBLE, seg_pair[s] // m, seg_pair[s] % m] = False
    return True


@numba.njit(cache=True)
def _grade_row(i, prm, crit, px, py, pairs, cam):
    """Cycles on target for row i's visible pairs, against the two Johnson thresholds
    (:func:`~counter_cli.sensors.resolution.resolution_grades`, in numpy's order of
    operations: the range as ``sqrt((dx^2 + dy^2) + dz^2)``, then ``0.5 * crit / (r * ifov)``)."""
    ifov = prm[i, P_IFOV]
    for j in range(pairs.shape[2]):
        if not pairs[VISIBLE, i, j]:
            continue
        dx = cam[i, 0] - px[j]
        dy = cam[i, 1] - py[j]
        dz = cam[i, 2] - prm[i, P_AIM_Z]
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        if not r >= 1e-9 and r == r:  # np.maximum(r, 1e-9), NaN kept
            r = 1e-9
        cyc = 0.5 * crit[i, j] / (r * ifov)
        pairs[CAN_DETECT, i, j] = cyc >= prm[i, P_DET]
        pairs[CAN_IDENT, i, j] = cyc >= prm[i, P_IDENT]


@numba.njit(cache=True)
def _unpack_team(fp, ip, bp, lay):
    """The team's tables and buffers from their packs (slot order: ``_TEAM_SLOTS``)."""
    return (_v1(ip, lay, 0), ip[lay[1, 1]], _v2(fp, lay, 2), _v3(fp, lay, 3), _v2(fp, lay, 4),
            _v1(fp, lay, 5), _v1(fp, lay, 6),
            _v1(ip, lay, 7), _v1(fp, lay, 8), _v1(ip, lay, 9), _v1(ip, lay, 10),
            _v1(ip, lay, 11), _v1(ip, lay, 12), _v1(bp, lay, 13), _v1(ip, lay, 14),
            _v2(fp, lay, 15), _v1(ip, lay, 16), _v2(fp, lay, 17),
            bp[lay[18, 1]], _v3(fp, lay, 19), _v2(fp, lay, 20), _v1(ip, lay, 21),
            _v1(fp, lay, 22), _v1(ip, lay, 23), _v1(ip, lay, 24), _v1(fp, lay, 25),
            fp[lay[26, 1]], ip[lay[27, 1]],
            _v1(bp, lay, 28), _v3(fp, lay, 29), _v2(bp, lay, 30), _v2(fp, lay, 31),
            _v3(bp, lay, 32), _v2(fp, lay, 33), _v2(fp, lay, 34), _v1(ip, lay, 35),
            _v1(bp, lay, 36), _v2(fp, lay, 37), _v1(ip, lay, 38))


@numba.njit(cache=True)
def team_sense(pos, q_ned, flying, fp, ip, bp, lay):
    """The team's sensing from positions ``pos (n, 3)`` (ENU m) and attitudes ``q_ned (n, 4)``
    (q_ned_from_frd) of the rows where ``flying (n,)``; ``fp, ip, bp, lay`` are
    :attr:`TeamSensing.args`. Returns the number of visible pairs, or -1 when the step needs
    the Embree backend (nothing decided then)."""
    (group, n_groups, prm, dirs, crit, px, py,
     t_road, road_f, road_i, raster, cell_slot, slot_road, slot_inside, slot_edge, edges,
     side_s, samples,
     has_scene, tri, box, tstart, grid, cell_start, cell_items, cell_top, tol, embree_min,
     on, corners, hit, cam, pairs, seg_org, seg_end, seg_pair, seg_out, xy1,
     road1) = _unpack_team(fp, ip, bp, lay)
    n, m = pairs.shape[1], pairs.shape[2]
    pairs[:] = False
    for i in range(n):
        on[i] = False
        if not flying[i]:
            continue
        _footprint_row(i, pos, q_ned, prm, dirs, on, corners, hit, cam)
        _in_polygons(corners[i:i + 1], on[i:i + 1], px, py, pairs[INSIDE, i:i + 1])
        if prm[i, P_ROAD] != 0.0:
            _road_rule_row(i, pos, pairs, t_road, road_f, road_i, raster, cell_slot,
                           slot_road, slot_inside, slot_edge, edges, side_s, samples, xy1,
                           road1)
        else:
            pairs[ROAD_OK, i] = pairs[INSIDE, i]
        if prm[i, P_LOS] == 0.0:
            pairs[VISIBLE, i] = pairs[ROAD_OK, i]
    if not _cast(flying, group, n_groups, prm, px, py, pairs, cam, has_scene, tri, box,
                 tstart, grid, cell_start, cell_items, cell_top, tol, embree_min, seg_org,
                 seg_end, seg_pair, seg_out):
        return -1
    seen = 0
    for i in range(n):
        if not flying[i]:
            continue
        _grade_row(i, prm, crit, px, py, pairs, cam)
        for j in range(m):
            seen += pairs[VISIBLE, i, j]
    return seen


class TeamSensing:
    """Sensing of a fixed team (one sensor per row) against fixed targets.

    Args:
        sensors: the sensor of each row (n rows); trapezoid footprints only.
        target_xy: (m, 2) target ground positions, ENU metres.
        length_m, width_m: (m,) target sizes (the resolution's critical dimension).
        roads: the road lookup (needed when a sensor uses the road rule).
        los: the building scene (needed when a sensor uses line of sight).
        target_road: (m,) the targets' road indices in ``roads`` (looked up when None).
        groups: (n,) sensor group of each row (default: one group per distinct sensor).
            Line-of-sight batches are counted per group (see the module docstring).

    After :meth:`sense`, the buffers (rewritten in place every call) hold, per row:
    ``on (n,)`` sensor on (False for rows not flying), ``corners (n, 4, 2)``, ``hit (n, 4)`` and
    ``camera_enu_m (n, 3)`` (valid for flying rows), and the pair planes ``in_footprint``,
    ``road_ok``, ``visible``, ``can_detect``, ``can_identify`` (n, m) (``road_ok`` is the
    footprint test for rows without the road rule).
    """

    def __init__(self, sensors: Sequence[Sensor], target_xy: np.ndarray, length_m: np.ndarray,
                 width_m: np.ndarray, *, roads: RoadIndex | None = None,
                 los: LineOfSight | None = None, target_road: np.ndarray | None = None,
                 groups: np.ndarray | None = None) -> None:
        if not self.supports(sensors, roads, los):
            raise ValueError("TeamSensing needs trapezoid sensors and the data their rules use")
        n = len(sensors)
        tgt = np.asarray(target_xy, dtype=np.float64).reshape(-1, 2)
        m = len(tgt)
        self.n, self.m = n, m
        self.px, self.py = (np.ascontiguousarray(c) for c in tgt.T)
        if groups is None:
            first: dict[int, int] = {}
            groups = np.array([first.setdefault(id(s), len(first)) for s in sensors])
        groups = np.ascontiguousarray(groups, dtype=np.int64)
        self.n_groups = int(groups.max()) + 1 if n else 0
        params, dirs, crit = _row_params(sensors, length_m, width_m, m)
        p = max(n * m, 1)
        scratch = (np.zeros((p, 3)), np.zeros((p, 3)), np.zeros(p, np.int64),
                   np.zeros(p, np.bool_), np.zeros((2, 1)), np.zeros(1, np.int64))
        buffers = (np.zeros(n, dtype=np.bool_), np.full((n, 4, 2), np.nan),
                   np.zeros((n, 4), dtype=np.bool_), np.full((n, 3), np.nan),
                   np.zeros((N_PLANES, n, m), dtype=np.bool_))
        # The kernel's arguments (packed once: the buffers are rewritten in place), in the
        # slot order of _unpack_team.
        self.args, views = pack((groups, self.n_groups, params, dirs, crit, self.px, self.py,
                                 *_road_args(roads, tgt, target_road), *_los_args(los),
                                 *buffers, *scratch))
        self.params, self.dirs, self.crit = views[2:5]
        self.on, self.corners, self.hit, self.camera_enu_m, self.pairs = views[ON:PAIRS + 1]
        (self.in_footprint, self.road_ok, self.visible, self.can_detect,
         self.can_identify) = self.pairs

    @staticmethod
    def supports(sensors: Sequence[Sensor], roads: RoadIndex | None,
                 los: LineOfSight | None) -> bool:
        """Whether every sensor is a trapezoid and has the data its rules ask for (otherwise
        the numpy path applies, which also raises the missing-data errors)."""
        return all(s.footprint == "trapezoid" and (roads is not None or not s.uses_road_rule)
                   and (los is not None or not s.uses_line_of_sight) for s in sensors)

    def sense(self, pos_enu_m: np.ndarray, q_ned_from_frd: np.ndarray,
              flying: np.ndarray) -> int:
        """Sense from positions ``(n, 3)`` ENU m and attitudes ``(n, 4)`` for the rows where
        ``flying (n,)`` is True. Returns the number of visible pairs, or -1 (buffers
        undefined) when the step needs the Embree backend."""
        return team_sense(np.asarray(pos_enu_m, dtype=np.float64),
                          np.asarray(q_ned_from_frd, dtype=np.float64),
                          np.ascontiguousarray(flying, dtype=np.bool_), *self.args)


def _row_params(sensors: Sequence[Sensor], length_m, width_m,
                m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(params (n, N_PARAMS), corner-ray directions (n, 4, 3), critical dimension (n, m))``,
    each sensor's numbers computed as the numpy path computes them."""
    n = len(sensors)
    prm = np.zeros((n, N_PARAMS))
    dirs = np.zeros((n, 4, 3))
    crit = np.zeros((n, m))
    for i, s in enumerate(sensors):
        d, offset = _camera_rays(s.camera)
        ident = s.identification
        dirs[i] = d
        prm[i, P_OFFSET:P_OFFSET + 3] = offset
        prm[i, P_STAB] = bool(s.camera.stabilized)
        prm[i, P_RANGE] = float(s.max_range_m)
        prm[i, P_ROLL] = float(s.roll_limit_deg)
        prm[i, P_ROAD] = s.uses_road_rule
        prm[i, P_LOS] = s.uses_line_of_sight
        prm[i, P_AIM_Z] = float(ident.target_height_m)
        prm[i, P_IFOV] = ifov_rad(s.camera)
        prm[i, P_DET] = ident.detection_cycles
        prm[i, P_IDENT] = ident.identification_cycles
        crit[i] = critical_dimension_m(length_m, width_m, ident.critical_dimension)
    return prm, dirs, crit


def _road_args(roads: RoadIndex | None, tgt: np.ndarray, target_road) -> tuple:
    """The road lookup's tables for the kernel (placeholders when there are no roads)."""
    if roads is None:
        z_i, z_f = np.zeros(1, np.int32), np.zeros(1)
        return (np.full(len(tgt), -1, np.int64), np.zeros(3), np.ones(2, np.int64), z_i, z_i,
                z_i, np.zeros(1, np.bool_), z_i, np.zeros((4, 1)), np.zeros(1, np.int8),
                np.stack([z_f, z_f]))
    t_road = (roads.road_at(tgt[:, 0], tgt[:, 1]) if target_road is None
              else np.asarray(target_road))
    ny, nx = roads.shape
    return (np.ascontiguousarray(t_road, dtype=np.int64),
            np.array([roads.origin_m[0], roads.origin_m[1], roads.cell_m]),
            np.array([nx, ny], np.int64), roads._raster, roads._cell_slot, roads._slot_road,
            roads._slot_inside, roads._slot_edge, np.ascontiguousarray(np.stack(roads._e)),
            roads._side_s, np.ascontiguousarray(np.stack([roads._sx, roads._sy])))


def _los_args(los: LineOfSight | None) -> tuple:
    """The building scene's tables for the kernel (placeholders without a scene)."""
    if los is None:
        los = LineOfSight(())
    return los.tables()


__all__ = ["TeamSensing", "team_sense"]
