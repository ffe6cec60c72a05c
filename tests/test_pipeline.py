"""Pipelines: parsing, validation, staleness, dry runs, failures (with toy commands)."""

from __future__ import annotations

import json
import textwrap

import pytest

from counter_cli import pipeline as pl
from counter_cli import stages
from counter_cli.errors import PipelineError
from tests import pipeline_toys


@pytest.fixture(autouse=True)
def toy_commands(monkeypatch):
    cmds = {
        "toy upper": stages.StageCommand("toy upper", "tests.pipeline_toys:upper",
                                         ("source",), ("output",)),
        "toy join": stages.StageCommand("toy join", "tests.pipeline_toys:join",
                                        ("a", "b"), ("output",)),
    }
    monkeypatch.setattr(pl, "COMMANDS", cmds)
    pipeline_toys.CALLS.clear()


def write_pipeline(tmp_path, body: str):
    (tmp_path / "data").mkdir(exist_ok=True)
    (tmp_path / "data" / "a.txt").write_text("alpha")
    (tmp_path / "data" / "b.txt").write_text("beta")
    p = tmp_path / "p.toml"
    p.write_text(textwrap.dedent(body))
    return p


CHAIN = """
    schema_version = 1
    name = "chain"

    [[stage]]
    name = "ua"
    command = "toy upper"
    inputs = { source = "data/a.txt" }
    params = { suffix = "!" }
    outputs = { output = "ua.txt" }

    [[stage]]
    name = "both"
    command = "toy join"
    inputs = { a = "@ua.output", b = "@ub.output" }
    outputs = { output = "both.txt" }

    [[stage]]
    name = "ub"
    command = "toy upper"
    inputs = { source = "data/b.txt" }
    outputs = { output = "ub.txt" }
"""


def statuses(reports):
    return {r.name: r.status for r in reports}


