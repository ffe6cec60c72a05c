"""Mission files: the team, the task order, the assignment algorithm, comms and timing as data.

A mission is TOML (format ``counter.mission``, ``schema_version = 1`` first)::

    format = "counter.mission"
    schema_version = 1
    name = "counter"
    task_order = "counter"            # target state machine: "counter" | "wide_area_search"
    assignment = "iterative"          # "optimal" | "iterative" | "auction" |
                                      # "relative_benefits"

    [timing]   major_step_s = 0.1, dynamics_step_s = 0.01, duration_s = 600.0
    [search]   pattern = "serpentine", area_m = [xmin, ymin, xmax, ymax], spacing_m, ...
    [planning] value_time_s, replan_s, auction_eps, auction_round_s, auction_max_rounds,
               max_looks, relook_sep_deg, ...
    [identification]  threshold = 0.9, designation_sigma_m, designation_heading_sigma_deg,
                      confusion = [[...]], refine_estimate = true, look_sigma_m,
                      look_heading_sigma_deg
    [attack]   kill_probability, bda_error_probability   (wide-area search)
    [recovery] enabled = true, point_m = [x, y], radius_m = 40.0, reserve_s = 60.0
    [wind]     profile = "log", speed_m_s, ref_height_m, from_deg, roughness_m (or exponent,
               shear_per_s), blend_m: the ambient wind around the CFD grid of ``--wind``,
               and the whole run's wind when no grid is given
               turbulence = "moderate" (none | light | moderate | severe), or a table with
               one of intensity, w20_m_s (the 20 ft wind) and sigma_w_m_s: Dryden gusts
               (counter_cli.mission.turbulence)
    [comms]    loss_probability, line_of_sight, relay, ground_station_enu_m,
               type_latency_s = {...}, links = {"ground-suav" = {range_m, latency_s}, ...},
               delay_matrix_s = [[...]] (N x N over the vehicles in id order, or
               N + 1 with the ground last: MultiUAV2's per-vehicle delays)

    [[vehicle]]           one table per vehicle type
    type = "suav"         ids are TYPE-1, TYPE-2, ... (upper case)
    airframe = "../vehicles/suav.toml"      counter.vehicle file, relative to the mission
    sensor = "../sensors/suav_gimbal.toml"  counter.sensor file
    count = 1
    roles = ["search", "carry", "relay", "plan", "process"]
    endurance_s = 14400.0
    speed_m_s = 25.0, alt_m = 300.0, turn_radius_m = 150.0
    stows = "mav", stowed_count = 4         a carrier: MAVs stowed per vehicle
    carried = true                          (on the MAV type) starts stowed aboard a carrier
    visibility = "line-of-sight"            optional: this type's sensor visibility rule in
                                            place of the sensor file's ("footprint",
                                            "road-rule", "line-of-sight" or "both")

Roles: ``search`` (flies the search pattern, detects and designates with its sensor), ``carry``
(stows vehicles), ``relay`` (forwards messages), ``plan`` (solves the team's assignment),
``process`` (combines looks into identification decisions), ``identify`` / ``classify`` (look
passes), ``attack``, ``verify``. Every problem is an :class:`InputError` naming the mission file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from counter_cli.artifacts import load_toml, toml_or_text
from counter_cli.errors import InputError, ParameterError
from counter_cli.mission.tasks import MACHINES
from counter_cli.wind.profile import DEFAULT_BLEND_M, ZERO, BackgroundProfile
from counter_cli.wind.profile import KINDS as PROFILE_KINDS
from counter_cli.wind.turbulence_spec import TurbulenceSpec, turbulence_spec

FORMAT = "counter.mission"
SCHEMA_VERSION = 1
ROLES = ("search", "carry", "relay", "plan", "process", "identify", "classify", "attack",
         "verify")
TASK_ORDERS = tuple(MACHINES)  # the target state machines (tasks.py)
ASSIGNMENTS = ("optimal", "iterative", "auction", "relative_benefits")
PATTERNS = ("serpentine", "racetrack", "orbit", "expanding_square", "spiral")

_TOP = {"format", "schema_version", "name", "description", "task_order", "assignment",
        "timing", "search", "planning", "identification", "attack", "comms", "recovery", "wind",
        "vehicle"}


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle type of the team (see the module docstring for the keys)."""

    type: str
    airframe: Path
    sensor: Path
    count: int
    roles: tuple[str, ...]
    endurance_s: float
    speed_m_s: float
    alt_m: float
    turn_radius_m: float
    stows: str | None = None
    stowed_count: int = 0
    carried: bool = False
    look_in_m: float = 200.0
    look_out_m: float = 60.0
    avoid_buildings: bool = True
    building_clearance_m: float = 15.0
    visibility: str | None = None  # None: the sensor file's rule

    @property
    def label(self) -> str:
        return self.type.upper()


