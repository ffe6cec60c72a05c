"""The Rerun recording of a run: ``recording.rrd`` in the run folder (rerun-sdk, no viewer).

Entity tree (ENU metres, z up; the timeline ``sim_time`` is mission time as a duration)::

    world                         view coordinates (right-handed, z up), static
    world/city/buildings          every building, one Mesh3D, static
    world/city/ground/<class>     ground pieces by class (road, parking, other), static
    world/roads/<road id>         each road's pieces, one colour per road, static
    world/wind                    Arrows3D on a horizontal slice of the wind grid, static
    world/targets                 Boxes3D (type, size, heading) static; colour + label by state
    world/targets/heading         Arrows3D, each target's heading, static
    world/threats                 LineStrips3D, each live threat's lethal radius (a ring on the
                                  ground and one at 0.7 R up), from its appearance to its removal
    world/threat_kills            Points3D where threats destroyed vehicles (accumulating)
    world/vehicles/<id>           Transform3D (position, attitude) per sample
    world/vehicles/<id>/body      the vehicle's shape in its body frame (FRD), static
    world/paths/<id>              the whole flown track, static (faint)
    world/trails/<id>             the last ``trail_s`` seconds of track, over time
    world/footprints/<id>         sensor footprint outline over time (none while off)
    world/looks                   Points3D where each look was taken (accumulating)
    world/los                     line-of-sight rays vehicle -> target of current looks
    events                        TextLog, one row per event
    plots/altitude_m/<id>, plots/airspeed_mps/<id>, plots/battery_frac/<id>   Scalars
    plots/atr/<target id>         Scalars, the combined identification value

Time series go out as columns (``send_columns``), static geometry once. The recording id is
derived from the trajectories' sha256, so the same run gets the same id; rerun stamps every
chunk and row with a time-based unique id, so two recordings of one run differ in bytes but
compare equal in content (``rerun rrd compare``).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from counter_cli.artifacts import atomic_path, sha256_file
from counter_cli.city.model import City
from counter_cli.errors import InputError
from counter_cli.frames import DEG_TO_RAD, quat_enu_from_frd, quat_from_euler321
from counter_cli.mission import runfiles as rf
from counter_cli.render import style
from counter_cli.render.runview import Run, read_run

APPLICATION_ID = "counter"
TIMELINE = "sim_time"

LOOK_TYPES = frozenset({"look"})
WARN_TYPES = frozenset({"crashed", "destroyed", "battery_out", "battery out", "misidentified",
                        "link_lost",
                        "link lost", "message_lost", "look_failed", "look_plan_failed",
                        "abandoned"})
DEFAULT_TARGET_SIZE_M = (6.0, 3.0)  # length, width when the targets file lacks the target
ROAD_LIFT_M = 0.15  # draw roads just above the ground pieces so they win the depth test


def _quat_xyzw(roll_deg: np.ndarray, pitch_deg: np.ndarray, heading_deg: np.ndarray) -> np.ndarray:
    """(..., 4) xyzw quaternions of body FRD -> world ENU (rerun wants scalar last)."""
    q_wxyz = quat_enu_from_frd(quat_from_euler321(heading_deg * DEG_TO_RAD,
                                                  pitch_deg * DEG_TO_RAD, roll_deg * DEG_TO_RAD))
    return np.concatenate([q_wxyz[..., 1:], q_wxyz[..., :1]], axis=-1)


def _flat_mesh(pieces: list[tuple[np.ndarray, np.ndarray]], lift_m: float = 0.0):
    """Concatenate (vertices, faces) pieces into unshared-vertex triangles with face normals.

    Unshared vertices give crisp flat shading on box-like buildings. Returns (positions (3k, 3),
    normals (3k, 3)) float32, or None when there is nothing.
    """
    tris = [v[f] for v, f in pieces if len(f)]
    if not tris:
        return None
    tri = np.concatenate(tris).astype(np.float64)  # (k, 3 vertices, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    pos = tri.reshape(-1, 3)
    pos[:, 2] += lift_m
    return pos.astype(np.float32), np.repeat(n, 3, axis=0).astype(np.float32)


def _log_mesh(rec, rr, path: str, pieces, rgb, lift_m: float = 0.0) -> bool:
    mesh = _flat_mesh(pieces, lift_m)
    if mesh is None:
        return False
    pos, normals = mesh
    rec.log(path, rr.Mesh3D(vertex_positions=pos, vertex_normals=normals,
                            triangle_indices=np.arange(len(pos), dtype=np.uint32).reshape(-1, 3),
                            albedo_factor=(*rgb, 255)), static=True)
    return True


def _log_city(rec, rr, city_path: Path, roads_path: Path, city=None) -> list[str]:
    from counter_cli.city.glb import read_city_glb
    from counter_cli.roads.geojson import read_roads

    if city is None:
        city, _ = read_city_glb(city_path, meshes=True)
    roads, _ = read_roads(roads_path)
    entities = []
    if _log_mesh(rec, rr, "world/city/buildings",
                 [(b.vertices_enu_m, b.faces) for b in city.buildings], style.BUILDING_RGB):
        entities.append("world/city/buildings")
    for cls, rgb in style.GROUND_RGB.items():
        path = f"world/city/ground/{cls}"
        if _log_mesh(rec, rr, path, [(g.vertices_enu_m, g.faces) for g in city.ground
                                     if g.cls == cls], rgb):
            entities.append(path)
    pieces = {g.id: g for g in city.ground}
    for k, road in enumerate(roads):
        path = f"world/roads/{rr.escape_entity_path_part(road.id)}"
        found = [(pieces[p].vertices_enu_m, pieces[p].faces) for p in road.polygons
                 if p in pieces]
        if _log_mesh(rec, rr, path, found, style.road_rgb(k), ROAD_LIFT_M):
            entities.append(path)
        elif road.geometry is not None:
            # The roads file belongs to another version of the city: draw its outline instead.
            rings = [np.c_[np.asarray(poly.exterior.coords), np.full(len(poly.exterior.coords),
                                                                     ROAD_LIFT_M)]
                     for poly in getattr(road.geometry, "geoms", [road.geometry])]
            rec.log(path, rr.LineStrips3D(rings, colors=style.road_rgb(k)), static=True)
            entities.append(path)
    return entities


def _log_wind(rec, rr, wind_path: Path, slice_m: float | None, max_arrows: int) -> dict:
    from counter_cli.wind.grid import read_wind

    grid = read_wind(wind_path)
    z = grid.z_m
    # Default slice: 30 m above the lowest level (rooftop height of a small city), clamped.
    want = float(z[0] + 30.0) if slice_m is None else float(slice_m)
    iz = int(np.argmin(np.abs(z - want)))
    ny, nx = len(grid.y_m), len(grid.x_m)
    stride = max(1, int(np.ceil(np.sqrt(nx * ny / max(max_arrows, 1)))))
    sy, sx = slice(None, None, stride), slice(None, None, stride)
    xx, yy = np.meshgrid(grid.x_m[sx], grid.y_m[sy])
    vec = np.stack([grid.u[iz][sy, sx], grid.v[iz][sy, sx], grid.w[iz][sy, sx]], axis=-1)
    fluid = grid.solid[iz][sy, sx] == 0
    origins = np.stack([xx, yy, np.full_like(xx, z[iz])], axis=-1)[fluid]
    vec = vec[fluid].astype(np.float64)
    speed = np.linalg.norm(vec, axis=1)
    # Arrow length: one grid step (times the stride) at the slice's top speed.
    step = stride * max(grid.spacing_m[0], grid.spacing_m[1], 1e-6)
    scale = step / max(float(speed.max(initial=0.0)), 1e-6)
    frac = speed / max(float(speed.max(initial=0.0)), 1e-6)
    colors = np.stack([60 + 195 * frac, 120 + 0 * frac, 255 - 195 * frac], axis=-1)
    rec.log("world/wind", rr.Arrows3D(origins=origins, vectors=vec * scale,
                                      colors=colors.astype(np.uint8), radii=0.25), static=True)
    return {"wind_slice_m": float(z[iz]), "wind_arrows": int(len(origins))}


def _log_targets(rec, rr, run: Run, targets_path: Path, tcol) -> None:
    from counter_cli.targets import read_targets

    tset, _ = read_targets(targets_path)
    by_id = {tid: k for k, tid in enumerate(tset.ids)}
    tr = run.traj
    ids = tr.target_ids
    if not ids:
        return
    missing = [t for t in ids if t not in by_id]
    if missing:
        raise InputError(f"targets {', '.join(missing[:5])} of the run are not in this file",
                         targets_path)
    idx = np.array([by_id[t] for t in ids])
    xy = run.target_xy_m()
    heading = np.asarray(tr["target_heading_deg"], dtype=np.float64)
    length = np.asarray(tset.length_m)[idx]
    width = np.asarray(tset.width_m)[idx]
    types = [tset.type_name[k] for k in idx]
    height = np.clip(0.4 * width, 1.0, 3.0)
    centers = np.c_[xy, height / 2]
    # Box x along the target's length: rotate body x (east) onto the compass heading.
    yaw = (90.0 - heading) * DEG_TO_RAD
    quats = np.c_[np.zeros((len(ids), 2)), np.sin(yaw / 2), np.cos(yaw / 2)]
    rec.log("world/targets", rr.Boxes3D.from_fields(
        centers=centers, half_sizes=np.c_[length / 2, width / 2, height / 2], quaternions=quats,
        fill_mode="solid", show_labels=True), static=True)
    fwd = np.c_[np.cos(yaw), np.sin(yaw), np.zeros(len(ids))]
    rec.log("world/targets/heading", rr.Arrows3D(
        origins=centers + np.c_[0 * xy, height / 2], vectors=fwd * (length[:, None] * 0.8 + 2),
        colors=(250, 250, 250)), static=True)
    # Colour and label change only when some target's state changes: log just those rows.
    state = np.asarray(tr["target_state"], dtype=np.int64)
    changed = np.ones(len(state), dtype=bool)
    changed[1:] = np.any(state[1:] != state[:-1], axis=1)
    # a pop-up target (appear_s > 0) is grey and says when it appears until it does
    appear = np.asarray(tset.appear_s)[idx]
    for a in np.unique(appear[appear > 0]):
        k = int(np.searchsorted(run.time_s, a - 1e-9))
        if k < len(changed):
            changed[k] = True
    rows = np.flatnonzero(changed)
    names = tr.target_states
    rgb = style.state_rgb(names)
    st = np.clip(state[rows], 0, len(names) - 1)
    absent = run.time_s[rows][:, None] + 1e-9 < appear[None, :]
    colors = np.where(absent[..., None], np.uint8(110), rgb[st]).astype(np.uint8)
    labels = [f"{ids[j]} {types[j]}: " + (f"appears at {appear[j]:g} s" if absent[r, j]
                                          else names[s])
              for r, row in enumerate(st) for j, s in enumerate(row)]
    rec.send_columns("world/targets", indexes=[tcol(run.time_s[rows])],
                     columns=rr.Boxes3D.columns(colors=colors.reshape(-1, 3),
                                                labels=labels).partition([len(ids)] * len(rows)))


def threat_rows(events: list[dict[str, Any]], targets_path: Path) -> dict[str, list]:
    """What the recording draws of the run's threats: ``threats``, one ``(target id, lethal
    radius m, appears s, removed s or None)`` per threat of the targets file (in file order),
    and ``kills``, one ``(t_s, vehicle, threat id)`` per vehicle a threat destroyed."""
    from counter_cli.targets import read_targets

    tset, _ = read_targets(targets_path)
    removed = {ev.get("target"): float(ev["t_s"]) for ev in events
               if ev["type"] == "threat_removed"}
    threats = [(tset.ids[j], float(tset.lethal_radius_m[j]), float(tset.appear_s[j]),
                removed.get(tset.ids[j])) for j in np.flatnonzero(tset.is_threat)]
    kills = [(float(ev["t_s"]), str(ev.get("vehicle")), str(ev.get("threat")))
             for ev in events if ev["type"] == "destroyed" and ev.get("cause") == "threat"]
    return {"threats": threats, "kills": kills}


def _ring(center_xy: np.ndarray, radius_m: float, z_m: float, k: int = 64) -> np.ndarray:
    """(k + 1, 3) a closed horizontal circle, ENU m."""
    a = np.linspace(0.0, 2.0 * np.pi, k + 1)
    return np.c_[center_xy[0] + radius_m * np.sin(a), center_xy[1] + radius_m * np.cos(a),
                 np.full(k + 1, z_m)]


def _log_threats(rec, rr, run: Run, targets_path: Path, tcol) -> int:
    """The threats' lethal radii while they live (rings at the ground and at 0.7 R, where the
    dome's radius is 0.71 R) and the kills. Returns the number of threats."""
    rows = threat_rows(run.events, targets_path)
    if not rows["threats"]:
        return 0
    txy = run.target_xy_m()
    t_end = float(run.time_s[-1])
    # the strips of every threat alive at each change (an appearance or a removal)
    spans = [(max(appear, 0.0), t_end + 1.0 if gone is None else gone)
             for _tid, _r, appear, gone in rows["threats"]]
    times = np.unique(np.array([t for span in spans for t in span if t <= t_end]))
    strips, counts = [], []
    for t in times:
        n = 0
        for (tid, radius, _a, _g), (t0, t1) in zip(rows["threats"], spans, strict=True):
            m = run.target_index(tid)
            if m is None or not t0 <= t + 1e-9 < t1:
                continue
            strips += [_ring(txy[m], radius, 0.5), _ring(txy[m], 0.71 * radius, 0.7 * radius)]
            n += 2
        counts.append(n)
    if strips:  # (none when every threat appears after the run's end)
        rec.send_columns("world/threats", indexes=[tcol(times)], columns=[
            *rr.LineStrips3D.columns(strips=np.stack(strips)).partition(counts)])
        rec.log("world/threats", rr.LineStrips3D.from_fields(colors=(230, 40, 40), radii=0.6),
                static=True)
    kills = rows["kills"]
    if kills:
        pts, kt_list = [], []
        for t, vid, _tid in kills:
            j = run.vehicle_index(vid)
            if j is not None:  # (each kill's time with its point: none shifts)
                k = run.sample_at(t)
                v = run.traj.values
                pts.append([v["x_m"][k, j], v["y_m"][k, j], v["z_m"][k, j]])
                kt_list.append(t)
        if pts:
            kt = np.array(kt_list)
            counts_k = np.arange(1, len(pts) + 1)
            allp = np.concatenate([np.asarray(pts[:c], dtype=np.float64) for c in counts_k])
            rec.send_columns("world/threat_kills", indexes=[tcol(kt)], columns=[
                *rr.Points3D.columns(positions=allp).partition(counts_k)])
            rec.log("world/threat_kills", rr.Points3D.from_fields(colors=(255, 0, 0),
                                                                   radii=4.0), static=True)
    return len(rows["threats"])


