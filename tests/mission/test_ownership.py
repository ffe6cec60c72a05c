"""Ownership of vehicles among several planners (#18.3): a vehicle is tasked only by its
owner; owners share their vehicles' bids over the comms and hand a vehicle over on request."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from counter_cli.mission.event_audit import assignments_with_owner, doubled
from counter_cli.mission.ownership import handover_choice, leave_to_other
from tests.conftest import ROOT
from tests.mission.test_loop import TARGET, mission
from tests.mission_world import build_world


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return build_world(tmp_path_factory.mktemp("world"), [TARGET])


def two_carriers(tmp: Path, mavs_each: int = 1, **edits: str) -> Path:
    """The test world's counter mission (one target under the search strips) with two SUAVs
    carrying ``mavs_each`` MAVs each and a link between the SUAVs."""
    m = mission(tmp, mavs=2 * mavs_each, **edits)
    text = m.read_text()
    text, k = re.subn(r"\ncount = 1\nroles = \[\"search\"", '\ncount = 2\nroles = ["search"',
                      text)
    text = text.replace("stowed_count = 4", f"stowed_count = {mavs_each}")
    text = text.replace('"mav-suav"', '"suav-suav" = { range_m = 10000.0, latency_s = 0.2 }\n'
                                      '"mav-suav"')
    assert k == 1
    m.write_text(text)
    return m


# --- the rules, by hand ---------------------------------------------------------------------
def test_a_task_is_left_to_another_owner_only_for_a_sooner_bid():
    assert not leave_to_other((30.0, "MAV-1"), [])
    assert not leave_to_other(None, [])  # nobody bids: kept (the planner asks for a vehicle)
    assert leave_to_other(None, [(500.0, "MAV-4")])  # none of its own can take it
    assert leave_to_other((30.0, "MAV-4"), [(40.0, "MAV-5"), (26.9, "MAV-6")])
    assert not leave_to_other((30.0, "MAV-4"), [(33.1, "MAV-2"), (45.0, "MAV-1")])
    # within the tie (3 s) the id that sorts first has it, whichever is sooner
    assert not leave_to_other((30.0, "MAV-1"), [(27.5, "MAV-4")])
    assert leave_to_other((27.5, "MAV-4"), [(30.0, "MAV-1")])
    assert leave_to_other((30.0, "MAV-1"), [(28.5, "MAV-4")], tie_s=1.0)


def test_two_owners_holding_each_others_bids_leave_a_task_to_exactly_one():
    """Each holds its own ETA of now and the other's of a moment ago: within the tie the
    decisions agree even when the ETAs crossed in between."""
    for mine, heard_by_other, other, heard_by_me in [
            ((30.0, "MAV-1"), (30.0, "MAV-1"), (30.0, "MAV-4"), (30.0, "MAV-4")),
            ((38.97, "MAV-2"), (38.74, "MAV-2"), (38.29, "MAV-5"), (39.01, "MAV-5")),
            ((20.0, "MAV-4"), (21.0, "MAV-4"), (35.0, "MAV-1"), (34.0, "MAV-1"))]:
        assert leave_to_other(mine, [heard_by_me]) != leave_to_other(other, [heard_by_other])


def test_the_nearest_spare_vehicle_is_handed_over_never_a_needed_one():
    assert handover_choice([]) is None
    assert handover_choice([("MAV-1", 100.0, True)]) is None
    assert handover_choice([("MAV-1", 100.0, True), ("MAV-2", 900.0, False),
                            ("MAV-3", 400.0, False)]) == "MAV-3"
    assert handover_choice([("MAV-3", 400.0, False), ("MAV-2", 400.0, False)]) == "MAV-2"


# --- the rule in the loop -------------------------------------------------------------------
def test_with_one_carrier_it_owns_every_mav_and_the_munitions_own_themselves(world, tmp_path):
    from counter_cli.mission.stage import prepare

    loop = prepare(mission(tmp_path, mavs=4), world / "city.glb", world / "roads.geojson",
                   None, world / "targets.geojson", 1, 10.0)
    mavs = [f"MAV-{k}" for k in range(1, 5)]
    assert [loop.owner_of(v) for v in mavs] == ["SUAV-1"] * 4
    assert loop.owned_by("SUAV-1") == mavs and loop.owner_of("SUAV-1") == "SUAV-1"
    assert loop.may_task("SUAV-1", "MAV-3")
    wide = prepare(ROOT / "assets/missions/wide_area_search.toml", world / "city.glb",
                   world / "roads.geojson", None, world / "targets.geojson", 1, 10.0)
    ids = [a.id for a in wide.agents]
    assert [wide.owner_of(v) for v in ids] == ids and wide.owned_by(ids[0]) == []
    assert not wide.may_task(ids[0], ids[1])
    with pytest.raises(KeyError):
        loop.owner_of("MAV-9")


def test_each_carrier_owns_the_mavs_it_carries(world, tmp_path):
    from counter_cli.mission.stage import prepare

    loop = prepare(two_carriers(tmp_path, mavs_each=2), world / "city.glb",
                   world / "roads.geojson", None, world / "targets.geojson", 1, 10.0)
    assert loop.owned_by("SUAV-1") == ["MAV-1", "MAV-2"]
    assert loop.owned_by("SUAV-2") == ["MAV-3", "MAV-4"]
    assert not loop.may_task("SUAV-2", "MAV-1") and loop.may_task("SUAV-2", "MAV-4")


def test_a_free_mav_is_handed_over_on_request_and_then_refuses_its_old_owner(world, tmp_path):
    """Two carriers with one MAV each: once the target is identified the MAV that flew it is
    free; the other carrier asks its owner for a vehicle (a ``handover_request`` message): the
    owner hands the MAV over (event, message), the asker plans it once the message arrives,
    and a task the old owner sends afterwards is refused."""
    from counter_cli.mission.stage import prepare

    loop = prepare(two_carriers(tmp_path), world / "city.glb", world / "roads.geojson", None,
                   world / "targets.geojson", 1, 300.0)
    done = None
    for _ in range(2500):
        loop.step()
        done = next((e for e in loop.events if e["type"] == "task_complete"), None)
        if done is not None:
            break
    assert done is not None, "the target was not identified"
    mav = done["vehicle"]
    giver = loop.owner_of(mav)
    asker = "SUAV-2" if giver == "SUAV-1" else "SUAV-1"
    for _ in range(30):  # its status (free) reaches its owner
        loop.step()
    assert mav not in loop.owned_by(asker)
    loop.comms.send(loop.t, asker, giver, "handover_request",
                    {"target": "T01", "kind": "identify", "estimate": [TARGET["x"],
                                                                       TARGET["y"]]})
    t_asked = loop.t
    for _ in range(10):
        loop.step()
    hand = [e for e in loop.events if e["type"] == "handover"]
    assert len(hand) == 1 and hand[0]["vehicle"] == mav
    assert hand[0]["by"] == giver and hand[0]["to"] == asker and hand[0]["t_s"] > t_asked
    assert loop.owner_of(mav) == asker and not loop.may_task(giver, mav)
    assert mav not in loop.owned_by(giver) and mav in loop.owned_by(asker)
    sent = [m for m in loop.comms.log if m.type == "handover"]
    assert [(m.src, m.dst, m.payload["vehicle"]) for m in sent] == [(giver, asker, mav)]
    # a task from the old owner is refused
    n_started = sum(1 for e in loop.events if e["type"] == "task_started")
    loop.comms.send(loop.t, giver, mav, "task", {"target": "T01", "kind": "identify",
                                                 "epoch": 0, "state": "detected"})
    for _ in range(10):
        loop.step()
    assert sum(1 for e in loop.events if e["type"] == "task_started") == n_started
    # every assignment of the run was its owner's
    assert all(by_owner == e["by"] for e, by_owner, _b in assignments_with_owner(loop.events))


def test_the_mavs_of_a_carrier_that_ends_go_to_the_other(world, tmp_path):
    """A carrier ends (here ended by hand, as a crash or a threat would) with its MAV
    airborne: the MAV's owner becomes the other carrier at its next plan (a ``handover``
    event with reason "owner ended"), which may task it from then on."""
    from counter_cli.mission.runfiles import PHASES
    from counter_cli.mission.stage import prepare

    loop = prepare(two_carriers(tmp_path), world / "city.glb", world / "roads.geojson", None,
                   world / "targets.geojson", 1, 300.0)
    released = None
    for _ in range(600):
        loop.step()
        released = next((e for e in loop.events if e["type"] == "released"), None)
        if released is not None:
            break
    assert released is not None
    mav, lost = released["vehicle"], released["by"]
    other = "SUAV-2" if lost == "SUAV-1" else "SUAV-1"
    carrier = next(a for a in loop.agents if a.id == lost)
    loop._end(carrier, PHASES.index("crashed"), "crashed", cause="test")
    for _ in range(20):
        loop.step()
    assert loop.owner_of(mav) == other and mav in loop.owned_by(other)
    assert loop.owned_by(lost) == []
    hand = [e for e in loop.events if e["type"] == "handover"]
    assert [(e["vehicle"], e["by"], e["to"], e["reason"]) for e in hand] == [
        (mav, lost, other, "owner ended")]
    assert "target" not in hand[0]


def test_carriers_send_their_mavs_bids_to_each_other(world, tmp_path):
    from counter_cli.mission.stage import prepare

    loop = prepare(two_carriers(tmp_path, mavs_each=2), world / "city.glb",
                   world / "roads.geojson", None, world / "targets.geojson", 1, 60.0)
    loop.run()
    bids = [m for m in loop.comms.log if m.type == "bids"]
    assert bids
    for m in bids:
        owner = m.payload["owner"]
        assert m.dst != owner and m.dst.startswith("SUAV")
        assert loop.owner_of(m.payload["vehicle"]) == owner  # (no handover in this run)
        assert m.src in (m.payload["vehicle"], owner)  # the MAV, or its carrier for it
        assert all(t == "T01" and e > 0.0 for t, e in m.payload["bids"])
    assert all(by_owner == e["by"] for e, by_owner, _b in assignments_with_owner(loop.events))
    # both carriers know the target (the designation goes to both) and both have MAVs
    # aboard, but the bids give it to one: never two MAVs on it at once
    assert {m.dst for m in bids} == {"SUAV-1", "SUAV-2"}
    assert max(doubled(loop.events).values(), default=0) == 0
    assert any(e["type"] == "task_started" for e in loop.events)


def test_the_quiet_step_core_gives_the_python_run_of_two_carriers(tmp_path):
    """Bids, handover requests and handovers stop the compiled core like any message: the
    run is the Python step's, bit for bit (three targets, two MAVs a carrier)."""
    from counter_cli.mission.stage import prepare
    from tests.mission.test_compiled_step import TARGETS, same_run

    w = build_world(tmp_path / "world", TARGETS)
    m = two_carriers(tmp_path, mavs_each=2)
    runs = []
    for core in (True, False):
        loop = prepare(m, w / "city.glb", w / "roads.geojson", None, w / "targets.geojson", 2,
                       150.0)
        assert loop._core is not None
        if not core:
            loop._core = None
        loop.run()
        runs.append(loop)
    same_run(*runs)
    types = {msg.type for msg in runs[0].comms.log}
    assert "bids" in types and {"SUAV-1", "SUAV-2"} == {
        e["by"] for e in runs[0].events if e["type"] == "released"}


