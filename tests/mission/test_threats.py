"""Pop-up targets and threats (:mod:`counter_cli.mission.threats`): appearance, kills at the
rate the kill probability states, removal by attack, bad input, and runs without them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from counter_cli.mission import runfiles as rf
from counter_cli.mission.stage import run_mission
from counter_cli.mission.threats import Threats, threat_generator
from counter_cli.targets.model import TargetSet
from tests.mission.test_loop import TARGET, events, run, wide_area_mission
from tests.mission_world import build_world

APPEAR_S = 30.0  # after the SUAV's first pass over the target (designated at 5.4 s without)


def _targets(xy, appear_s=(0.0,), radius_m=(0.0,), kill_per_s=(0.0,)) -> TargetSet:
    n = len(xy)
    return TargetSet(ids=tuple(f"T{i + 1:02d}" for i in range(n)),
                     pos_enu_m=np.asarray(xy, float).reshape(n, 2), heading_deg=np.zeros(n),
                     type_name=("tank",) * n, type_number=np.ones(n, np.int64),
                     length_m=np.full(n, 6.0), width_m=np.full(n, 3.0), value=np.ones(n),
                     is_target=np.ones(n, bool), road=(None,) * n, placement=("explicit",) * n,
                     appear_s=np.asarray(appear_s, float),
                     lethal_radius_m=np.asarray(radius_m, float),
                     kill_probability_per_s=np.asarray(kill_per_s, float))


def test_a_parked_vehicle_dies_at_the_rate_the_kill_probability_states():
    """p per second of exposure: over 600 seeds, a vehicle parked 60 m (slant) from a threat
    of radius 80 m survives t seconds with probability (1 - p)^t; one at 81 m never dies."""
    p, dt, steps = 0.3, 0.1, 150
    th0 = Threats(_targets([[0.0, 0.0]], radius_m=[80.0], kill_per_s=[p]), dt)
    assert th0.p_step[0] == pytest.approx(1.0 - 0.7 ** 0.1)
    pos = np.array([[36.0, 0.0, 48.0], [0.0, 81.0, 0.5]])  # 60 m inside; 81 m outside
    flying = np.ones(2, bool)
    death_s = []
    for seed in range(600):
        th = Threats(_targets([[0.0, 0.0]], radius_m=[80.0], kill_per_s=[p]), dt)
        rng = threat_generator(seed)  # the mission run's stream for that seed
        alive = flying.copy()
        t_dead = math.inf
        for k in range(1, steps + 1):
            for r, j in th.kills(pos, alive, rng):
                assert (r, j) == (0, 0)  # never the vehicle outside the radius
                alive[r] = False
                t_dead = k * dt
            if not alive[0]:
                break
        death_s.append(t_dead)
    death = np.array(death_s)
    for t in (1.0, 2.0, 5.0):
        want = 1.0 - (1.0 - p) ** t
        got = float(np.mean(death <= t + 1e-9))
        sd = math.sqrt(want * (1.0 - want) / len(death))
        assert abs(got - want) < 4.0 * sd, (t, got, want)
    # the mean time to the kill: dt / p_step (a geometric number of steps), about 2.85 s
    mean_s = dt / th0.p_step[0]
    finite = death[np.isfinite(death)]
    assert len(finite) >= 590
    assert abs(float(finite.mean()) - mean_s) < 4.0 * mean_s / math.sqrt(len(finite))


def test_no_draws_without_exposure_and_none_before_a_threat_appears():
    th = Threats(_targets([[0.0, 0.0]], appear_s=[5.0], radius_m=[100.0], kill_per_s=[1.0]),
                 0.1)
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    inside = np.array([[0.0, 0.0, 50.0]])
    assert th.kills(inside, np.ones(1, bool), rng) == []  # not appeared: no draw
    assert th.kills(inside, np.zeros(1, bool), rng) == []  # not flying
    assert rng.bit_generator.state == state
    assert th.appear(4.9).tolist() == [] and th.appear(5.0).tolist() == [0]
    assert th.appear(6.0).tolist() == []  # once
    assert th.kills(inside, np.ones(1, bool), rng) == [(0, 0)]  # p = 1: the first step
    assert th.remove(0) and not th.remove(0) and not th.active
    assert th.kills(inside, np.ones(1, bool), rng) == []


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    return build_world(tmp_path_factory.mktemp("world"), [TARGET])


def _world_with(tmp: Path, world: Path, **props) -> Path:
    """A copy of ``world`` whose target has the extra properties ``props``."""
    d = tmp / "w"
    d.mkdir()
    for name in ("city.glb", "roads.geojson"):
        (d / name).symlink_to(world / name)
    doc = json.loads((world / "targets.geojson").read_text())
    doc["features"][0]["properties"].update(props)
    (d / "targets.geojson").write_text(json.dumps(doc))
    return d


def test_a_pop_up_target_is_not_sensed_before_it_appears_and_is_after(world, tmp_path):
    w = _world_with(tmp_path, world, appear_s=APPEAR_S)
    summary, out = run(w, tmp_path, "popup", duration=150.0)
    ev = events(out)
    appeared = [e for e in ev if e["type"] == "target_appeared"]
    assert [(e["t_s"], e["target"]) for e in appeared] == [(APPEAR_S, "T01")]
    seen = [e for e in ev if e.get("target") == "T01" and e["type"] in ("designated", "look")]
    assert seen and min(e["t_s"] for e in seen) > APPEAR_S  # (without: designated at 5.4 s)
    assert seen[0]["type"] == "designated"
    assert summary["threats"] == {"threats": 0, "removed": 0, "vehicles_destroyed": 0,
                                  "pop_up_targets": 1, "appeared": 1}
    # the recording: the target grey, "appears at 30 s", until a row at its appearance
    from counter_cli.render.recording import write_recording
    from tests.render.test_recording import _read

    write_recording(out, city=w / "city.glb", roads=w / "roads.geojson",
                    targets=w / "targets.geojson", wind=None)
    _stores, ents = _read(out / rf.RECORDING)
    t_rows = ents["/world/targets"]["t"].tolist()
    assert 0.0 in t_rows and APPEAR_S in t_rows
    labels = [x for b in ents["/world/targets"]["batches"]
              for c in b.schema.names if c.endswith("text") or "label" in c.lower()
              for x in b.column(c).to_pylist() if x]
    assert any("appears at 30 s" in str(x) for x in labels), labels[:3]
    # the same target from the start is designated on the first pass, before APPEAR_S
    _s, plain = run(world, tmp_path, "plain", duration=20.0)
    first = next(e for e in events(plain) if e["type"] == "designated")
    assert first["t_s"] < APPEAR_S


def test_a_threat_far_from_every_vehicle_changes_nothing_but_the_summary(world, tmp_path):
    """A threat no vehicle comes near: no draw, no kill, and the Python steps it asks for
    give the bits of the compiled core's run without it."""
    w = _world_with(tmp_path, world, lethal_radius_m=5.0, kill_probability_per_s=1.0)
    s1, with_threat = run(w, tmp_path, "far", duration=60.0)
    s0, without = run(world, tmp_path, "none", duration=60.0)
    # (the headers differ: another targets file, and the threats' stream named)
    for name, fmt in ((rf.EVENTS, rf.EVENTS_FORMAT), (rf.MESSAGES, rf.MESSAGES_FORMAT)):
        assert rf.read_jsonl(with_threat / name, fmt)[0] == rf.read_jsonl(without / name,
                                                                          fmt)[0], name
    a, b = (rf.read_trajectories(d / rf.TRAJECTORIES) for d in (with_threat, without))
    assert a.values.keys() == b.values.keys()
    for k in a.values:
        np.testing.assert_array_equal(a.values[k], b.values[k], err_msg=k)
    assert a.header["params"]["threat_spawn_key"] == 1001
    assert "threats" not in s0 and s1["threats"]["vehicles_destroyed"] == 0
    assert s1["threats"]["threats"] == 1
    for k in ("threats", "output"):
        s1.pop(k)
    s0.pop("output")
    assert s1 == s0


