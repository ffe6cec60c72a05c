"""``counter targets place`` and ``counter targets list``: in-process (``cli``); one test of
each through the installed entry point."""

from __future__ import annotations

import json
import re

import pytest

from counter_cli.targets import read_targets


def _place(cli, city_roads, *args, out="targets.geojson"):
    city, roads = city_roads
    return cli("targets", "place", city, roads, "-o", out, *args, cwd=city.parent)


def test_place_combines_every_option_group(counter, city_roads):
    """Through the installed entry point."""
    city, _ = city_roads
    lst = city.parent / "more.csv"
    lst.write_text("x,y,heading_deg,type\n75,40,45,decoy\n")
    r = _place(counter, city_roads,
               "--at", "70,0", "--at", "-70,-1", "--heading-deg", "10", "--heading-deg", "20",
               "--type", "tank",
               "--random", "normal", "--count", "3", "--mean", "70,-80", "--sigma", "5,5",
               "--rho", "0.2", "--list", lst, "--seed", "3")
    assert r.returncode == 0, r.stderr
    t, header = read_targets(city.parent / "targets.geojson")
    assert t.placement == ("list", "explicit", "explicit", "normal", "normal", "normal")
    assert t.heading_deg[:3].tolist() == [45.0, 10.0, 20.0]
    assert t.type_name == ("decoy",) + ("tank",) * 5  # one --type applies to all
    assert header["params"]["seed"] == 3
    assert "placed 6 targets" in r.stderr


def test_road_options_place_along_and_against(cli, city_roads):
    city, _ = city_roads
    r = _place(cli, city_roads, "--road", "Bend Lane", "--along-m", "100",
               "--road", "road-001", "--along-m", "30", "--against", "--type", "SAM launcher")
    assert r.returncode == 0, r.stderr
    t, _ = read_targets(city.parent / "targets.geojson")
    assert t.pos_enu_m.tolist() == [[95.0, 50.0], [-70.0, 0.0]]
    assert t.heading_deg.tolist() == [0.0, 270.0]  # against: south-running leg faces north
    assert t.road == ("road-003", "road-001")
    assert t.type_name == ("SAM launcher",) * 2


@pytest.mark.parametrize("mode", ["area", "roads", "parking"])
def test_random_modes_from_the_command_line(cli, city_roads, mode):
    city, _ = city_roads
    r = _place(cli, city_roads, "--random", mode, "-n", "4", "--heading-deg", "90",
               "--seed", "1")
    assert r.returncode == 0, r.stderr
    t, _ = read_targets(city.parent / "targets.geojson")
    assert len(t) == 4 and t.placement == (mode,) * 4
    assert (t.heading_deg == 90.0).all()  # --heading-deg alone means a fixed heading
    if mode == "parking":
        assert t.road == ("road-004",) * 4


def test_seeded_runs_are_byte_identical(cli, city_roads):
    city, _ = city_roads
    args = ("--random", "roads", "-n", "5", "--heading", "normal", "--heading-deg", "0",
            "--heading-sigma-deg", "10", "--type", "random")
    for out, seed in (("a.geojson", "8"), ("b.geojson", "8"), ("c.geojson", "9")):
        assert _place(cli, city_roads, *args, "--seed", seed, out=out).returncode == 0
    a, b, c = ((city.parent / n).read_bytes() for n in ("a.geojson", "b.geojson", "c.geojson"))
    assert a == b and a != c


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--at", "40,-40"), r"city\.glb: target 1 \(placement 1\) at \(40\.0, -40\.0\) is "
                             r"inside building Building_0001"),
        (("--at", "70,0", "--at", "0,250"), r"city\.glb: target 2 \(placement 2\) at "
                                            r"\(0\.0, 250\.0\) is outside the city"),
    ],
)
def test_at_in_building_or_outside_exits_2(cli, city_roads, args, message):
    city, _ = city_roads
    r = _place(cli, city_roads, *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), r.stderr
    assert lines[0].startswith("counter: error: ")
    assert not (city.parent / "targets.geojson").exists()


