"""The editor's HTTP API through the real server (urllib, no browser): what it reads, what it
writes (the same bytes as the CLI), and what it refuses (token, host, size, shape, paths,
files changed on disk)."""

from __future__ import annotations

import http.client
import json
import shutil
import urllib.request

import numpy as np
import pytest
import shapely

from counter_cli.artifacts import sha256_file
from counter_cli.city.glb import read_city_glb
from counter_cli.edit.server import MAX_BODY_BYTES
from counter_cli.roads.geojson import read_roads
from counter_cli.roads.stage import edit_roads, edit_roads_many
from counter_cli.targets.targetfile import read_targets
from counter_cli.wind.grid import read_wind
from tests.conftest import ROOT
from tests.edit.conftest import WIND


def _roads(world):
    return {r.id: r for r in read_roads(world / "roads.geojson")[0]}


def _edits(world):
    """Four edits of every kind on the bundled city's demo grouping."""
    roads = _roads(world)
    r1, r2, r3 = roads["road-001"], roads["road-002"], roads["road-003"]
    return [
        {"op": "merge", "roads": ["road-001", "road-002"], "into": "road-001"},
        {"op": "split", "road": "road-001", "polygons": [r2.polygons[0]], "new_id": "road-900",
         "name": "Split Lane"},
        {"op": "assign", "road": "road-003", "polygons": [r1.polygons[0]]},
        {"op": "rename", "road": "road-003", "name": "Harbour Road"},
    ], (r1, r2, r3)


def test_scene_needs_the_token_and_sends_the_whole_plan(client, world):
    assert client.get("/api/scene", token=False)[0] == 403
    assert client.get("/api/scene", token="wrong")[0] == 403
    status, scene = client.get("/api/scene")
    assert status == 200
    city, _ = read_city_glb(world / "city.glb", meshes=False)
    assert len(scene["buildings"]) == len(city.buildings)
    assert len(scene["ground"]) == len(city.ground)
    b0 = city.buildings[0]
    assert scene["buildings"][0]["id"] == b0.id
    assert scene["buildings"][0]["height_m"] == pytest.approx(b0.roof_m - b0.base_m, abs=0.01)
    assert [r["id"] for r in scene["roads"]["roads"]] == list(_roads(world))
    targets, _ = read_targets(world / "targets.geojson")
    assert [t["id"] for t in scene["targets"]] == list(targets.ids)
    assert {t["name"] for t in scene["types"]} >= {"truck", "tank"}


def test_page_needs_the_token_in_its_url_and_its_code_is_local(client):
    assert client.get("/", token=False)[0] == 403
    status, html = client.get(f"/?token={client.token}", token=False)
    assert status == 200 and b'src="editor.js"' in html
    for asset in ("/editor.js", "/editor.css"):
        status, body = client.get(asset, token=False)
        assert status == 200 and len(body) > 500
    for text in (html, client.get("/editor.js")[1], client.get("/editor.css")[1]):
        assert b"http://" not in text and b"https://" not in text  # nothing from elsewhere
    req = urllib.request.Request(client.base + "/editor.js")
    with urllib.request.urlopen(req) as res:
        assert "default-src 'none'" in res.headers["Content-Security-Policy"]


@pytest.mark.parametrize("path", [
    "/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/editor.js/../../session.py",
    "/static/../server.py", "/..%2fserver.py", "/api/../../roads.geojson", "/roads.geojson",
    "/city.glb", "//etc/passwd", "/api/scene/../../targets.geojson",
])
def test_no_path_reaches_a_file(client, path):
    status, body = client.get(path)
    assert status == 404
    assert body["error"].startswith("no such route: GET /")


@pytest.mark.parametrize("query", ["path=../roads.geojson", "file=/etc/passwd", "roads=x"])
def test_no_query_names_a_file(client, query, world):
    before = sha256_file(world / "roads.geojson")
    assert client.get(f"/api/scene?{query}")[0] == 400
    status, body = client.post(f"/api/save?{query}", {"edits": [], "targets": []})
    assert status == 400 and "unknown query parameter" in body["error"]
    assert sha256_file(world / "roads.geojson") == before
    assert not (world / "roads.rules.toml").exists()