def _body_shape(vehicle_type: str) -> np.ndarray:
    """A dart in body FRD coordinates (x forward, y right, z down): (strips of points)."""
    s = 12.0 if vehicle_type == "SUAV" else 5.0  # drawn larger than life to be seen from afar
    return np.array([[s, 0, 0], [-0.6 * s, 0.7 * s, 0], [-0.3 * s, 0, 0],
                     [-0.6 * s, -0.7 * s, 0], [s, 0, 0], [-0.3 * s, 0, -0.35 * s],
                     [-0.3 * s, 0, 0]])


def _log_vehicles(rec, rr, run: Run, tcol, trail_s: float, trail_dt_s: float) -> None:
    tr = run.traj
    t = run.time_s
    pos = run.pos_enu_m()
    flying = run.flying_mask()
    quat = _quat_xyzw(tr["roll_deg"].astype(np.float64), tr["pitch_deg"].astype(np.float64),
                      tr["heading_deg"].astype(np.float64))
    colors = style.vehicle_rgb(tr.vehicle_types)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    stride = max(1, int(round(trail_dt_s / max(dt, 1e-9))))
    k_back = max(1, int(np.ceil(trail_s / (stride * max(dt, 1e-9)))))
    trail_rows = np.arange(0, len(t), stride)
    if trail_rows[-1] != len(t) - 1:
        trail_rows = np.append(trail_rows, len(t) - 1)
    fx, fy = tr["footprint_x_m"].astype(np.float64), tr["footprint_y_m"].astype(np.float64)
    for j, vid in enumerate(tr.vehicle_ids):
        name = rr.escape_entity_path_part(vid)
        rgb = tuple(int(c) for c in colors[j])
        ent = f"world/vehicles/{name}"
        rec.send_columns(ent, indexes=[tcol(t)], columns=rr.Transform3D.columns(
            translation=pos[:, j], quaternion=quat[:, j]))
        rec.log(f"{ent}/body", rr.LineStrips3D([_body_shape(tr.vehicle_types[j])], colors=rgb,
                                               radii=0.3, labels=vid, show_labels=True),
                static=True)
        free = np.flatnonzero(flying[:, j])
        if len(free) == 0:
            continue
        first = int(free[0])
        rec.log(f"world/paths/{name}", rr.LineStrips3D([pos[first:, j]], colors=(*rgb, 90),
                                                       radii=0.15), static=True)
        # Trail rows: the last k_back decimated samples, clipped at the release sample; rows
        # before release carry no strip (a stowed MAV has no trail of its own).
        back = trail_rows[:, None] - stride * np.arange(k_back, -1, -1)[None, :]
        back = np.maximum(back, first)
        has = trail_rows >= first
        # An (n, k, 3) array takes rerun's fast numpy path (a list of arrays is ~10x slower).
        strips = np.ascontiguousarray(pos[back[has], j])  # (rows, k_back + 1, 3)
        rec.send_columns(f"world/trails/{name}", indexes=[tcol(t[trail_rows])],
                         columns=rr.LineStrips3D.columns(strips=strips).partition(
                             has.astype(np.int32)))
        rec.log(f"world/trails/{name}", rr.LineStrips3D.from_fields(colors=rgb, radii=0.4),
                static=True)
        on = np.all(np.isfinite(fx[:, j]) & np.isfinite(fy[:, j]), axis=1) & \
            (tr["sensor_on"][:, j] > 0)
        if on.any():
            quad = np.stack([fx[:, j], fy[:, j], np.full(fx[:, j].shape, 0.3)], axis=-1)
            quad = np.ascontiguousarray(np.concatenate([quad, quad[:, :1]], axis=1)[on])
            rec.send_columns(f"world/footprints/{name}", indexes=[tcol(t)], columns=[
                *rr.LineStrips3D.columns(strips=quad).partition(on.astype(np.int32))])
            rec.log(f"world/footprints/{name}", rr.LineStrips3D.from_fields(colors=rgb,
                                                                           radii=0.5),
                    static=True)


