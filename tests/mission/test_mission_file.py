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
    # the ambient wind around the CFD grid: the bundled case's inflow
    assert (m.wind.profile.kind, m.wind.profile.speed_mps, m.wind.profile.from_deg) == (
        "log", 5.0, 240.0)
    assert m.wind.blend_m == 30.0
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
    ('type = "suav"', 'type = "MAV"', "vehicle types 'MAV', 'mav' differ only in case"),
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
    ('profile = "log"', 'profile = "cubic"', "profile must be one of none, uniform"),
    ("roughness_m = 0.5", "roughness_m = 20.0", "log profile needs 0 < roughness"),
    ("speed_m_s = 5.0", "speed_m_s = -5.0", "speed_m_s must be in"),
    ("blend_m = 30.0", "blend_m = 30.0\ngust = 3", "[wind]: unknown key 'gust'"),
    ("loss_probability = 0.02", "loss_probability = 0.02\ndelay_matrix_s = [[0.0, 1.0]]",
     "delay_matrix_s must be a square matrix of seconds >= 0"),
    ("loss_probability = 0.02", "loss_probability = 0.02\ndelay_matrix_s = [[0.0, -1.0], "
     "[0.0, 0.0]]", "delay_matrix_s must be a square matrix"),
    ("loss_probability = 0.02", "loss_probability = 0.02\ndelay_matrix_s = [[0.0, 1.0], "
     "[1.0, 0.0]]", "delay_matrix_s is 2 x 2 but the mission has 5 vehicles (N x N, or N + 1"),
])
def test_bad_missions(tmp_path, old, new, message):
    path = edited(tmp_path, old, new)
    with pytest.raises(InputError) as exc:
        load_mission(path)
    assert exc.value.path == path or str(path) in str(exc.value)
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_delay_matrix_over_the_vehicles_and_the_ground(tmp_path):
    six = "[" + ", ".join("[" + ", ".join(str(0.1 * (i + j)) for j in range(6)) + "]"
                          for i in range(6)) + "]"
    m = load_mission(edited(tmp_path, "loss_probability = 0.02",
                            f"loss_probability = 0.02\ndelay_matrix_s = {six}"))
    d = m.comms.delay_matrix_s
    assert d is not None and len(d) == 6 and d[1][2] == pytest.approx(0.3)
    assert load_mission(COUNTER).comms.delay_matrix_s is None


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


def test_ambient_wind_surrounds_the_grid_and_defaults_to_still_air(tmp_path):
    """Outside the CFD grid (and above it) the mission's wind is its [wind] profile; inside,
    the grid; a mission without [wind] has still air around the grid."""
    import numpy as np

    from counter_cli.mission.mission_file import _Check, _wind
    from counter_cli.wind.field import GridWind
    from counter_cli.wind.grid import read_wind

    m = load_mission(COUNTER)
    grid = read_wind(ROOT / "assets/wind/wind.nc")
    field = GridWind(grid, background=m.wind.profile, blend_m=m.wind.blend_m)
    far = np.array([[600.0, 600.0, 70.0], [-500.0, 400.0, 300.0]])
    assert np.allclose(field(0.0, far), m.wind.profile(0.0, far))
    speed = np.hypot(*m.wind.profile(0.0, far)[:, :2].T)
    # log law, 5 m/s at 10 m, z0 = 0.5 m: ln(z / z0) / ln(10 / z0)
    assert speed == pytest.approx(5.0 * np.log(far[:, 2] / 0.5) / np.log(20.0))
    inside = np.array([[0.0, 0.0, 20.0]])
    assert np.allclose(field(0.0, inside), GridWind(grid)(0.0, inside))
    still = _wind(_Check(COUNTER), None)
    assert still.profile.speed_mps == 0.0


def test_reading_a_mission_needs_no_compiled_kernels():
    """A study's driver reads every cell's mission and flies none: parsing one (its wind and
    turbulence included) imports neither numba nor the sensors' kernels."""
    import subprocess
    import sys

    probe = ("import sys\n"
             "from counter_cli.mission.mission_file import load_mission\n"
             f"m = load_mission({str(COUNTER)!r}, {{'wind.turbulence': 'moderate'}})\n"
             "assert m.wind.turbulence is not None and m.wind.profile.kind == 'log'\n"
             "print(sorted(k for k in sys.modules if k == 'numba' or k.startswith("
             "'counter_cli.sensors')))\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