@dataclass(frozen=True)
class Timing:
    major_step_s: float = 0.1
    dynamics_step_s: float = 0.01
    duration_s: float = 600.0


@dataclass(frozen=True)
class Search:
    pattern: str = "serpentine"
    area_m: tuple[float, float, float, float] | None = None  # None: the city, inset
    spacing_m: float | None = None  # None: the searcher's sensor swath (mission/search.py)
    radius_m: float = 400.0
    inset_m: float = 150.0


@dataclass(frozen=True)
class Planning:
    value_time_s: float = 120.0
    replan_s: float = 1.0
    auction_eps: float = 0.01
    # auction rounds over the radio (mission/bidding.py): 0 = the whole auction in one step
    auction_round_s: float = 0.0
    auction_max_rounds: int = 200
    max_looks: int = 4
    relook_sep_deg: float = 15.0
    max_attempts: int = 3  # tasks per target before it is abandoned; 0: no such cap
    status_period_s: float = 1.0
    report_retry_s: float = 4.0
    task_timeout_s: float = 5.0


@dataclass(frozen=True)
class IdentificationSpec:
    threshold: float = 0.9
    designation_sigma_m: float = 3.0
    designation_heading_sigma_deg: float = 10.0
    confusion: tuple[tuple[float, ...], ...] | None = None
    # each usable look measures the target's pose again (counter_cli.mission.identification)
    refine_estimate: bool = True
    look_sigma_m: float = 1.0
    look_heading_sigma_deg: float = 5.0


@dataclass(frozen=True)
class AttackSpec:
    kill_probability: float = 0.8
    bda_error_probability: float = 0.0
    hit_radius_m: float = 20.0


@dataclass(frozen=True)
class RecoverySpec:
    """Recovering carried vehicles "if convenient": a free one (no task) whose battery has
    only the flight to ``point_m`` plus ``reserve_s`` left flies there and lands (recovered)
    within ``radius_m``. ``point_m`` None: below the ground station."""

    enabled: bool = True
    point_m: tuple[float, float] | None = None
    radius_m: float = 40.0
    reserve_s: float = 60.0


@dataclass(frozen=True)
class AmbientWind:
    """``[wind]``: the mean wind around the CFD grid given with ``--wind`` (the grid covers a
    neighbourhood; outside it, and above it, the flow is the undisturbed boundary layer its
    inflow came from), and the distance over which the grid's boundary values blend into it
    (:class:`~counter_cli.wind.field.GridWind`). Without a grid the profile alone is the
    run's wind (``mission run`` without ``--wind``)."""

    profile: BackgroundProfile = ZERO
    blend_m: float = DEFAULT_BLEND_M
    turbulence: TurbulenceSpec | None = None  # ``turbulence``: Dryden gusts (None: none)


@dataclass(frozen=True)
class Link:
    range_m: float
    latency_s: float


