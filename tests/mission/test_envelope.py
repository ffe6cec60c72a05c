"""The flight envelope (issue 18, item 6): the SUAV starts trimmed to its airspeed in the
wind, not to a ground speed; the SUAV and the MAV hold their commanded airspeed and their bank
limits; the run summary reports each vehicle's minimum airspeed over stall and its largest
bank."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from counter_cli.mission.mission_file import load_mission
from counter_cli.mission.stage import (
    build_loop,
    read_mission_targets,
    read_world,
    wind_field,
)
from counter_cli.vehicles.control.control_common import Commands, flight_vars
from counter_cli.vehicles.control.trim import state_for, trim_level
from counter_cli.vehicles.dynamics.aircraft import Fleet
from counter_cli.vehicles.dynamics.atmosphere import us76
from counter_cli.vehicles.envelope import cl_max, stall_speed_m_s
from counter_cli.vehicles.simulation import Simulation
from counter_cli.vehicles.vehicle_file import load_vehicle
from tests.mission.test_compiled_step import TARGETS
from tests.mission_world import ROOT, build_world

SUAV = ROOT / "assets/vehicles/suav.toml"
MAV = ROOT / "assets/vehicles/mav.toml"
COUNTER = ROOT / "assets/missions/counter.toml"
WIND = ROOT / "assets/wind/wind.nc"


def test_stall_speed_is_level_lift_at_cl_max():
    veh = load_vehicle(SUAV)
    assert cl_max(veh) == pytest.approx(1.62822)  # the table's peak, at 24 deg
    rho = float(us76(300.0)["density_kg_m3"])
    want = math.sqrt(2 * 13.5 * 9.80665 / (rho * 0.55 * 1.62822))
    assert float(stall_speed_m_s(veh, 300.0)) == pytest.approx(want, rel=1e-12)
    assert float(stall_speed_m_s(veh, 300.0)) == pytest.approx(15.76, abs=0.01)
    assert float(stall_speed_m_s(veh, 1000.0)) > float(stall_speed_m_s(veh, 0.0))


def _fly_courses(vehicle_file: Path, speed_m_s: float, alt_m: float, wind, courses_deg,
                 steps_each: int) -> tuple[list[float], list[float]]:
    """One vehicle trimmed at ``speed_m_s`` and ``alt_m`` in a uniform ``wind`` (E, N, U m/s),
    commanded to each course of ``courses_deg`` in turn for ``steps_each`` major steps of
    0.1 s: its roll (deg) and airspeed (m/s) after each step."""
    veh = load_vehicle(vehicle_file)
    tr = trim_level(veh, speed_m_s, alt_m)
    y0 = state_for(tr.airspeed_m_s, alt_m, tr.alpha_rad, tr.beta_rad, tr.roll_rad, yaw=0.0,
                   pos_enu=np.array([0.0, 0.0, alt_m]))
    w = np.array(wind)
    y0[3:6] += w
    sim = Simulation(Fleet.of(veh, 1), y0[None], [tr],
                     wind_fn=lambda t, p: np.broadcast_to(w, (len(p), 3)).copy())
    roll, speed = [], []
    for course in courses_deg:
        for _ in range(steps_each):
            sim.advance(Commands.hold(1, alt_m, math.radians(course), speed_m_s), 10)
            f = flight_vars(sim.y, sim.air())
            roll.append(math.degrees(f.roll[0]))
            speed.append(f.airspeed[0])
    return roll, speed


@pytest.mark.parametrize("wind", [(0.0, 0.0, 0.0), (8.0, 0.0, 0.0), (0.0, -8.0, 0.0)])
def test_suav_holds_its_airspeed_and_bank_limit_in_a_hard_turn(wind):
    """A 170 deg course change and back (the course loop saturated) at 25 m/s: the bank
    stays within the 35 deg limit (it reached 40.4 deg before the commanded bank was
    clipped), the airspeed within 0.5 m/s of the command."""
    roll, speed = _fly_courses(SUAV, 25.0, 300.0, wind, (170.0, -10.0), 200)
    assert max(np.abs(roll)) <= 35.0
    assert max(np.abs(roll)) > 30.0  # (the turn did bank hard)
    assert np.all(np.abs(np.array(speed) - 25.0) < 0.5)


@pytest.mark.parametrize("wind", [(0.0, 0.0, 0.0), (8.0, 0.0, 0.0)])
def test_mav_holds_its_bank_limit_through_course_reversals(wind):
    """Three 180 deg course reversals at 17 m/s, the course loop saturated: the flying wing's
    bank stays inside its 40 deg limit (its proportional roll loop holds about 1.5 deg past
    the command in a steady turn: 41.5 deg, and 42.6 deg in the demo, before the command was
    kept 3.5 deg inside the limit), and the turns do bank hard."""
    roll, _speed = _fly_courses(MAV, 17.0, 70.0, wind, (170.0, -10.0, 170.0), 200)
    assert max(np.abs(roll)) <= 40.0
    assert max(np.abs(roll)) > 37.0


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> tuple:
    """The demo's world (pipelines/demo.toml's twelve targets in the bundled city, the bundled
    wind grid), read once."""
    from counter_cli.artifacts import load_toml
    from counter_cli.targets.stage import place_targets
    from counter_cli.wind.grid import read_wind

    stage = next(s for s in load_toml(ROOT / "pipelines/demo.toml")["stage"]
                 if s["name"] == "targets")
    d: Path = build_world(tmp_path_factory.mktemp("envelope_world"), TARGETS)
    place_targets(city=d / "city.glb", roads=d / "roads.geojson", output=d / "targets.geojson",
                  **stage["params"])
    world = read_world(d / "city.glb", d / "roads.geojson")
    return world, read_mission_targets(d / "targets.geojson", world), read_wind(WIND)


def _fly(demo, seed: int, seconds: float, trims: dict, grid=True):
    world, tset, wind = demo
    plan = load_mission(COUNTER)
    loop = build_loop(plan, world, tset, wind_field(plan, wind if grid else None), seed,
                      seconds, trims)
    return loop


def test_the_suav_starts_at_its_airspeed_in_the_wind(demo):
    loop = _fly(demo, 1, 0.2, {})
    suav = loop.agents[0]
    assert suav.id == "SUAV-1"
    assert float(loop.sim.airspeed()[suav.row]) == pytest.approx(25.0, abs=1e-9)
    wind = loop.sim.wind_fn(0.0, loop.sim.y[:, :3])
    assert np.linalg.norm(wind[suav.row, :2]) > 8.0  # (a real tailwind at 300 m)
    # set again at t = 0 (as a study sets its wind): the start wind is replaced, not added
    loop.set_wind(loop.sim.wind_fn.wind_fn)
    assert float(loop.sim.airspeed()[suav.row]) == pytest.approx(25.0, abs=1e-9)
    loop.run()
    assert loop.log.arrays()["airspeed_mps"][0, suav.row] == pytest.approx(25.0, abs=1e-5)


@pytest.mark.slow
def test_the_envelope_over_the_demo_and_20_seeds(demo):
    """The demo (seed 1, 200 s) and seeds 2-21 over the SUAV's start in its tailwind and its
    first two turns (52 s): every vehicle flies at >= 1.2 x its stall speed and within its
    bank limit (before: the SUAV at 16.6 m/s = 1.05 x stall at the start and 41.6 deg banks;
    the MAVs at 42.6 deg against their 40)."""
    trims: dict = {}
    worst_margin, worst_bank, worst_mav = math.inf, 0.0, 0.0
    for seed, seconds in [(1, 200.0)] + [(s, 52.0) for s in range(2, 22)]:
        loop = _fly(demo, seed, seconds, trims)
        loop.run()
        env = loop.summary()["envelope"]
        assert set(env) == {a.id for a in loop.agents}
        for vid, e in env.items():
            if e["min_airspeed_over_stall"] is not None:
                assert e["min_airspeed_over_stall"] >= 1.2, (seed, vid, e)
                worst_margin = min(worst_margin, e["min_airspeed_over_stall"])
        for vid, e in env.items():  # (every vehicle that flew: the MAVs too)
            if e["max_bank_deg"] is not None:
                assert e["max_bank_deg"] <= e["bank_limit_deg"], (seed, vid, e)
                if vid.startswith("MAV"):
                    worst_mav = max(worst_mav, e["max_bank_deg"])
        s = env["SUAV-1"]
        assert s["max_bank_deg"] > 30.0  # (it did turn)
        worst_bank = max(worst_bank, s["max_bank_deg"])
    print(f"worst airspeed/stall {worst_margin:.3f}, worst SUAV bank {worst_bank:.2f} deg, "
          f"worst MAV bank {worst_mav:.2f} deg")