def _log_looks(rec, rr, run: Run, tcol, ray_s: float) -> int:
    txy = run.target_xy_m()
    looks = []  # (t, vehicle position, target position)
    for ev in run.events:
        if ev["type"] not in LOOK_TYPES:
            continue
        p = run.event_pos_enu_m(ev)
        m = run.target_index(ev.get("target"))
        if p is None or m is None:
            continue
        looks.append((float(ev["t_s"]), p, np.array([txy[m, 0], txy[m, 1], 1.0])))
    if not looks:
        return 0
    lt = np.array([lk[0] for lk in looks])
    lp = np.array([lk[1] for lk in looks])
    tp = np.array([lk[2] for lk in looks])
    # Look points accumulate: row k shows looks 0..k.
    order = np.argsort(lt, kind="stable")
    lt, lp, tp = lt[order], lp[order], tp[order]
    counts = np.arange(1, len(lt) + 1)
    pts = np.concatenate([lp[:c] for c in counts])
    rec.send_columns("world/looks", indexes=[tcol(lt)], columns=[
        *rr.Points3D.columns(positions=pts).partition(counts)])
    rec.log("world/looks", rr.Points3D.from_fields(colors=(255, 230, 0), radii=1.5), static=True)
    # Rays are shown for ray_s after each look, then cleared (an empty row).
    rows = np.unique(np.concatenate([lt, lt + ray_s]))
    active = (lt[None, :] <= rows[:, None] + 1e-9) & (rows[:, None] < lt[None, :] + ray_s - 1e-9)
    ray_of = np.nonzero(active)[1]  # row-major: the rays of row 0, then of row 1, ...
    strips = np.stack([lp[ray_of], tp[ray_of]], axis=1)  # (rays, 2, 3)
    rec.send_columns("world/los", indexes=[tcol(rows)], columns=[
        *rr.LineStrips3D.columns(strips=strips).partition(active.sum(axis=1))])
    rec.log("world/los", rr.LineStrips3D.from_fields(colors=(255, 230, 0), radii=0.3),
            static=True)
    return len(looks)


