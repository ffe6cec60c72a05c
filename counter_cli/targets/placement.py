"""Placing targets: predefined lists, explicit points, road positions, random distributions.

Pure functions of the world, the types, the requests and the seed. Randomness: random request
k (counting random requests only, 0-based, in order) draws from its own generator,
``default_rng(SeedSequence(seed, spawn_key=(k,)))`` -- the k-th child of
``SeedSequence(seed).spawn`` -- so adding explicit, road or listed targets, or appending another
random request, never changes the draws of the others.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely

from counter_cli.errors import InputError, ParameterError
from counter_cli.targets import sampling
from counter_cli.targets.centreline import (
    line_length_m,
    point_along,
    road_centreline,
    wrap_heading_deg,
)
from counter_cli.targets.listfile import ListedTarget
from counter_cli.targets.model import TargetSet, target_ids
from counter_cli.targets.requests import RANDOM_MODES, RANDOM_TYPE
from counter_cli.targets.types import TargetType, TargetTypes
from counter_cli.targets.world import World, find_road

MAX_DRAWS_PER_TARGET = 1000
MIN_MAX_DRAWS = 10_000
_DECIMALS = 6  # micrometres and micro-degrees: exact enough, short in the file


@dataclass
class _Rows:
    """Targets accumulated in output order."""

    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    heading: list[float] = field(default_factory=list)
    types: list[TargetType] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    road_hint: list[int] = field(default_factory=list)  # requested road index, -1 for none
    # appear_s, lethal_radius_m, kill_probability_per_s (0: unset)
    extra: list[tuple[float, float, float]] = field(default_factory=list)

    def add(self, x, y, heading, ttype, mode, road_hint=-1,
            extra: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.extra.append(extra)
        self.x.append(float(x))
        self.y.append(float(y))
        self.heading.append(float(heading))
        self.types.append(ttype)
        self.mode.append(mode)
        self.road_hint.append(int(road_hint))

    def __len__(self) -> int:
        return len(self.x)


def _refuse(world: World, x: float, y: float, where: str,
            path: str | os.PathLike[str]) -> None:
    reason = world.refusal(x, y)
    if reason is not None:
        raise InputError(f"{where} at ({x:.1f}, {y:.1f}) {reason}", path)


def road_pieces(world: World, r: int) -> list:
    """The plan polygons road ``r`` was grouped from: the city's ground pieces it names, or
    the parts of its geometry when the city does not have them all."""
    ids = world.roads.pieces[r]
    if ids and all(i in world.ground for i in ids):
        return [world.ground[i] for i in ids]
    return list(shapely.get_parts(world.roads.geoms[r]))


def road_centreline_of(world: World, r: int) -> np.ndarray:
    """Centreline (k, 2) of road ``r``, metres (see :mod:`counter_cli.targets.centreline`)."""
    return road_centreline(road_pieces(world, r))


def _place_on_road(world: World, req: dict[str, Any], lines: dict[int, np.ndarray],
                   where: str) -> tuple[float, float, float, int]:
    r = find_road(world, req["road"])
    if r not in lines:
        lines[r] = road_centreline_of(world, r)
    line = lines[r]
    length = line_length_m(line)
    along = req["along_m"]
    if along > length + 1e-9:
        raise ParameterError(
            f"{where}: road {world.roads.ids[r]} is {length:.1f} m long; along_m {along:g} is "
            "beyond its end", world.roads_path,
        )
    pos, heading = point_along(line, min(along, length))
    if req["against"]:
        heading = float(wrap_heading_deg(heading + 180.0))
    return float(pos[0]), float(pos[1]), heading, r


def _random_region(world: World, req: dict[str, Any], where: str):
    """A batch sampler ``f(rng, n) -> (n, 2)`` for a random request's positions."""
    mode = req["mode"]
    if mode == "area":
        xmin, ymin, xmax, ymax = world.bounds_xy_m
        box = req["box"] or [xmin, ymin, xmax, ymax]
        clipped = (max(box[0], xmin), max(box[1], ymin), min(box[2], xmax), min(box[3], ymax))
        if clipped[0] >= clipped[2] or clipped[1] >= clipped[3]:
            raise ParameterError(
                f"{where}: box {box} does not overlap the city "
                f"(x {xmin:g}..{xmax:g} m, y {ymin:g}..{ymax:g} m)", world.city_path
            )
        # Uniform in the box and inside the city is uniform in their intersection.
        return lambda rng, n: sampling.uniform_box(rng, n, clipped)
    if mode in ("roads", "parking"):
        cls = "road" if mode == "roads" else "parking"
        geoms = [g for g, c in zip(world.roads.geoms, world.roads.classes, strict=True) if c == cls]
        tris = sampling.triangulate(geoms)
        if tris.area_m2 <= 0.0:
            raise InputError(f"{where}: the roads file has no {cls} polygons (class '{cls}')",
                             world.roads_path)
        return lambda rng, n: sampling.uniform_triangles(rng, n, tris)
    if mode == "normal":
        return lambda rng, n: sampling.bivariate_normal(rng, n, req["mean"], req["sigma"],
                                                        req["rho"])
    raise AssertionError(mode)