@dataclass(frozen=True)
class CommsSpec:
    loss_probability: float = 0.0
    line_of_sight: bool = False
    relay: bool = True
    ground_station_enu_m: tuple[float, float, float] = (0.0, 0.0, 10.0)
    default_latency_s: float = 0.1
    type_latency_s: dict[str, float] = field(default_factory=dict)
    links: dict[str, Link] = field(default_factory=dict)
    # MultiUAV2's N x N delay matrix (s): row the sender, column the receiver, nodes the
    # vehicles in id order (Mission.vehicle_ids) and, when N + 1 square, the ground last;
    # added to every message's hop and type latencies. None: no such delays.
    delay_matrix_s: tuple[tuple[float, ...], ...] | None = None

    def link(self, kind_a: str, kind_b: str) -> Link | None:
        return self.links.get(link_key(kind_a, kind_b))


def link_key(kind_a: str, kind_b: str) -> str:
    """``"a-b"`` with the two node kinds in alphabetical order ("ground-suav", "mav-suav")."""
    a, b = sorted((kind_a, kind_b))
    return f"{a}-{b}"


@dataclass(frozen=True)
class Mission:
    name: str
    description: str
    task_order: str
    assignment: str
    timing: Timing
    search: Search
    planning: Planning
    identification: IdentificationSpec
    attack: AttackSpec
    comms: CommsSpec
    vehicles: tuple[VehicleSpec, ...]
    path: Path
    doc: dict[str, Any]
    recovery: RecoverySpec = RecoverySpec()
    wind: AmbientWind = AmbientWind()

    def spec(self, vtype: str) -> VehicleSpec:
        return next(v for v in self.vehicles if v.type == vtype)

    def vehicle_ids(self) -> list[tuple[str, VehicleSpec]]:
        """``(id, spec)`` of every vehicle, types in file order: SUAV-1, MAV-1, MAV-2, ..."""
        return [(f"{v.label}-{k + 1}", v) for v in self.vehicles for k in range(v.count)]


class _Check:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, msg: str) -> InputError:
        return InputError(msg, self.path)

    def table(self, doc: Any, where: str, allowed: set[str]) -> dict[str, Any]:
        if doc is None:
            return {}
        if not isinstance(doc, dict):
            raise self.fail(f"[{where}] must be a table")
        unknown = sorted(set(doc) - allowed)
        if unknown:
            raise self.fail(f"[{where}]: unknown key {unknown[0]!r} (known: "
                            f"{', '.join(sorted(allowed))})")
        return doc

    def num(self, doc: dict, key: str, where: str, default: float | None = None, *,
            lo: float | None = None, hi: float | None = None, positive: bool = False) -> float:
        v = doc.get(key, default)
        if v is None:
            raise self.fail(f"{where}: missing {key!r}")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(f"{where}: {key} must be a finite number, found {v!r}")
        v = float(v)
        if positive and not v > 0:
            raise self.fail(f"{where}: {key} must be positive, found {v:g}")
        if lo is not None and v < lo or hi is not None and v > hi:
            raise self.fail(f"{where}: {key} must be in [{lo}, {hi}], found {v:g}")
        return v

    def integer(self, doc: dict, key: str, where: str, default: int | None = None,
                lo: int = 0) -> int:
        v = doc.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(f"{where}: {key} must be an integer, found {v!r}")
        if v < lo:
            raise self.fail(f"{where}: {key} must be >= {lo}, found {v}")
        return v

    def choice(self, doc: dict, key: str, where: str, options: tuple[str, ...],
               default: str | None = None) -> str:
        v = doc.get(key, default)
        if v not in options:
            raise self.fail(f"{where}: {key} must be one of {', '.join(options)}, found {v!r}")
        return v

    def boolean(self, doc: dict, key: str, where: str, default: bool) -> bool:
        v = doc.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(f"{where}: {key} must be true or false, found {v!r}")
        return v

    def file(self, doc: dict, key: str, where: str) -> Path:
        v = doc.get(key)
        if not isinstance(v, str) or not v:
            raise self.fail(f"{where}: {key} must be a file path")
        p = Path(v)
        p = p if p.is_absolute() else self.path.parent / p
        if not p.is_file():
            raise self.fail(f"{where}: {key} file {v!r} not found (looked at {p})")
        return p