def _event_text(ev: dict) -> str:
    head = [ev["type"]]
    for key in ("vehicle", "target"):
        if ev.get(key) is not None:
            head.append(f"{key}={ev[key]}")
    rest = [f"{k}={v}" for k, v in sorted(ev.items())
            if k not in ("t_s", "type", "vehicle", "target")]
    return " ".join(head + rest)


def _log_events(rec, rr, run: Run, tcol) -> None:
    if not run.events:
        return
    t = np.array([float(ev["t_s"]) for ev in run.events])
    order = np.argsort(t, kind="stable")
    text = [_event_text(run.events[i]) for i in order]
    level = ["WARN" if run.events[i]["type"] in WARN_TYPES else "INFO" for i in order]
    rec.send_columns("events", indexes=[tcol(t[order])],
                     columns=rr.TextLog.columns(text=text, level=level))


def _log_scalars(rec, rr, run: Run, tcol) -> None:
    tr = run.traj
    t = run.time_s
    colors = style.vehicle_rgb(tr.vehicle_types)
    for var in ("altitude_m", "airspeed_mps", "battery_frac"):
        data = tr["z_m" if var == "altitude_m" else var].astype(np.float64)
        for j, vid in enumerate(tr.vehicle_ids):
            ent = f"plots/{var}/{rr.escape_entity_path_part(vid)}"
            rec.log(ent, rr.SeriesLines(colors=tuple(int(c) for c in colors[j]), names=vid),
                    static=True)
            rec.send_columns(ent, indexes=[tcol(t)], columns=rr.Scalars.columns(
                scalars=data[:, j]))
    atr = tr["target_atr"].astype(np.float64)
    for m, tid in enumerate(tr.target_ids):
        ent = f"plots/atr/{rr.escape_entity_path_part(tid)}"
        rec.log(ent, rr.SeriesLines(colors=style.palette(m), names=tid), static=True)
        rec.send_columns(ent, indexes=[tcol(t)], columns=rr.Scalars.columns(scalars=atr[:, m]))


