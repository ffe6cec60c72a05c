"""Pipeline variables: [vars] defaults, ${name} substitution, counter run --set."""

from __future__ import annotations

import json

import pytest

from counter_cli.city.glb import read_city_header
from counter_cli.errors import ParameterError, PipelineError
from counter_cli.pipeline import load_pipeline, parse_set
from tests.conftest import REFERENCE, ROOT, require_reference

PIPE = """schema_version = 1
name = "vars"
root = "{root}"

[vars]
source = "assets/city/osm/ostankino.osm.gz"
bbox = "37.600,55.815,37.616,55.824"
crs = ""
storey = 3.0

[[stage]]
name = "city"
command = "city import"
inputs = {{ source = "${{source}}" }}
params = {{ bbox = "${{bbox}}", crs = "${{crs}}", storey_m = "${{storey}}" }}
outputs = {{ output = "city.glb" }}

[[stage]]
name = "roads"
command = "roads group"
inputs = {{ city = "@city.output" }}
outputs = {{ output = "roads-${{storey}}.geojson" }}
"""


@pytest.fixture
def pipe(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(PIPE.format(root=ROOT))
    return p


def test_parse_set_types():
    assert parse_set(["a=3", "b=1.5", "c=37.6,55.8", "d=[1, 2]", "e=", "f=x.osm"]) == {
        "a": 3, "b": 1.5, "c": "37.6,55.8", "d": [1, 2], "e": "", "f": "x.osm"}
    with pytest.raises(ParameterError):
        parse_set(["novalue"])


def test_defaults_substitute_with_types(pipe):
    p = load_pipeline(pipe)
    city = p.stages["city"]
    assert city.params == {"bbox": "37.600,55.815,37.616,55.824", "storey_m": 3.0}  # crs dropped
    assert city.inputs[0].path == "assets/city/osm/ostankino.osm.gz"
    assert p.stages["roads"].outputs["output"] == "roads-3.0.geojson"


def test_set_overrides_a_default(pipe):
    p = load_pipeline(pipe, {"storey": 4.0, "bbox": "37.605,55.815,37.615,55.822"})
    assert p.stages["city"].params["storey_m"] == 4.0
    assert p.stages["city"].params["bbox"] == "37.605,55.815,37.615,55.822"


def test_unknown_set_and_unknown_reference(pipe, tmp_path):
    with pytest.raises(PipelineError, match="no variable 'colour'"):
        load_pipeline(pipe, {"colour": "red"})
    bad = tmp_path / "bad.toml"
    bad.write_text(PIPE.format(root=ROOT).replace("${{bbox}}".format(), "${box}"))
    with pytest.raises(PipelineError, match=r"unknown variable '\$\{box\}'"):
        load_pipeline(bad)


def test_run_with_set(cli, pipe, tmp_path):
    out = tmp_path / "out"
    r = cli("run", pipe, "--out", out, "--set", "bbox=37.605,55.815,37.615,55.822",
            "--set", "storey=4")
    assert r.returncode == 0, r.stderr
    params = read_city_header(out / "city.glb")["params"]
    assert params["bbox_deg"] == [37.605, 55.815, 37.615, 55.822] and params["storey_m"] == 4.0
    assert (out / "roads-4.geojson").exists()
    # The same --set again: up to date; a changed one makes the city stage stale.
    r = cli("run", pipe, "--out", out, "--json", "--set", "bbox=37.605,55.815,37.615,55.822",
            "--set", "storey=4")
    assert [s["status"] for s in json.loads(r.stdout)] == ["up to date", "up to date"]
    r = cli("run", pipe, "--out", out, "--json", "--dry-run", "--set", "storey=5")
    assert json.loads(r.stdout)[0]["reason"] == "params changed"


def test_bad_set_is_one_line(cli, pipe, tmp_path):
    r = cli("run", pipe, "--out", tmp_path / "o", "--set", "colour=red")
    assert r.returncode == 2
    line, = r.stderr.strip().splitlines()
    assert str(pipe) in line and "colour" in line


def test_real_city_pipeline_loads_and_takes_a_gis_source(cli, tmp_path):
    p = load_pipeline(ROOT / "pipelines" / "real_city.toml")
    assert p.order == ("city", "roads", "targets", "mission", "render")
    assert p.stages["targets"].params["placements"] == [
        {"mode": "roads", "count": 8, "type": "random"}]
    # the MAVs see through the real buildings' line of sight, not the paper's road rule
    assert p.stages["mission"].params["overrides"] == {
        "vehicle.mav.visibility": "line-of-sight"}
    slc = require_reference(REFERENCE / "cities/salt_lake_city_downtown_shp/slc_cut.shp")
    out = tmp_path / "slc"
    r = cli("run", ROOT / "pipelines" / "real_city.toml", "--out", out, "--only", "city",
            "--set", f"source={slc}", "--set", "crs=EPSG:26912",
            "--set", "height_attr=MEANHEIGHT", "--set", "bbox=")
    assert r.returncode == 0, r.stderr
    params = read_city_header(out / "city.glb")["params"]
    assert params["crs"] == "EPSG:26912" and params["counts"]["buildings"] == 165


@pytest.mark.slow
def test_the_demo_team_identifies_most_targets_on_a_real_city(cli, tmp_path):
    """Issue #19's bar on the bundled Ostankino district (the pipeline's default source):
    at least 60 % of 8 random on-road targets identified in 600 s over three seeds, with the
    pipeline's line of sight; the same targets under the paper's same-road rule as well
    (visibility "both") fare worse, which is why the pipeline sets it."""
    fractions: dict[str, list[float]] = {"line-of-sight": [], "both": []}
    for seed in (1, 2, 3):
        for vis in fractions:
            out = tmp_path / f"{vis}-{seed}"
            r = cli("run", ROOT / "pipelines" / "real_city.toml", "--out", out,
                    "--set", f"targets_seed={seed}", "--set", f"seed={seed}",
                    "--set", f"visibility={vis}")
            assert r.returncode == 0, r.stderr
            s = json.loads((out / "run/summary.json").read_text())
            assert s["targets"] == 8
            fractions[vis].append(s["fraction_identified"])
    assert sum(fractions["line-of-sight"]) / 3 >= 0.6, fractions
    assert sum(fractions["both"]) < sum(fractions["line-of-sight"]), fractions
