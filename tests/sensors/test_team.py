"""TeamSensing (one compiled call for a team) gives the bits of the numpy path: visibility()
per sensor group, then resolution_grades(), on random scenes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh
from shapely.geometry import box

from counter_cli.city.model import Building, City
from counter_cli.mission.pose import attitudes
from counter_cli.roads.lookup import RoadIndex
from counter_cli.sensors.camera import attitude_from_deg
from counter_cli.sensors.los import LineOfSight, embree_available
from counter_cli.sensors.model import Camera, Identification, Sensor
from counter_cli.sensors.resolution import resolution_grades
from counter_cli.sensors.team import TeamSensing
from counter_cli.sensors.visibility import target_points_enu, visibility


def random_city(rng: np.random.Generator, n: int = 40) -> City:
    blds = []
    for k in range(n):
        x0, y0 = rng.uniform(-400, 380, 2)
        w, d = rng.uniform(8, 40, 2)
        h = rng.uniform(5, 60)
        m = trimesh.creation.box(bounds=[[x0, y0, 0.0], [x0 + w, y0 + d, h]])
        blds.append(Building(f"B{k}", np.asarray(m.vertices, float),
                             np.asarray(m.faces, np.int64), box(x0, y0, x0 + w, y0 + d), 0.0, h))
    return City(buildings=tuple(blds), ground=())


def streets() -> RoadIndex:
    geoms = [box(-400, y - 6, 400, y + 6) for y in (-200, 0, 200)]
    geoms += [box(x - 6, -400, x + 6, 400) for x in (-150, 150)]
    return RoadIndex(geoms)


def sensors() -> list[Sensor]:
    high = Sensor("high", "trapezoid", Camera(60.0, 18.0, 24.0, mount_offset_m=(0.3, 0.0, 0.15),
                                              stabilized=True),
                  visibility="line-of-sight", roll_limit_deg=45.0, max_range_m=2000.0)
    low = Sensor("low", "trapezoid", Camera(45.0, 20.0, 30.0, mount_offset_m=(0.1, 0.0, 0.03)),
                 visibility="both", roll_limit_deg=30.0, max_range_m=300.0)
    road = replace(low, name="road", visibility="road-rule",
                   identification=Identification(2.0, 5.0, "sqrt-area", 0.5))
    plain = replace(high, name="plain", visibility="footprint", camera=replace(
        high.camera, stabilized=False, azimuth_deg=30.0))
    return [high, low, road, plain]


def scene(seed: int, n: int = 9, m: int = 25):
    rng = np.random.default_rng(seed)
    kinds = sensors()
    row_sensor = [kinds[k] for k in rng.integers(0, len(kinds), n)]
    t_xy = rng.uniform(-350, 350, (m, 2))
    on_road = rng.random(m) < 0.5  # half the targets snapped onto a street
    t_xy[on_road, 1] = rng.choice([-200.0, 0.0, 200.0], on_road.sum()) + rng.uniform(-5, 5,
                                                                                    on_road.sum())
    length, width = rng.uniform(3, 9, m), rng.uniform(2, 4, m)
    pos = np.column_stack([rng.uniform(-350, 350, (n, 2)), rng.uniform(-5, 320, n)])
    # Vehicles near targets, so footprints hold something.
    near = rng.random(n) < 0.6
    pick = rng.integers(0, m, n)
    pos[near, :2] = t_xy[pick[near]] + rng.normal(0, 60, (near.sum(), 2))
    q = attitude_from_deg(rng.uniform(-60, 60, n), rng.uniform(-20, 20, n),
                          rng.uniform(0, 360, n))
    flying = rng.random(n) < 0.85
    return row_sensor, t_xy, length, width, pos, np.ascontiguousarray(q), flying


def numpy_path(row_sensor, t_xy, length, width, pos, q, flying, roads, los):
    """The per-group numpy answers, as the mission loop computed them: (n, m) planes."""
    n, m = len(row_sensor), len(t_xy)
    out = {k: np.zeros((n, m), bool) for k in ("inside", "road_ok", "visible", "det", "ident")}
    on = np.zeros(n, bool)
    corners = np.full((n, 4, 2), np.nan)
    cam = np.full((n, 3), np.nan)
    for s in dict.fromkeys(row_sensor):
        rows = np.array([i for i in range(n) if row_sensor[i] == s and flying[i]], int)
        if not len(rows):
            continue
        v = visibility(s, pos[rows], q[rows], t_xy, roads=roads, los=los)
        out["inside"][rows] = v.in_footprint
        out["road_ok"][rows] = v.road_ok if s.uses_road_rule else v.in_footprint
        out["visible"][rows] = v.visible
        _c, det, ident = resolution_grades(
            s.camera, s.identification, v.footprint.camera_enu_m,
            target_points_enu(t_xy, s.identification.target_height_m), length, width)
        out["det"][rows] = det & v.visible
        out["ident"][rows] = ident & v.visible
        on[rows] = v.footprint.on
        corners[rows] = v.footprint.corners_enu_m
        cam[rows] = v.footprint.camera_enu_m
    return out, on, corners, cam


@pytest.fixture(scope="module")
def world():
    return streets(), LineOfSight(random_city(np.random.default_rng(7)), backend="numba")


@pytest.mark.parametrize("seed", range(12))
def test_team_sensing_equals_the_numpy_path_on_random_scenes(world, seed):
    roads, los = world
    row_sensor, t_xy, length, width, pos, q, flying = scene(seed)
    team = TeamSensing(row_sensor, t_xy, length, width, roads=roads, los=los)
    seen = team.sense(pos, q, flying)
    ref, on, corners, cam = numpy_path(row_sensor, t_xy, length, width, pos, q, flying, roads,
                                       los)
    assert seen == int(ref["visible"].sum())
    assert np.array_equal(team.in_footprint, ref["inside"])
    assert np.array_equal(team.road_ok, ref["road_ok"])
    assert np.array_equal(team.visible, ref["visible"])
    assert np.array_equal(team.can_detect, ref["det"])
    assert np.array_equal(team.can_identify, ref["ident"])
    assert np.array_equal(team.on, on)
    fly = flying
    assert np.array_equal(team.corners[fly], corners[fly])  # bit for bit
    assert np.array_equal(team.camera_enu_m[fly], cam[fly])


def test_scenes_exercise_every_branch(world):
    """The random scenes above see through every rule: something visible, something in the
    footprint but hidden by buildings, something off the vehicle's road, sensors off."""
    roads, los = world
    hidden = off_road = seen = off = 0
    for seed in range(12):
        row_sensor, t_xy, length, width, pos, q, flying = scene(seed)
        team = TeamSensing(row_sensor, t_xy, length, width, roads=roads, los=los)
        seen += team.sense(pos, q, flying)
        hidden += int((team.road_ok & ~team.visible).sum())
        off_road += int((team.in_footprint & ~team.road_ok).sum())
        off += int((flying & ~team.on).sum())
    assert min(hidden, off_road, seen, off) > 0