def place_random(world: World, types: TargetTypes, req: dict[str, Any],
                 rng: np.random.Generator, where: str) -> tuple[np.ndarray, np.ndarray, list]:
    """Draw ``req["count"]`` targets for a random request.

    Returns:
        (positions (count, 2) m, headings (count,) deg, list of TargetType).

    Raises:
        ParameterError: when the draw budget runs out (the region is almost all buildings or
            outside the city).
    """
    region = _random_region(world, req, where)
    random_type = req["type"] == RANDOM_TYPE
    n_types = len(types)

    def draw(g: np.random.Generator, n: int):
        pos = region(g, n)
        head = sampling.headings_deg(g, n, req["heading"], req["heading_deg"],
                                     req["heading_sigma_deg"] or 0.0)
        kind = g.integers(0, n_types, n) if random_type else np.zeros(n, dtype=np.int64)
        return pos, head, kind

    count = req["count"]
    budget = max(MIN_MAX_DRAWS, MAX_DRAWS_PER_TARGET * count)
    out, drawn = sampling.draw_accepted(
        rng, count, draw, lambda pos: world.valid(pos[:, 0], pos[:, 1]), budget
    )
    got = len(out[0]) if out else 0
    if got < count:
        raise ParameterError(
            f"{where}: placed only {got} of {count} targets after {drawn} random draws; the "
            "region is (almost) all inside buildings or outside the city"
        )
    pos, head, kind = out
    fixed = types.find(req["type"]) if not random_type else None
    chosen = [types.types[int(k)] for k in kind] if random_type else [fixed] * count
    return pos, head, chosen


def _rng(seed: int, k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))


def _extra(req: dict[str, Any], k: int = 0) -> tuple[float, float, float]:
    """``(appear_s, lethal_radius_m, kill_probability_per_s)`` of a request's k-th target: it
    appears at ``appear_s + k * appear_every_s`` (MultiUAV2's time-based distribution)."""
    appear = req.get("appear_s", 0.0) + k * req.get("appear_every_s", 0.0)
    return (float(appear), float(req.get("lethal_radius_m", 0.0)),
            float(req.get("kill_probability_per_s", 0.0)))


def place_all(
    world: World,
    types: TargetTypes,
    requests: Sequence[dict[str, Any]],
    *,
    listed: Sequence[ListedTarget] = (),
    list_path: str | os.PathLike[str] | None = None,
    seed: int = 0,
) -> TargetSet:
    """Place the listed targets, then every request in order.

    Raises:
        InputError: a listed target (naming the list file) or an explicit target (naming the
            city file) inside a building or outside the city; an unknown road.
        ParameterError: a road position beyond the road's end; a random request that cannot
            be satisfied.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, found {seed!r}")
    rows = _Rows()
    for t in listed:
        _refuse(world, t.x_m, t.y_m, t.where, list_path or world.city_path)
        rows.add(t.x_m, t.y_m, t.heading_deg, t.type, "list", extra=t.extra)
    lines: dict[int, np.ndarray] = {}
    k_random = 0
    for i, req in enumerate(requests):
        mode = req["mode"]
        where = f"placement {i + 1} ({mode})"
        if mode == "explicit":
            n = len(rows) + 1
            _refuse(world, req["x"], req["y"], f"target {n} (placement {i + 1})", world.city_path)
            rows.add(req["x"], req["y"], req["heading_deg"], types.find(req["type"]), mode,
                     extra=_extra(req))
        elif mode == "road":
            x, y, h, r = _place_on_road(world, req, lines, where)
            n = len(rows) + 1
            _refuse(world, x, y, f"target {n} (placement {i + 1}, road {world.roads.ids[r]})",
                    world.city_path)
            rows.add(x, y, h, types.find(req["type"]), mode, road_hint=r, extra=_extra(req))
        elif mode in RANDOM_MODES:
            pos, head, chosen = place_random(world, types, req, _rng(seed, k_random), where)
            k_random += 1
            for k, ((x, y), h, t) in enumerate(zip(pos, head, chosen, strict=True)):
                rows.add(x, y, h, t, mode, extra=_extra(req, k))
        else:  # normalize_request refuses these first
            raise ParameterError(f"{where}: unknown mode {mode!r}")
    return _target_set(world, rows)


def _target_set(world: World, rows: _Rows) -> TargetSet:
    n = len(rows)
    pos = np.round(np.column_stack([rows.x, rows.y]).reshape(n, 2), _DECIMALS) + 0.0
    heading = wrap_heading_deg(np.round(wrap_heading_deg(rows.heading), _DECIMALS))
    roads = world.road_ids_at(pos[:, 0], pos[:, 1])
    for i, r in enumerate(rows.road_hint):
        # A road target on the seam with a crossing road belongs to the road it was put on.
        if r >= 0 and shapely.intersects_xy(world.roads.geoms[r], pos[i, 0], pos[i, 1]):
            roads[i] = world.roads.ids[r]
    return TargetSet(
        ids=target_ids(n),
        pos_enu_m=pos,
        heading_deg=heading,
        type_name=tuple(t.name for t in rows.types),
        type_number=np.array([t.number for t in rows.types], dtype=np.int64),
        length_m=np.array([t.length_m for t in rows.types], dtype=np.float64),
        width_m=np.array([t.width_m for t in rows.types], dtype=np.float64),
        value=np.array([t.value for t in rows.types], dtype=np.float64),
        is_target=np.array([t.is_target for t in rows.types], dtype=bool),
        road=tuple(roads),
        placement=tuple(rows.mode),
        appear_s=np.round([e[0] for e in rows.extra], _DECIMALS).reshape(n),
        lethal_radius_m=np.array([e[1] for e in rows.extra], dtype=np.float64).reshape(n),
        kill_probability_per_s=np.array([e[2] for e in rows.extra],
                                        dtype=np.float64).reshape(n),
    )
