"""The mission loop end to end on the bundled city: identification, determinism, comms loss,
crashes and batteries, bad input."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from counter_cli.mission import runfiles as rf
from counter_cli.mission.stage import run_mission
from tests.mission_world import build_world

ROOT = Path(__file__).resolve().parents[2]
FILES = (rf.TRAJECTORIES, rf.EVENTS, rf.MESSAGES, rf.SUMMARY)
# One on-road target (E-W street 30) and a SUAV lane straight over it.
TARGET = {"mode": "explicit", "x": 508.7, "y": -233.2, "heading_deg": 114.3,
          "type": "SAM launcher"}


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return build_world(tmp_path_factory.mktemp("world"), [TARGET])


def mission(tmp: Path, mavs: int = 1, **edits: str) -> Path:
    text = (ROOT / "assets/missions/counter.toml").read_text()
    text = text.replace('"../', f'"{ROOT}/assets/')
    # one serpentine lane (x = 500) straight over the target
    text = re.sub(r'\npattern = "\w+"', '\npattern = "serpentine"\narea_m = [300.0, -700.0, '
                  '700.0, 100.0]', text, count=1)
    text = re.sub(r"\nspacing_m = [0-9.]+", "\nspacing_m = 400.0", text, count=1)
    text = text.replace("\ncount = 4", f"\ncount = {mavs}")
    # still air: these runs have no --wind grid, and without one run_mission flies the
    # mission's [wind] profile
    text = text.replace('profile = "log"', 'profile = "none"')
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    p = tmp / "mission.toml"
    p.write_text(text)
    return p


def run(world: Path, tmp: Path, name: str, seed: int = 1, duration: float = 120.0,
        **edits: str) -> tuple[dict, Path]:
    out = tmp / name / "run"
    (tmp / name).mkdir(parents=True, exist_ok=True)
    m = mission(tmp / name, **edits)
    s = run_mission(mission=m, city=world / "city.glb", roads=world / "roads.geojson",
                    wind=None, targets=world / "targets.geojson", output=out, seed=seed,
                    duration_s=duration, recording=False)
    return s, out


def events(run_dir: Path) -> list[dict]:
    return rf.read_jsonl(run_dir / rf.EVENTS, rf.EVENTS_FORMAT)[0]


@pytest.fixture(scope="module")
def identified(world, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ident")
    return tmp, run(world, tmp, "a")


def test_a_target_is_identified_through_the_operator(identified):
    _tmp, (summary, out) = identified
    assert summary["identified"] == 1 and summary["fraction_identified"] == 1.0
    ev = events(out)
    kinds = [e["type"] for e in ev]
    for k in ("designated", "released", "look", "identification_made", "identified"):
        assert k in kinds, k
    made = next(e["t_s"] for e in ev if e["type"] == "identification_made")
    got = next(e for e in ev if e["type"] == "identified")
    assert got["t_s"] > made  # it counts when the report has reached the ground
    assert summary["time_to_identify_s"]["T01"] == got["t_s"]
    looks = [e for e in ev if e["type"] == "look" and e["atr"] > 0]
    assert len(looks) >= 2  # one look is worth at most 0.8 < 0.9
    # the run folder: every file has its header; the MAV was released from the SUAV's state
    traj = rf.read_trajectories(out / rf.TRAJECTORIES)
    assert traj.vehicle_ids == ("SUAV-1", "MAV-1")
    assert traj.header["format"] == rf.TRAJECTORIES_FORMAT
    rel = next(e for e in ev if e["type"] == "released")
    k = int(round(rel["t_s"] / 0.1))
    assert traj["phase"][k - 1, 1] == rf.PHASES.index("stowed")
    assert traj["phase"][k, 1] == rf.PHASES.index("flying")
    assert abs(traj["z_m"][k, 1] - traj["z_m"][k, 0]) < 5.0  # dropped from the SUAV
    assert traj["z_m"][-1, 1] < 100.0  # and descended to look
    msgs, mh = rf.read_jsonl(out / rf.MESSAGES, rf.MESSAGES_FORMAT)
    assert mh["params"]["seed"] == 1 and any(m["type"] == "identification" for m in msgs)
    # the MAV is beyond its own reach of the ground station: the SUAV relays its reports
    relayed = [m for m in msgs if m["src"] == "MAV-1" and m["dst"] == "ground"]
    assert relayed and all(m["via"] == "SUAV-1" for m in relayed if m["status"] != "no_route")
    assert all(m["t_active_s"] is None or m["t_active_s"] > m["t_sent_s"] for m in msgs)
    doc, sh = rf.read_summary(out / rf.SUMMARY)
    assert doc["messages"]["sent"] == len(msgs)


def test_same_seed_gives_identical_bytes_and_another_seed_other_draws(world, identified):
    tmp, (_s, out) = identified
    _s2, again = run(world, tmp, "b")
    for name in FILES:
        assert (out / name).read_bytes() == (again / name).read_bytes(), name
    _s3, other = run(world, tmp, "c", seed=2, duration=20.0)
    first = [e for e in events(out) if e["type"] == "designated"][0]
    second = [e for e in events(other) if e["type"] == "designated"][0]
    assert (first["x_m"], first["y_m"]) != (second["x_m"], second["y_m"])


def test_lost_messages_do_not_count_an_identification(world, tmp_path):
    summary, out = run(world, tmp_path, "loss",
                       **{"loss_probability = 0.02": "loss_probability = 1.0"})
    kinds = [e["type"] for e in events(out)]
    assert "identified" not in kinds and "misidentified" not in kinds
    assert summary["identified"] == 0 and summary["time_to_identify_s"] == {"T01": None}
    assert summary["messages"]["lost"] > 0 and summary["messages"]["delivered"] == 0
    msgs, _ = rf.read_jsonl(out / rf.MESSAGES, rf.MESSAGES_FORMAT)
    assert {m["status"] for m in msgs} == {"lost"}


def test_a_mav_flown_into_a_building_crashes_and_is_frozen(world, tmp_path):
    # (20 m: low enough to fly into the village's houses, high enough for the camera's look
    # window to hold a pass, which the MAV plans whatever the buildings once it ignores them)
    summary, out = run(world, tmp_path, "crash", duration=80.0, **{
        "alt_m = 70.0": "alt_m = 20.0", "avoid_buildings = true": "avoid_buildings = false"})
    ev = [e for e in events(out) if e["type"] == "crashed"]
    assert ev and ev[0]["vehicle"] == "MAV-1" and ev[0]["cause"] == "building"
    assert summary["vehicle_phases"]["MAV-1"] == "crashed" and summary["vehicles_lost"] == 1
    traj = rf.read_trajectories(out / rf.TRAJECTORIES)
    k = int(round(ev[0]["t_s"] / 0.1))
    after = np.stack([traj[v][k:, 1] for v in ("x_m", "y_m", "z_m")], axis=1)
    assert np.isfinite(after).all() and np.ptp(after, axis=0).max() == 0.0
    assert (traj["phase"][k:, 1] == rf.PHASES.index("crashed")).all()


def test_battery_out_ends_a_mav(world, tmp_path):
    # (without recovery: with it the planner sends no MAV whose battery cannot bring it back)
    summary, out = run(world, tmp_path, "battery", duration=40.0,
                       **{"endurance_s = 1200.0": "endurance_s = 15.0",
                          "\n[comms]\n": "\n[recovery]\nenabled = false\n\n[comms]\n"})
    ev = [e for e in events(out) if e["type"] == "battery_out"]
    rel = [e for e in events(out) if e["type"] == "released"]
    assert ev and ev[0]["t_s"] == pytest.approx(rel[0]["t_s"] + 15.0, abs=0.11)
    assert summary["vehicle_phases"]["MAV-1"] == "battery_out"
    traj = rf.read_trajectories(out / rf.TRAJECTORIES)
    assert traj["battery_frac"][-1, 1] == 0.0


def _fly_free_mav(world: Path, tmp: Path, endurance_s: float, home_xy: tuple[float, float],
                  **edits: str):
    """The test mission with one MAV of ``endurance_s``, recovery at ``home_xy`` (reserve
    20 s), released at once with no task and flown until it stops flying (at most 150 s):
    ``(loop, the MAV, its distance from home at the release, m)``."""
    from counter_cli.mission.stage import prepare

    m = mission(tmp, **{"endurance_s = 1200.0": f"endurance_s = {endurance_s}",
                        "[comms]": f"[recovery]\npoint_m = [{home_xy[0]}, {home_xy[1]}]\n"
                                   "reserve_s = 20.0\n\n[comms]", **edits})
    loop = prepare(m, world / "city.glb", world / "roads.geojson", None,
                   world / "targets.geojson", 1, 150.0)
    mav, suav = loop.agents[1], loop.agents[0]
    loop._release(mav, suav)  # released with no task: free
    d0 = float(np.hypot(*(loop.sim.y[mav.row, :2] - np.array(home_xy))))
    for _ in range(1500):
        loop.step()
        if loop.phase[mav.row] != rf.PHASES.index("flying"):
            break
    return loop, mav, d0


def test_a_free_mav_short_of_battery_flies_home_and_is_recovered(world, tmp_path):
    # every message lost: no task ever reaches the MAV, so it stays free
    loop, mav, d0 = _fly_free_mav(world, tmp_path, 120.0, (500.0, -300.0),
                                  **{"loss_probability = 0.02": "loss_probability = 1.0"})
    ev = {e["type"]: e for e in loop.events if e.get("vehicle") == "MAV-1"}
    start, done = ev["recovery_started"], ev["recovered"]
    # it turned home when the battery held the flight there plus the reserve, not before
    left = 120.0 - (start["t_s"] - ev["released"]["t_s"])
    assert left <= start["distance_m"] / 17.0 + 20.0 + 0.2
    assert left > start["distance_m"] / 17.0  # and early enough to make it
    assert start["distance_m"] > 200.0 and d0 > 200.0  # it had to fly there
    assert np.hypot(done["x_m"] - 500.0, done["y_m"] + 300.0) <= 40.0
    assert loop.phase[mav.row] == rf.PHASES.index("landed")
    assert "battery_out" not in ev and loop.summary()["vehicles_recovered"] == 1
    assert loop.summary()["vehicles_lost"] == 0
    z = loop.sim.y[mav.row].copy()
    loop.step()
    assert np.array_equal(loop.sim.y[mav.row], z)  # landed: frozen


def test_planning_follows_events_not_only_the_period(world, tmp_path):
    # With a re-plan period longer than the run, only events can make the SUAV assign its
    # MAV: the designation is one, and the MAV goes at once.
    summary, out = run(world, tmp_path, "events", **{"replan_s = 1.0": "replan_s = 1000.0"})
    ev = events(out)
    designated = next(e for e in ev if e["type"] == "designated")
    assigned = next(e for e in ev if e["type"] == "assigned")
    released = next(e for e in ev if e["type"] == "released")
    assert designated["t_s"] > 0.1  # after the first (periodic) plan at the start
    assert assigned["t_s"] == released["t_s"] == designated["t_s"]
    assert summary["identified"] == 1


def test_targets_from_another_city_are_refused_with_no_run_folder(world, tmp_path, counter):
    from counter_cli.city.stage import import_city
    from counter_cli.roads.stage import group_roads

    obj = tmp_path / "tiny.obj"
    obj.write_text("o Building_0001\nv 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\n"
                   "v 0 0 10\nv 10 0 10\nv 10 10 10\nv 0 10 10\n"
                   "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\n"
                   "f 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n"
                   "o Road_Segment_0001\nv 20 0 0\nv 120 0 0\nv 120 8 0\nv 20 8 0\n"
                   "f 9 10 11\nf 9 11 12\n")
    import_city(source=obj, output=tmp_path / "tiny.glb", units="m", up="z")
    group_roads(city=tmp_path / "tiny.glb", output=tmp_path / "tiny_roads.geojson")
    out = tmp_path / "run"
    r = counter("mission", "run", mission(tmp_path), "--city", tmp_path / "tiny.glb",
                "--roads", tmp_path / "tiny_roads.geojson", "--targets",
                world / "targets.geojson", "-o", out, "--no-recording")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(world / "targets.geojson") in lines[0]
    assert "another city" in lines[0]
    assert not out.exists() and list(tmp_path.glob("run*")) == []


def test_summary_is_json_with_the_promised_keys(identified):
    _tmp, (_s, out) = identified
    doc = json.loads((out / rf.SUMMARY).read_text())
    for key in ("time_to_identify_s", "fraction_identified", "mavs_used", "vehicles_lost",
                "messages", "events"):
        assert key in doc


def wide_area_mission(tmp: Path) -> Path:
    """assets/missions/wide_area_search.toml over the test world: one lane over the target,
    two munitions, attacks that always kill, still air (as :func:`mission` has)."""
    text = (ROOT / "assets/missions/wide_area_search.toml").read_text()
    text = text.replace('"../', f'"{ROOT}/assets/')
    text = text.replace('pattern = "serpentine"',
                        'pattern = "serpentine"\narea_m = [300.0, -700.0, 700.0, 100.0]')
    text = text.replace("count = 8 ", "count = 2 ")
    text = text.replace("kill_probability = 0.8", "kill_probability = 1.0")
    text = text.replace('profile = "log"', 'profile = "none"')
    m = tmp / "was.toml"
    m.write_text(text)
    return m


def test_wide_area_search_classifies_attacks_and_verifies(world, tmp_path):
    m = wide_area_mission(tmp_path)
    out = tmp_path / "run"
    summary = run_mission(mission=m, city=world / "city.glb", roads=world / "roads.geojson",
                          targets=world / "targets.geojson", output=out, seed=1,
                          duration_s=300.0, recording=False)
    assert summary["target_states"] == {"T01": "verified"}
    ev = events(out)
    order = [e["type"] for e in ev if e["type"] in
             ("designated", "classification_made", "attacked", "verified")]
    assert order == ["designated", "classification_made", "attacked", "verified"]
    attacker = next(e["vehicle"] for e in ev if e["type"] == "attacked")
    verifier = next(e["vehicle"] for e in ev if e["type"] == "verified")
    assert attacker != verifier  # the munition is spent; a teammate verifies
    assert summary["vehicle_phases"][attacker] == "crashed"
    # the ground's picture advanced through the states (most advanced report adopted)
    traj = rf.read_trajectories(out / rf.TRAJECTORIES)
    assert traj.target_states[-1] == "verified"
    assert np.all(np.diff(traj["target_state"][:, 0]) >= 0)


@pytest.mark.parametrize("algorithm", ["optimal", "auction"])
def test_every_assignment_algorithm_flies_the_mission(world, tmp_path, algorithm):
    summary, out = run(world, tmp_path, algorithm, **{
        'assignment = "iterative"': f'assignment = "{algorithm}"'})
    assert summary["assignment"] == algorithm and summary["identified"] == 1
    if algorithm == "auction":
        msgs, _ = rf.read_jsonl(out / rf.MESSAGES, rf.MESSAGES_FORMAT)
        # the MAV was stowed when it bid: no radio, so the first auction sent nothing; later
        # plans (if any) send bids from airborne MAVs over the comms model
        assert all(m["src"] != "SUAV-1" for m in msgs if m["type"] == "bid")


def test_cli_run_prints_the_summary(world, tmp_path):
    from typer.testing import CliRunner

    from counter_cli.cli.mission import app

    m = mission(tmp_path)
    out = tmp_path / "cli_run"
    r = CliRunner().invoke(app, ["run", str(m), "--city", str(world / "city.glb"), "--roads",
                                 str(world / "roads.geojson"), "--targets",
                                 str(world / "targets.geojson"), "-o", str(out), "--seed", "3",
                                 "--duration", "10", "--no-recording", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["output"] == str(out) and doc["sim_time_s"] == 10.0
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    h = CliRunner().invoke(app, ["run", "--help"])
    assert "Example: counter mission run" in h.output


def test_ground_contact_is_a_crash_event_and_the_run_goes_on(world, tmp_path):
    from counter_cli.mission.stage import prepare

    loop = prepare(mission(tmp_path), world / "city.glb", world / "roads.geojson", None,
                   world / "targets.geojson", 1, 30.0)
    mav, suav = loop.agents[1], loop.agents[0]
    loop._release(mav, suav)
    loop.sim.y[mav.row, :3] = [-700.0, -700.0, 0.3]  # a corner of the city, nothing built
    loop.sim.y[mav.row, 5] = -5.0  # sinking
    loop.prev_pos[mav.row] = loop.sim.y[mav.row, :3]
    for _ in range(20):
        loop.step()
    ev = [e for e in loop.events if e["type"] == "crashed"]
    assert ev and ev[0]["cause"] == "ground" and ev[0]["vehicle"] == "MAV-1"
    assert loop.phase[mav.row] == rf.PHASES.index("crashed")
    assert np.isfinite(loop.sim.y).all()
    z = loop.sim.y[mav.row, 2]
    loop.step()
    assert loop.sim.y[mav.row, 2] == z  # frozen
    # the SUAV's control law (dynamic inversion) keeps running on its frozen row: no NaN,
    # no division by a zero airspeed
    loop.sim.y[suav.row, :3] = [700.0, -700.0, 0.3]
    loop.sim.y[suav.row, 5] = -5.0
    loop.prev_pos[suav.row] = loop.sim.y[suav.row, :3]
    for _ in range(10):
        loop.step()
    assert loop.phase[suav.row] == rf.PHASES.index("crashed")
    assert np.isfinite(loop.sim.y).all()


def lot_target(world: Path, tmp: Path) -> Path:
    """A targets file with one truck near the west end of parking lot 1 (its lot runs east-west;
    from the lot the truck can be seen only looking west)."""
    from counter_cli.targets.stage import place_targets

    lot = tmp / "lot.geojson"
    place_targets(city=world / "city.glb", roads=world / "roads.geojson", output=lot, seed=0,
                  placements=[{"mode": "explicit", "x": 13.85, "y": -418.2,
                               "heading_deg": 96.7, "type": "truck"}])
    return lot


def test_a_pass_that_gave_no_look_is_not_flown_again(world, tmp_path):
    """A target near the end of a parking lot is seen from the lot only one way along it: when
    a pass gives no usable look, the next pass comes from another heading, and a fruitless
    heading is not flown again (#18.4): with none left the look plan fails."""
    from counter_cli.frames import angle_diff_deg
    from counter_cli.mission.loop import Task
    from counter_cli.mission.stage import prepare

    lot = lot_target(world, tmp_path)
    loop = prepare(mission(tmp_path), world / "city.glb", world / "roads.geojson", None, lot, 1,
                   10.0)
    suav, mav = loop.agents[0], loop.agents[1]
    assert loop.road_dir[0] is not None  # in a lot: passes run along the lot's long axis
    loop._release(mav, suav)
    loop._start_task(mav, Task(0, "identify"))
    flown = [mav.task.heading_deg]
    while loop._plan_pass(mav):  # no pass gives a look (none is simulated)
        flown.append(mav.task.heading_deg)
        assert mav.task.fruitless == flown[:-1]
    assert len(flown) >= 2
    for i, h in enumerate(flown):
        for g in flown[:i]:
            assert abs(float(angle_diff_deg(h, g))) >= loop.m.planning.relook_sep_deg


def test_an_assigned_mav_plans_from_the_looks_its_planner_holds(world, tmp_path):
    """The planner's looks on a target go with the task: a MAV sent to a target already seen
    from one heading flies its pass from another."""
    from counter_cli.frames import angle_diff_deg
    from counter_cli.mission.stage import prepare

    lot = lot_target(world, tmp_path)

    def planned(seen_from: float | None) -> tuple[float, dict]:
        loop = prepare(mission(tmp_path, mavs=2), world / "city.glb", world / "roads.geojson",
                       None, lot, 1, 10.0)
        suav, mav = loop.agents[0], loop.agents[1]
        if seen_from is not None:  # MAV-2 looked from there and reported it to the SUAV
            loop.look_store[suav.id][0] = {("MAV-2", 0): (0.79, seen_from)}
        loop._assign(suav, mav, 0, "identify", 30.0)
        return mav.task.heading_deg, loop.look_store[mav.id].get(0, {})

    alone, store = planned(None)
    assert store == {}
    second, store = planned(alone)
    assert store == {("MAV-2", 0): (0.79, round(alone, 6))}  # (the task message's rounding)
    assert abs(float(angle_diff_deg(alone, second))) >= 15.0  # relook_sep_deg


def test_look_passes_in_a_cross_wind_are_planned_as_headings(world, tmp_path):
    """In wind a look's heading (what the camera sees) and its pass course differ by the crab:
    an on-road pass keeps the road's course and records the heading it will hold."""
    from counter_cli.frames import angle_diff_deg
    from counter_cli.mission.loop import Task
    from counter_cli.mission.stage import prepare
    from counter_cli.wind.field import UniformWind

    lot = lot_target(world, tmp_path)
    loop = prepare(mission(tmp_path), world / "city.glb", world / "roads.geojson", None, lot, 1,
                   10.0)
    loop.set_wind(UniformWind((0.0, 8.0, 0.0)))  # across the lot's east-west axis
    suav, mav = loop.agents[0], loop.agents[1]
    loop._release(mav, suav)
    loop._start_task(mav, Task(0, "identify"))
    ev = [e for e in loop.events if e["type"] == "look_pass_planned"][-1]
    # along the lot, or (the lot is wide) up to 15 deg off it
    assert min(abs(float(angle_diff_deg(ev["course_deg"], c))) for c in (90.0, 270.0)) <= 15.0
    crab = float(angle_diff_deg(ev["heading_deg"], ev["course_deg"]))
    # asin(W_r / 17), W_r the wind across the track (28.07 deg along the lot)
    w_right = 8.0 * abs(math.sin(math.radians(ev["course_deg"])))
    assert abs(crab) == pytest.approx(math.degrees(math.asin(w_right / 17.0)), abs=0.01)
    assert mav.task.heading_deg == pytest.approx(ev["heading_deg"], abs=1e-3)


def test_a_free_mav_with_the_battery_for_no_target_recovers_at_once(world, tmp_path):
    """Issue #18.4's "or else recovers": once the target is designated and the MAV's battery
    cannot take it there, through a pass and home, its owner tells it to recover; it turns
    home then (reason given), well before its reserve alone would have sent it."""
    loop, mav, _d0 = _fly_free_mav(world, tmp_path, 75.0, (500.0, -700.0))
    ev = [e for e in loop.events if e.get("vehicle") == "MAV-1"]
    start = next(e for e in ev if e["type"] == "recovery_started")
    assert start.get("reason") == "no target within its battery"
    designated = next(e for e in loop.events if e["type"] == "designated")
    assert start["t_s"] >= designated["t_s"]
    # earlier than the reserve would have turned it: more than the flight home + reserve left
    assert start["battery_left_s"] > start["distance_m"] / 17.0 + 20.0
    assert not any(e["type"] == "assigned" for e in ev)
    assert loop.phase[mav.row] == rf.PHASES.index("landed")
    assert loop.summary()["vehicles_lost"] == 0