_VEHICLE_KEYS = {"type", "airframe", "sensor", "count", "roles", "endurance_s", "speed_m_s",
                 "alt_m", "turn_radius_m", "stows", "stowed_count", "carried", "look_in_m",
                 "look_out_m", "avoid_buildings", "building_clearance_m", "visibility"}


def _vehicle(c: _Check, raw: Any, k: int) -> VehicleSpec:
    where = f"vehicle {k + 1}"
    d = c.table(raw, where, _VEHICLE_KEYS)
    vtype = d.get("type")
    if not isinstance(vtype, str) or not vtype.isidentifier() or vtype == "ground":
        raise c.fail(f"{where}: type must be a simple name (not 'ground'), found {vtype!r}")
    where = f"vehicle {vtype!r}"
    roles = d.get("roles", [])
    if not isinstance(roles, list) or not roles or not all(isinstance(r, str) for r in roles):
        raise c.fail(f"{where}: roles must be a non-empty list of names")
    for r in roles:
        if r not in ROLES:
            raise c.fail(f"{where}: unknown role {r!r} (known: {', '.join(ROLES)})")
    stows = d.get("stows")
    if stows is not None and not isinstance(stows, str):
        raise c.fail(f"{where}: stows must name a vehicle type")
    visibility = d.get("visibility")
    if visibility is not None:  # (the sensors package, with its kernels, only when needed)
        from counter_cli.sensors.model import VISIBILITY

        if visibility not in VISIBILITY:
            raise c.fail(f"{where}: visibility must be one of {', '.join(VISIBILITY)}, "
                         f"found {visibility!r}")
    spec = VehicleSpec(
        type=vtype,
        airframe=c.file(d, "airframe", where),
        sensor=c.file(d, "sensor", where),
        count=c.integer(d, "count", where, 1, lo=1),
        roles=tuple(roles),
        endurance_s=c.num(d, "endurance_s", where, positive=True),
        speed_m_s=c.num(d, "speed_m_s", where, positive=True),
        alt_m=c.num(d, "alt_m", where, positive=True),
        turn_radius_m=c.num(d, "turn_radius_m", where, positive=True),
        stows=stows,
        stowed_count=c.integer(d, "stowed_count", where, 0),
        carried=c.boolean(d, "carried", where, False),
        look_in_m=c.num(d, "look_in_m", where, 200.0, positive=True),
        look_out_m=c.num(d, "look_out_m", where, 60.0, lo=0.0),
        avoid_buildings=c.boolean(d, "avoid_buildings", where, True),
        building_clearance_m=c.num(d, "building_clearance_m", where, 15.0, lo=0.0),
        visibility=visibility,
    )
    if spec.stows is not None and "carry" not in spec.roles:
        raise c.fail(f"{where}: stows {spec.stows!r} but lacks the 'carry' role")
    return spec


