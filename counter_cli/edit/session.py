"""One editing session: the files named on the command line, and what the page may do to them.

The page holds the user's work (the list of road edits, the targets); this object turns it
into results with the library code the CLI uses, so nothing here re-implements a rule:

- road edits are parsed by the rules file's parser and applied by
  :func:`~counter_cli.roads.rules.apply_edit`; a save writes them with
  :func:`~counter_cli.roads.stage.edit_roads_many` (what ``counter roads edit`` writes);
- a target is checked with :meth:`~counter_cli.targets.world.World.refusal` (what ``targets
  place`` refuses), snapped with the road centreline of :mod:`counter_cli.targets.centreline`,
  and saved by :func:`~counter_cli.targets.stage.place_targets` as explicit and road placements.

Files are opened once; their sha256 is kept, and a save refuses a file that changed on disk
since (:class:`ConflictError`). A file the session writes is only ever one of those named on
the command line.
"""

from __future__ import annotations

import dataclasses
import json
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Point

from counter_cli.artifacts import sha256_file, write_bytes_atomic
from counter_cli.city.glb import read_city_glb
from counter_cli.edit.requests import TargetSpec
from counter_cli.edit.rulesfile import derive_rules, rules_text
from counter_cli.errors import CounterError, InputError, ParameterError
from counter_cli.roads.geojson import read_roads
from counter_cli.roads.grouping import GroupingParams, group_pieces
from counter_cli.roads.model import Road, road_geometry
from counter_cli.roads.rules import Edit, apply_edit, next_free_id
from counter_cli.roads.stage import edit_roads_many
from counter_cli.targets.centreline import line_length_m, point_along, wrap_heading_deg
from counter_cli.targets.model import OPTIONAL
from counter_cli.targets.placement import place_all, road_centreline_of
from counter_cli.targets.requests import normalize_placements
from counter_cli.targets.stage import place_targets
from counter_cli.targets.targetfile import read_targets
from counter_cli.targets.types import load_target_types
from counter_cli.targets.world import RoadSet, World, load_world

SNAP_RADIUS_M = 15.0  # how far from a road a click may be and still snap to it
_DECIMALS = 2  # plan coordinates sent to the page: centimetres


class ConflictError(CounterError):
    """A file changed on disk since the session opened it (HTTP 409)."""


def _sha_or_none(path: Path) -> str | None:
    return sha256_file(path) if path.is_file() else None


def _rings(geom) -> list[list[list[list[float]]]]:
    """Polygons of a plan geometry as [polygon][ring][vertex][x, y], centimetres rounded."""
    out = []
    for part in shapely.get_parts(geom):
        if part.geom_type != "Polygon" or part.is_empty:
            continue
        rings = [part.exterior, *part.interiors]
        out.append([np.round(np.asarray(r.coords)[:-1, :2], _DECIMALS).tolist() for r in rings])
    return out


def _road_json(r: Road) -> dict[str, Any]:
    return {"id": r.id, "name": r.name, "class": r.cls, "polygons": list(r.polygons)}