@pytest.mark.parametrize("algorithm", ["iterative", "optimal", "relative_benefits", "auction",
                                       "auction rounds"])
def test_every_assignment_algorithm_keeps_to_the_owners(tmp_path, algorithm):
    """Two carriers, three targets, two MAVs a carrier, each assignment algorithm (and the
    auction over the radio, 0.5 s rounds): every assignment is the owner's, none of a busy
    MAV, and no two MAVs work on one target at once."""
    from counter_cli.mission.stage import prepare
    from tests.mission.test_compiled_step import TARGETS

    name = algorithm.split()[0]
    edits = {'assignment = "iterative"': f'assignment = "{name}"'}
    if algorithm == "auction rounds":
        edits["replan_s = 1.0"] = "replan_s = 1.0\nauction_round_s = 0.5"
    w = build_world(tmp_path / "world", TARGETS)
    loop = prepare(two_carriers(tmp_path, mavs_each=2, **edits), w / "city.glb",
                   w / "roads.geojson", None, w / "targets.geojson", 3, 200.0)
    loop.run()
    checked = assignments_with_owner(loop.events)
    assert checked and all(e["by"] == owner for e, owner, _busy in checked)
    assert doubled(loop.events) == {}
    if algorithm == "auction rounds":
        assert any(e["type"] == "auction_closed" for e in loop.events)