def test_attitudes_of_the_fleet_state_feed_it_as_in_the_mission(world):
    """From a fleet state (q_enu_from_frd) through mission.pose.attitudes, as the loop does."""
    roads, los = world
    row_sensor, t_xy, length, width, pos, _q, flying = scene(3)
    rng = np.random.default_rng(3)
    y = np.zeros((len(pos), 13))
    y[:, :3] = pos
    qq = rng.normal(size=(len(pos), 4))
    y[:, 6:10] = qq / np.linalg.norm(qq, axis=1, keepdims=True)
    q_ned, _euler = attitudes(y)
    team = TeamSensing(row_sensor, t_xy, length, width, roads=roads, los=los)
    team.sense(y[:, :3], q_ned, flying)
    ref, *_ = numpy_path(row_sensor, t_xy, length, width, pos, q_ned, flying, roads, los)
    assert np.array_equal(team.visible, ref["visible"])


def test_no_buildings_and_no_roads_where_no_rule_needs_them():
    row_sensor, t_xy, length, width, pos, q, flying = scene(5)
    plain = [replace(s, visibility="footprint") for s in row_sensor]
    team = TeamSensing(plain, t_xy, length, width)
    team.sense(pos, q, flying)
    ref, *_ = numpy_path(plain, t_xy, length, width, pos, q, flying, None, None)
    assert np.array_equal(team.visible, ref["visible"])
    empty = LineOfSight(City(buildings=(), ground=()), backend="numba")
    los_only = [replace(s, visibility="line-of-sight") for s in row_sensor]
    team = TeamSensing(los_only, t_xy, length, width, los=empty)
    team.sense(pos, q, flying)
    assert np.array_equal(team.visible, team.in_footprint)  # nothing can block


def test_unsupported_teams_are_refused():
    s = sensors()
    assert not TeamSensing.supports([s[1]], None, None)  # needs roads and buildings
    assert not TeamSensing.supports([replace(s[3], footprint="ellipse")], None, None)
    assert TeamSensing.supports([s[3]], None, None)
    with pytest.raises(ValueError):
        TeamSensing([s[1]], np.zeros((1, 2)), np.ones(1), np.ones(1))


@pytest.mark.skipif(not embree_available(), reason="embreex not installed")
def test_batches_for_embree_are_handed_back():
    city = random_city(np.random.default_rng(7))
    roads = streets()
    row_sensor, t_xy, length, width, pos, q, flying = scene(0)
    los = LineOfSight(city, backend="embree")
    team = TeamSensing(row_sensor, t_xy, length, width, roads=roads, los=los)
    seen = team.sense(pos, q, flying)
    ref, *_ = numpy_path(row_sensor, t_xy, length, width, pos, q, flying, roads, los)
    assert seen == int(ref["visible"].sum())  # small batches: the compiled test, as numpy's
    los.small_batch = 1  # now any segment past the roof test goes to Embree
    needs = TeamSensing(row_sensor, t_xy, length, width, roads=roads, los=los)
    assert needs.sense(pos, q, flying) == -1
