"""Mission files: the bundled missions load; bad missions are one clear error naming the file."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from counter_cli.errors import InputError
from counter_cli.mission.mission_file import load_mission

ROOT = Path(__file__).resolve().parents[2]
COUNTER = ROOT / "assets/missions/counter.toml"
WAS = ROOT / "assets/missions/wide_area_search.toml"


def test_bundled_missions_load():
    m = load_mission(COUNTER)
    assert m.task_order == "counter" and m.assignment == "iterative"
    assert [vid for vid, _ in m.vehicle_ids()] == ["SUAV-1", "MAV-1", "MAV-2", "MAV-3",
                                                   "MAV-4"]
    assert m.spec("suav").stowed_count == 4 and m.spec("mav").carried
    assert m.timing.major_step_s == 0.1 and m.timing.dynamics_step_s == 0.01
    assert m.comms.link("suav", "mav").range_m == 3000.0
    assert m.recovery.enabled and m.recovery.point_m is None  # below the ground station
    w = load_mission(WAS)
    assert w.task_order == "wide_area_search"
    assert {"classify", "attack", "verify"} <= set(w.spec("uav").roles)


def edited(tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    text = COUNTER.read_text()
    assert old in text
    out = tmp_path / "missions" / "m.toml"
    out.parent.mkdir(parents=True, exist_ok=True)
    # keep relative airframe/sensor paths valid from the copy's folder
    text = text.replace('"../vehicles/', f'"{ROOT}/assets/vehicles/')
    text = text.replace('"../sensors/', f'"{ROOT}/assets/sensors/')
    old = old.replace('"../vehicles/', f'"{ROOT}/assets/vehicles/')
    old = old.replace('"../sensors/', f'"{ROOT}/assets/sensors/')
    out.write_text(text.replace(old, new, count))
    return out


@pytest.mark.parametrize("old,new,message", [
    ('airframe = "../vehicles/mav.toml"', 'airframe = "nope.toml"', "airframe file 'nope.toml'"),
    ('sensor = "../sensors/mav_camera.toml"', 'sensor = "cam.toml"', "sensor file 'cam.toml'"),
    ("\ncount = 4", "\ncount = 5", "5 mav vehicles but stowage for only 4"),
    ('assignment = "iterative"', 'assignment = "magic"', "assignment must be one of"),
    ('task_order = "counter"', 'task_order = "chess"', "task_order must be one of"),
    ('pattern = "serpentine"', 'pattern = "zigzag"', "pattern must be one of"),
    ("major_step_s = 0.1", "major_step_s = 0.105", "whole multiple"),
    ("loss_probability = 0.02", "loss_probability = 1.5", "loss_probability must be in"),
    ('roles = ["identify"]', 'roles = ["fly"]', "unknown role 'fly'"),
    ("[timing]", "[timing]\nbogus = 1", "unknown key 'bogus'"),
    ('stows = "mav"', 'stows = "blimp"', "stows unknown vehicle type 'blimp'"),
    ('"mav-mav" = {', '"mav-cat" = {', "'mav-cat' must be 'kind-kind'"),
    ("[comms]", "[recovery]\npoint_m = [1.0]\n[comms]", "point_m must be [x, y]"),
    ("[comms]", "[recovery]\nenabled = 1\n[comms]", "enabled must be true or false"),
    ("[comms]", "[recovery]\nradius_m = -5\n[comms]", "radius_m"),
])
def test_bad_missions(tmp_path, old, new, message):
    path = edited(tmp_path, old, new)
    with pytest.raises(InputError) as exc:
        load_mission(path)
    assert exc.value.path == path or str(path) in str(exc.value)
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_wrong_format_and_version(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('format = "counter.vehicle"\nschema_version = 1\n')
    with pytest.raises(InputError, match=re.escape("expected format 'counter.mission'")):
        load_mission(p)
    p.write_text('format = "counter.mission"\nschema_version = 2\n')
    with pytest.raises(InputError, match="version 1, found version 2"):
        load_mission(p)
    with pytest.raises(InputError, match="no such file"):
        load_mission(tmp_path / "missing.toml")


def test_study_copy_changes_only_the_carried_count(tmp_path):
    from counter_cli.mission.study import mission_with

    out = mission_with(COUNTER, 2, tmp_path / "two.toml")
    m = load_mission(out)
    assert m.spec("mav").count == 2 and m.spec("suav").count == 1
    assert m.spec("mav").airframe.resolve() == (ROOT / "assets/vehicles/mav.toml").resolve()