def _comms(c: _Check, raw: Any, kinds: set[str]) -> CommsSpec:
    d = c.table(raw, "comms", {"loss_probability", "line_of_sight", "relay",
                               "ground_station_enu_m", "default_latency_s", "type_latency_s",
                               "links", "delay_matrix_s"})
    gs = d.get("ground_station_enu_m", [0.0, 0.0, 10.0])
    if (not isinstance(gs, list) or len(gs) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in gs)):
        raise c.fail("[comms]: ground_station_enu_m must be three numbers [x, y, z]")
    types = d.get("type_latency_s", {})
    if not isinstance(types, dict):
        raise c.fail("[comms]: type_latency_s must be a table of message type = seconds")
    type_lat = {str(k): c.num(types, k, "[comms.type_latency_s]", lo=0.0) for k in types}
    links_raw = d.get("links", {})
    if not isinstance(links_raw, dict):
        raise c.fail("[comms]: links must be a table")
    links: dict[str, Link] = {}
    for key, lr in links_raw.items():
        parts = key.split("-")
        if len(parts) != 2 or not set(parts) <= kinds:
            raise c.fail(f"[comms.links]: {key!r} must be 'kind-kind' with kinds from "
                         f"{', '.join(sorted(kinds))}")
        ld = c.table(lr, f"comms.links.{key}", {"range_m", "latency_s"})
        links[link_key(*parts)] = Link(c.num(ld, "range_m", key, positive=True),
                                       c.num(ld, "latency_s", key, 0.1, lo=0.0))
    dm = d.get("delay_matrix_s")
    delay = None
    if dm is not None:
        ok = (isinstance(dm, list) and len(dm) > 0
              and all(isinstance(row, list) and len(row) == len(dm) for row in dm)
              and all(isinstance(v, int | float) and not isinstance(v, bool)
                      and math.isfinite(v) and v >= 0.0 for row in dm for v in row))
        if not ok:
            raise c.fail("[comms]: delay_matrix_s must be a square matrix of seconds >= 0 "
                         "(row: sender, column: receiver)")
        delay = tuple(tuple(float(v) for v in row) for row in dm)
    return CommsSpec(
        loss_probability=c.num(d, "loss_probability", "[comms]", 0.0, lo=0.0, hi=1.0),
        line_of_sight=c.boolean(d, "line_of_sight", "[comms]", False),
        relay=c.boolean(d, "relay", "[comms]", True),
        ground_station_enu_m=tuple(float(v) for v in gs),
        default_latency_s=c.num(d, "default_latency_s", "[comms]", 0.1, lo=0.0),
        type_latency_s=type_lat,
        links=links,
        delay_matrix_s=delay,
    )


