"""Mission keys set over the file's (``mission run --set``, a pipeline's ``overrides``) and a
vehicle entry's ``visibility``, which replaces its sensor file's rule."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from counter_cli.errors import InputError, ParameterError
from counter_cli.mission.mission_file import load_mission, parse_overrides
from counter_cli.mission.stage import read_team_files
from tests.mission_world import ROOT, build_world

COUNTER = ROOT / "assets/missions/counter.toml"


def test_values_are_toml_or_else_plain_text():
    assert parse_overrides(["planning.max_looks=6", "comms.relay=false",
                            "search.area_m=[0, 0, 100, 200]", 'name="x y"',
                            "vehicle.mav.visibility=line-of-sight", "wind.speed_m_s = 2.5"]) == {
        "planning.max_looks": 6, "comms.relay": False, "search.area_m": [0, 0, 100, 200],
        "name": "x y", "vehicle.mav.visibility": "line-of-sight", "wind.speed_m_s": 2.5}
    assert parse_overrides(None) == {} and parse_overrides([]) == {}
    table = {"vehicle.mav.visibility": "both"}
    assert parse_overrides(table) == table


@pytest.mark.parametrize("item", ["novalue", "=3", "a.b=", "a..b=1"])
def test_malformed_items_name_the_option(item):
    with pytest.raises(ParameterError, match="--set"):
        parse_overrides([item])


def test_overrides_reach_the_plan_and_the_sensor():
    base = load_mission(COUNTER)
    assert base.spec("mav").visibility is None
    assert read_team_files(base)["mav"][1].visibility == "both"  # the camera file's rule
    plan = load_mission(COUNTER, {"vehicle.mav.visibility": "line-of-sight",
                                  "planning.max_looks": 6})
    assert plan.spec("mav").visibility == "line-of-sight" and plan.planning.max_looks == 6
    team = read_team_files(plan)
    assert team["mav"][1].visibility == "line-of-sight"
    assert team["mav"][1].uses_line_of_sight and not team["mav"][1].uses_road_rule
    assert team["suav"][1].visibility == read_team_files(base)["suav"][1].visibility


def test_a_bad_value_names_the_mission_and_a_bad_path_the_option():
    with pytest.raises(InputError, match="vehicle 'mav': visibility must be one of") as e:
        load_mission(COUNTER, {"vehicle.mav.visibility": "x-ray"})
    assert str(COUNTER) in str(e.value)
    assert str(e.value).endswith("(with --set vehicle.mav.visibility)")  # (not in the file)
    with pytest.raises(ParameterError, match="--set: vehicle has no entry of type 'uav'"):
        load_mission(COUNTER, {"vehicle.uav.count": 2})
    with pytest.raises(InputError, match="unknown key"):
        load_mission(COUNTER, {"planning.max_lookz": 2})


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return build_world(tmp_path_factory.mktemp("world"),
                       [{"mode": "explicit", "x": 0.0, "y": -300.0}])


def test_mission_run_set_is_recorded_and_bad_set_writes_nothing(cli, world, tmp_path):
    args = ("mission", "run", COUNTER, "--city", world / "city.glb", "--roads",
            world / "roads.geojson", "--targets", world / "targets.geojson", "--duration", "3",
            "--no-recording")
    r = cli(*args, "-o", tmp_path / "run", "--set", "vehicle.mav.visibility=line-of-sight",
            "--set", "planning.max_looks=6")
    assert r.returncode == 0, r.stderr
    params = json.loads((tmp_path / "run/summary.json").read_text())["counter"]["params"]
    assert params["set"] == {"vehicle.mav.visibility": "line-of-sight",
                             "planning.max_looks": 6}
    r = cli(*args, "-o", tmp_path / "plain")
    assert r.returncode == 0, r.stderr
    plain = json.loads((tmp_path / "plain/summary.json").read_text())["counter"]["params"]
    assert "set" not in plain
    for bad, message in (("vehicle.mav.visibility=x-ray", "visibility must be one of"),
                         ("nothing", "--set: expected PATH=VALUE")):
        r = cli(*args, "-o", tmp_path / "bad", "--set", bad)
        assert r.returncode == 2
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], r.stderr
        assert not (tmp_path / "bad").exists()