def test_a_foreign_host_header_is_refused(client):
    status, body = client.get("/api/scene", headers={"Host": "attacker.example:80"})
    assert status == 403 and "not this machine" in body["error"]
    assert client.get("/api/scene", headers={"Host": "localhost"})[0] == 200


def test_bodies_are_size_limited_and_checked(client, world):
    # Refused on its Content-Length, before a byte of it is read.
    conn = http.client.HTTPConnection("127.0.0.1", int(client.base.rsplit(":", 1)[1]), timeout=30)
    conn.putrequest("POST", "/api/save")
    for k, v in (("X-Counter-Token", client.token), ("Content-Type", "application/json"),
                 ("Content-Length", str(MAX_BODY_BYTES + 1))):
        conn.putheader(k, v)
    conn.endheaders()
    res = conn.getresponse()
    assert res.status == 413 and "limit" in json.loads(res.read())["error"]
    conn.close()
    assert not (world / "roads.rules.toml").exists()
    status, _ = client.request("POST", "/api/roads", raw=b'{"edits": []}',
                               headers={"Content-Type": "text/plain"})
    assert status == 415
    status, body = client.request("POST", "/api/roads", raw=b"{not json",
                                  headers={"Content-Type": "application/json"})
    assert status == 400 and "not JSON" in body["error"]
    assert client.post("/api/roads", {"edits": [], "extra": 1})[1]["error"].startswith(
        "request: unknown key 'extra'")
    assert "finite number" in client.post("/api/check", {"x": "1", "y": 0, "edits": []})[1]["error"]
    status, body = client.post("/api/roads", {"edits": [{"op": "merge", "roads": "road-001"}]})
    assert status == 400 and "'roads' must be a non-empty list of ids" in body["error"]
    status, body = client.post("/api/roads", {"edits": [{"op": "rename", "road": "nope",
                                                          "name": "X"}]})
    assert status == 400 and "unknown road 'nope'" in body["error"]
    status, body = client.post("/api/save", {"edits": [{"op": "drop", "road": "road-001"}],
                                             "targets": None})
    assert status == 400 and "'op' one of" in body["error"]
    assert client.post("/api/roads", {"edits": []}, token=False)[0] == 403  # writes need it too


def test_road_state_applies_the_edits_like_the_library(client, world):
    edits, (r1, r2, r3) = _edits(world)
    status, state = client.post("/api/roads", {"edits": edits})
    assert status == 200
    roads = {r["id"]: r for r in state["roads"]}
    assert "road-002" not in roads
    assert roads["road-900"]["polygons"] == [r2.polygons[0]]
    assert r1.polygons[0] in roads["road-003"]["polygons"]
    assert roads["road-003"]["name"] == "Harbour Road"


def test_saved_roads_are_the_bytes_the_cli_writes(client, world, tmp_path_factory, cli):
    edits, _ = _edits(world)
    by_cli = tmp_path_factory.mktemp("cli")
    for name in ("city.glb", "roads.geojson"):
        shutil.copy2(world / name, by_cli / name)
    status, saved = client.post("/api/save", {"edits": edits, "targets": None})
    assert status == 200, saved
    roads = by_cli / "roads.geojson"
    m, s, a, r = edits
    assert cli("roads", "edit", roads, "merge", *m["roads"], "--into",
               m["into"]).returncode == 0
    assert cli("roads", "edit", roads, "split", s["road"], "--polygons",
               ",".join(s["polygons"]), "--new-id", s["new_id"], "--name",
               s["name"]).returncode == 0
    assert cli("roads", "edit", roads, "assign", a["road"], "--polygons",
               ",".join(a["polygons"])).returncode == 0
    assert cli("roads", "edit", roads, "rename", r["road"], r["name"]).returncode == 0
    assert (world / "roads.geojson").read_bytes() == roads.read_bytes()
    header = read_roads(world / "roads.geojson")[1]
    assert [e["op"] for e in header["params"]["edits"]] == ["merge", "split", "assign", "rename"]
    assert saved["written"] == [str(world / "roads.geojson"), str(world / "roads.rules.toml")]