def test_a_threat_destroys_a_vehicle_in_its_radius_and_the_recording_shows_it(world, tmp_path):
    """A certain kill (p = 1) within 400 m (slant) of the target: the MAV released towards it
    and the SUAV flying its lane over it are destroyed each in its first step inside, the MAV
    still stowed aboard the SUAV with it; the events name the threat, the summary counts
    them."""
    w = _world_with(tmp_path, world, lethal_radius_m=400.0, kill_probability_per_s=1.0)
    summary, out = run(w, tmp_path, "kill", duration=40.0, mavs=2)
    ev = events(out)
    dead = [e for e in ev if e["type"] == "destroyed"]
    assert [(e["vehicle"], e["cause"], e["threat"]) for e in dead] == [
        ("MAV-2", "threat", "T01"), ("SUAV-1", "threat", "T01"), ("MAV-1", "carrier", "T01")]
    assert dead[1]["t_s"] == dead[2]["t_s"]
    assert summary["threats"]["vehicles_destroyed"] == 3 and summary["vehicles_lost"] == 2  # (MAVs)
    assert set(summary["vehicle_phases"].values()) == {"crashed"}
    traj = rf.read_trajectories(out / rf.TRAJECTORIES)
    for e in dead[:2]:
        v = traj.vehicle_ids.index(e["vehicle"])
        k = int(round(e["t_s"] / 0.1))
        p = np.array([[traj[c][i, v] for c in ("x_m", "y_m", "z_m")] for i in (k - 1, k)])
        slant = np.hypot(np.hypot(p[:, 0] - TARGET["x"], p[:, 1] - TARGET["y"]), p[:, 2])
        assert slant[1] <= 400.0 < slant[0]  # killed in its first step inside
        assert traj["phase"][k - 1, v] == rf.PHASES.index("flying")
        assert (traj["phase"][k:, v] == rf.PHASES.index("crashed")).all()
    # the recording: the threat's dome and the kill
    from counter_cli.render.recording import threat_rows

    rows = threat_rows(ev, w / "targets.geojson")
    assert rows["kills"] == [(e["t_s"], e["vehicle"], "T01") for e in dead[:2]]
    assert rows["threats"] == [("T01", 400.0, 0.0, None)]
    from counter_cli.render.recording import write_recording
    from tests.render.test_recording import _read

    rec = write_recording(out, city=w / "city.glb", roads=w / "roads.geojson",
                          targets=w / "targets.geojson", wind=None)
    assert rec["threats"] == 1
    _stores, ents = _read(out / rf.RECORDING)
    assert ents["/world/threats"]["t"].tolist() == [0.0]  # there from the start, never removed
    assert ents["/world/threat_kills"]["t"].tolist() == [e["t_s"] for e in dead[:2]]


