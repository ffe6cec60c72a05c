"""The mission's runtime records: routes, tasks, a vehicle's state and a planner's picture of
the others (what :class:`counter_cli.mission.loop.MissionLoop` and its parts share)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from counter_cli.mission.mission_file import VehicleSpec
from counter_cli.sensors.model import Sensor
from counter_cli.vehicles.vehicle_file import Vehicle

LOOK_ROLES = {"identify", "classify", "verify"}


@dataclass
class Route:
    """Waypoints ``(k, 3)`` ENU (z = altitude) and the leg being flown; ``cyclic`` routes wrap,
    others end (``done``) after the last waypoint; a route of one point is an orbit."""

    wp: np.ndarray
    cyclic: bool = False
    leg: int = 1
    done: bool = False
    uid: int = field(default_factory=itertools.count().__next__)  # identifies its waypoints


@dataclass
class Task:
    target: int
    kind: str  # identify | classify | attack | verify
    heading_deg: float | None = None
    tried: list[float] = field(default_factory=list)
    fruitless: list[float] = field(default_factory=list)  # pass headings that gave no look
    passes: int = 0
    claim_s: float = math.inf  # the ETA it was assigned with (settles double claims)
    valid_looks: int = 0  # usable looks of the vehicle on the target when the pass began


class Known(dict):
    """A planner's picture of the others: row -> their last reported ``(pos, course, task
    target, task kind)``. Counts its changes (``version``), every mutating method included, so
    the re-plan key re-reads it only after a change."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.version = 0

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        self.version += 1

    def __delitem__(self, key) -> None:
        super().__delitem__(key)
        self.version += 1

    def __ior__(self, other):
        self.version += 1
        return super().__ior__(other)

    def pop(self, *args):
        self.version += 1
        return super().pop(*args)

    def popitem(self):
        self.version += 1
        return super().popitem()

    def clear(self) -> None:
        self.version += 1
        super().clear()

    def update(self, *args, **kwargs) -> None:
        self.version += 1
        super().update(*args, **kwargs)

    def setdefault(self, key, default=None):
        self.version += 1
        return super().setdefault(key, default)


@dataclass
class Agent:
    """Runtime state of one vehicle (a row of the fleet)."""

    id: str
    row: int
    spec: VehicleSpec
    airframe: Vehicle
    sensor: Sensor
    alt_m: float
    carrier: int = -1  # row of the carrier while stowed
    route: Route | None = None
    task: Task | None = None
    t_launch_s: float = 0.0
    search_route: np.ndarray | None = None
    looks: dict[int, list[tuple[float, float]]] = field(default_factory=dict)  # own looks
    # planner view: row -> (target, t_assigned) and row -> last reported (pos, course, task)
    assigned: dict[int, tuple[int, float]] = field(default_factory=dict)
    known: dict[int, tuple[np.ndarray, float, int, str | None]] = field(default_factory=Known)
    pending_reports: dict[int, tuple[float, dict]] = field(default_factory=dict)
    attempts: dict[int, int] = field(default_factory=dict)
    failed: set[tuple[int, int]] = field(default_factory=set)  # (row, target) look plans failed
    abandoned: set[int] = field(default_factory=set)
    exhausted: set[int] = field(default_factory=set)  # abandoned while no vehicle has a pass
    # target -> headings (deg) of this vehicle's passes that gave no usable look (not re-flown)
    fruitless: dict[int, list[float]] = field(default_factory=dict)
    # ownership (ownership.py): the row of the planner that may task this vehicle (-1: none);
    # for a planner, the rows it knows it owns, the latest bids heard from vehicles it does
    # not own (row -> (t_sent_s, owner id, {target: eta_s})), when it last asked for a
    # vehicle for each target, the vehicles it handed over (row -> receiver row), and since
    # when its own vehicles have bid on each target without a break
    owner: int = -1
    owns: set[int] = field(default_factory=set)
    bids_heard: dict[int, tuple[float, str, dict[int, float]]] = field(default_factory=dict)
    handover_asked: dict[int, float] = field(default_factory=dict)
    handed: dict[int, int] = field(default_factory=dict)
    # target -> (first, latest) time its own vehicles bid on it, s
    bids_out: dict[int, tuple[float, float]] = field(default_factory=dict)
    returning: bool = False  # flying to the recovery point (takes no tasks)
    t_landed_s: float | None = None  # when it was recovered (its battery stops draining)

    def has(self, role: str) -> bool:
        return role in self.spec.roles

    @property
    def searcher(self) -> bool:
        return "search" in self.spec.roles

    @property
    def looker(self) -> bool:
        return not LOOK_ROLES.isdisjoint(self.spec.roles)