def test_runs_in_dependency_order_then_everything_is_up_to_date(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    out = tmp_path / "out"
    reports = pl.run_pipeline(p, out)
    assert [r.name for r in reports] == ["ua", "ub", "both"]
    assert statuses(reports) == {"ua": "ran", "ub": "ran", "both": "ran"}
    assert (out / "both.txt").read_text() == "ALPHA!+BETA"
    mtimes = {f.name: f.stat().st_mtime_ns for f in out.iterdir()}
    pipeline_toys.CALLS.clear()
    again = pl.run_pipeline(p, out)
    assert set(statuses(again).values()) == {"up to date"}
    assert pipeline_toys.CALLS == []
    assert {f.name: f.stat().st_mtime_ns for f in out.iterdir()} == mtimes


def test_param_change_reruns_only_affected_stages(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    out = tmp_path / "out"
    pl.run_pipeline(p, out)
    p.write_text(p.read_text().replace('suffix = "!"', 'suffix = "?"'))
    reports = pl.run_pipeline(p, out)
    assert statuses(reports) == {"ua": "ran", "ub": "up to date", "both": "ran"}
    assert {r.name: r.reason for r in reports}["ua"] == "params changed"
    assert (out / "both.txt").read_text() == "ALPHA?+BETA"


def test_identical_upstream_bytes_do_not_rerun_downstream(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    out = tmp_path / "out"
    pl.run_pipeline(p, out)
    (tmp_path / "data" / "b.txt").write_text("BETA")  # upper-cases to the same bytes
    reports = pl.run_pipeline(p, out)
    assert statuses(reports) == {"ua": "up to date", "ub": "ran", "both": "up to date"}


def test_modified_or_missing_output_reruns_its_stage(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    out = tmp_path / "out"
    pl.run_pipeline(p, out)
    (out / "ub.txt").write_text("tampered")
    (out / "both.txt").unlink()
    reports = {r.name: r for r in pl.run_pipeline(p, out)}
    assert reports["ub"].status == "ran" and "modified" in reports["ub"].reason
    assert reports["both"].status == "ran" and "missing" in reports["both"].reason


def test_dry_run_says_why_and_writes_nothing(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    out = tmp_path / "out"
    reports = pl.run_pipeline(p, out, dry_run=True)
    assert set(statuses(reports).values()) == {"would run"}
    assert {r.name: r.reason for r in reports}["both"].startswith("after upstream")
    assert not out.exists()
    pl.run_pipeline(p, out)
    (tmp_path / "data" / "a.txt").write_text("changed")
    reports = pl.run_pipeline(p, out, dry_run=True)
    assert statuses(reports) == {"ua": "would run", "ub": "up to date", "both": "would run"}
    assert reports[0].reason == "input 'source' changed"


def test_force_and_only(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    out = tmp_path / "out"
    pl.run_pipeline(p, out)
    assert statuses(pl.run_pipeline(p, out, force=True)) == dict.fromkeys(
        ("ua", "ub", "both"), "ran")
    only = pl.run_pipeline(p, out, only="ub", force=True)
    assert [r.name for r in only] == ["ub"]
    with pytest.raises(PipelineError, match="no stage 'nope'"):
        pl.run_pipeline(p, out, only="nope")


def test_only_with_missing_upstream_output_is_a_clear_error(tmp_path):
    p = write_pipeline(tmp_path, CHAIN)
    with pytest.raises(PipelineError, match="run stage 'ua' first"):
        pl.run_pipeline(p, tmp_path / "out", only="both")


def test_failed_stage_stops_chain_and_keeps_earlier_outputs(tmp_path):
    p = write_pipeline(tmp_path, CHAIN.replace(
        'outputs = { output = "both.txt" }',
        'params = { fail = true }\n    outputs = { output = "both.txt" }'))
    out = tmp_path / "out"
    with pytest.raises(PipelineError, match="stage 'both' failed: .*refusing on purpose") as err:
        pl.run_pipeline(p, out)
    assert statuses(err.value.__cause__.reports) == {"ua": "ran", "ub": "ran", "both": "failed"}
    assert sorted(f.name for f in out.iterdir()) == ["counter.lock.json", "ua.txt", "ub.txt"]
    lock = json.loads((out / "counter.lock.json").read_text())
    assert set(lock["stages"]) == {"ua", "ub"}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s.replace('"@ub.output"', '"@ghost.output"'), "unknown stage 'ghost'"),
        (lambda s: s.replace('"toy join"', '"toy frobnicate"'), "unknown command"),
        (lambda s: s.replace("schema_version = 1", "schema_version = 9"), "version 9"),
        (lambda s: s.replace('suffix = "!"', 'colour = "red"'), "no param.*colour"),
        (lambda s: s.replace('source = "data/b.txt"', 'src = "data/b.txt"'), "no input.*src"),
        (lambda s: s.replace('"ub.txt"', '"ua.txt"'), "also written by"),
        (lambda s: s.replace('"ub.txt"', '"../escape.txt"'), "relative path inside"),
        (lambda s: s + "\nbogus = 1\n", "unknown key"),
        (lambda s: s.replace('name = "ub"', 'name = "ua"'), "duplicate stage"),
        (lambda s: s.replace('source = "data/b.txt"', 'source = "@both.output"'), "cycle"),
    ],
)
def test_malformed_pipelines_are_refused_naming_the_file(tmp_path, edit, message):
    p = write_pipeline(tmp_path, edit(CHAIN))
    with pytest.raises(PipelineError, match=message) as err:
        pl.run_pipeline(p, tmp_path / "out")
    assert str(err.value).startswith(str(p))
    assert not (tmp_path / "out").exists()


def test_not_toml_is_refused(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text("[[stage]\nname=")
    with pytest.raises(Exception, match="not valid TOML"):
        pl.load_pipeline(p)


def test_mission_stage_is_stale_when_a_file_its_mission_names_changes(tmp_path, monkeypatch):
    """A mission's airframes, their aero tables and its sensors are read through the mission
    file: editing any of them makes the stage stale, naming the file's role."""
    import shutil

    from tests.conftest import ROOT

    monkeypatch.setattr(pl, "COMMANDS", {"mission run": stages.COMMANDS["mission run"]})
    for sub in ("missions", "vehicles", "sensors"):
        shutil.copytree(ROOT / "assets" / sub, tmp_path / "assets" / sub)
    for name in ("city.glb", "roads.geojson", "targets.geojson"):
        (tmp_path / name).write_text(name)  # only hashed here, never read
    p = write_pipeline(tmp_path, """
        schema_version = 1
        name = "m"

        [[stage]]
        name = "run"
        command = "mission run"
        outputs = { output = "run" }
        [stage.inputs]
        mission = "assets/missions/counter.toml"
        city = "city.glb"
        roads = "roads.geojson"
        targets = "targets.geojson"
    """)
    pipeline = pl.load_pipeline(p)
    stage = pipeline.stages["run"]
    runner = pl._Runner(pipeline, tmp_path / "out")
    before = runner.fingerprint(stage)
    assert {"mission:suav.airframe", "mission:suav.aero", "mission:suav.sensor",
            "mission:mav.airframe", "mission:mav.aero", "mission:mav.sensor"} <= set(
        before["inputs"])
    (tmp_path / "out" / "run").mkdir(parents=True)
    entry = {**before, "outputs": {"output": pl.sha256_path(tmp_path / "out" / "run")}}
    assert runner.stale_reason(stage, entry) is None
    for rel, role in (("vehicles/mav_aero.toml", "mission:mav.aero"),
                      ("sensors/suav_gimbal.toml", "mission:suav.sensor"),
                      ("vehicles/suav.toml", "mission:suav.airframe")):
        f = tmp_path / "assets" / rel
        f.write_text(f.read_text() + "\n# edited\n")
        assert runner.stale_reason(stage, entry) == f"input '{role}' changed"
        entry = {**runner.fingerprint(stage), "outputs": entry["outputs"]}
    # A mission that no longer loads: stale (running it reports the error), not a crash here.
    m = tmp_path / "assets" / "missions" / "counter.toml"
    m.write_text(m.read_text().replace('airframe = "../vehicles/mav.toml"',
                                       'airframe = "../vehicles/gone.toml"'))
    assert runner.stale_reason(stage, entry) == "input 'mission' changed"
    assert runner.fingerprint(stage)["inputs"]["references"].startswith("unreadable: ")
