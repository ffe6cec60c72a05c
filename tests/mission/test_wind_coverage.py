"""The summary's ``wind_grid_fraction``: the share of each vehicle's flight inside the CFD grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from counter_cli.mission.stage import prepare
from counter_cli.mission.wind_coverage import grid_box_m, grid_time_fraction
from counter_cli.wind.grid import read_wind
from tests.mission_world import ROOT, build_world

MISSION = ROOT / "assets/missions/counter.toml"
WIND = ROOT / "assets/wind/wind.nc"


def test_the_fraction_counts_flying_rows_inside_the_box():
    box = (0.0, 10.0, 0.0, 10.0, 0.0, 5.0)
    # three vehicles, four rows: inside, inside, outside (too high), outside (x)
    x = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [3.0, 3.0, 3.0], [11.0, 11.0, 3.0]])
    y = np.full_like(x, 5.0)
    z = np.array([[1.0, 1.0, 1.0], [4.0, 4.0, 4.0], [6.0, 6.0, 6.0], [1.0, 1.0, 1.0]])
    flying = np.array([[True, False, False], [True, True, False], [True, True, False],
                       [True, True, False]])
    got = grid_time_fraction(["A", "B", "C"], x, y, z, flying, box)
    assert got == {"A": 0.5, "B": pytest.approx(1 / 3, abs=1e-6), "C": None}


def test_the_box_is_the_grid_nodes_and_a_buried_grid_has_none():
    from counter_cli.mission.mission_file import load_mission
    from counter_cli.mission.stage import ambient_everywhere

    grid = read_wind(WIND)
    x0, x1, y0, y1, z0, z1 = grid_box_m(grid)
    assert (x0, x1, z1) == (float(grid.x_m[0]), float(grid.x_m[-1]), float(grid.z_m[-1]))
    assert z1 > 0 and y1 > y0
    assert grid_box_m(None) is None
    # the stand-in grid of a run in the ambient profile alone lies below the ground
    assert grid_box_m(ambient_everywhere(load_mission(MISSION).wind).grid) is None


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return build_world(tmp_path_factory.mktemp("world"),
                       [{"mode": "explicit", "x": -20.0, "y": -10.0}])


def test_a_run_with_the_grid_reports_it_and_one_without_does_not(world):
    args = (MISSION, world / "city.glb", world / "roads.geojson")
    with_grid = prepare(*args, WIND, world / "targets.geojson", 1, 30.0)
    with_grid.run()
    frac = with_grid.summary()["wind_grid_fraction"]
    assert set(frac) == {a.id for a in with_grid.agents}
    assert frac["SUAV-1"] == 0.0  # (at 300 m, above the grid)
    assert all(v is None or 0.0 <= v <= 1.0 for v in frac.values())
    assert with_grid.wind_grid_box == grid_box_m(read_wind(WIND))
    ambient = prepare(*args, None, world / "targets.geojson", 1, 30.0, ambient_wind=True)
    ambient.run()
    assert "wind_grid_fraction" not in ambient.summary()