def test_attacking_a_threat_removes_it_and_later_vehicles_survive(world, tmp_path):
    """Wide-area search with the target a threat of 160 m (slant: 56 m around it at the
    munitions' 150 m) and 0.01 per second: the classifier survives its passes (seed 2), the
    attack kills the target, the threat is removed, and the verifier flies through its former
    radius afterwards unharmed."""
    w = _world_with(tmp_path, world, lethal_radius_m=160.0, kill_probability_per_s=0.01)
    out = tmp_path / "run"
    summary = run_mission(mission=wide_area_mission(tmp_path), city=w / "city.glb",
                          roads=w / "roads.geojson", targets=w / "targets.geojson", output=out,
                          seed=2, duration_s=300.0, recording=False)
    ev = events(out)
    removed = [e for e in ev if e["type"] == "threat_removed"]
    assert len(removed) == 1 and removed[0]["target"] == "T01"
    attack = next(e for e in ev if e["type"] == "attacked")
    assert attack["killed"] and attack["t_s"] == removed[0]["t_s"]
    assert all(e["t_s"] <= removed[0]["t_s"] for e in ev if e["type"] == "destroyed")
    assert summary["threats"]["removed"] == 1
    verify = next(e for e in ev if e["type"] == "verified")
    assert summary["vehicle_phases"][verify["vehicle"]] == "flying"
    # the verifier was inside the (former) lethal radius after the removal
    traj = rf.read_trajectories(out / rf.TRAJECTORIES)
    v = traj.vehicle_ids.index(verify["vehicle"])
    k0 = int(round(removed[0]["t_s"] / 0.1))
    d = np.sqrt((traj["x_m"][k0:, v] - TARGET["x"]) ** 2 + (traj["y_m"][k0:, v] - TARGET["y"])
                ** 2 + traj["z_m"][k0:, v] ** 2)
    assert d.min() < 160.0