def parse_mission(doc: dict[str, Any], path: str | os.PathLike[str]) -> Mission:
    """Validate a parsed mission document (``path`` names it in errors and anchors files)."""
    p = Path(path)
    c = _Check(p)
    if doc.get("format") != FORMAT:
        raise c.fail(f"expected format {FORMAT!r}, found {doc.get('format')!r}")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise c.fail(f"expected {FORMAT} version {SCHEMA_VERSION}, found version "
                     f"{doc.get('schema_version')!r}")
    c.table(doc, "mission", _TOP)
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise c.fail("missing 'name'")
    vraw = doc.get("vehicle")
    if not isinstance(vraw, list) or not vraw:
        raise c.fail("no [[vehicle]] tables: a mission needs at least one vehicle type")
    vehicles = tuple(_vehicle(c, v, k) for k, v in enumerate(vraw))
    types = [v.type for v in vehicles]
    if len(set(types)) != len(types):
        raise c.fail("two [[vehicle]] tables have the same type")
    labels = [v.label for v in vehicles]
    if len(set(labels)) != len(labels):  # (vehicle ids are LABEL-k: they would collide)
        same = sorted({t for t in types if labels.count(t.upper()) > 1})
        raise c.fail(f"vehicle types {', '.join(map(repr, same))} differ only in case "
                     "(their vehicles' ids would be the same)")
    for v in vehicles:
        if v.stows is not None and v.stows not in types:
            raise c.fail(f"vehicle {v.type!r}: stows unknown vehicle type {v.stows!r}")
        if v.carried:
            carriers = [w for w in vehicles if w.stows == v.type]
            room = sum(w.count * w.stowed_count for w in carriers)
            if not carriers:
                raise c.fail(f"vehicle {v.type!r} is carried but no vehicle stows it")
            if v.count > room:
                raise c.fail(f"{v.count} {v.type} vehicles but stowage for only {room} "
                             f"({' + '.join(f'{w.count} x {w.stowed_count}' for w in carriers)})")
    order = c.choice(doc, "task_order", "mission", TASK_ORDERS)
    for role in MACHINES[order].roles_needed:
        if not any(role in v.roles for v in vehicles):
            raise c.fail(f"task_order {order!r} needs a vehicle with the {role!r} role")
    if not any("plan" in v.roles for v in vehicles):
        raise c.fail("no vehicle has the 'plan' role (someone must solve the assignment)")
    t = c.table(doc.get("timing"), "timing", {"major_step_s", "dynamics_step_s", "duration_s"})
    timing = Timing(c.num(t, "major_step_s", "[timing]", 0.1, positive=True),
                    c.num(t, "dynamics_step_s", "[timing]", 0.01, positive=True),
                    c.num(t, "duration_s", "[timing]", 600.0, positive=True))
    ratio = timing.major_step_s / timing.dynamics_step_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise c.fail("[timing]: major_step_s must be a whole multiple of dynamics_step_s")
    s = c.table(doc.get("search"), "search", {"pattern", "area_m", "spacing_m", "radius_m",
                                                "inset_m"})
    area = s.get("area_m")
    if area is not None:
        if (not isinstance(area, list) or len(area) != 4
                or not all(isinstance(v, int | float) for v in area)
                or not (area[0] < area[2] and area[1] < area[3])):
            raise c.fail("[search]: area_m must be [xmin, ymin, xmax, ymax] with min < max")
        area = tuple(float(v) for v in area)
    search = Search(c.choice(s, "pattern", "[search]", PATTERNS, "serpentine"), area,
                    (c.num(s, "spacing_m", "[search]", 400.0, positive=True)
                     if "spacing_m" in s else None),
                    c.num(s, "radius_m", "[search]", 400.0, positive=True),
                    c.num(s, "inset_m", "[search]", 150.0, lo=0.0))
    pl = c.table(doc.get("planning"), "planning", set(Planning.__dataclass_fields__))
    dflt = Planning()
    planning = Planning(
        value_time_s=c.num(pl, "value_time_s", "[planning]", dflt.value_time_s, positive=True),
        replan_s=c.num(pl, "replan_s", "[planning]", dflt.replan_s, positive=True),
        auction_eps=c.num(pl, "auction_eps", "[planning]", dflt.auction_eps, positive=True),
        auction_round_s=c.num(pl, "auction_round_s", "[planning]", dflt.auction_round_s,
                              lo=0.0),
        auction_max_rounds=c.integer(pl, "auction_max_rounds", "[planning]",
                                     dflt.auction_max_rounds, lo=1),
        max_looks=c.integer(pl, "max_looks", "[planning]", dflt.max_looks, lo=1),
        relook_sep_deg=c.num(pl, "relook_sep_deg", "[planning]", dflt.relook_sep_deg,
                             lo=0.0, hi=180.0),
        max_attempts=c.integer(pl, "max_attempts", "[planning]", dflt.max_attempts, lo=0),
        status_period_s=c.num(pl, "status_period_s", "[planning]", dflt.status_period_s,
                              positive=True),
        report_retry_s=c.num(pl, "report_retry_s", "[planning]", dflt.report_retry_s,
                             positive=True),
        task_timeout_s=c.num(pl, "task_timeout_s", "[planning]", dflt.task_timeout_s,
                             positive=True),
    )
    i = c.table(doc.get("identification"), "identification",
                {"threshold", "designation_sigma_m", "designation_heading_sigma_deg",
                 "confusion", "refine_estimate", "look_sigma_m", "look_heading_sigma_deg"})
    conf = i.get("confusion")
    if conf is not None:
        arr = np.asarray(conf, dtype=float) if isinstance(conf, list) else np.zeros((0,))
        if (arr.ndim != 2 or arr.shape[0] != arr.shape[1] or (arr < 0).any()
                or not np.allclose(arr.sum(axis=1), 1.0)):
            raise c.fail("[identification]: confusion must be a square matrix whose rows are "
                         "probabilities summing to 1 (one row per target type number)")
        conf = tuple(tuple(float(x) for x in row) for row in arr)
    refine = i.get("refine_estimate", True)
    if not isinstance(refine, bool):
        raise c.fail("[identification]: refine_estimate must be true or false")
    ident = IdentificationSpec(c.num(i, "threshold", "[identification]", 0.9, lo=0.0, hi=1.0),
                               c.num(i, "designation_sigma_m", "[identification]", 3.0, lo=0.0),
                               c.num(i, "designation_heading_sigma_deg", "[identification]",
                                     10.0, lo=0.0, hi=180.0),
                               conf, refine,
                               c.num(i, "look_sigma_m", "[identification]", 1.0, lo=0.0),
                               c.num(i, "look_heading_sigma_deg", "[identification]", 5.0,
                                     lo=0.0, hi=180.0))
    a = c.table(doc.get("attack"), "attack", {"kill_probability", "bda_error_probability",
                                              "hit_radius_m"})
    attack = AttackSpec(c.num(a, "kill_probability", "[attack]", 0.8, lo=0.0, hi=1.0),
                        c.num(a, "bda_error_probability", "[attack]", 0.0, lo=0.0, hi=1.0),
                        c.num(a, "hit_radius_m", "[attack]", 20.0, positive=True))
    comms = _comms(c, doc.get("comms"), set(types) | {"ground"})
    n_vehicles = sum(v.count for v in vehicles)
    if comms.delay_matrix_s is not None and len(comms.delay_matrix_s) not in (n_vehicles,
                                                                              n_vehicles + 1):
        raise c.fail(f"[comms]: delay_matrix_s is {len(comms.delay_matrix_s)} x "
                     f"{len(comms.delay_matrix_s)} but the mission has {n_vehicles} vehicles "
                     f"(N x N, or N + 1 with the ground last)")
    r = c.table(doc.get("recovery"), "recovery", {"enabled", "point_m", "radius_m",
                                                  "reserve_s"})
    enabled = r.get("enabled", True)
    if not isinstance(enabled, bool):
        raise c.fail("[recovery]: enabled must be true or false")
    point = r.get("point_m")
    if point is not None:
        if (not isinstance(point, list) or len(point) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool)
                           and math.isfinite(v) for v in point)):
            raise c.fail("[recovery]: point_m must be [x, y] in metres")
        point = (float(point[0]), float(point[1]))
    recovery = RecoverySpec(enabled, point, c.num(r, "radius_m", "[recovery]", 40.0,
                                                  positive=True),
                            c.num(r, "reserve_s", "[recovery]", 60.0, lo=0.0))
    return Mission(
        wind=_wind(c, doc.get("wind")),
        name=name,
        description=str(doc.get("description", "")),
        task_order=order,
        assignment=c.choice(doc, "assignment", "mission", ASSIGNMENTS, "iterative"),
        timing=timing, search=search, planning=planning, identification=ident, attack=attack,
        comms=comms, vehicles=vehicles, path=p, doc=doc, recovery=recovery,
    )


