"""Two carriers over the demo world (#18.3): do their planners fight over the MAVs?

Run from the repository root: ``python benchmarks/measure_carriers.py [--seeds N]
[--mission FILE] [--world DIR]``. Not part of ``make bench`` (a 600 s mission per seed); it
measures, it asserts nothing. Flies ``assets/missions/two_carriers.toml`` (or ``--mission``)
over the demo world (pipelines/demo.toml's city, roads, CFD wind and 12 targets, made into a
temporary folder, or read from ``--world DIR`` holding city.glb, roads.geojson,
targets.geojson and wind.nc) with the mission's [wind] profile around the grid, mission seeds
1..N, and reads each run's events:

- ``identified``: targets the operator identified;
- ``abandoned`` / ``abandoned_without_pass``: targets some planner gave up, and those it gave
  up before any MAV had planned a look pass on them;
- ``never_attempted``: detected targets no MAV was ever tasked with and nobody identified;
- ``assigned_by_non_owner``: assignments by a planner that did not own the MAV then (its
  owner: the carrier that released it, or the receiver of its latest ``handover``), and
  ``busy_reassigned_by_non_owner``, those of a MAV busy with a task (``task_started``, not
  yet complete, failed or yielded);
- ``handovers``, and the ``bids`` and ``handover_request`` messages sent.

Writes out/bench/carriers.json (per seed, and the totals).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import OUT_DIR, ROOT  # noqa: E402

MISSION = ROOT / "assets" / "missions" / "two_carriers.toml"
def carrier_metrics(events: list[dict], messages: list[dict]) -> dict:
    """The measures above from a run's events and messages (in order)."""
    from counter_cli.mission.event_audit import assignments_with_owner

    checked = assignments_with_owner(events)
    wrong = [(owner, busy) for e, owner, busy in checked if owner is not None
             and owner != e["by"]]
    non_owner = len(wrong)
    busy_non_owner = sum(1 for _o, busy in wrong if busy is not None)
    passes: set[str] = set()
    tasked: set[str] = set()
    abandoned: set[str] = set()
    no_pass: set[str] = set()
    for e in events:
        t, j = e["type"], e.get("target")
        if t == "task_started":
            tasked.add(j)
        elif t == "look_pass_planned":
            passes.add(j)
        elif t == "abandoned":
            abandoned.add(j)
            if j not in passes:
                no_pass.add(j)
    designated = {e["target"] for e in events if e["type"] == "designated"}
    identified = {e["target"] for e in events if e["type"] == "identified"}
    sent = {k: sum(1 for m in messages if m["type"] == k) for k in ("bids", "handover_request")}
    return {"identified": len(identified), "designated": len(designated),
            "abandoned": sorted(abandoned), "abandoned_without_pass": sorted(no_pass),
            "never_attempted": sorted(designated - tasked - identified),
            "assigned_by_non_owner": non_owner, "busy_reassigned_by_non_owner": busy_non_owner,
            "handovers": sum(1 for e in events if e["type"] == "handover"),
            "messages": sent}


def main() -> None:
    from counter_cli.mission import runfiles as rf
    from counter_cli.mission.stage import run_mission
    from counter_cli.pipeline import run_pipeline

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--mission", type=Path, default=MISSION)
    ap.add_argument("--world", type=Path, help="a folder with the demo's inputs")
    args = ap.parse_args()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        w = args.world
        if w is None:
            w = t
            for stage in ("city", "roads", "wind", "targets"):
                run_pipeline(ROOT / "pipelines" / "demo.toml", t, only=stage)
        for seed in range(1, args.seeds + 1):
            out = t / f"run{seed}"
            run_mission(mission=args.mission, city=w / "city.glb", roads=w / "roads.geojson",
                        wind=w / "wind.nc", targets=w / "targets.geojson", output=out,
                        seed=seed, recording=False)
            ev = rf.read_jsonl(out / rf.EVENTS, rf.EVENTS_FORMAT)[0]
            msgs = rf.read_jsonl(out / rf.MESSAGES, rf.MESSAGES_FORMAT)[0]
            runs.append({"seed": seed, **carrier_metrics(ev, msgs)})
            print(json.dumps(runs[-1]), flush=True)
    totals = {k: sum(r[k] for r in runs) for k in
              ("identified", "assigned_by_non_owner", "busy_reassigned_by_non_owner",
               "handovers")}
    totals.update({k: sum(len(r[k]) for r in runs) for k in
                   ("abandoned_without_pass", "never_attempted")})
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "carriers.json").write_text(json.dumps(
        {"mission": str(args.mission), "runs": runs, "totals": totals}, indent=2) + "\n")
    print("totals", json.dumps(totals))


if __name__ == "__main__":
    main()