BAD = [({"appear_s": -1.0}, "appear_s must be >= 0"),
       ({"appear_s": "soon"}, "appear_s must be a finite number"),
       ({"lethal_radius_m": 50.0}, "needs both lethal_radius_m and kill_probability_per_s"),
       ({"lethal_radius_m": 0.0, "kill_probability_per_s": 0.5}, "lethal_radius_m must be > 0"),
       ({"lethal_radius_m": 50.0, "kill_probability_per_s": 1.5},
        "kill_probability_per_s must be in (0, 1]")]


@pytest.mark.parametrize(("props", "message"), BAD)
def test_bad_threat_or_appearance_input_is_one_line_naming_the_file(world, tmp_path, cli, props,
                                                                   message):
    w = _world_with(tmp_path, world, **props)
    r = cli("targets", "list", w / "targets.geojson")
    assert r.returncode == 2, r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(w / "targets.geojson") in lines[0] and message in lines[0]


def test_mission_run_refuses_a_bad_threat_with_no_run_folder(world, tmp_path, cli):
    from tests.mission.test_loop import mission

    w = _world_with(tmp_path, world, lethal_radius_m=50.0, kill_probability_per_s=0.0)
    out = tmp_path / "run"
    r = cli("mission", "run", mission(tmp_path), "--city", w / "city.glb", "--roads",
            w / "roads.geojson", "--targets", w / "targets.geojson", "-o", out,
            "--no-recording")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(w / "targets.geojson") in lines[0]
    assert not out.exists()


def test_targets_place_writes_appearance_and_threats(world, tmp_path, cli):
    out = tmp_path / "t.geojson"
    r = cli("targets", "place", world / "city.glb", world / "roads.geojson", "-o", out,
            "--at", "508.7,-233.2", "--random", "roads", "--count", "3", "--appear-s", "20",
            "--appear-every-s", "15", "--threat", "150,0.2")
    assert r.returncode == 0, r.stderr
    from counter_cli.targets.targetfile import read_targets

    ts, header = read_targets(out)
    assert ts.appear_s.tolist() == [20.0, 20.0, 35.0, 50.0]
    assert ts.lethal_radius_m.tolist() == [150.0] * 4
    assert ts.kill_probability_per_s.tolist() == [0.2] * 4
    assert header["params"]["placements"][1]["appear_every_s"] == 15.0
    # without the options the file has none of the keys
    plain = json.loads((world / "targets.geojson").read_text())
    assert not {"appear_s", "lethal_radius_m", "kill_probability_per_s"} & set(
        plain["features"][0]["properties"])
    for bad, message in ((["--threat", "150"], "--threat"),
                         (["--threat", "150,2"], "kill_probability_per_s"),
                         (["--appear-s", "-3"], "appear_s"),
                         (["--appear-every-s", "3"], "--appear-every-s needs --random")):
        r = cli("targets", "place", world / "city.glb", world / "roads.geojson", "-o",
                tmp_path / "bad.geojson", "--at", "508.7,-233.2", *bad)
        assert r.returncode == 2, bad
        assert len(r.stderr.strip().splitlines()) == 1 and message in r.stderr, r.stderr