# --- the demo -------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 7))
def test_two_carriers_over_the_demo_never_fight_over_a_mav(tmp_path_factory, seed):
    """assets/missions/two_carriers.toml over the demo world (pipelines/demo.toml), 600 s,
    seeds 1-6: every assignment is made by the vehicle's owner (none of a busy MAV by another
    planner), every target detected is attempted (a MAV was tasked with it) or identified,
    and no two MAVs work on one target at once. (Before ownership, 5-8 assignments of a busy
    MAV by the other carrier per run.)"""
    from counter_cli.mission.stage import prepare
    from counter_cli.pipeline import run_pipeline

    d = tmp_path_factory.getbasetemp() / "demo_world"
    if not (d / "targets.geojson").exists():
        d.mkdir(exist_ok=True)
        for stage in ("city", "roads", "wind", "targets"):
            run_pipeline(ROOT / "pipelines" / "demo.toml", d, only=stage)
    loop = prepare(ROOT / "assets/missions/two_carriers.toml", d / "city.glb",
                   d / "roads.geojson", d / "wind.nc", d / "targets.geojson", seed, None,
                   ambient_wind=True)
    loop.run()
    ev = loop.events
    checked = assignments_with_owner(ev)
    assert checked
    wrong = [(e["t_s"], e["vehicle"], e["by"], owner, busy) for e, owner, busy in checked
             if e["by"] != owner]
    assert wrong == []
    designated = {e["target"] for e in ev if e["type"] == "designated"}
    attempted = {e["target"] for e in ev if e["type"] in ("task_started", "identified")}
    assert designated and designated <= attempted
    assert {e["by"] for e in ev if e["type"] == "released"} == {"SUAV-1", "SUAV-2"}
    assert sum(1 for m in loop.comms.log if m.type == "bids") > 0
    assert doubled(ev) == {}
