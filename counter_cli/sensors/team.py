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
from numba.core import cgutils, types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from counter_cli.roads.lookup import RoadIndex, _query_point
from counter_cli.sensors._kernels import _in_polygon_row, _roll_ok
from counter_cli.sensors.footprint_trapezoid import _camera_rays, _trapezoid_row
from counter_cli.sensors.los import LineOfSight, _above_roof, _segments_blocked_stamped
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


@intrinsic
def _view(typingctx, p, start, shape):
    """``p[start:start + prod(shape)].reshape(shape)`` of a C-contiguous 1-d pack ``p``,
    without the bounds and size checks (a layout from :func:`pack` fits its packs): a slice
    and a reshape cost tens of nanoseconds each, and the sensing step takes some fifty views.
    The view holds a reference to the pack, as a slice would."""
    if not (isinstance(p, types.Array) and p.ndim == 1 and p.layout == "C"
            and isinstance(start, types.Integer) and isinstance(shape, types.UniTuple)
            and isinstance(shape.dtype, types.Integer)):
        return None
    out_t = types.Array(p.dtype, shape.count, "C")

    def codegen(context, builder, sig, args):
        pack_a = make_array(p)(context, builder, args[0])
        dims = cgutils.unpack_tuple(builder, args[2])
        dims = [context.cast(builder, d, shape.dtype, types.intp) for d in dims]
        itemsize = context.get_constant(types.intp,
                                        context.get_abi_sizeof(context.get_data_type(p.dtype)))
        strides = [itemsize]
        for d in reversed(dims[1:]):
            strides.insert(0, builder.mul(strides[0], d))
        first = context.cast(builder, args[1], start, types.intp)
        view = make_array(out_t)(context, builder)
        populate_array(view, data=builder.gep(pack_a.data, [first]), shape=dims,
                       strides=strides, itemsize=itemsize, meminfo=pack_a.meminfo,
                       parent=pack_a.parent)
        return impl_ret_borrowed(context, builder, out_t, view._getvalue())

    return out_t(p, start, shape), codegen


@numba.njit(cache=True, inline="always")
def _v1(p, lay, k):
    return _view(p, lay[k, 1], (lay[k, 2],))


@numba.njit(cache=True, inline="always")
def _v2(p, lay, k):
    return _view(p, lay[k, 1], (lay[k, 2], lay[k, 3]))


@numba.njit(cache=True, inline="always")
def _v3(p, lay, k):
    return _view(p, lay[k, 1], (lay[k, 2], lay[k, 3], lay[k, 4]))


@numba.njit(cache=True, inline="always")
def _road_rule_row(i, pos, inside, road_ok, t_road, road_f, road_i, raster, cell_slot,
                   slot_road, slot_inside, slot_edge, edges, side_s, samples):
    """ROAD_OK of row i: in the footprint and the target off road or on the vehicle's road
    (:func:`counter_cli.roads.rule.same_road_visible`); the vehicle's road is looked up only
    when it decides something (a target on a road in the footprint)."""
    need_road = False
    for j in range(inside.shape[1]):
        if inside[i, j]:
            if t_road[j] == -1:
                road_ok[i, j] = True
            else:
                need_road = True
    if not need_road:
        return
    v = _query_point(pos[i, 0], pos[i, 1], road_f[0], road_f[1], 1.0 / road_f[2], road_i[0],
                     road_i[1], raster, cell_slot, slot_road, slot_inside, slot_edge, edges[0],
                     edges[1], edges[2], edges[3], side_s, samples[0], samples[1])
    for j in range(inside.shape[1]):
        if inside[i, j] and t_road[j] != -1 and v == t_road[j]:
            road_ok[i, j] = True


@numba.njit(cache=True, inline="always")
def _segments_of_row(i, prm, px, py, road_ok, visible, cam, has_scene, grid, cell_top, seg_org,
                     seg_end, seg_pair, k):
    """Line of sight of row i (a sensor that asks for it), first part: VISIBLE where the
    cheaper tests allowed, and the segments the roof-height shortcut does not settle appended
    to ``seg_*`` from index k (:meth:`LineOfSight.visible`). Returns the new count."""
    m = road_ok.shape[1]
    for j in range(m):
        if not road_ok[i, j]:
            continue
        visible[i, j] = True  # stays so without buildings or when the roofs clear it
        if not has_scene:
            continue
        if _above_roof(cam[i, 0], cam[i, 1], cam[i, 2], px[j], py[j], prm[i, P_AIM_Z], grid,
                       cell_top):
            continue
        seg_org[k, 0], seg_org[k, 1], seg_org[k, 2] = cam[i, 0], cam[i, 1], cam[i, 2]
        seg_end[k, 0], seg_end[k, 1], seg_end[k, 2] = px[j], py[j], prm[i, P_AIM_Z]
        seg_pair[k] = i * m + j
        k += 1
    return k