class _Strict:
    """A recording stream whose log/send_columns raise on bad data instead of warning."""

    def __init__(self, rec) -> None:
        self.rec = rec

    def log(self, *args, **kwargs) -> None:
        self.rec.log(*args, strict=True, **kwargs)

    def send_columns(self, *args, **kwargs) -> None:
        self.rec.send_columns(*args, strict=True, **kwargs)


def recording_id(trajectories_path: str | os.PathLike[str]) -> str:
    """A UUID made from the trajectories' sha256: the same run gets the same recording id."""
    return str(uuid.UUID(hex=sha256_file(trajectories_path)[:32]))


def write_recording(
    run_dir: Path,
    *,
    city: Path,
    roads: Path,
    targets: Path,
    wind: Path | None,
    output: Path | None = None,
    trail_s: float = 60.0,
    trail_dt_s: float = 0.5,
    ray_s: float = 2.0,
    wind_slice_m: float | None = None,
    max_wind_arrows: int = 1500,
    city_model: City | None = None,
) -> dict[str, Any]:
    """Write the Rerun recording of the run in ``run_dir`` (default ``run_dir/recording.rrd``).

    Reads ``trajectories.nc`` and ``events.jsonl`` from ``run_dir`` and the world files given
    (``wind`` may be None: no arrows). ``trail_s`` is the trail length behind each vehicle,
    sampled every ``trail_dt_s``; line-of-sight rays stay ``ray_s`` after each look; the wind
    slice is the grid level nearest ``wind_slice_m`` (default 30 m above the grid bottom),
    subsampled to about ``max_wind_arrows`` arrows. The file is written atomically.
    ``city_model``: the already loaded city (with meshes) of ``city``, to skip reading it again
    (reading the bundled city's GLB is most of the cost; the mission loop has it in memory).

    Returns a JSON-ready summary: path, bytes, recording id, time range, entity count.
    """
    import rerun as rr

    run = read_run(run_dir)
    out = Path(output) if output is not None else Path(run_dir) / rf.RECORDING
    for role, p in (("city", city), ("roads", roads), ("targets", targets), ("wind", wind)):
        if p is not None and not Path(p).is_file():
            raise InputError(f"no such {role} file", p)

    def tcol(times_s: np.ndarray):
        return rr.TimeColumn(TIMELINE, duration=np.asarray(times_s, dtype=np.float64))

    rid = recording_id(run.trajectories_path)
    summary: dict[str, Any] = {}
    with atomic_path(out) as tmp:
        # send_properties=False: no recording start time or other wall-clock properties.
        # The batcher never flushes on its own (NEVER): data logged with rec.log leaves in one
        # deterministic batch at flush(), so two recordings of a run have the same chunks
        # (with timed flushes the chunking depends on thread timing).
        stream = rr.RecordingStream(APPLICATION_ID, recording_id=rid, send_properties=False,
                                    batcher_config=rr.ChunkBatcherConfig.NEVER())
        rec = _Strict(stream)
        try:
            stream.save(tmp)
            rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            _log_city(rec, rr, Path(city), Path(roads), city_model)
            if wind is not None:
                summary.update(_log_wind(rec, rr, Path(wind), wind_slice_m, max_wind_arrows))
            _log_targets(rec, rr, run, Path(targets), tcol)
            n_threats = _log_threats(rec, rr, run, Path(targets), tcol)
            _log_vehicles(rec, rr, run, tcol, trail_s, trail_dt_s)
            n_looks = _log_looks(rec, rr, run, tcol, ray_s)
            _log_events(rec, rr, run, tcol)
            _log_scalars(rec, rr, run, tcol)
            stream.flush()
        finally:
            # Closes the file sink (writes the footer) before atomic_path renames it.
            stream.disconnect()
    return {
        "recording": str(out),
        "bytes": out.stat().st_size,
        "recording_id": rid,
        "application_id": APPLICATION_ID,
        "timeline": TIMELINE,
        "time_range_s": [float(run.time_s[0]), float(run.time_s[-1])],
        "vehicles": len(run.traj.vehicle_ids),
        "targets": len(run.traj.target_ids),
        "events": len(run.events),
        "looks": n_looks,
        **({"threats": n_threats} if n_threats else {}),
        **summary,
    }