_WIND_KEYS = {"profile", "speed_m_s", "ref_height_m", "from_deg", "exponent", "roughness_m",
              "shear_per_s", "blend_m", "turbulence"}
_TURBULENCE_KEYS = {"intensity", "w20_m_s", "sigma_w_m_s"}


def _turbulence(c: _Check, raw: Any) -> TurbulenceSpec | None:
    """``[wind] turbulence``: an intensity name, or a table with exactly one of
    ``intensity``, ``w20_m_s`` and ``sigma_w_m_s``."""
    if raw is None:
        return None
    if isinstance(raw, str):
        raw = {"intensity": raw}
    if not isinstance(raw, dict):
        raise c.fail("[wind]: turbulence must be none, light, moderate or severe, or a table "
                     "{ intensity = ..., or w20_m_s = ..., or sigma_w_m_s = ... }, found "
                     f"{raw!r}")
    t = c.table(raw, "wind.turbulence", _TURBULENCE_KEYS)
    if len(t) != 1:
        raise c.fail("[wind.turbulence]: give exactly one of intensity, w20_m_s and "
                     f"sigma_w_m_s (found {', '.join(sorted(t)) or 'none'})")
    if "intensity" in t:
        name = t["intensity"]
        if not isinstance(name, str):
            raise c.fail(f"[wind.turbulence]: intensity must be a name, found {name!r}")
        try:
            return turbulence_spec(intensity=name)
        except ValueError as exc:
            raise c.fail(f"[wind.turbulence]: {exc}") from exc
    if "w20_m_s" in t:
        return turbulence_spec(w20_mps=c.num(t, "w20_m_s", "[wind.turbulence]", lo=0.0))
    return turbulence_spec(sigma_w_mps=c.num(t, "sigma_w_m_s", "[wind.turbulence]", lo=0.0))


