"""Reading a run's events.jsonl back for who tasked whom (issue #18 item 3's measures).

A run's events say when a vehicle was released and by whom, handed over, assigned (``by`` a
planner), started a task and ended it. From them, in event order:

* :func:`assignments_with_owner`: each ``assigned`` event with the vehicle's owner at that
  moment (the carrier that released it, then the receiver of its latest ``handover``) and the
  target it was busy with (None: free);
* :func:`doubled`: per target, how often a vehicle started a task on it while another was
  still busy with it.

benchmarks/measure_carriers.py and tests/mission/test_ownership.py audit runs with these.
"""

from __future__ import annotations

from typing import Any

# The events after which a vehicle is free again (or gone).
TASK_ENDS = frozenset({"task_complete", "look_plan_failed", "task_yielded", "recovered",
                       "crashed", "battery_out", "expended", "destroyed"})


def assignments_with_owner(events: list[dict[str, Any]]
                           ) -> list[tuple[dict[str, Any], str | None, str | None]]:
    """``(assigned event, owner then, busy target then)`` for each ``assigned`` event, in
    order (owner None for a vehicle never released: a planner assigning itself)."""
    owner: dict[str, str] = {}
    for e in events:  # (a stowed MAV's assignment comes just before its release)
        if e["type"] == "released":
            owner.setdefault(e["vehicle"], e["by"])
    busy: dict[str, str | None] = {}
    out = []
    for e in events:
        t, v = e["type"], e.get("vehicle")
        if t == "handover":
            owner[v] = e["to"]
        elif t == "assigned":
            out.append((e, owner.get(v), busy.get(v)))
        elif t == "task_started":
            busy[v] = e["target"]
        elif t in TASK_ENDS:
            busy[v] = None
    return out


def doubled(events: list[dict[str, Any]]) -> dict[str, int]:
    """Per target id, how often a vehicle started a task on it while another vehicle was
    busy with it (no entry: never)."""
    busy: dict[str, str | None] = {}
    out: dict[str, int] = {}
    for e in events:
        if e["type"] == "task_started":
            if any(j == e["target"] for v, j in busy.items() if v != e["vehicle"]):
                out[e["target"]] = out.get(e["target"], 0) + 1
            busy[e["vehicle"]] = e["target"]
        elif e["type"] in TASK_ENDS:
            busy[e["vehicle"]] = None
    return out
