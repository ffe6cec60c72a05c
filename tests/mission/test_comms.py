"""Comms: latency per link and type, range, line of sight, relay, loss, the log."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from shapely.geometry import box

from counter_cli.city.model import Building
from counter_cli.mission.comms import Comms
from counter_cli.mission.mission_file import CommsSpec, Link
from counter_cli.sensors.los import LineOfSight

KINDS = {"SUAV-1": "suav", "MAV-1": "mav", "MAV-2": "mav", "ground": "ground"}


def spec(**kw) -> CommsSpec:
    links = {"ground-suav": Link(5000.0, 0.2), "mav-suav": Link(2000.0, 0.05),
             "ground-mav": Link(300.0, 0.01), "mav-mav": Link(500.0, 0.02)}
    base = dict(loss_probability=0.0, line_of_sight=False, relay=True,
                ground_station_enu_m=(0.0, 0.0, 10.0), type_latency_s={"identification": 0.5},
                links=links)
    base.update(kw)
    return CommsSpec(**base)


def make(s: CommsSpec, los=None, seed=0) -> Comms:
    c = Comms(s, KINDS, np.random.default_rng(seed), los)
    c.positions.update({"SUAV-1": np.array([0.0, 1000.0, 300.0]),
                        "MAV-1": np.array([0.0, 2500.0, 60.0]),
                        "MAV-2": np.array([0.0, 100.0, 60.0])})
    c.relays = ["SUAV-1"]
    return c


def test_latency_is_link_plus_type():
    c = make(spec())
    m = c.send(1.0, "MAV-2", "ground", "identification", {"target": "T01"})[0]
    assert m.status == "delivered" and m.via is None
    assert m.t_active_s == pytest.approx(1.0 + 0.01 + 0.5)
    assert c.due(1.4) == []
    assert [x.id for x in c.due(1.6)] == [m.id]


def test_out_of_range_goes_through_the_relay_with_both_hops_latency():
    c = make(spec())
    m = c.send(0.0, "MAV-1", "ground", "status", {})[0]  # MAV-1 is 2.5 km from the ground
    assert m.via == "SUAV-1" and m.status == "delivered"
    assert m.t_active_s == pytest.approx(0.05 + 0.2)


def test_no_relay_no_route():
    c = make(spec(relay=False))
    m = c.send(0.0, "MAV-1", "ground", "status", {})[0]
    assert m.status == "no_route" and m.t_active_s is None and c.due(100.0) == []
    assert c.counts() == {"sent": 1, "delivered": 0, "lost": 0, "no_route": 1}


def test_a_building_blocks_the_link():
    mesh = trimesh.creation.box(extents=(100.0, 100.0, 200.0))
    mesh.apply_translation((0.0, 500.0, 100.0))
    b = Building("B", np.asarray(mesh.vertices), np.asarray(mesh.faces),
                 box(-50, 450, 50, 550), 0.0, 200.0)
    los = LineOfSight([b])
    c = make(spec(line_of_sight=True, relay=False), los)
    c.positions["MAV-2"] = np.array([0.0, 100.0, 60.0])
    assert c.send(0.0, "SUAV-1", "MAV-2", "task", {})[0].status == "no_route"
    c.positions["MAV-2"] = np.array([300.0, 100.0, 60.0])  # around the building
    assert c.send(0.0, "SUAV-1", "MAV-2", "task", {})[0].status == "delivered"


def test_loss_probability_with_its_own_generator():
    c = make(spec(loss_probability=0.3), seed=5)
    for k in range(2000):
        c.send(float(k), "MAV-2", "SUAV-1", "status", {})
    lost = c.counts()["lost"] / 2000
    assert lost == pytest.approx(0.3, abs=0.04)
    again = make(spec(loss_probability=0.3), seed=5)
    for k in range(2000):
        again.send(float(k), "MAV-2", "SUAV-1", "status", {})
    assert [m.status for m in again.log] == [m.status for m in c.log]


def test_total_loss_delivers_nothing():
    c = make(spec(loss_probability=1.0))
    c.send(0.0, "MAV-2", "ground", "identification", {})
    assert c.due(10.0) == [] and c.log[0].status == "lost"


def test_broadcast_and_dead_nodes():
    c = make(spec())
    msgs = c.send(0.0, "SUAV-1", "all", "target_status", {"target": "T01"})
    assert sorted(m.dst for m in msgs) == ["MAV-1", "MAV-2", "ground"]
    c.alive.discard("MAV-2")
    assert c.send(1.0, "MAV-2", "SUAV-1", "status", {})[0].status == "no_route"
    rec = msgs[0].record()
    assert set(rec) == {"id", "type", "src", "dst", "via", "t_sent_s", "t_active_s", "status",
                        "payload"}


def test_hop_answers_are_kept_between_moved_calls_only():
    c = make(spec())
    assert c.hop_ok("MAV-2", "ground")  # 100 m from the ground station: in range
    c.positions["MAV-2"] = np.array([0.0, 900.0, 60.0])  # now out of the 300 m range
    assert not c.hop_ok("MAV-2", "ground")  # before any moved(): every answer is fresh
    c.moved()
    c.positions["MAV-2"] = np.array([0.0, 100.0, 60.0])
    assert c.hop_ok("MAV-2", "ground")  # asked after moved(): kept ...
    c.positions["MAV-2"] = np.array([0.0, 900.0, 60.0])
    assert c.hop_ok("MAV-2", "ground")  # ... until the next moved()
    c.moved()
    assert not c.hop_ok("MAV-2", "ground")
    assert c.send(0.0, "MAV-2", "ground", "status", {})[0].via == "SUAV-1"
