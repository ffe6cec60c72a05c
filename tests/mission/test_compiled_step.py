"""The mission loop's compiled per-step parts (sensing, ends) give the run of their numpy
reference paths, bit for bit, also when the two alternate step by step."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from counter_cli.mission.stage import prepare
from tests.mission_world import build_world

ROOT = Path(__file__).resolve().parents[2]
TARGETS = [
    {"mode": "explicit", "x": 508.7, "y": -233.2, "heading_deg": 114.3, "type": "SAM launcher"},
    {"mode": "explicit", "x": 494.0, "y": -521.9, "heading_deg": 193.0, "type": "SAM launcher"},
    {"mode": "explicit", "x": 308.0, "y": -428.5, "heading_deg": 250.3, "type": "transporter"},
]


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    d = build_world(tmp_path_factory.mktemp("world"), TARGETS)
    text = (ROOT / "assets/missions/counter.toml").read_text()
    text = text.replace('"../', f'"{ROOT}/assets/')
    text = re.sub(r'\npattern = "\w+"', '\npattern = "serpentine"\narea_m = [250.0, -700.0, '
                  '700.0, 100.0]', text, count=1)
    text = re.sub(r"\nspacing_m = [0-9.]+", "\nspacing_m = 300.0", text, count=1)
    # short batteries: some MAVs run out within the run (without recovery: with it the
    # planner sends no MAV whose battery cannot bring it back)
    text = text.replace("endurance_s = 1200.0", "endurance_s = 70.0")
    text = text.replace("\n[comms]\n", "\n[recovery]\nenabled = false\n\n[comms]\n", 1)
    (d / "mission.toml").write_text(text)
    return d


def fly(world: Path, seconds: float, numpy_sense=None, numpy_ends=None, core=True):
    """Run ``seconds``; ``numpy_sense(k)`` / ``numpy_ends(k)`` True: step k takes the numpy
    path of the sensing / the line of sight's batch path of the ends' building test (as for
    Embree; None: never); those runs, and ``core=False``, take every step in Python
    (:meth:`MissionLoop.step`), the others the quiet-step core."""
    loop = prepare(world / "mission.toml", world / "city.glb", world / "roads.geojson", None,
                   world / "targets.geojson", 3, seconds)
    assert loop._sensing is not None  # the demo team qualifies for the compiled sensing
    assert loop._core is not None  # and for the quiet-step core
    if not core or numpy_sense is not None or numpy_ends is not None:
        loop._core = None
    step_no = [0]
    if numpy_sense is not None:
        compiled = loop._sensing.step
        loop._sensing.step = lambda y, f, b: (-1 if numpy_sense(step_no[0])
                                              else compiled(y, f, b))
    if numpy_ends is not None:
        scene = loop.scene
        forced = scene._replace(embree_min=0)  # every building test is handed back

        def before_step(orig=loop.step):
            loop.scene = forced if numpy_ends(step_no[0]) else scene
            orig()
            step_no[0] += 1
        loop.step = before_step
    elif numpy_sense is not None:
        def counting(orig=loop.step):
            orig()
            step_no[0] += 1
        loop.step = counting
    loop.run()
    return loop


def same_run(a, b) -> None:
    assert a.events == b.events
    assert [m.record() for m in a.comms.log] == [m.record() for m in b.comms.log]
    arr_a, arr_b = a.log.arrays(), b.log.arrays()
    assert arr_a.keys() == arr_b.keys()
    for k in arr_a:
        assert np.array_equal(arr_a[k], arr_b[k], equal_nan=True), k
    assert a.summary() == b.summary()


@pytest.fixture(scope="module")
def compiled(world):
    return fly(world, 150.0)


def test_the_run_sees_looks_and_ends(compiled):
    kinds = {e["type"] for e in compiled.events}
    assert {"designated", "look", "released", "battery_out"} <= kinds


def test_python_steps_give_the_core_run(world, compiled):
    same_run(compiled, fly(world, 150.0, core=False))


def test_numpy_sensing_gives_the_same_run(world, compiled):
    same_run(compiled, fly(world, 150.0, numpy_sense=lambda k: True))


def test_paths_alternating_step_by_step_give_the_same_run(world, compiled):
    same_run(compiled, fly(world, 150.0, numpy_sense=lambda k: k % 2 == 1,
                           numpy_ends=lambda k: k % 3 == 0))


def test_known_counts_every_change():
    from counter_cli.mission.loop import Known

    k = Known({1: "a"})
    seen = [k.version]
    for change in (lambda: k.__setitem__(2, "b"), lambda: k.pop(2), lambda: k.update({3: "c"}),
                   lambda: k.setdefault(4, "d"), lambda: k.__delitem__(4), lambda: k.popitem(),
                   lambda: k.__ior__({5: "e"}), k.clear):
        change()
        seen.append(k.version)
    assert all(b > a for a, b in zip(seen, seen[1:], strict=False)) and k == {}


def test_the_replan_key_is_its_definition(compiled):
    """The cached parts of the key equal the key computed from scratch."""
    loop = compiled
    planners = [p for p in loop.agents if p.has("plan")]
    rows = [loop.beliefs.row[p.id] for p in planners]
    want = (loop.beliefs.state[rows].tobytes(), loop.beliefs.epoch[rows].tobytes(),
            loop.phase.tobytes(), tuple(a.task is None for a in loop.agents),
            tuple((p.id, r, k[2], k[3]) for p in planners for r, k in sorted(p.known.items())),
            tuple(tuple(a.row for a in loop.agents if a.id in loop.owned_by(p.id))
                  for p in planners))  # (ownership.py: who owns what, handovers)
    assert any(p.known for p in planners)
    assert loop._plan_key() == want
    p = planners[0]
    row = next(iter(p.known))
    p.known[row] = (*p.known[row][:2], -7, "changed")
    assert loop._plan_key() != want