def test_list_files_carry_appearance_and_threats_and_targets_list_shows_them(world, tmp_path,
                                                                             cli):
    csv = tmp_path / "list.csv"
    csv.write_text("x,y,type,appear_s,lethal_radius_m,kill_probability_per_s\n"
                   "508.7,-233.2,tank,45,,\n508.7,-233.2,tank,,120,0.25\n")
    toml = tmp_path / "list.toml"
    toml.write_text('[[target]]\nx = 508.7\ny = -233.2\nappear_s = 10.0\n'
                    'lethal_radius_m = 90.0\nkill_probability_per_s = 1.0\n')
    from counter_cli.targets.targetfile import read_targets

    for lst, want in ((csv, [(45.0, 0.0, 0.0), (0.0, 120.0, 0.25)]),
                      (toml, [(10.0, 90.0, 1.0)])):
        out = tmp_path / f"{lst.suffix[1:]}.geojson"
        r = cli("targets", "place", world / "city.glb", world / "roads.geojson", "-o", out,
                "--list", lst)
        assert r.returncode == 0, r.stderr
        ts, _ = read_targets(out)
        got = list(zip(ts.appear_s.tolist(), ts.lethal_radius_m.tolist(),
                       ts.kill_probability_per_s.tolist(), strict=True))
        assert got == want
    r = cli("targets", "list", tmp_path / "csv.geojson")
    assert "appears s" in r.stdout and "120, 0.25" in r.stdout
    assert "appears s" not in cli("targets", "list", world / "targets.geojson").stdout
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,lethal_radius_m\n508.7,-233.2,120\n")
    r = cli("targets", "place", world / "city.glb", world / "roads.geojson", "-o",
            tmp_path / "bad.geojson", "--list", bad)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert str(bad) in r.stderr and "needs both" in r.stderr


@pytest.mark.parametrize("mission_kind", ["counter", "wide_area_search"])
def test_the_core_with_threats_gives_the_python_run(world, tmp_path, mission_kind):
    """The compiled core stops after the dynamics of each step with a vehicle inside a live
    threat (Python draws the kills): the run is the one of every step in Python, bit for bit,
    kills and (wide-area search) the removal included; and the core takes the other steps."""
    from counter_cli.mission import core as cq
    from counter_cli.mission.stage import prepare
    from tests.mission.test_compiled_step import same_run
    from tests.mission.test_loop import mission

    if mission_kind == "counter":
        w = _world_with(tmp_path, world, lethal_radius_m=400.0, kill_probability_per_s=0.02)
        m, seed, seconds, kinds = mission(tmp_path, mavs=2), 1, 120.0, {"destroyed"}
    else:
        w = _world_with(tmp_path, world, lethal_radius_m=160.0, kill_probability_per_s=0.01)
        m, seed, seconds, kinds = wide_area_mission(tmp_path), 2, 260.0, {"threat_removed"}
    runs, taken = [], [0]
    for core in (True, False):
        loop = prepare(m, w / "city.glb", w / "roads.geojson", None, w / "targets.geojson",
                       seed, seconds)
        assert loop._core is not None
        if core:
            call = loop._core.call

            def counted(*args, _call=call, _loop=loop):
                ret = _call(*args)
                taken[0] += int(_loop._core.io[cq.IO_STEPS])
                return ret
            loop._core.call = counted
        else:
            loop._core = None
        loop.run()
        runs.append(loop)
    assert kinds <= {e["type"] for e in runs[0].events}
    assert taken[0] > 0.3 * len(runs[0].log)
    same_run(*runs)


