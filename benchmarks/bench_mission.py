"""The demo mission's real-time factor against JSBSim's single aircraft.

Run from the repository root: ``python benchmarks/bench_mission.py`` (``make bench`` does).

Ours: the COUNTER demo (assets/missions/counter.toml: one SUAV carrying four MAVs, 6-DOF at
100 Hz, sensors, comms, assignment) over the bundled city with the bundled CFD wind and the
demo's twelve targets, 600 simulated seconds, one core: simulated seconds per wall second of
the mission loop (world preparation and file writing not counted; numba compiled first by a
short warm-up run).

Baseline, measured in the same invocation: JSBSim's c172x trimmed in cruise at 120 Hz, one
aircraft (``bench_dynamics.jsbsim_rate``, itself best of three), as simulated seconds per wall
second, its best of three measurements interleaved with ours. The issue's
target is the whole team at >= 3x that single aircraft. Skipped when jsbsim is not installed.

Writes out/bench/mission_rtf_vs_jsbsim.json.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, write_result  # noqa: E402

REPEATS = 3
PLACEMENTS = [
    {"mode": "road", "road": "Village Main Street", "along_m": 60.0, "type": "tank"},
    {"mode": "road", "road": "South Arterial", "along_m": 700.0, "against": True,
     "type": "truck"},
    {"mode": "roads", "count": 4, "type": "random"},
    {"mode": "parking", "count": 3, "type": "random", "heading": "uniform"},
    {"mode": "normal", "mean": [0.0, 0.0], "sigma": [60.0, 60.0], "count": 3, "type": "random"},
]


def main() -> None:
    from bench_dynamics import jsbsim_rate

    from counter_cli.city.stage import import_city
    from counter_cli.mission.stage import prepare
    from counter_cli.roads.stage import group_roads
    from counter_cli.targets.stage import place_targets

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        import_city(source=ROOT / "assets/city/city.obj", output=d / "city.glb", units="m",
                    up="z")
        group_roads(city=d / "city.glb", output=d / "roads.geojson",
                    rules=ROOT / "pipelines/demo_roads.toml")
        place_targets(city=d / "city.glb", roads=d / "roads.geojson",
                      output=d / "targets.geojson", seed=7, placements=PLACEMENTS)
        args = (ROOT / "assets/missions/counter.toml", d / "city.glb", d / "roads.geojson",
                ROOT / "assets/wind/wind.nc", d / "targets.geojson", 1)
        prepare(*args, 5.0).run()  # warm-up: numba compilation
        # Both sides best of three, interleaved: the host's speed drifts (other tenants), and
        # the best run of each is the one least disturbed.
        ours = 0.0
        steps_per_s = None
        for _ in range(REPEATS):
            loop = prepare(*args, 600.0)
            t0 = time.perf_counter()
            loop.run()
            ours = max(ours, loop.t / (time.perf_counter() - t0))
            rate = jsbsim_rate(1, 6000)
            if rate is not None:
                steps_per_s = max(steps_per_s or 0.0, rate)
    if steps_per_s is None:
        print(f"mission_rtf: {ours:.4g} sim-s/s (jsbsim not installed: no baseline)")
        return
    write_result("mission_rtf_vs_jsbsim", ours, "sim-s/s", "jsbsim-c172x-single",
                 steps_per_s / 120.0)


if __name__ == "__main__":
    main()