@numba.njit(cache=True, inline="always")
def _group_batch(group, n_groups, seg_pair, k, m, embree_min):
    """Whether a sensor group has ``embree_min`` or more of the k segments to cast (the
    numpy path would send its batch to Embree)."""
    if k < embree_min:  # no group can have that many
        return False
    for g in range(n_groups):
        count = 0
        for s in range(k):
            count += group[seg_pair[s] // m] == g
        if count >= embree_min:
            return True
    return False


@numba.njit(cache=True, inline="always")
def _grade_row(i, prm, crit, px, py, visible, can_detect, can_ident, cam):
    """Cycles on target for row i's visible pairs, against the two Johnson thresholds
    (:func:`~counter_cli.sensors.resolution.resolution_grades`, in numpy's order of
    operations: the range as ``sqrt((dx^2 + dy^2) + dz^2)``, then ``0.5 * crit / (r * ifov)``).
    Returns the number of visible pairs."""
    ifov = prm[i, P_IFOV]
    seen = 0
    for j in range(visible.shape[1]):
        if not visible[i, j]:
            continue
        seen += 1
        dx = cam[i, 0] - px[j]
        dy = cam[i, 1] - py[j]
        dz = cam[i, 2] - prm[i, P_AIM_Z]
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        if not r >= 1e-9 and r == r:  # np.maximum(r, 1e-9), NaN kept
            r = 1e-9
        cyc = 0.5 * crit[i, j] / (r * ifov)
        can_detect[i, j] = cyc >= prm[i, P_DET]
        can_ident[i, j] = cyc >= prm[i, P_IDENT]
    return seen


@numba.njit(cache=True, inline="always")
def _unpack_team(fp, ip, bp, lay):
    """The team's tables and buffers from their packs (in the order TeamSensing packs them)."""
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
            _v1(bp, lay, 36), _v1(ip, lay, 37), _v1(ip, lay, 38))


@numba.njit(cache=True, inline="always")
def team_sense(pos, q_ned, flying, fp, ip, bp, lay):
    """The team's sensing from positions ``pos (n, 3)`` (ENU m) and attitudes ``q_ned (n, 4)``
    (q_ned_from_frd) of the rows where ``flying (n,)``; ``fp, ip, bp, lay`` are
    :attr:`TeamSensing.args`. Returns the number of visible pairs, or -1 when the step needs
    the Embree backend (nothing decided then)."""
    (group, n_groups, prm, dirs, crit, px, py,
     t_road, road_f, road_i, raster, cell_slot, slot_road, slot_inside, slot_edge, edges,
     side_s, samples,
     has_scene, tri, box, tstart, grid, cell_start, cell_items, cell_top, tol, embree_min,
     on, corners, hit, cam, pairs, seg_org, seg_end, seg_pair, seg_out, stamp,
     mark) = _unpack_team(fp, ip, bp, lay)
    n, m = pairs.shape[1], pairs.shape[2]
    pairs[:] = False
    inside, road_ok, visible = pairs[INSIDE], pairs[ROAD_OK], pairs[VISIBLE]
    k = 0  # segments past the roof-height shortcut
    for i in range(n):
        on[i] = False
        if not flying[i]:
            continue
        # the roll limit and the trapezoid (the batch kernels' arithmetic, row by row)
        on[i] = _roll_ok(q_ned[i, 0], q_ned[i, 1], q_ned[i, 2], q_ned[i, 3], prm[i, P_ROLL])
        _trapezoid_row(i, pos, q_ned, prm[i, P_OFFSET:P_OFFSET + 3], prm[i, P_STAB] != 0.0,
                       dirs[i], prm[i, P_RANGE], on, corners, hit, cam)
        if not on[i]:  # sees nothing: the row's pairs stay False
            continue
        _in_polygon_row(corners, i, px, py, inside)
        if prm[i, P_ROAD] != 0.0:
            _road_rule_row(i, pos, inside, road_ok, t_road, road_f, road_i, raster, cell_slot,
                           slot_road, slot_inside, slot_edge, edges, side_s, samples)
        else:
            for j in range(m):
                road_ok[i, j] = inside[i, j]
        if prm[i, P_LOS] == 0.0:
            for j in range(m):
                visible[i, j] = road_ok[i, j]
        else:
            k = _segments_of_row(i, prm, px, py, road_ok, visible, cam, has_scene, grid,
                                 cell_top, seg_org, seg_end, seg_pair, k)
    if k > 0:
        if _group_batch(group, n_groups, seg_pair, k, m, embree_min):
            return -1
        # stamps of this call start past every earlier call's (no clearing)
        base = mark[0]
        mark[0] = base + k
        _segments_blocked_stamped(seg_org[:k], seg_end[:k], tri, box, tstart, grid, cell_start,
                                  cell_items, tol, seg_out[:k], stamp, base)
        for s in range(k):
            if seg_out[s]:
                visible[seg_pair[s] // m, seg_pair[s] % m] = False
    seen = 0
    for i in range(n):
        if on[i]:  # (False for rows not flying)
            seen += _grade_row(i, prm, crit, px, py, visible, pairs[CAN_DETECT],
                               pairs[CAN_IDENT], cam)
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
        los_args = _los_args(los)
        # segment staging, and the line-of-sight stamps (one per building) with the next
        # stamp base (see _segments_blocked_stamped)
        scratch = (np.zeros((p, 3)), np.zeros((p, 3)), np.zeros(p, np.int64),
                   np.zeros(p, np.bool_), np.full(len(los_args[2]), -1, np.int64),
                   np.zeros(1, np.int64))
        buffers = (np.zeros(n, dtype=np.bool_), np.full((n, 4, 2), np.nan),
                   np.zeros((n, 4), dtype=np.bool_), np.full((n, 3), np.nan),
                   np.zeros((N_PLANES, n, m), dtype=np.bool_))
        # The kernel's arguments (packed once: the buffers are rewritten in place), in the
        # slot order of _unpack_team.
        self.args, views = pack((groups, self.n_groups, params, dirs, crit, self.px, self.py,
                                 *_road_args(roads, tgt, target_road), *los_args,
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