def test_the_rules_file_reproduces_the_grouping(client, world, cli):
    edits, _ = _edits(world)
    status, saved = client.post("/api/save", {"edits": edits, "targets": None})
    assert status == 200 and saved["rules"]["reproduces"], saved
    rules = world / "roads.rules.toml"
    text = rules.read_text()
    assert text.startswith("# Road rules written by `counter edit`")
    assert "counter roads group city.glb --rules roads.rules.toml" in text
    out = world / "regrouped.geojson"
    res = cli("roads", "group", world / "city.glb", "-o", out, "--rules", rules)
    assert res.returncode == 0, res.stderr
    again = [(r.id, r.name, r.cls, r.polygons) for r in read_roads(out)[0]]
    edited = [(r.id, r.name, r.cls, r.polygons) for r in read_roads(world / "roads.geojson")[0]]
    assert again == edited


def test_edit_roads_many_equals_one_command_per_edit(world, tmp_path_factory):
    from counter_cli.edit.requests import edits as parse_edits

    edits = parse_edits(_edits(world)[0], "x")
    one = tmp_path_factory.mktemp("one")
    for name in ("city.glb", "roads.geojson"):
        shutil.copy2(world / name, one / name)
    edit_roads_many(roads=world / "roads.geojson", edits=edits)
    for e in edits:
        edit_roads(roads=one / "roads.geojson", edit=e)
    assert (world / "roads.geojson").read_bytes() == (one / "roads.geojson").read_bytes()


def test_check_refuses_what_targets_place_refuses(client, world, cli):
    city, _ = read_city_glb(world / "city.glb", meshes=False)
    b = city.buildings[5]
    x, y = shapely.get_coordinates(b.footprint.representative_point())[0]
    status, res = client.post("/api/check", {"x": x, "y": y, "edits": []})
    assert status == 200 and res == {
        "ok": False, "message": f"target at ({x:.1f}, {y:.1f}) is inside building {b.id}"}
    cli = cli("targets", "place", world / "city.glb", world / "roads.geojson", "-o",
              world / "t.geojson", "--at", f"{x},{y}")
    assert cli.returncode == 2 and f"is inside building {b.id}" in cli.stderr
    res = client.post("/api/check", {"x": 5000.0, "y": 0.0, "edits": []})[1]
    assert not res["ok"] and "is outside the city" in res["message"]


