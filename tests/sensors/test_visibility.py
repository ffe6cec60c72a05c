"""Urban visibility: figure 14's branches with a footprint, and line of sight through boxes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh
from shapely.geometry import box

from counter_cli.city.model import Building, City
from counter_cli.errors import ParameterError
from counter_cli.roads.lookup import RoadIndex
from counter_cli.sensors.camera import attitude_from_deg
from counter_cli.sensors.los import LineOfSight, embree_available
from counter_cli.sensors.model import Camera, EllipseParams, Sensor
from counter_cli.sensors.visibility import visibility

CAMERA = Camera(depression_deg=90.0, half_vertical_deg=30.0, half_horizontal_deg=30.0)


def streets() -> RoadIndex:
    # Main street (E-W) owns the crossing; the side street (N-S) is split by it; a far lane.
    main = box(-100, -5, 100, 5)
    side = box(-5, 5, 5, 100).union(box(-5, -100, 5, -5))
    lane = box(200, -50, 206, 50)
    return RoadIndex([main, side, lane], ["main", "side", "lane"])


def ellipse_sensor(vis: str) -> Sensor:
    # 100 m along the heading (north), 80 m across, centred below the vehicle.
    return Sensor("e", "ellipse", CAMERA, visibility=vis, ellipse=EllipseParams(100.0, 80.0))


TARGETS = np.array([
    [20.0, 20.0],    # 0 off road, in the footprint of vehicle 0
    [200.0, 200.0],  # 1 off road, in no footprint
    [30.0, 0.0],     # 2 on main street, in footprint of vehicles 0 and 2
    [90.0, 0.0],     # 3 on main street, outside vehicle 0's footprint
    [0.0, 30.0],     # 4 on the side street, in the footprints of vehicles 0 and 1
])  # fmt: skip
VEHICLES = np.array([
    [0.0, 0.0, 30.0],    # 0 over main street (the crossing)
    [0.0, 40.0, 30.0],   # 1 over the side street
    [30.0, 30.0, 30.0],  # 2 over no road (above a roof)
])  # fmt: skip


def test_road_rule_covers_every_branch_of_figure_14():
    q = attitude_from_deg(np.zeros(3), np.zeros(3), np.zeros(3))
    v = visibility(ellipse_sensor("road-rule"), VEHICLES, q, TARGETS, roads=streets())
    fp = v.in_footprint
    assert fp[0].tolist() == [True, False, True, False, True]
    assert fp[1, 4] and fp[2, 2] and fp[2, 0]
    vis = v.visible
    # Off road, in the footprint: seen (from over a road or over no road).
    assert vis[0, 0] and vis[2, 0]
    # Off road, outside every footprint: not seen.
    assert not vis[:, 1].any()
    # On a road, vehicle over the same road, in the footprint: seen.
    assert vis[0, 2] and vis[1, 4]
    # On a road, vehicle over the same road, outside the footprint: not seen.
    assert not vis[0, 3]
    # On a road, in the footprint, vehicle over another road: not seen.
    assert fp[0, 4] and not vis[0, 4]
    # On a road, in the footprint, vehicle over no road: not seen.
    assert not vis[2, 2]
    # Footprint only: the road rule is not applied.
    f = visibility(ellipse_sensor("footprint"), VEHICLES, q, TARGETS)
    assert np.array_equal(f.visible, fp) and f.road_ok.all()


def test_road_rule_without_roads_is_a_parameter_error():
    q = attitude_from_deg([0.0], [0.0], [0.0])
    with pytest.raises(ParameterError):
        visibility(ellipse_sensor("road-rule"), VEHICLES[:1], q, TARGETS)
    with pytest.raises(ParameterError):
        visibility(ellipse_sensor("line-of-sight"), VEHICLES[:1], q, TARGETS)


def building(name: str, x0, y0, x1, y1, height) -> Building:
    m = trimesh.creation.box(bounds=[[x0, y0, 0.0], [x1, y1, height]])
    return Building(name, np.asarray(m.vertices, float), np.asarray(m.faces, np.int64),
                    box(x0, y0, x1, y1), 0.0, float(height))


def scene() -> City:
    return City(
        buildings=(
            building("A", 10, -10, 20, 10, 30),   # tall, between camera and the east
            building("B", 40, -10, 50, 10, 10),   # low, further east
            building("C", -50, -10, -40, 10, 30),  # tall, behind a western target
        ),
        ground=(),
    )


BACKENDS = ["numba", pytest.param("embree", marks=pytest.mark.skipif(
    not embree_available(), reason="embreex not installed"))]


@pytest.mark.parametrize("backend", BACKENDS)
def test_line_of_sight_hidden_and_visible_between_two_buildings(backend):
    los = LineOfSight(scene(), backend=backend)
    los.small_batch = 0  # every batch to the backend under test, however small
    assert los.backend == backend and los.n_triangles == 36
    org = np.array([
        [0.0, 0.0, 20.0],   # west of A, below its roof
        [0.0, 0.0, 20.0],
        [0.0, 0.0, 20.0],
        [30.0, 0.0, 25.0],  # between A and B
        [30.0, 0.0, 25.0],
        [30.0, 0.0, 60.0],  # between, high up
        [0.0, 0.0, 60.0],   # above A's roof line to a target right behind A
    ])  # fmt: skip
    tgt = np.array([
        [30.0, 0.0, 1.0],   # behind A: hidden
        [-30.0, 0.0, 1.0],  # west, C stands behind it (beyond the segment): visible
        [60.0, 0.0, 1.0],   # behind A and B: hidden
        [35.0, 0.0, 1.0],   # nothing between: visible
        [60.0, 0.0, 1.0],   # the ray clips B's far wall at z = 9 < 10: hidden
        [60.0, 0.0, 1.0],   # high enough to clear B: visible
        [21.0, 0.0, 1.0],   # just behind A's east wall, steep but A is in the way: hidden
    ])  # fmt: skip
    got = los.visible_segments(org, tgt)
    assert got.tolist() == [False, True, False, True, False, True, False]
    # The pairwise form casts only the masked pairs and agrees with the segment form.
    cams, aims = org[[0, 3, 5]], tgt[[0, 1, 3]]
    full = los.visible(cams, aims)
    for i in range(3):
        for j in range(3):
            assert full[i, j] == los.visible_segments(cams[i:i + 1], aims[j:j + 1])[0]
    mask = np.zeros((3, 3), bool)
    mask[1, 2] = True
    assert los.visible(cams, aims, mask).tolist() == [[False] * 3, [False, False, True],
                                                      [False] * 3]


def test_line_of_sight_backends_agree_on_random_segments():
    if not embree_available():
        pytest.skip("embreex not installed")
    rng = np.random.default_rng(5)
    org = np.column_stack([rng.uniform(-70, 70, (4000, 2)), rng.uniform(5, 60, 4000)])
    tgt = np.column_stack([rng.uniform(-70, 70, (4000, 2)), np.ones(4000)])
    a = LineOfSight(scene(), backend="numba").visible_segments(org, tgt)
    b = LineOfSight(scene(), backend="embree").visible_segments(org, tgt)
    assert 0.05 < a.mean() < 0.95
    assert (a != b).sum() <= 2  # float32 inside embree may differ on grazing rays


def test_visibility_both_uses_road_rule_and_line_of_sight():
    # A trapezoid looking straight down from 60 m over main street; A blocks a target on main.
    cam = Camera(depression_deg=90.0, half_vertical_deg=40.0, half_horizontal_deg=40.0)
    s = Sensor("t", "trapezoid", cam, visibility="both", max_range_m=1000.0)
    city = City(buildings=(building("A", 10, -4, 20, 4, 50),), ground=())
    pos = np.array([[0.0, 0.0, 40.0]])
    q = attitude_from_deg([0.0], [0.0], [0.0])
    tgt = np.array([[30.0, 0.0], [-30.0, 0.0], [0.0, 30.0], [25.0, 25.0]])
    v = visibility(s, pos, q, tgt, roads=streets(), los=LineOfSight(city, backend="numba"))
    assert v.in_footprint[0].all()
    assert v.road_ok[0].tolist() == [True, True, False, True]
    assert v.visible[0].tolist() == [False, True, False, True]
    only_los = visibility(replace(s, visibility="line-of-sight"), pos, q, tgt,
                          los=LineOfSight(city, backend="numba"))
    assert only_los.visible[0].tolist() == [False, True, True, True]


def _brute_force_blocked(org, end, tris, tol=1e-3):
    """Every segment against every triangle (numpy Moller-Trumbore), no culling."""
    d = end - org
    length = np.linalg.norm(d, axis=1)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(d[:, None, :], e2[None])
    det = np.einsum("tk,rtk->rt", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = org[:, None, :] - v0[None]
        u = np.einsum("rtk,rtk->rt", s, p) / det
        q = np.cross(s, e1[None])
        v = np.einsum("rk,rtk->rt", d, q) / det
        t = np.einsum("tk,rtk->rt", e2, q) / det
    lo = (tol / length)[:, None]
    hit = (np.abs(det) > 1e-14) & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1)
    return (hit & (t > lo) & (t < 1 - lo)).any(axis=1)


def test_numba_backend_equals_brute_force_including_segments_leaving_the_city():
    city = scene()
    tris = np.concatenate([b.vertices_enu_m[b.faces] for b in city.buildings])
    rng = np.random.default_rng(9)
    org = np.column_stack([rng.uniform(-200, 200, (3000, 2)), rng.uniform(2, 60, 3000)])
    tgt = np.column_stack([rng.uniform(-80, 80, (3000, 2)), rng.uniform(0.5, 2, 3000)])
    got = LineOfSight(city, backend="numba").visible_segments(org, tgt)
    want = ~_brute_force_blocked(org, tgt, tris)
    assert 0.05 < want.mean() < 0.95
    assert np.array_equal(got, want)


@pytest.mark.parametrize("small_batch", [0, 64, 10_000])
def test_small_batches_on_the_compiled_path_give_the_backend_answers(small_batch):
    if not embree_available():
        pytest.skip("embreex not installed")
    city = scene()
    tris = np.concatenate([b.vertices_enu_m[b.faces] for b in city.buildings])
    rng = np.random.default_rng(3)
    org = np.column_stack([rng.uniform(-70, 70, (200, 2)), rng.uniform(5, 40, 200)])
    tgt = np.column_stack([rng.uniform(-70, 70, (200, 2)), np.ones(200)])
    los = LineOfSight(city, backend="embree")
    los.small_batch = small_batch
    want = ~_brute_force_blocked(org, tgt, tris)
    got = np.concatenate([los.visible_segments(org[k:k + 5], tgt[k:k + 5])
                          for k in range(0, 200, 5)])
    assert 0.05 < want.mean() < 0.95
    assert (got != want).sum() <= (1 if small_batch == 0 else 0)


@pytest.mark.parametrize("backend", ["numba", "embree"])
def test_segments_near_the_roofs_equal_brute_force(backend):
    # Short flight-step segments around roof height: the roof-height shortcut settles those
    # above every nearby roof, the rest are cast; together they must equal the brute force.
    if backend == "embree" and not embree_available():
        pytest.skip("embreex not installed")
    city = scene()
    tris = np.concatenate([b.vertices_enu_m[b.faces] for b in city.buildings])
    top = max(b.roof_m for b in city.buildings)
    rng = np.random.default_rng(11)
    n = 4000
    org = np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-15, 15, n),
                           rng.uniform(0.5, top + 10.0, n)])
    end = org + rng.normal(0.0, 8.0, (n, 3))
    got = LineOfSight(city, backend=backend).visible_segments(org, end)
    want = ~_brute_force_blocked(org, end, tris)
    assert 0.03 < (~want).mean() < 0.9
    assert (got != want).sum() <= (2 if backend == "embree" else 0)
    high = org.copy()
    high[:, 2] = top + 1.0
    assert LineOfSight(city, backend=backend).visible_segments(high, high + [5.0, 0, 0]).all()