@pytest.mark.parametrize("suffix", [".toml", ".csv"])
def test_list_target_in_building_exits_2_naming_the_list(cli, city_roads, suffix):
    city, _ = city_roads
    lst = city.parent / f"list{suffix}"
    lst.write_text("[[target]]\nx = 40.0\ny = 40.0\n[[target]]\nx = -30.0\ny = 30.0\n"
                   if suffix == ".toml" else "x,y\n40,40\n-30,30\n")
    r = _place(cli, city_roads, "--list", lst)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert f"list{suffix}: target 2" in lines[0]
    assert "at (-30.0, 30.0) is inside building Building_0002" in lines[0]
    assert not (city.parent / "targets.geojson").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "nothing to place"),
        (("--random", "everywhere"), "--random 'everywhere': choose one of"),
        (("--random", "area", "--types", "missing.toml"), "missing.toml: no such file"),
    ],
)
def test_bad_options_exit_2_with_one_line(cli, city_roads, args, message):
    city, _ = city_roads
    r = _place(cli, city_roads, *args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and message in r.stderr, r.stderr
    assert not (city.parent / "targets.geojson").exists()


@pytest.mark.parametrize("option", [("--threat", "150,0.2"), ("--appear-s", "30")])
def test_threat_and_appearance_options_are_not_silently_dropped_for_a_list(cli, city_roads,
                                                                          option):
    city, _ = city_roads
    lst = city.parent / "only_list.toml"
    lst.write_text("[[target]]\nx = 40.0\ny = -300.0\n")
    r = _place(cli, city_roads, "--list", lst, *option)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--appear-s/--threat apply to --at, --road and --random" \
        in lines[0], r.stderr
    assert not (city.parent / "targets.geojson").exists()


_NO_OPTIONS = dict(at=[], heading_deg=[], type_=[], road=[], along_m=[], against=False,
                   random=None, count=1, box=None, mean=None, sigma=None, rho=0.0, heading=None,
                   heading_sigma_deg=None)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"random": "normal"}, "needs --mean X,Y and --sigma SX,SY"),
        ({"at": ["1;2"]}, "--at '1;2': expected X,Y"),
        ({"at": ["1,inf"]}, "--at '1,inf': expected X,Y"),
        ({"road": ["road-001"]}, "give one --along-m per --road"),
        ({"against": True}, "--against needs --road"),
        ({"at": ["1,2", "3,4"], "heading_deg": [1.0, 2.0, 3.0]},
         "--heading-deg was given 3 times for 2 targets"),
        ({"at": ["1,2", "3,4"], "type_": ["tank", "decoy"], "random": "area"},
         "give --type once with --random"),
        ({"box": "0,0,1,1", "at": ["70,0"]}, "--box needs --random"),
        ({"random": "roads", "box": "0,0,1,1"}, "--box belongs to --random area"),
        ({"random": "area", "box": "0,0,1"}, "--box '0,0,1': expected XMIN,YMIN,XMAX,YMAX"),
        ({"random": "area", "mean": "1,2"}, "--mean and --sigma belong to --random normal"),
    ],
)
def test_option_combinations_that_make_no_sense_are_refused(options, message):
    from counter_cli.cli.targets import build_placements
    from counter_cli.errors import ParameterError

    with pytest.raises(ParameterError, match=re.escape(message)):
        build_placements(**{**_NO_OPTIONS, **options})


def test_options_become_placement_requests():
    from counter_cli.cli.targets import build_placements

    reqs = build_placements(**{**_NO_OPTIONS, "at": ["1,2", "-3,4.5"], "heading_deg": [30.0],
                               "road": ["Main Street"], "along_m": [12.0], "against": True,
                               "random": "normal", "count": 4, "mean": "0,-1",
                               "sigma": "5,6", "rho": 0.5, "heading": "normal",
                               "heading_sigma_deg": 3.0})
    assert reqs == [
        {"mode": "explicit", "x": 1.0, "y": 2.0, "heading_deg": 30.0},
        {"mode": "explicit", "x": -3.0, "y": 4.5, "heading_deg": 30.0},
        {"mode": "road", "road": "Main Street", "along_m": 12.0, "against": True},
        {"mode": "normal", "count": 4, "mean": [0.0, -1.0], "sigma": [5.0, 6.0], "rho": 0.5,
         "heading": "normal", "heading_deg": 30.0, "heading_sigma_deg": 3.0},
    ]


def test_list_prints_a_table_and_json(cli, counter, city_roads):
    """The table through the installed entry point."""
    city, _ = city_roads
    r = _place(cli, city_roads, "--at", "70,0", "--at", "75,40", "--type", "tank",
               "--type", "decoy", "--heading-deg", "90", "--heading-deg", "359.96")
    assert r.returncode == 0, r.stderr
    r = counter("targets", "list", "targets.geojson", cwd=city.parent)
    assert r.returncode == 0, r.stderr
    rows = [line for line in r.stdout.splitlines() if "T0" in line]
    assert len(rows) == 2
    assert all(w in rows[0] for w in ("T01", "tank", "70.00", "0.00", "90.0", "road-001", "8"))
    assert all(w in rows[1] for w in ("T02", "decoy (decoy)", "75.00", "40.00", " 0.0", "6"))
    assert "360.0" not in rows[1]
    assert "-" in rows[1].split("decoy")[-1]  # no road
    r = cli("targets", "list", "targets.geojson", "--json", cwd=city.parent)
    assert r.returncode == 0, r.stderr
    records = json.loads(r.stdout)
    assert [rec["id"] for rec in records] == ["T01", "T02"]
    assert records[1] == {
        "id": "T02", "x_m": 75.0, "y_m": 40.0, "heading_deg": 359.96, "type": "decoy",
        "type_number": 4, "length_m": 6.096, "width_m": 3.048, "value": 6.0,
        "is_target": False, "road": None, "placement": "explicit",
    }


def test_list_refuses_a_non_targets_file(cli, city_roads):
    city, roads = city_roads
    r = cli("targets", "list", roads, cwd=city.parent)
    assert r.returncode == 2
    assert "expected counter.targets version 1, found counter.roads version 1" in r.stderr


@pytest.mark.parametrize("command", ["place", "list"])
def test_help_ends_with_an_example(cli, command):
    r = cli("targets", command, "--help")
    assert r.returncode == 0
    assert f"Example: counter targets {command}" in " ".join(r.stdout.split())