def test_snap_lands_on_the_centreline_with_its_heading(client, world):
    from counter_cli.targets.placement import road_centreline_of
    from counter_cli.targets.world import load_world

    w = load_world(world / "city.glb", world / "roads.geojson")
    r = w.roads.ids.index("road-005")
    line = road_centreline_of(w, r)
    mid = line[len(line) // 2] + np.array([1.5, 1.5])
    status, res = client.post("/api/snap", {"x": float(mid[0]), "y": float(mid[1]), "edits": []})
    assert status == 200 and res["ok"] and res["road"]["id"] == "road-005"
    assert shapely.LineString(line).distance(shapely.Point(res["x"], res["y"])) < 1e-6
    far = client.post("/api/snap", {"x": 5000.0, "y": 5000.0, "edits": []})[1]
    assert not far["ok"] and "no road within" in far["message"]


def test_saved_targets_are_what_targets_place_writes(client, world, cli):
    snap = client.post("/api/snap", {"x": -644.0, "y": -371.0, "edits": []})[1]
    targets = [
        {"type": "tank", "x": 10.0, "y": -2.0, "heading_deg": 45.0},
        {"type": "truck", "x": snap["x"], "y": snap["y"], "heading_deg": snap["heading_deg"],
         "road": snap["road"]},
    ]
    assert client.post("/api/check", {"x": 10.0, "y": -2.0, "edits": []})[1]["ok"]
    status, saved = client.post("/api/save", {"edits": [], "targets": targets})
    assert status == 200, saved
    ts, header = read_targets(world / "targets.geojson")
    assert ts.type_name == ("tank", "truck") and ts.placement == ("explicit", "road")
    assert ts.heading_deg[0] == 45.0 and ts.road[1] == snap["road"]["id"]
    by_cli = world / "by_cli.geojson"
    res = cli("targets", "place", world / "city.glb", world / "roads.geojson", "-o", by_cli,
              "--at", "10,-2", "--heading-deg", "45", "--type", "tank")
    assert res.returncode == 0
    assert read_targets(by_cli)[0].records()[0] == ts.records()[0]
    assert header["params"]["placements"][1]["mode"] == "road"
    assert cli("targets", "list", world / "targets.geojson").returncode == 0


def test_a_refused_target_saves_nothing(client, world):
    city, _ = read_city_glb(world / "city.glb", meshes=False)
    x, y = shapely.get_coordinates(city.buildings[0].footprint.representative_point())[0]
    before = {p.name: sha256_file(p) for p in world.iterdir()}
    edits, _ = _edits(world)
    status, body = client.post("/api/save", {"edits": edits, "targets": [
        {"type": "tank", "x": float(x), "y": float(y), "heading_deg": 0.0}]})
    assert status == 400 and f"is inside building {city.buildings[0].id}" in body["error"]
    assert {p.name: sha256_file(p) for p in world.iterdir()} == before


def test_a_file_changed_on_disk_is_not_overwritten(client, world):
    roads = world / "roads.geojson"
    doc = json.loads(roads.read_text())
    doc["features"][0]["properties"]["name"] = "Changed Elsewhere"
    roads.write_text(json.dumps(doc))
    changed = roads.read_bytes()
    edits, _ = _edits(world)
    status, body = client.post("/api/save", {"edits": edits, "targets": None})
    assert status == 409 and "changed on disk since the editor opened it" in body["error"]
    assert roads.read_bytes() == changed and not (world / "roads.rules.toml").exists()
    (world / "targets.geojson").unlink()
    status, body = client.post("/api/save", {"edits": [], "targets": []})
    assert status == 409 and "was deleted on disk" in body["error"]


def test_wind_layer_is_the_grid_speed_at_that_height(client):
    grid = read_wind(WIND)
    z = float(grid.z_m[3])
    status, layer = client.get(f"/api/wind?z_m={z}")
    assert status == 200 and (layer["nx"], layer["ny"]) == (len(grid.x_m), len(grid.y_m))
    speed = np.sqrt(grid.u[3] ** 2 + grid.v[3] ** 2 + grid.w[3] ** 2)
    values = np.array([np.nan if v is None else v for v in layer["speed_mps"]])
    values = values.reshape(layer["ny"], layer["nx"])
    fluid = grid.solid[3] == 0
    np.testing.assert_allclose(values[fluid], np.round(speed[fluid], 2), atol=1e-5)
    assert np.isnan(values[~fluid]).all()
    assert client.get("/api/wind?z_m=1e6")[0] == 400
    assert client.get("/api/wind?z_m=abc")[0] == 400


@pytest.mark.parametrize("token", [False, "wrong", "x" * 32])
def test_a_save_without_the_token_writes_nothing(client, world, token):
    before = {p.name: sha256_file(p) for p in world.iterdir()}
    edits, _ = _edits(world)
    status, body = client.post("/api/save", {"edits": edits, "targets": [
        {"type": "tank", "x": 10.0, "y": -2.0, "heading_deg": 45.0}]}, token=token)
    assert status == 403 and "session token" in body["error"]
    assert {p.name: sha256_file(p) for p in world.iterdir()} == before


def test_it_listens_on_loopback_only(server):
    import socket

    assert server.server_address[0] == "127.0.0.1"
    # Another address of this machine, when it has one, is not served. The address a UDP
    # socket would send from is one (connect() on UDP sends nothing).
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("192.0.2.1", 9))  # TEST-NET-1: any routable address does
        other = probe.getsockname()[0]
    except OSError:
        other = "127.0.0.1"
    finally:
        probe.close()
    if other.startswith("127."):
        pytest.skip("this machine has no non-loopback IPv4 address")
    with pytest.raises(OSError):
        socket.create_connection((other, server.port), timeout=5).close()


