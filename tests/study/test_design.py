"""Study files, dotted paths, cells and seeds (no runs flown)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from counter_cli.artifacts import load_toml
from counter_cli.errors import InputError
from counter_cli.mission import paths as P
from counter_cli.study import design as D
from counter_cli.study import tomlw
from counter_cli.study.studyfile import load_study
from tests.study.conftest import COUNTER, write_study


def test_paths_set_vehicle_by_type_tables_by_key_lists_by_number():
    doc = load_toml(COUNTER)
    out = P.set_paths(doc, {"vehicle.mav.count": 2, "wind.speed_m_s": 8.0,
                            "comms.links.ground-suav.range_m": 5.0, "recovery.radius_m": 9.0})
    assert P.get_path(out, "vehicle.mav.count") == 2
    assert P.get_path(out, "vehicle.suav.count") == 1
    assert out["wind"]["speed_m_s"] == 8.0 and out["recovery"] == {"radius_m": 9.0}
    assert out["comms"]["links"]["ground-suav"]["range_m"] == 5.0
    assert doc["vehicle"][1]["count"] == 4  # the base is not touched
    lst = {"placements": [{"count": 1}, {"count": 2}]}
    assert P.set_paths(lst, {"placements.2.count": 7})["placements"][1]["count"] == 7
    with pytest.raises(P.PathError, match="no entry of type 'uav'"):
        P.set_paths(doc, {"vehicle.uav.count": 2})
    with pytest.raises(P.PathError, match="not a number from 1 to 2"):
        P.set_paths(lst, {"placements.3.count": 1})
    assert P.flatten({"vehicle": {"mav": {"count": [1]}}, "a.b": 2}) == {
        "vehicle.mav.count": [1], "a.b": 2}


def test_cell_missions_written_as_toml_read_back_equal():
    doc = load_toml(COUNTER)
    doc["identification"]["confusion"] = [[1.0, 0.0], [0.25, 0.75]]
    text = tomlw.dumps(doc)
    assert tomllib.loads(text) == doc
    assert text.startswith('format = "counter.mission"\nschema_version = 1\n')
    assert tomlw.dumps(tomllib.loads(text)) == text


def test_factorial_cells_last_factor_fastest_and_seeds_by_cell_and_replicate(tmp_path, world):
    s = load_study(write_study(tmp_path / "s.toml", world, replicates=3))
    cells = D.cells_of(s)
    assert [c.levels for c in cells] == [
        {"vehicle.mav.count": 1, "wind.speed_m_s": 0.0},
        {"vehicle.mav.count": 1, "wind.speed_m_s": 8.0},
        {"vehicle.mav.count": 2, "wind.speed_m_s": 0.0},
        {"vehicle.mav.count": 2, "wind.speed_m_s": 8.0}]
    seeds = {(c.index, r): D.run_seed(s, c, r) for c in cells for r in range(3)}
    assert len(set(seeds.values())) == 12
    # The seed is the SeedSequence spawn tree's node (cell's level indices, replicate).
    node = np.random.SeedSequence(11).spawn(2)[1].spawn(1)[0].spawn(3)[2]
    assert seeds[(2, 2)] == int(node.generate_state(1, np.uint64)[0] >> np.uint64(1))
    # Adding a level at the end of a factor keeps every other run's seed.
    more = load_study(write_study(tmp_path / "more.toml", world, replicates=3, factors={
        "vehicle.mav.count": [1, 2], "wind.speed_m_s": [0.0, 8.0, 12.0]}))
    by_levels = {tuple(c.levels.values()): c for c in D.cells_of(more)}
    for c in cells:
        for r in range(3):
            assert D.run_seed(more, by_levels[tuple(c.levels.values())], r) == seeds[(c.index, r)]


def test_multiuav2_seeds_are_scenario_times_20000_plus_run(tmp_path, world):
    s = load_study(write_study(tmp_path / "s.toml", world, extra='seeding = "multiuav2"'))
    cells = D.cells_of(s)
    assert [D.run_seed(s, c, r) for c in cells for r in range(2)] == [
        20001, 20002, 40001, 40002, 60001, 60002, 80001, 80002]


def test_explicit_cells_and_the_study_file_shape(tmp_path, world):
    p = write_study(tmp_path / "s.toml", world, factors={})
    p.write_text(p.read_text() + '\n[design]\nkind = "cells"\ncells = [\n'
                 '  { "vehicle.mav.count" = 1, assignment = "optimal" },\n'
                 '  { "vehicle.mav.count" = 4, assignment = "auction" },\n]\n')
    s = load_study(p)
    assert [c.levels for c in D.cells_of(s)] == [
        {"vehicle.mav.count": 1, "assignment": "optimal"},
        {"vehicle.mav.count": 4, "assignment": "auction"}]
    assert [c.key for c in D.cells_of(s)] == [(0,), (1,)]
    bad = tmp_path / "bad.toml"
    bad.write_text(p.read_text().replace("replicates = 2", "replicates = 2\ncolour = 1"))
    with pytest.raises(InputError, match="unknown key 'colour'"):
        load_study(bad)


def test_the_shipped_study_plans_480_runs_of_the_demo_team():
    """pipelines/study.toml (flown in docs/studies.md): 4 MAV counts x 4 winds x 30."""
    from counter_cli.study.stage import _world_refs, plan_cells
    from tests.study.conftest import ROOT

    s = load_study(ROOT / "pipelines/study.toml")
    cells = plan_cells(s, _world_refs(s, {}))
    assert len(cells) == 16 and s.replicates == 30 and s.ambient_wind
    assert {c.cell.levels["vehicle.mav.count"] for c in cells} == {1, 2, 4, 6}
    assert {c.cell.levels["wind.speed_m_s"] for c in cells} == {0.0, 4.0, 8.0, 12.0}
    six = next(c for c in cells if c.cell.levels == {"vehicle.mav.count": 6,
                                                     "wind.speed_m_s": 12.0})
    assert P.get_path(six.doc, "vehicle.suav.stowed_count") == 6
    assert six.doc["wind"]["profile"] == "uniform" and six.doc["wind"]["speed_m_s"] == 12.0
    assert s.world["city"] == "@city.output"


def test_cell_intervals_are_students_t_intervals_of_the_mean():
    from scipy import stats

    from counter_cli.study import tables as T

    values = np.array([0.5, 0.75, np.nan, 1.0, 0.25, 0.5])
    n, mean, std, lo, hi = T.interval(values)
    v = values[np.isfinite(values)]
    assert n == 5 and mean == v.mean() and std == v.std(ddof=1)
    want = stats.t.interval(0.95, n - 1, loc=v.mean(), scale=stats.sem(v))
    assert np.allclose((lo, hi), want, rtol=1e-12, atol=0)
    assert T.interval(np.array([0.5]))[:2] == (1, 0.5)
    assert all(np.isnan(x) for x in T.interval(np.array([0.5]))[2:])
    assert T.interval(np.array([np.nan]))[0] == 0
