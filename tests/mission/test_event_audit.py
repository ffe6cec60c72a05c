"""Who tasked whom, read back from a run's events (counter_cli.mission.event_audit)."""

from __future__ import annotations

from counter_cli.mission.event_audit import assignments_with_owner, doubled


def _ev(t, kind, vehicle, **kw):
    return {"t_s": t, "type": kind, "vehicle": vehicle, **kw}


EVENTS = [
    _ev(1.0, "assigned", "MAV-1", target="T01", by="SUAV-1"),  # stowed: released just after
    _ev(1.0, "released", "MAV-1", by="SUAV-1"),
    _ev(1.0, "task_started", "MAV-1", target="T01"),
    _ev(2.0, "released", "MAV-2", by="SUAV-2"),
    _ev(3.0, "assigned", "MAV-1", target="T02", by="SUAV-2"),  # a non-owner, MAV-1 busy
    _ev(4.0, "task_started", "MAV-2", target="T01"),          # T01 doubled
    _ev(5.0, "task_complete", "MAV-1", target="T01"),
    _ev(6.0, "handover", "MAV-1", target="T02", by="SUAV-1", to="SUAV-2"),
    _ev(7.0, "assigned", "MAV-1", target="T02", by="SUAV-2"),  # its owner now, free
    _ev(7.0, "task_started", "MAV-1", target="T02"),
    _ev(8.0, "destroyed", "MAV-1", cause="threat"),
    _ev(9.0, "task_started", "MAV-2", target="T02"),          # MAV-1 is gone: not doubled
]


def test_each_assignment_has_the_owner_and_the_task_of_its_moment():
    got = [(e["t_s"], e["by"], owner, busy) for e, owner, busy in
           assignments_with_owner(EVENTS)]
    assert got == [(1.0, "SUAV-1", "SUAV-1", None), (3.0, "SUAV-2", "SUAV-1", "T01"),
                   (7.0, "SUAV-2", "SUAV-2", None)]


def test_a_target_is_doubled_only_while_another_vehicle_is_busy_with_it():
    assert doubled(EVENTS) == {"T01": 1}