def test_saved_targets_fly_in_a_mission(client, world, counter, tmp_path):
    """`mission run` accepts the targets file the editor saves (explicit and road placements)."""
    snap = client.post("/api/snap", {"x": -644.0, "y": -371.0, "edits": []})[1]
    status, saved = client.post("/api/save", {"edits": [], "targets": [
        {"type": "tank", "x": 10.0, "y": -2.0, "heading_deg": 45.0},
        {"type": "truck", "x": snap["x"], "y": snap["y"], "heading_deg": snap["heading_deg"],
         "road": snap["road"]}]})
    assert status == 200, saved
    run = tmp_path / "run"
    r = counter("mission", "run", ROOT / "assets" / "missions" / "counter.toml", "--city",
                world / "city.glb", "--roads", world / "roads.geojson", "--targets",
                world / "targets.geojson", "--duration", "2", "--no-recording", "-o", run,
                "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["targets"] == 2


def test_a_body_without_a_length_and_too_many_edits_are_refused(client, world):
    conn = http.client.HTTPConnection("127.0.0.1", int(client.base.rsplit(":", 1)[1]), timeout=30)
    conn.putrequest("POST", "/api/save")
    for k, v in (("X-Counter-Token", client.token), ("Content-Type", "application/json"),
                 ("Transfer-Encoding", "chunked")):
        conn.putheader(k, v)
    conn.endheaders()
    conn.send(b"2\r\n{}\r\n0\r\n\r\n")
    res = conn.getresponse()
    assert res.status == 411 and "Content-Length" in json.loads(res.read())["error"]
    conn.close()
    rename = {"op": "rename", "road": "road-001", "name": "X"}
    status, body = client.post("/api/save", {"edits": [rename] * 10_001, "targets": None})
    assert status == 400 and body["error"] == "at most 10000 edits per session, found 10001"
    status, body = client.post("/api/save", {"edits": [], "targets": [
        {"type": "tank", "x": 0.0, "y": 0.0, "heading_deg": 0.0}] * 10_001})
    assert status == 400 and body["error"] == "at most 10000 targets, found 10001"
    assert not (world / "roads.rules.toml").exists()


def test_snap_takes_the_heading_of_the_centreline(client, world):
    """The snapped heading is the compass direction of the centreline segment at the point."""
    from counter_cli.targets.placement import road_centreline_of
    from counter_cli.targets.world import load_world

    w = load_world(world / "city.glb", world / "roads.geojson")
    for rid in ("road-003", "road-005", "road-010"):
        line = road_centreline_of(w, w.roads.ids.index(rid))
        on = shapely.LineString(line)
        # A point of the centreline inside this road's own pieces (not a crossing), moved 1 m.
        pts = [on.interpolate(f, normalized=True) for f in np.linspace(0.3, 0.7, 41)]
        mid = next(np.array(p.coords[0]) for p in pts
                   if w.road_ids_at(np.array([p.x]), np.array([p.y]))[0] == rid) + 0.7
        res = client.post("/api/snap", {"x": float(mid[0]), "y": float(mid[1]),
                                        "edits": []})[1]
        assert res["ok"] and res["road"]["id"] == rid, res
        seg = np.diff(line, axis=0)
        along = on.project(shapely.Point(res["x"], res["y"]))
        k = int(np.searchsorted(np.cumsum(np.hypot(*seg.T)), along))
        dx, dy = seg[min(k, len(seg) - 1)]
        heading = np.degrees(np.arctan2(dx, dy)) % 360.0
        assert res["heading_deg"] == pytest.approx(heading, abs=1e-6)


def test_pop_up_and_threat_properties_survive_a_save(client, world):
    """The page sends back a target's appear_s and threat keys as the file had them (it does
    not edit them): saved, they are in the targets file; out of range, nothing is saved."""
    targets = [{"type": "tank", "x": 10.0, "y": -2.0, "heading_deg": 45.0, "appear_s": 60.0,
                "lethal_radius_m": 150.0, "kill_probability_per_s": 0.1},
               {"type": "truck", "x": 12.0, "y": -2.0, "heading_deg": 0.0}]
    status, saved = client.post("/api/save", {"edits": [], "targets": targets})
    assert status == 200, saved
    ts, _ = read_targets(world / "targets.geojson")
    assert ts.appear_s.tolist() == [60.0, 0.0]
    assert ts.lethal_radius_m.tolist() == [150.0, 0.0]
    assert ts.kill_probability_per_s.tolist() == [0.1, 0.0]
    state = saved["state"]["targets"]  # what the page holds again: the keys to send back
    assert state[0]["appear_s"] == 60.0 and "appear_s" not in state[1]
    before = sha256_file(world / "targets.geojson")
    bad = [dict(targets[0], kill_probability_per_s=2.0)]
    status, body = client.post("/api/save", {"edits": [], "targets": bad})
    assert status == 400 and "kill_probability_per_s" in body["error"]
    assert sha256_file(world / "targets.geojson") == before