class EditSession:
    """The opened city, roads, targets (and optional wind), and the operations on them.

    Thread-safe: the server calls it from several threads; a re-entrant lock serialises saves
    and the world cache.
    """

    def __init__(
        self,
        *,
        city: Path,
        roads: Path,
        targets: Path,
        rules: Path | None = None,
        types: Path | None = None,
        wind: Path | None = None,
    ) -> None:
        self.city_path, self.roads_path, self.targets_path = Path(city), Path(roads), Path(targets)
        self.rules_path = Path(rules) if rules is not None else self._default_rules(self.roads_path)
        self.types_path = Path(types) if types is not None else None
        self.wind_path = Path(wind) if wind is not None else None
        paths = [self.roads_path, self.targets_path, self.rules_path]
        if len({p.resolve() for p in paths} | {self.city_path.resolve()}) != 4:
            raise ParameterError("the city, roads, targets and rules files must be four files")
        self._lock = threading.RLock()
        self.city_sha256 = sha256_file(self.city_path)
        model, _ = read_city_glb(self.city_path, meshes=False)
        self._model = model
        self._pieces = {g.id: g for g in model.ground if g.cls in ("road", "parking")}
        self._piece_class = {pid: g.cls for pid, g in self._pieces.items()}
        self._city_ids = {g.id for g in model.ground}
        self.types = load_target_types(self.types_path)
        self._wind = None
        if self.wind_path is not None:
            from counter_cli.wind.grid import read_wind

            self._wind = read_wind(self.wind_path)
        self._open_roads()
        self._open_targets()
        self._rules_sha = _sha_or_none(self.rules_path)

    @staticmethod
    def _default_rules(roads: Path) -> Path:
        stem = roads.name[: -len(roads.suffix)] if roads.suffix else roads.name
        return roads.with_name(f"{stem}.rules.toml")

    # -- opening ---------------------------------------------------------------------------

    def _open_roads(self) -> None:
        roads, header = read_roads(self.roads_path)
        recs = [r for r in header.get("inputs", [])
                if isinstance(r, dict) and r.get("role") == "city"]
        if not recs or recs[0].get("sha256") != self.city_sha256:
            raise InputError(
                f"was not grouped from {self.city_path} (its header records another city, or "
                "none); run 'counter roads group' on this city first", self.roads_path,
            )
        for r in roads:
            missing = [p for p in r.polygons if p not in self._pieces]
            if missing:
                raise InputError(f"road '{r.id}' names piece '{missing[0]}' that the city does "
                                 "not have", self.roads_path)
        params = header.get("params") or {}
        defaults = dataclasses.asdict(GroupingParams())
        self.grouping = {k: float(params.get(k, v)) for k, v in defaults.items()}
        self._base_roads = roads
        self._roads_sha = sha256_file(self.roads_path)
        self._auto: list[Road] | None = None  # the automatic pass, computed when rules are saved
        self._base_world = load_world(self.city_path, self.roads_path)
        self._worlds: dict[str, World] = {}

    def _open_targets(self) -> None:
        self._targets_sha = _sha_or_none(self.targets_path)
        self._targets: list[dict[str, Any]] = []
        if self._targets_sha is None:
            return
        ts, _ = read_targets(self.targets_path)
        for rec in ts.records():
            # (a pop-up target's or threat's properties ride along, kept as they are)
            self._targets.append({"id": rec["id"], "type": rec["type"], "x": rec["x_m"],
                                  "y": rec["y_m"], "heading_deg": rec["heading_deg"],
                                  "road": None, "on_road": rec["road"],
                                  **{k: rec[k] for k in OPTIONAL if k in rec}})

    # -- reading ---------------------------------------------------------------------------

    def scene(self) -> dict[str, Any]:
        """Everything the page draws, sent once: the plan, the roads, the types, the targets."""
        xmin, ymin, xmax, ymax = self._base_world.bounds_xy_m
        buildings = [
            {"id": b.id, "height_m": round(b.roof_m - b.base_m, 2), "roof_m": round(b.roof_m, 2),
             "rings": _rings(b.footprint)}
            for b in self._model.buildings
        ]
        ground = [{"id": g.id, "class": g.cls, "rings": _rings(g.polygon)}
                  for g in self._model.ground]
        wind = None
        if self._wind is not None:
            z = self._wind.z_m
            wind = {"z_min_m": float(z[0]), "z_max_m": float(z[-1]),
                    "dz_m": float(self._wind.spacing_m[2])}
        return {
            "files": {"city": str(self.city_path), "roads": str(self.roads_path),
                      "targets": str(self.targets_path), "rules": str(self.rules_path),
                      "wind": None if self.wind_path is None else str(self.wind_path)},
            "bounds_m": [xmin, ymin, xmax, ymax],
            "buildings": buildings,
            "ground": ground,
            "roads": self.road_state([]),
            "types": [{"name": t.name, "number": t.number, "length_m": t.length_m,
                       "width_m": t.width_m, "is_target": t.is_target} for t in self.types],
            "targets": self._targets,
            "wind": wind,
            "snap_radius_m": SNAP_RADIUS_M,
        }

    def _apply(self, edits: Sequence[Edit]) -> list[Road]:
        roads: list[Road] = list(self._base_roads)
        for k, edit in enumerate(edits, start=1):
            roads = apply_edit(roads, edit, self._piece_class, where=f"edit {k} ({edit.op})",
                               path=self.roads_path, city_ids=self._city_ids)
        return roads

    def road_state(self, edits: Sequence[Edit]) -> dict[str, Any]:
        """The grouping after ``edits`` (applied to the opened file in order)."""
        roads = self._apply(edits)
        return {"roads": [_road_json(r) for r in roads], "next_id": next_free_id(roads)}

    def world(self, edits: Sequence[Edit]) -> World:
        """The placement world (city + the roads after ``edits``), cached per edit list."""
        key = json.dumps([dataclasses.asdict(e) | {"op": e.op} for e in edits])
        with self._lock:
            found = self._worlds.get(key)
        if found is not None:
            return found
        roads = self._apply(edits)
        geoms = np.empty(len(roads), dtype=object)
        geoms[:] = [r.geometry if r.geometry is not None else
                    road_geometry(self._pieces[p].polygon for p in r.polygons) for r in roads]
        road_set = RoadSet(ids=tuple(r.id for r in roads), names=tuple(r.name for r in roads),
                           classes=tuple(r.cls for r in roads), geoms=geoms,
                           pieces=tuple(r.polygons for r in roads), path=self.roads_path)
        world = dataclasses.replace(self._base_world, roads=road_set)
        with self._lock:
            if len(self._worlds) > 32:
                self._worlds.clear()
            self._worlds[key] = world
        return world

    def check(self, x_m: float, y_m: float, edits: Sequence[Edit]) -> dict[str, Any]:
        """Whether a target may stand at (x, y): the rule ``targets place`` applies."""
        world = self.world(edits)
        reason = world.refusal(x_m, y_m)
        if reason is not None:
            return {"ok": False, "message": f"target at ({x_m:.1f}, {y_m:.1f}) {reason}"}
        return {"ok": True, "road": world.road_ids_at(np.array([x_m]), np.array([y_m]))[0]}

    def snap(self, x_m: float, y_m: float, edits: Sequence[Edit]) -> dict[str, Any]:
        """The point of the nearest road's centreline to (x, y), with the road's heading there.

        The road is the one containing the point, else the nearest within
        :data:`SNAP_RADIUS_M`. Returns ``{"ok", "x", "y", "heading_deg", "road": {"id",
        "along_m", "against"}}`` or ``{"ok": False, "message"}``.
        """
        world = self.world(edits)
        roads = world.roads
        if len(roads) == 0:
            return {"ok": False, "message": "the roads file has no roads to snap to"}
        inside = world.road_ids_at(np.array([x_m]), np.array([y_m]))[0]
        if inside is not None:
            r = roads.ids.index(inside)
        else:
            dist = shapely.distance(roads.geoms, Point(x_m, y_m))
            r = int(np.argmin(dist))
            if dist[r] > SNAP_RADIUS_M:
                return {"ok": False, "message": f"no road within {SNAP_RADIUS_M:g} m of "
                                                f"({x_m:.1f}, {y_m:.1f}) to snap to"}
        line = road_centreline_of(world, r)
        along = min(max(LineString(line).project(Point(x_m, y_m)), 0.0), line_length_m(line))
        pos, heading = point_along(line, along)
        reason = world.refusal(float(pos[0]), float(pos[1]))
        if reason is not None:
            return {"ok": False, "message": f"the centreline point ({pos[0]:.1f}, {pos[1]:.1f}) "
                                            f"of road {roads.ids[r]} {reason}"}
        return {"ok": True, "x": float(pos[0]), "y": float(pos[1]),
                "heading_deg": float(wrap_heading_deg(heading)),
                "road": {"id": roads.ids[r], "along_m": float(along), "against": False}}

    def wind_layer(self, z_m: float) -> dict[str, Any]:
        """Wind speed (m/s) on the plan at height ``z_m``, linear between the grid's levels;
        cells inside buildings are null. Rows run south to north, columns west to east."""
        g = self._wind
        if g is None:
            raise ParameterError("no wind file was given (--wind)")
        z = g.z_m
        if not z[0] <= z_m <= z[-1]:
            raise ParameterError(f"height {z_m:g} m is outside the wind grid "
                                 f"({z[0]:g}..{z[-1]:g} m)")
        k = int(np.clip(np.searchsorted(z, z_m, side="right") - 1, 0, max(len(z) - 2, 0)))
        t = 0.0 if len(z) == 1 else float((z_m - z[k]) / (z[k + 1] - z[k]))
        k1 = min(k + 1, len(z) - 1)
        speed = [np.sqrt(g.u[i] ** 2 + g.v[i] ** 2 + g.w[i] ** 2) for i in (k, k1)]
        layer = (1.0 - t) * speed[0] + t * speed[1]
        solid = (g.solid[k] > 0) | (g.solid[k1] > 0)
        values = np.where(solid, np.nan, np.round(layer, 2))
        return {"x0_m": float(g.x_m[0]), "y0_m": float(g.y_m[0]), "dx_m": float(g.spacing_m[0]),
                "dy_m": float(g.spacing_m[1]), "nx": len(g.x_m), "ny": len(g.y_m), "z_m": z_m,
                "min_mps": float(np.nanmin(values)) if np.isfinite(values).any() else 0.0,
                "max_mps": float(np.nanmax(values)) if np.isfinite(values).any() else 0.0,
                "speed_mps": [None if not np.isfinite(v) else float(v) for v in values.ravel()]}

    # -- saving ----------------------------------------------------------------------------

    def _placements(self, targets: Sequence[TargetSpec]) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for t in targets:
            if t.road is None:
                out.append({"mode": "explicit", "x": t.x_m, "y": t.y_m,
                            "heading_deg": t.heading_deg, "type": t.type, **dict(t.extra)})
            else:
                road, along, against = t.road
                out.append({"mode": "road", "road": road, "along_m": along, "against": against,
                            "type": t.type, **dict(t.extra)})
        return out

    def _check_unchanged(self, path: Path, opened_sha: str | None) -> None:
        now = _sha_or_none(path)
        if now != opened_sha:
            what = "was created" if opened_sha is None else (
                "was deleted" if now is None else "changed")
            raise ConflictError(f"{what} on disk since the editor opened it; nothing was saved "
                                "(restart 'counter edit' to load it, or move it away)", path)

    def save(self, edits: Sequence[Edit], targets: Sequence[TargetSpec] | None) -> dict[str, Any]:
        """Write the road edits (roads file + rules file) and, when given, the targets.

        Everything is checked before anything is written: that no file changed on disk, that
        the edits apply, and that every target passes ``targets place``'s rules on the edited
        roads. Returns what was written and the session's new state.
        """
        with self._lock:
            return self._save(list(edits), None if targets is None else list(targets))

    def _save(self, edits: list[Edit], targets: list[TargetSpec] | None) -> dict[str, Any]:
        if edits:
            self._check_unchanged(self.roads_path, self._roads_sha)
            self._check_unchanged(self.rules_path, self._rules_sha)
        if targets is not None:
            self._check_unchanged(self.targets_path, self._targets_sha)
        final = self._apply(edits)
        placements: list[dict[str, Any]] = []
        if targets is not None:
            placements = normalize_placements(self._placements(targets), self.types)
            # The checks of `targets place`, before anything is written.
            place_all(self.world(edits), self.types, placements, seed=0)
        result: dict[str, Any] = {"written": []}
        if edits:
            if self._auto is None:
                prm = GroupingParams(**self.grouping)
                self._auto = group_pieces(list(self._pieces.values()), prm)
            derived = derive_rules(self._auto, final, self._piece_class)
            text = rules_text(derived, output=self.rules_path, city=self.city_path,
                              city_sha256=self.city_sha256, roads=self.roads_path,
                              grouping=self.grouping, n_session_edits=len(edits))
            result["roads"] = edit_roads_many(roads=self.roads_path, edits=edits)
            write_bytes_atomic(self.rules_path, text.encode("utf-8"))
            result["rules"] = {"output": str(self.rules_path), "rules": len(derived.edits),
                               "reproduces": not derived.differences,
                               "differences": list(derived.differences)}
            result["written"] += [str(self.roads_path), str(self.rules_path)]
            self._rules_sha = sha256_file(self.rules_path)
            self._open_roads()
        if targets is not None:
            kwargs = {"types": self.types_path} if self.types_path is not None else {}
            result["targets"] = place_targets(city=self.city_path, roads=self.roads_path,
                                              output=self.targets_path, seed=0,
                                              placements=placements, **kwargs)
            result["written"].append(str(self.targets_path))
            self._open_targets()
        result["state"] = {"roads": self.road_state([]), "targets": self._targets}
        return result