def test_numpy_sensing_hides_a_pop_up_target_as_the_compiled_sensing_does(world, tmp_path):
    """Before its appearance a target is hidden from both sensing paths alike: the run of the
    numpy sensing (any footprint) is the compiled sensing's, bit for bit."""
    from counter_cli.mission.stage import prepare
    from tests.mission.test_compiled_step import same_run
    from tests.mission.test_loop import mission

    w = _world_with(tmp_path, world, appear_s=APPEAR_S)
    m = mission(tmp_path)
    runs = []
    for numpy_sense in (False, True):
        loop = prepare(m, w / "city.glb", w / "roads.geojson", None, w / "targets.geojson", 1,
                       150.0)
        assert loop._sensing is not None
        if numpy_sense:
            loop._sensing.step = lambda y, f, b: -1  # every step takes the numpy path
        loop.run()
        runs.append(loop)
    assert {"target_appeared", "designated", "look"} <= {e["type"] for e in runs[0].events}
    same_run(*runs)


def test_a_parked_vehicle_in_a_mission_loop_dies_at_the_stated_rate(world, tmp_path):
    """The loop's own threat stage over 300 seeds: the SUAV held still 50 m (slant) from a
    threat of 80 m and p = 0.5 per s is destroyed by t with probability 1 - (1 - p)^t (the
    `destroyed` event at that step, naming the threat); the MAVs stowed aboard go with it."""
    from counter_cli.mission.stage import prepare
    from tests.mission.test_loop import mission

    p = 0.5
    w = _world_with(tmp_path, world, lethal_radius_m=80.0, kill_probability_per_s=p)
    loop = prepare(mission(tmp_path), w / "city.glb", w / "roads.geojson", None,
                   w / "targets.geojson", 1, 30.0)
    suav = loop.agents[0]
    here = np.array([TARGET["x"] + 30.0, TARGET["y"], 40.0])
    death = []
    for seed in range(300):
        loop.phase[suav.row] = rf.PHASES.index("flying")  # (alive again for this trial)
        loop.sim.y[suav.row, :3] = here
        loop._seed, loop._threat_rng = seed, None
        loop.events.clear()
        t = math.inf
        for k in range(1, 101):
            loop.t = round(0.1 * k, 9)
            loop._threat_step()
            if loop.phase[suav.row] != rf.PHASES.index("flying"):
                e = next(e for e in loop.events if e.get("vehicle") == suav.id)
                assert (e["type"], e["cause"], e["threat"]) == ("destroyed", "threat", "T01")
                assert e["t_s"] == loop.t
                t = loop.t
                break
        death.append(t)
    death_s = np.array(death)
    for t in (0.5, 1.0, 2.0):
        want = 1.0 - (1.0 - p) ** t
        sd = math.sqrt(want * (1.0 - want) / len(death_s))
        assert abs(float(np.mean(death_s <= t + 1e-9)) - want) < 4.0 * sd, t
    assert all(loop.phase[a.row] == rf.PHASES.index("crashed") for a in loop.agents[1:])


def test_mission_run_prints_the_threats_line(world, tmp_path, cli):
    from tests.mission.test_loop import mission

    w = _world_with(tmp_path, world, lethal_radius_m=5.0, kill_probability_per_s=1.0)
    r = cli("mission", "run", mission(tmp_path), "--city", w / "city.glb", "--roads",
            w / "roads.geojson", "--targets", w / "targets.geojson", "-o", tmp_path / "run",
            "--duration", "5", "--no-recording")
    assert r.returncode == 0, r.stderr
    assert "threats 1: 0 vehicles destroyed, 0 removed by attacks" in r.stdout + r.stderr
    r = cli("mission", "run", mission(tmp_path), "--city", world / "city.glb", "--roads",
            world / "roads.geojson", "--targets", world / "targets.geojson", "-o",
            tmp_path / "plain", "--duration", "5", "--no-recording")
    assert r.returncode == 0 and "threats" not in r.stdout + r.stderr