def _wind(c: _Check, raw: Any) -> AmbientWind:
    w = c.table(raw, "wind", _WIND_KEYS)
    if not w:
        return AmbientWind()
    kind = c.choice(w, "profile", "[wind]", ("none", *PROFILE_KINDS), "none")
    blend = c.num(w, "blend_m", "[wind]", DEFAULT_BLEND_M, lo=0.0)
    turbulence = _turbulence(c, w.get("turbulence"))
    if kind == "none":
        return AmbientWind(ZERO, blend, turbulence)
    dflt = BackgroundProfile()
    shear = w.get("shear_per_s")
    try:
        profile = BackgroundProfile(
            kind=kind,
            speed_mps=c.num(w, "speed_m_s", "[wind]", lo=0.0),
            ref_height_m=c.num(w, "ref_height_m", "[wind]", dflt.ref_height_m, positive=True),
            from_deg=c.num(w, "from_deg", "[wind]", dflt.from_deg),
            exponent=c.num(w, "exponent", "[wind]", dflt.exponent),
            roughness_m=c.num(w, "roughness_m", "[wind]", dflt.roughness_m, positive=True),
            shear_per_s=None if shear is None else c.num(w, "shear_per_s", "[wind]"),
        )
    except ParameterError as exc:
        raise c.fail(f"[wind]: {exc}") from exc
    return AmbientWind(profile, blend, turbulence)


def load_mission(path: str | os.PathLike[str],
                 overrides: dict[str, Any] | None = None) -> Mission:
    """Read and validate a mission file (:class:`InputError` naming it on any problem).

    ``overrides``: ``{dotted path: value}`` set in the document before it is checked
    (``mission run --set``; :mod:`counter_cli.mission.paths`): a path that leads nowhere is a
    :class:`ParameterError` naming ``--set``, a value the mission refuses an
    :class:`InputError` naming the file, as if the file said it."""
    doc = load_toml(path)
    if overrides:
        from counter_cli.mission import paths as P

        try:
            doc = P.set_paths(doc, overrides)
        except P.PathError as exc:
            raise ParameterError(f"--set: {exc}") from exc
        try:
            return parse_mission(doc, path)
        except InputError as exc:  # (say where the value came from: not the file)
            raise InputError(f"{exc.message} (with --set {', '.join(overrides)})",
                             path) from exc
    return parse_mission(doc, path)


def parse_overrides(items: dict[str, Any] | list[str] | tuple[str, ...] | None
                    ) -> dict[str, Any]:
    """``["vehicle.mav.visibility=line-of-sight", "planning.max_looks=6"]`` ->
    ``{path: value}``: each value is read as a TOML value (``6``, ``true``, ``[1, 2]``,
    ``"text"``), or else taken as a bare string (``line-of-sight``). A table (a pipeline's
    ``overrides``) is taken as it is once its paths are checked. Malformed items are a
    :class:`ParameterError` naming ``--set``."""
    out: dict[str, Any] = {}
    if isinstance(items, dict):
        for path, value in items.items():
            if not isinstance(path, str) or any(not p for p in path.split(".")):
                raise ParameterError(f"--set: {path!r} is not a dotted mission path")
            out[path] = value
        return out
    for item in items or ():
        path, eq, text = str(item).partition("=")
        path, text = path.strip(), text.strip()
        if not eq or not path or not text or any(not p for p in path.split(".")):
            raise ParameterError(f"--set: expected PATH=VALUE (e.g. "
                                 f"vehicle.mav.visibility=line-of-sight), got {item!r}")
        out[path] = toml_or_text(text)
    return out
