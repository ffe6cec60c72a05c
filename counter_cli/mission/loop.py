"""The mission loop: vehicles, sensors, comms, beliefs and assignment at a fixed major step.

Each major step (``timing.major_step_s``, 0.1 s like MultiUAV2):

1. the 6-DOF fleet (:class:`counter_cli.vehicles.simulation.Simulation`) advances
   ``major / dynamics_step`` substeps (100 Hz) under the commands set at the start of the step;
2. stowed vehicles ride with their carrier; crashes (ground contact from the integrator,
   buildings: the step's flown segment against the building meshes) and empty batteries end a
   vehicle (its state is frozen, its phase says why -- never a NaN); pop-up targets due appear
   and live threats draw their kills (:mod:`~counter_cli.mission.threats`);
3. messages due by now are delivered and handled (beliefs merge, tasks, acknowledgements);
4. sensors: footprints with the visibility rules; searchers detect and designate (with a
   position estimate); lookers take a look when a visible target leaves the footprint
   (MultiUAV2), valued with the heading-dependent ATR template gated by resolution;
5. processors combine looks (the best pair whose type estimates agree,
   :mod:`~counter_cli.mission.identification`); at the threshold the target is
   identified/classified and the decision is reported -- for the operator it counts when the
   report arrives; each vehicle refines its estimate of the target's pose from the looks;
6. behaviours advance (routes end, passes end, re-look headings, attacks, verification);
7. planners re-plan (on events, and at least every ``replan_s``): free capable vehicles x
   open tasks, by the mission's assignment algorithm; stowed vehicles are released with their
   carrier's state;
8. guidance turns each vehicle's route (or orbit) into autopilot commands; a row is logged.

The continuous per-step work is compiled, each part beside its numpy reference path and giving
its bits: sensing (:mod:`~counter_cli.mission.sensing`), the ends of step 2
(:mod:`~counter_cli.mission.hazards`), guidance (:mod:`~counter_cli.mission.route_guidance`)
and the log row (:mod:`~counter_cli.mission.record`); Python handles what happens (events,
messages, plans). Steps where nothing happens run many at a time in one compiled call
(:mod:`~counter_cli.mission.core`, driven by :mod:`~counter_cli.mission.stepping`), with the
same bits as the step-by-step path.

Randomness: one generator per consumer, spawned from the run's seed in a fixed order
(:data:`CONSUMERS`), so adding a consumer never changes another's draws.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from counter_cli.city.model import City
from counter_cli.mission import behaviours as bh
from counter_cli.mission import hazards as hz
from counter_cli.mission import identification as idn
from counter_cli.mission import look_geometry as lg
from counter_cli.mission.agents import Agent, Known, Route, Task  # noqa: F401 (re-exported)
from counter_cli.mission.arrays import Hazards, LogBuffers, LogRow, Scene, Vehicles
from counter_cli.mission.bidding import AuctionRun, Bidding
from counter_cli.mission.comms import Comms
from counter_cli.mission.dubins import heading_vector, path_to_standoff
from counter_cli.mission.messaging import Messaging
from counter_cli.mission.mission_file import Mission
from counter_cli.mission.ownership import Ownership
from counter_cli.mission.planning import Planning
from counter_cli.mission.record import SteadyWindMemo, record_row
from counter_cli.mission.route_guidance import TeamGuidance
from counter_cli.mission.runfiles import PHASES, TrajectoryLog
from counter_cli.mission.search import (
    default_area,
    lane_spacing,
    search_route,
    split_area,
    swath_width_m,
)
from counter_cli.mission.sensing import MissionSensing, SenseState, sense_numpy
from counter_cli.mission.stepping import Stepping
from counter_cli.mission.tasks import DETECTED, MACHINES, UNDETECTED, Beliefs
from counter_cli.mission.threats import Threats, threat_generator
from counter_cli.mission.trips import battery_plenty, distance_bound_m, surely_outside
from counter_cli.mission.wind_coverage import grid_box_m, grid_time_fraction
from counter_cli.roads.lookup import RoadIndex
from counter_cli.sensors import atr
from counter_cli.sensors.los import LineOfSight
from counter_cli.sensors.model import Sensor
from counter_cli.sensors.team import TeamSensing
from counter_cli.targets.model import TargetSet
from counter_cli.vehicles.control.control_common import Commands
from counter_cli.vehicles.control.trim import state_for, trim_level
from counter_cli.vehicles.dynamics.aircraft import Fleet
from counter_cli.vehicles.simulation import Simulation
from counter_cli.vehicles.vehicle_file import Vehicle
from counter_cli.wind.field import GridWind

# Look planning of vehicles that do not search (_local_pass; docs/mission.md, "Look passes on
# any city"), metres and degrees: a route clears the roofs within ROUTE_MARGIN_M of it (the
# path follower's cross-track error in turns and the wingspan), a straight pass those within
# PASS_MARGIN_M; it descends to the pass at DESCENT_SLOPE (from where it is, as after its
# release, at RELEASE_DESCENT_SLOPE over the transit and the run-in: the MAV comes down at
# about 0.4) and climbs out at CLIMB_SLOPE (m per m flown, well inside what the MAV flies);
# its run-in leaves SETTLE_TURNS turn radii to settle out of the turn (in a tailwind the turn
# is wider than its Dubins circle) before the camera's look window. The window is sampled
# every LOOK_SAMPLE_M (about two major steps of a MAV) and a pass needs LOOK_RUN_M of it
# running over the target's road (TRACK_TOL_M either side of the line too when the pass is
# more than AXIS_TOL_DEG off the road's axis) with a line of sight; candidate headings every
# HEADING_STEP_DEG (the bundled relook_sep_deg).
ROUTE_MARGIN_M = 15.0
PASS_MARGIN_M = 8.0
SETTLE_TURNS = 1.5
DESCENT_SLOPE = 0.3
RELEASE_DESCENT_SLOPE = 0.3
CLIMB_SLOPE = 0.25
LOOK_SAMPLE_M = 4.0
LOOK_RUN_M = 16.0
TRACK_TOL_M = 4.0
AXIS_TOL_DEG = 5.0
HEADING_STEP_DEG = 15.0

CONSUMERS = ("designation", "identification", "comms", "attack", "bda")
STOWED, FLYING, LANDED, CRASHED, BATTERY_OUT = (PHASES.index(p) for p in PHASES)


def road_axis(road_geom, xy: np.ndarray, radius_m: float = 40.0):
    """Direction of a road near a point and the point's foot on the road's centre line:
    the long axis of the minimum rotated rectangle of the road within ``radius_m``.
    Returns ``(heading_deg in [0, 180), (2,) centre-line point)`` or None off the road."""
    local = road_geom.intersection(shapely.Point(float(xy[0]), float(xy[1])).buffer(radius_m))
    if local.is_empty:
        return None
    rect = np.asarray(local.minimum_rotated_rectangle.exterior.coords)[:4]
    sides = np.diff(np.vstack([rect, rect[:1]]), axis=0)
    longest = sides[np.argmax(np.hypot(sides[:, 0], sides[:, 1]))]
    u = longest / max(float(np.hypot(*longest)), 1e-9)
    centre = rect.mean(axis=0)
    foot = centre + float(np.dot(np.asarray(xy, float) - centre, u)) * u
    return float(np.mod(np.degrees(np.arctan2(u[0], u[1])), 180.0)), foot


class MissionLoop(Stepping, Messaging, Planning, Bidding, Ownership):
    """One mission run (owns the simulation, the comms and the logs). See the module docs.

    Args:
        mission: the mission.
        city: the city (with meshes: line of sight and building crashes).
        roads: road index (the road rule) and road geometries by index.
        wind_fn: ``f(t, pos (n, 3)) -> (n, 3)`` or None.
        targets: the targets (truth).
        seed: the run's seed.
        duration_s: simulated time (default: the mission's).
        los: the city's line of sight, when the caller keeps one (default: built here).
        trims: a memo of level trims the caller keeps across runs of the same vehicle files,
            keyed (type, airspeed, altitude); filled here (default: every type trimmed here).
        team_files: vehicle type -> its airframe and sensor, read by the caller from the
            files the mission names (:func:`counter_cli.mission.stage.read_team_files`).
    """

    def __init__(self, mission: Mission, city: City, roads: RoadIndex | None,
                 road_geoms: list, wind_fn, targets: TargetSet, seed: int,
                 duration_s: float | None = None, los: LineOfSight | None = None,
                 trims: dict | None = None, *,
                 team_files: dict[str, tuple[Vehicle, Sensor]]) -> None:
        self.m = mission
        self.city = city
        self.roads = roads
        self.targets = targets
        self.machine = MACHINES[mission.task_order]
        self.duration_s = float(duration_s if duration_s is not None else mission.timing.duration_s)
        self.dt = mission.timing.major_step_s
        self.substeps = int(round(self.dt / mission.timing.dynamics_step_s))
        kids = np.random.SeedSequence(int(seed)).spawn(len(CONSUMERS))
        self.rng = {name: np.random.default_rng(s) for name, s in zip(CONSUMERS, kids,
                                                                       strict=True)}
        # A LineOfSight is built once per city and only read: a study's worker passes the
        # one it keeps for its city (``los``) instead of building it for every run.
        self.los = LineOfSight(city) if los is None else los
        self._trims = trims
        self._team_files = team_files
        self.max_roof_m = max((b.roof_m for b in city.buildings), default=0.0)
        # the roofs near a route, for the altitude of vehicles that do not search
        self.roofs = lg.RoofIndex([b.footprint for b in city.buildings],
                                  [b.roof_m for b in city.buildings])
        self.events: list[dict[str, Any]] = []
        self.t = 0.0
        nt = len(targets)
        self.txy = np.asarray(targets.pos_enu_m, float).reshape(nt, 2)
        self.killed = np.zeros(nt, bool)
        self.reported_type = np.full(nt, -1, dtype=np.int64)
        # pop-up targets and threats (from the targets file; inert when it has neither)
        self.threats = Threats(targets, self.dt)
        self._seed = int(seed)
        self._threat_rng: np.random.Generator | None = None  # (made at the first draw)
        self.t_reported = np.full(nt, np.nan)
        # On-road targets are approached along their road, on its centre line (the road rule
        # needs the MAV over the same road when it sees the target).
        self.road_dir: list[float | None] = []
        self.road_foot = self.txy.copy()
        self.target_road = (None if roads is None
                            else roads.road_at(self.txy[:, 0], self.txy[:, 1]))
        for j in range(nt):
            axis = None
            if roads is not None:
                k = int(self.target_road[j])
                if k >= 0:
                    axis = road_axis(road_geoms[k], self.txy[j])
            self.road_dir.append(None if axis is None else axis[0])
            if axis is not None:
                self.road_foot[j] = axis[1]
        self._build_team()
        self.beliefs = Beliefs([a.id for a in self.agents] + ["ground"], nt)
        self._build_step_tables()
        self._build_ownership()
        # agent -> target -> (3,) estimate: x, y (ENU m) and the target's heading (deg)
        self.estimate = {a.id: {} for a in self.agents}
        # processor -> target -> {(looker, look number): (value, heading_deg)}
        self.look_store: dict[str, dict[int, dict[tuple[str, int], tuple[float, float]]]] = {
            a.id: {} for a in self.agents}
        # holder -> target -> {(looker, look number): its type estimate and measured pose}:
        # every look the holder knows, its own too (what pairing and refinement read)
        self.look_est: dict[str, dict[int, dict[tuple[str, int], idn.LookEstimate]]] = {
            a.id: {} for a in self.agents}
        # holder -> target -> (3,) the estimate refined from those looks' poses
        self.refined: dict[str, dict[int, np.ndarray]] = {a.id: {} for a in self.agents}
        self.atr_best = np.zeros(nt)
        # planner -> its auction in progress, and how many it has held (bidding.py)
        self._auctions: dict[str, AuctionRun] = {}
        self._auction_count: dict[str, int] = {}
        kinds = {a.id: a.spec.type for a in self.agents} | {"ground": "ground"}
        # (a status to the ground feeds the operator's picture: nothing in the run acts on
        # it, see _handle)
        self.comms = Comms(mission.comms, kinds, self.rng["comms"], self.los,
                           unacted=[("ground", "status")],
                           node_order=[a.id for a in self.agents])
        for a in self.agents:  # views of the positions copied from the state each step
            self.comms.positions[a.id] = self._comms_pos[a.row]
        self.link_up = {a.id: None for a in self.agents}
        # what the sensors saw this step (written by _sense, logged by record)
        self._build_sensing()
        self.prev_pos = self.sim.y[:, :3].copy()
        self.prev_vel = self.sim.y[:, 3:6].copy()
        self._build_kernel_state()
        self.log = TrajectoryLog(
            vehicle_ids=[a.id for a in self.agents],
            vehicle_types=[a.spec.label for a in self.agents],
            target_ids=list(targets.ids), target_xy_m=self.txy,
            target_heading_deg=np.asarray(targets.heading_deg, float),
            target_states=list(self.machine.states))
        self._team_guidance: TeamGuidance | None = None
        self._plan_idle = False  # see _plan
        self.next_plan_s = 0.0
        self._planned_on: tuple | None = None
        self.next_status_s = 0.0
        self.next_link_s = 0.0
        self._cmd: Commands | None = None
        self._turbulence = None  # the run's gusts (mission.turbulence.attach), or None
        self.wind_grid_box: tuple[float, ...] | None = None  # the CFD grid's box (set_wind)
        self.commands = self._guidance()
        self._build_core()

    # --- setup ----------------------------------------------------------------------------
    def _area(self) -> tuple[float, float, float, float]:
        if self.m.search.area_m is not None:
            return self.m.search.area_m
        return default_area(self.city.bounds_xy(), self.m.search.inset_m)

    def _build_team(self) -> None:
        m = self.m
        types, trims, ids = [], [], []
        frames_by_type: dict[str, int] = {}
        sensors: dict[str, Sensor] = {}
        for v in m.vehicles:
            veh, sensors[v.type] = self._team_files[v.type]
            alt = v.alt_m
            if v.avoid_buildings and "search" in v.roles:
                # a searcher flies over the whole area: above its tallest roof; the others fly
                # each route above the roofs along it (_route_alt)
                alt = max(alt, self.max_roof_m + v.building_clearance_m)
            key = (v.type, v.speed_m_s, alt)
            tr = None if self._trims is None else self._trims.get(key)
            if tr is None:
                tr = trim_level(veh, v.speed_m_s, alt)
                if self._trims is not None:
                    self._trims[key] = tr
            if not tr.converged:
                from counter_cli.errors import InputError

                raise InputError(f"vehicle {v.type!r}: its airframe cannot trim level flight at "
                                 f"{v.speed_m_s:g} m/s, {alt:g} m", m.path)
            frames_by_type[v.type] = len(types)
            types.append(veh)
            trims.append((tr, alt))
        self.agents: list[Agent] = []
        for row, (vid, spec) in enumerate(m.vehicle_ids()):
            k = frames_by_type[spec.type]
            ids.append(k)
            self.agents.append(Agent(vid, row, spec, types[k], sensors[spec.type], trims[k][1]))
        self.fleet = Fleet.build(types, ids)
        # Searchers start on their routes (one sector each); carried vehicles are stowed aboard
        # the carriers in order.
        area = self._area()
        searchers = [a for a in self.agents if a.has("search") and not a.spec.carried]
        sectors = split_area(area, len(searchers)) if searchers else []
        y0 = np.zeros((len(self.agents), 13))
        trim_rows = []
        for a in self.agents:
            tr, alt = trims[frames_by_type[a.spec.type]]
            trim_rows.append(tr)
            if a.spec.carried:
                continue
            if a in searchers:
                sec = sectors[searchers.index(a)]
                spacing = lane_spacing(m.search.spacing_m, swath_width_m(a.sensor, alt))
                wp = search_route(m.search.pattern, sec, spacing, m.search.radius_m)
                a.search_route = np.column_stack([wp, np.full(len(wp), alt)])
                start = a.search_route[0]
                nxt = a.search_route[1] if len(wp) > 1 else start + np.array([0, 1.0, 0])
            else:
                start = np.array([area[0], area[1], alt])
                nxt = start + np.array([0.0, 1.0, 0.0])
            d = nxt[:2] - start[:2]
            yaw = math.atan2(d[0], d[1])
            y0[a.row] = state_for(tr.airspeed_m_s, alt, tr.alpha_rad, tr.beta_rad, tr.roll_rad,
                                  yaw=yaw, pos_enu=start)
            if a.search_route is not None:
                a.route = Route(a.search_route, cyclic=True)
        carriers = [a for a in self.agents if a.spec.stows is not None]
        room = {c.row: c.spec.stowed_count for c in carriers}
        for a in self.agents:
            if not a.spec.carried:
                continue
            c = next(c for c in carriers if c.spec.stows == a.spec.type and room[c.row] > 0)
            room[c.row] -= 1
            a.carrier = c.row
            y0[a.row] = y0[c.row]
        self.sim = Simulation(self.fleet, y0, trim_rows, wind_fn=None,
                              dt_s=m.timing.dynamics_step_s)
        self.phase = np.array([STOWED if a.spec.carried else FLYING for a in self.agents])
        self.sim.active[:] = self.phase != STOWED  # stowed rows are frozen (they ride along)

    def set_wind(self, wind_fn) -> None:
        if self.t == 0.0 and (wind_fn is not None or hasattr(self, "_start_wind")):
            # The start states were trimmed to their airspeeds in still air: in the wind the
            # ground velocity is the air-relative velocity plus the wind there (stowed rows
            # share their carrier's position, so they get its velocity).
            y = self.sim.y
            start = (np.zeros((len(y), 3)) if wind_fn is None else
                     np.asarray(wind_fn(0.0, np.ascontiguousarray(y[:, :3])), float))
            y[:, 3:6] += start - getattr(self, "_start_wind", 0.0)  # (once, if set again)
            self._start_wind = start
            self.prev_vel[:] = y[:, 3:6]
            self.commands = self._guidance()
        if type(wind_fn) is GridWind:
            self.wind_grid_box = grid_box_m(wind_fn.grid)
            # A steady field: the log's air data at the end of a step and the next step's
            # dynamics sample the same positions; one evaluation serves both.
            wind_fn = SteadyWindMemo(wind_fn)
        self.sim.wind_fn = wind_fn
        self.sim.model.wind_fn = wind_fn
        self._build_core()

    # --- events ---------------------------------------------------------------------------
    def event(self, name: str, vehicle: str | None = None, target: int | None = None,
              **extra: Any) -> None:
        rec: dict[str, Any] = {"t_s": round(self.t, 6), "type": name}
        if vehicle is not None:
            rec["vehicle"] = vehicle
        if target is not None:
            rec["target"] = self.targets.ids[target]
        rec.update(extra)
        self.events.append(rec)

    # --- guidance -------------------------------------------------------------------------
    def _guidance(self) -> Commands:
        n = len(self.agents)
        y = self.sim.y
        if self._team_guidance is None:
            rows = []
            for a in self.agents:
                g = a.airframe.guidance
                rows.append([g["path_gain_per_m"], math.radians(g["course_approach_deg"]),
                             max(g["loiter_radius_m"], a.spec.turn_radius_m), g["orbit_gain"]])
            self._team_guidance = TeamGuidance(np.array(rows))
            self._alt_default = np.array([a.alt_m for a in self.agents])
            self._speed = np.array([a.spec.speed_m_s for a in self.agents])
        flying = self.phase == FLYING
        routes = []
        for a, f in zip(self.agents, flying.tolist(), strict=True):
            if f and a.route is None:  # nothing to fly: orbit where it is
                a.route = Route(y[a.row, :3].copy()[None, :], done=True)
            routes.append(a.route if f else None)
        # one set of command arrays, rewritten each step (the quiet core writes them too)
        cmd = self._cmd
        if cmd is None:
            cmd = self._cmd = Commands(np.zeros(n), np.zeros(n), self._speed.copy(),
                                       np.zeros(n), np.zeros(n))
        np.copyto(cmd.alt_m, self._alt_default)
        np.arctan2(y[:, 3], y[:, 4], out=cmd.course_rad)
        cmd.course_rate_rad_s.fill(0.0)
        self._team_guidance.commands(routes, y, flying, cmd.alt_m, cmd.course_rad,
                                     cmd.course_rate_rad_s)
        return cmd

    # --- the step -------------------------------------------------------------------------
    def finished(self) -> bool:
        """Whether every target reached its terminal state in the ground's picture (looked at
        afresh only when that picture or a reported type changed)."""
        st = self.beliefs.of("ground")
        key = (st.tobytes(), self.reported_type.tobytes())
        if self._finished_on is not None and self._finished_on[:2] == key:
            return self._finished_on[2]
        done = self.machine.done
        need = np.array([self._terminal_ok(j, st[j], done) for j in range(len(self.targets))])
        out = bool(len(self.targets)) and bool(need.all())
        self._finished_on = (*key, out)
        return out

    def _terminal_ok(self, j: int, s: int, done: int) -> bool:
        if s >= done:
            return True
        # (wide-area search) a decoy classified as a decoy needs nothing more
        return (self.machine.decoy_done and s >= self.machine.decided
                and self.reported_type[j] >= 0
                and not self._is_target_type(int(self.reported_type[j])))

    def _is_target_type(self, type_number: int) -> bool:
        known = self._target_type_cache.get(type_number)
        if known is None:  # the targets never change: look each type up once
            rows = np.flatnonzero(self.targets.type_number == type_number)
            known = bool(self.targets.is_target[rows[0]]) if len(rows) else True
            self._target_type_cache[type_number] = known
        return known

    def _after_dynamics(self) -> None:
        """Stowed vehicles ride along; crashes and empty batteries end vehicles (compiled
        decisions, :mod:`counter_cli.mission.hazards`; Python ends the rows it names)."""
        sim = self.sim
        why = self.hazards.why
        ends = hz.after_dynamics(sim.y, sim.crashed, self.t, self.vehicles, self.hazards,
                                 self.scene)
        if ends < 0:  # a batch for the Embree backend: the line of sight answers
            k = -1 - ends
            h = self.hazards
            h.seg_out[:k] = ~self.los.visible_segments(h.seg_org[:k], h.seg_end[:k])
            ends = hz.finish_ends(sim.y, self.t, self.vehicles, h, k)
        if ends == 0:
            return
        for cause, phase, name, extra in ((hz.GROUND, CRASHED, "crashed", {"cause": "ground"}),
                                          (hz.BUILDING, CRASHED, "crashed",
                                           {"cause": "building"}),
                                          (hz.BATTERY, BATTERY_OUT, "battery_out", {})):
            for r in np.flatnonzero(why == cause):
                self._end(self.agents[r], phase, name, **extra)
        self.prev_pos[:] = sim.y[:, :3]  # in place: the core holds these arrays
        self.prev_vel[:] = sim.y[:, 3:6]

    def _threat_step(self) -> None:
        """After the step's other ends: targets due appear (events), then the live threats'
        kill draws (:meth:`.threats.Threats.kills`); a destroyed carrier takes the vehicles
        stowed aboard with it."""
        th = self.threats
        for j in th.appear(self.t).tolist():
            self.event("target_appeared", None, j, x_m=round(float(self.txy[j, 0]), 3),
                       y_m=round(float(self.txy[j, 1]), 3))
        if self._threat_rng is None:
            self._threat_rng = threat_generator(self._seed)
        for r, j in th.kills(self.sim.y, self.phase == FLYING, self._threat_rng):
            a = self.agents[r]
            tid = self.targets.ids[j]
            self._end(a, CRASHED, "destroyed", cause="threat", threat=tid)
            for b in self.agents:
                if b.carrier == r and self.phase[b.row] == STOWED:
                    self._end(b, CRASHED, "destroyed", cause="carrier", threat=tid)

    def _build_step_tables(self) -> None:
        """Per-row constants and scratch of the compiled per-step parts (after the team)."""
        n = len(self.agents)
        # the rows' mission state the compiled parts read; launch and landing times (NaN: not
        # landed) are kept with the agents' own fields
        self.vehicles = Vehicles(
            self.phase, np.zeros(n, dtype=np.bool_),
            np.array([a.t_launch_s for a in self.agents], dtype=np.float64), np.full(n, np.nan),
            np.array([a.spec.endurance_s for a in self.agents], dtype=np.float64),
            np.array([a.spec.speed_m_s for a in self.agents], dtype=np.float64),
            self.beliefs.state)
        self.scene = Scene(*self.los.tables())
        self._comms_pos = np.zeros((n, 3))  # the radio nodes' positions (rows: vehicles)
        self._comms_nodes: dict[bytes, tuple[list[str], set[str]]] = {}
        self._comms_key: bytes | None = None
        self._finished_on: tuple[bytes, bytes, bool] | None = None
        self._planners = [p for p in self.agents if p.has("plan")]
        self._agent_by_id: dict[str, Agent] = {}
        self._heard_cache: dict[int, tuple[Known, int, tuple]] = {}
        self._target_row: dict[str, int] = {}
        for j, tid in enumerate(self.targets.ids):  # the first of an id, as ids.index finds
            self._target_row.setdefault(tid, j)
        for a in self.agents:  # the first of an id, as a scan of the team would find
            self._agent_by_id.setdefault(a.id, a)
        self._planner_rows = np.array([self.beliefs.row[p.id] for p in self._planners],
                                      dtype=np.int64)
        self._target_type_cache: dict[int, bool] = {}
        self._home = self._recovery_point()

    def _build_kernel_state(self) -> None:
        """The ends' and the log's structures (:mod:`.arrays`; after the sensing memory):
        views of the loop's own arrays, updated in place."""
        n = len(self.agents)
        # the building test's scratch: segments, and marks reused from step to step
        self.hazards = Hazards(np.array([max(a.carrier, 0) for a in self.agents], np.int64),
                               self.prev_pos, self.prev_vel, np.zeros(n, dtype=np.int64),
                               np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, np.int64),
                               np.zeros(n, np.bool_),
                               np.full(len(self.scene.box), -1, dtype=np.int64),
                               np.zeros(1, dtype=np.int64))
        self.log_row = LogRow(self.footprints, self.sensor_on, self.beliefs.of("ground"),
                              self.atr_best, np.zeros((n, 3)))
        self._log_buffers: LogBuffers | None = None

    def _end(self, a: Agent, phase: int, name: str, **extra: Any) -> None:
        self.phase[a.row] = phase
        # Frozen where it ended: inactive rows are neither integrated nor steered. The row keeps
        # its last velocity (the integrator zeroes it on ground contact), so its state still
        # says how it was moving when it ended; the log shows airspeed 0.
        self.sim.active[a.row] = False
        self.sim.y[a.row, 3:6] = self.prev_vel[a.row]
        self.sim.y[a.row, 10:13] = 0.0
        self.comms.alive.discard(a.id)
        self.comms.moved()
        x, y, z = (float(v) for v in self.sim.y[a.row, :3])
        self.event(name, a.id, a.task.target if a.task else None, x_m=round(x, 3),
                   y_m=round(y, 3), z_m=round(z, 3), **extra)
        a.task = None

    # --- sensing --------------------------------------------------------------------------
    def _build_sensing(self) -> None:
        """The sensing memory, and the compiled step when the team qualifies (trapezoid
        sensors with the data their rules use, and targets to see)."""
        n, nt = len(self.agents), len(self.targets)
        self._sense_state = SenseState(n, nt)
        # the log reads these every step; both sensing paths rewrite them in place
        self.footprints = self._sense_state.footprints
        self.sensor_on = self._sense_state.sensor_on
        groups = self._sensor_groups()
        self._sense_order = [a.row for _s, members, _r in groups for a in members]
        self._sensing: MissionSensing | None = None
        sensors = [a.sensor for a in self.agents]
        own_rows = all(self.beliefs.row[a.id] == a.row for a in self.agents)  # see _sense
        if nt and own_rows and TeamSensing.supports(sensors, self.roads, self.los):
            group_of = np.zeros(n, dtype=np.int64)
            for g, (_s, _members, rows) in enumerate(groups):
                group_of[rows] = g
            team = TeamSensing(sensors, self.txy, self.targets.length_m, self.targets.width_m,
                               roads=self.roads, los=self.los, target_road=self.target_road,
                               groups=group_of)
            self._sensing = MissionSensing(team, np.array([a.searcher for a in self.agents]),
                                           np.array([a.looker for a in self.agents]),
                                           self._sense_state)

    def _sense(self) -> None:
        """Footprints and visibility (one compiled call), then the designations and looks."""
        if self._sensing is None:
            self._sense_groups()
            return
        # (the beliefs' first rows are the vehicles', in row order)
        todo = self._sensing.step(self.sim.y, self.phase == FLYING, self.beliefs.state)
        if todo < 0:  # a batch for the Embree backend: this step takes the numpy path
            self._sense_groups()
            return
        if not self.threats.present.all():
            todo = self._hide_absent()
        if todo > 0:
            self._sense_apply()

    def _sense_apply(self) -> None:
        """The designations and looks of the compiled sensing step (in ``_sense_state``)."""
        st = self._sense_state
        for row in self._sense_order:  # the numpy path's order: by sensor group, team order
            a = self.agents[row]
            if a.searcher and st.detect[row].any():
                self._detect(a, np.flatnonzero(st.detect[row]))
            if a.looker and st.taken[row].any():
                for j in np.flatnonzero(st.taken[row]):
                    self._look(a, int(j), bool(st.taken_ident[row, j]),
                               float(st.look_heading_deg[row]))

    def _sense_groups(self) -> None:
        """The numpy path of the sensing step (:func:`.sensing.sense_numpy`: any footprint
        type), then the same designations and looks as the compiled step."""
        groups = getattr(self, "_numpy_groups", None)
        if groups is None:
            groups = self._numpy_groups = [
                (sensor, rows, np.array([a.searcher for a in members], dtype=bool),
                 np.array([a.looker for a in members], dtype=bool))
                for sensor, members, rows in self._sensor_groups()]
        belief = self.beliefs.state[[self.beliefs.row[a.id] for a in self.agents]]
        sense_numpy(self.sim.y, self.phase == FLYING, belief, groups, self.targets, self.txy,
                    self.roads, self.los, self.target_road, self._sense_state)
        if not self.threats.present.all():
            self._hide_absent()
        self._sense_apply()

    def _hide_absent(self) -> int:
        """Targets that have not appeared yet are seen by no sensor: this step's designations
        and looks of them are dropped, and no vehicle remembers seeing them (so a look is taken
        only after a target has been in view since it appeared). Returns the designations and
        looks left to handle."""
        st = self._sense_state
        absent = ~self.threats.present
        st.detect[:, absent] = False
        st.taken[:, absent] = False
        st.prev_visible[:, absent] = False
        return int(st.detect.sum() + st.taken.sum())

    def _detect(self, a: Agent, seen: np.ndarray) -> None:
        st = self.beliefs.of(a.id)
        for j in seen:
            j = int(j)
            if st[j] != UNDETECTED:
                continue
            ident = self.m.identification
            err_xy = self.rng["designation"].normal(0.0, ident.designation_sigma_m, 2)
            err_h = self.rng["designation"].normal(0.0, ident.designation_heading_sigma_deg)
            est = np.array([*(self.txy[j] + err_xy),
                            float(np.mod(self.targets.heading_deg[j] + err_h, 360.0))])
            self.estimate[a.id][j] = est
            self.beliefs.adopt(a.id, j, int(self.beliefs.epoch[self.beliefs.row[a.id], j]),
                               DETECTED)
            self.event("designated", a.id, j, x_m=round(float(est[0]), 3),
                       y_m=round(float(est[1]), 3), heading_deg=round(float(est[2]), 3))
            r = self.beliefs.row[a.id]
            self.send(a, "all", "designation",
                      {"target": self.targets.ids[j], "epoch": int(self.beliefs.epoch[r, j]),
                       "state": "detected", "by": a.id,
                       "estimate": [round(float(v), 3) for v in est]})

    def _look(self, a: Agent, j: int, resolved: bool, heading_deg: float) -> None:
        st = self.beliefs.of(a.id)
        if st[j] == UNDETECTED:
            return  # not a known target: MultiUAV2 only processes designated ones
        value = 0.0
        if resolved:
            value = float(atr.single_look(atr.aspect_rad(heading_deg, self.targets.heading_deg[j]),
                                          self.targets.length_m[j], self.targets.width_m[j]))
        a.looks.setdefault(j, []).append((value, heading_deg))
        est = self._look_estimate(j, value)
        self.look_est[a.id].setdefault(j, {})[(a.id, len(a.looks[j]) - 1)] = est
        extra: dict[str, Any] = {}
        if self.m.identification.confusion is not None:  # (else: the true type, no draw)
            extra["type_estimate"] = est.type_number
        if est.pose is not None:
            self._refresh_estimate(a.id, j)
            extra["pose"] = [round(x, 3) for x in est.pose]
        self.event("look", a.id, j, heading_deg=round(heading_deg, 3), atr=round(value, 6),
                   **extra)
        task = a.task
        if task is not None and task.kind == "verify" and task.target == j:
            self._verify(a, j)
            return
        if task is not None and task.kind == "attack":
            return
        if a.has("process"):
            k = len(a.looks[j]) - 1
            self.look_store[a.id].setdefault(j, {})[(a.id, k)] = (value, heading_deg)
            self._process(a, j)
        self._report_looks(a, j)

    def _look_estimate(self, j: int, value: float) -> idn.LookEstimate:
        """A look's type estimate and its measurement of the target's pose; none for a look
        too coarse to count (value 0). Both come from the ``identification`` generator, per
        usable look: one uniform for the type (only with a confusion matrix), then three
        normals for the pose (only with ``refine_estimate``)."""
        if not value > 0.0:
            return idn.LookEstimate(idn.NO_TYPE, None)
        ident = self.m.identification
        rng = self.rng["identification"]
        ty = idn.draw_look_type(int(self.targets.type_number[j]), ident.confusion, rng)
        pose = None
        if ident.refine_estimate:
            pose = idn.measure_pose(self.txy[j], float(self.targets.heading_deg[j]),
                                    ident.look_sigma_m, ident.look_heading_sigma_deg, rng)
        return idn.LookEstimate(ty, pose)

    def _refresh_estimate(self, holder: str, j: int) -> None:
        """``holder``'s estimate of target j (``refined``): its designation estimate fused
        with the poses of the looks it knows (:func:`.identification.refine_pose`)."""
        poses = [e.pose for e in self.look_est[holder].get(j, {}).values() if e.pose is not None]
        if not poses:
            return
        ident = self.m.identification
        self.refined[holder][j] = idn.refine_pose(
            self.estimate[holder].get(j), ident.designation_sigma_m,
            ident.designation_heading_sigma_deg, poses, ident.look_sigma_m,
            ident.look_heading_sigma_deg)

    def _look_entries(self, holder: str, j: int, by: str, k: int, value: float,
                      heading_deg: float) -> list:
        """Look ``(by, k)`` on target j as ``holder``'s messages carry it: ``[value,
        heading_deg]``, then its type estimate when the mission has a confusion matrix or
        refines estimates, then the measured pose ``x_m, y_m, heading_deg`` when it has one
        (rounded; without either the entry is what it was before per-look estimates)."""
        out: list = [round(value, 9), round(heading_deg, 6)]
        ident = self.m.identification
        if ident.confusion is None and not ident.refine_estimate:
            return out
        est = self.look_est[holder].get(j, {}).get((by, k))
        if est is None:  # (a look stored without one, only in hand-made tests: the identity's)
            out.append(int(self.targets.type_number[j]) if value > 0.0 else idn.NO_TYPE)
        else:
            out.append(est.type_number)
        if est is not None and est.pose is not None:
            out.extend(round(x, 3) for x in est.pose)
        return out

    def _learn_look(self, holder: str, j: int, by: str, k: int, entry: list) -> None:
        """One look ``entry`` (:meth:`_look_entries`) into ``holder``'s stores. An entry
        without a type (no confusion matrix: the identity) has the true type when usable."""
        value = float(entry[0])
        self.look_store[holder].setdefault(j, {})[(by, k)] = (value, float(entry[1]))
        if len(entry) > 2:
            ty = int(entry[2])
        else:
            ty = int(self.targets.type_number[j]) if value > 0.0 else idn.NO_TYPE
        pose = None if len(entry) < 6 else (float(entry[3]), float(entry[4]), float(entry[5]))
        self.look_est[holder].setdefault(j, {})[(by, k)] = idn.LookEstimate(ty, pose)

    def _look_types(self, holder: str, j: int, keys) -> list[int]:
        """The type estimates of looks ``keys`` (``(looker, look number)``) on target j that
        ``holder`` knows; a look stored without one (hand-made tests) has the type the
        identity matrix gives (the true type when usable)."""
        ests = self.look_est[holder].get(j, {})
        store = self.look_store[holder].get(j, {})
        true = int(self.targets.type_number[j])
        out = []
        for key in keys:
            e = ests.get(key)
            if e is None:
                out.append(true if store.get(key, (0.0, 0.0))[0] > 0.0 else idn.NO_TYPE)
            else:
                out.append(e.type_number)
        return out

    def _best_agreeing(self, holder: str, j: int) -> tuple[float, int]:
        """``holder``'s combined ATR of target j and its type: the best pair of the looks it
        stores whose type estimates agree (:func:`.identification.best_agreeing_pair`)."""
        store = self.look_store[holder].get(j, {})
        keys = list(store)
        best, _i, _k, rep = idn.best_agreeing_pair([store[x][0] for x in keys],
                                                   [store[x][1] for x in keys],
                                                   self._look_types(holder, j, keys))
        return best, rep

    def _report_looks(self, a: Agent, j: int) -> None:
        """Send every look of ``a`` on target j so far to the processors (cumulative), each
        with its type estimate and measured pose."""
        r = self.beliefs.row[a.id]
        payload = {"target": self.targets.ids[j], "by": a.id,
                   "looks": [self._look_entries(a.id, j, a.id, k, v, h)
                             for k, (v, h) in enumerate(a.looks.get(j, []))],
                   "epoch": int(self.beliefs.epoch[r, j]),
                   "state": self.machine.states[self.beliefs.state[r, j]]}
        if a.has("process"):
            dsts = ["all"]
        else:
            dsts = [p.id for p in self.agents if p.has("process") and p.id != a.id]
        for d in dsts:
            self.send(a, d, "atr_look", payload)

    def _process(self, a: Agent, j: int) -> None:
        """A processor's combined ATR for target j (the best pair of looks whose type
        estimates agree, :func:`.identification.best_agreeing_pair`); at the threshold,
        decide and report the pair's type."""
        store = self.look_store[a.id].get(j, {})
        if not store:
            return
        best, rep = self._best_agreeing(a.id, j)
        self.atr_best[j] = max(self.atr_best[j], best)
        st = self.beliefs.of(a.id)
        task = self.machine.decision_task
        if self.machine.task_for(int(st[j])) != task:
            return
        if not best > self.m.identification.threshold or rep == idn.NO_TYPE:
            return
        new = self.machine.index(self.machine.after(task))
        r = self.beliefs.row[a.id]
        self.beliefs.adopt(a.id, j, int(self.beliefs.epoch[r, j]), new)
        self.reported_type[j] = rep
        self.event("identification_made" if task == "identify" else "classification_made",
                   a.id, j, atr=round(best, 6), reported_type=rep)
        payload = {"target": self.targets.ids[j], "epoch": int(self.beliefs.epoch[r, j]),
                   "state": self.machine.states[new], "by": a.id, "reported_type": rep,
                   "atr": round(best, 6)}
        self.send(a, "ground", "identification", payload)
        a.pending_reports[j] = (self.t, payload)
        self._broadcast_state(a, j, reported_type=rep)

    # --- behaviours -----------------------------------------------------------------------
    def _prior_estimate(self, who: Agent | str, j: int) -> np.ndarray:
        """``(3,)`` the designation's estimate of target j as ``who`` received it: x, y (ENU
        m), heading (deg). A vehicle that never received one (only in hand-made tests) takes
        the truth."""
        est = self.estimate[who if isinstance(who, str) else who.id].get(j)
        if est is None:
            return np.array([*self.txy[j], float(self.targets.heading_deg[j])])
        return est

    def _full_estimate(self, a: Agent, j: int) -> np.ndarray:
        """``(3,)`` what ``a`` believes of target j: the designation's estimate refined by the
        looks ``a`` knows (:meth:`_refresh_estimate`), else the designation's."""
        est = self.refined[a.id].get(j)
        return self._prior_estimate(a, j) if est is None else est

    def _target_estimate(self, a: Agent, j: int) -> np.ndarray:
        return self._full_estimate(a, j)[:2]

    def _heading_estimate(self, a: Agent, j: int) -> float:
        return float(self._full_estimate(a, j)[2])

    def _aim_point(self, a: Agent, j: int) -> np.ndarray:
        """Where a look pass goes through: the estimate, moved onto the road's centre line
        (across the road only) for an on-road target."""
        est = self._target_estimate(a, j)
        h = self.road_dir[j]
        if h is None:
            return est
        u = heading_vector(h)
        foot = self.road_foot[j]
        return foot + float(np.dot(est - foot, u)) * u

    def _pass_usable(self, a: Agent, j: int, h: float) -> bool:
        """The pass on heading h is clear of buildings at the vehicle's altitude and the
        target can be seen from the run-in."""
        if not self.los.n_triangles:
            return True
        t = self._aim_point(a, j)
        u = heading_vector(h)
        side = np.array([u[1], -u[0]])
        ends = bh.look_pass(t, h, a.spec.look_in_m, a.spec.look_out_m)
        z = a.alt_m
        segs_a, segs_b = [], []
        for off in (-8.0, 0.0, 8.0):
            segs_a.append([*(ends[0] + off * side), z])
            segs_b.append([*(ends[1] + off * side), z])
        # the line of sight from where the target is mid-footprint
        look_from = [*(t - 0.5 * a.spec.look_in_m * u), z]
        segs_a.append(look_from)
        segs_b.append([*t, a.sensor.identification.target_height_m])
        ok = self.los.visible_segments(np.array(segs_a), np.array(segs_b))
        return bool(ok.all()) if a.spec.avoid_buildings else bool(ok[-1])

    def _local_looks(self, a: Agent) -> bool:
        """Whether ``a`` plans its passes by :mod:`.look_geometry` (a vehicle that does not
        search, with a forward camera): altitude from the roofs along each route, run-in from
        the camera, headings from every approach the street and the line of sight allow."""
        return not a.searcher and a.sensor.footprint == "trapezoid" \
            and not a.sensor.camera.stabilized

    def _route_alt(self, a: Agent, xy_m: np.ndarray) -> float:
        """Altitude (m) for a route ``(k, 2)`` of ``a``: its ``alt_m``, raised to
        ``building_clearance_m`` above the roofs within ROUTE_MARGIN_M of the route and of
        the orbit about its last point (a searcher keeps its city-wide altitude)."""
        if a.searcher or not a.spec.avoid_buildings:
            return a.alt_m
        xy = np.asarray(xy_m, float).reshape(-1, 2)
        roof = max(self.roofs.max_roof_near(xy, ROUTE_MARGIN_M),
                   self.roofs.max_roof_near(xy[-1:], a.spec.turn_radius_m + ROUTE_MARGIN_M))
        return max(a.alt_m, roof + a.spec.building_clearance_m)

    def _street(self, a: Agent, j: int) -> tuple[float | None, np.ndarray]:
        """``(axis_deg or None, aim (2,))`` of a local look pass on target j: for a target on
        a road, the street's axis and centre line through ``a``'s estimate
        (:func:`.look_geometry.street_axis`; the fitted ``road_dir`` and ``_aim_point`` when
        the estimate is off that road); off road, no axis and the estimate."""
        est = self._target_estimate(a, j)
        if self.roads is None or self.target_road[j] < 0:
            return None, est
        st = lg.street_axis(self.roads.road_at, int(self.target_road[j]), est,
                            prefer_deg=self.road_dir[j])
        if st is None:
            return self.road_dir[j], self._aim_point(a, j)
        return st

    def _local_pass(self, a: Agent, j: int, course: float, aim: np.ndarray,
                    pos: np.ndarray, pos_course: float, axis: float | None = None,
                    z_now: float | None = None) -> tuple[float, np.ndarray] | None:
        """``(pass altitude m, waypoints (k, 3))`` of the look pass on ``course`` through
        ``aim`` from the pose ``pos``/``pos_course``, or None when from that course the target
        cannot be identified or the route cannot clear the buildings.

        The route (docs/mission.md, "Look passes on any city"): the transit, a Dubins path at
        ``building_clearance_m`` above the roofs within ROUTE_MARGIN_M of it; a straight
        descent on the pass line (slope DESCENT_SLOPE) to the pass altitude, ``alt_m`` or
        ``building_clearance_m`` above the roofs within PASS_MARGIN_M of the pass line; the
        straight run-in (:func:`.look_geometry.run_in_m`: the camera's look window at that
        altitude and SETTLE_TURNS turn radii), the target, the run-out; a straight climb (slope
        CLIMB_SLOPE) to the altitude that clears the orbit about the route's end. The climb
        and the descent must clear the roofs along them. The pass is kept only when some
        stretch of the look window (:func:`.look_geometry.look_window_m`) is over the
        target's road (when the sensor has the road rule) with a line of sight."""
        sp, sensor = a.spec, a.sensor
        L, W = float(self.targets.length_m[j]), float(self.targets.width_m[j])
        th = sensor.identification.target_height_m
        clr = sp.building_clearance_m if sp.avoid_buildings else -math.inf
        roofs = self.roofs
        u = heading_vector(course)
        floor = a.alt_m

        def pass_alt(run_in: float) -> float:
            line = bh.look_pass(aim, course, run_in, sp.look_out_m)
            return max(floor, roofs.max_roof_near(line, PASS_MARGIN_M) + clr)

        settle = SETTLE_TURNS * sp.turn_radius_m
        run_in = lg.run_in_m(lg.look_window_m(sensor, floor - th, L, W), settle, sp.look_in_m)
        z_p = pass_alt(run_in)
        run_in = lg.run_in_m(lg.look_window_m(sensor, z_p - th, L, W), settle, sp.look_in_m)
        z_p = max(z_p, pass_alt(run_in))
        window = lg.look_window_m(sensor, z_p - th, L, W)
        if window is None:
            return None
        # the climb out after the run-out, to clear the orbit about the route's end
        end = aim + sp.look_out_m * u
        ext_out, z_end = 0.0, z_p
        for _ in range(3):
            e = end + ext_out * u
            z_end = max(z_p, roofs.max_roof_near(e[None, :], sp.turn_radius_m + ROUTE_MARGIN_M)
                        + clr)
            need = (z_end - z_p) / CLIMB_SLOPE
            if need <= ext_out + 1e-9:
                break
            ext_out = need
        if not roofs.ramp_clear(end, course, ext_out, z_p, z_end, clr, PASS_MARGIN_M):
            return None
        # the transit, and the descent on the pass line before the run-in
        ext_in, z_t = 0.0, z_p
        xy = np.zeros((0, 2))
        for _ in range(3):
            path = path_to_standoff(pos, pos_course, aim, course, run_in + ext_in,
                                    sp.turn_radius_m)
            xy, _ = path.sample(20.0)
            z_t = max(z_p, roofs.max_roof_near(xy, ROUTE_MARGIN_M) + clr)
            need = (z_t - z_p) / DESCENT_SLOPE
            if z_now is not None:  # (high above it, just released: down by the run-in)
                need = max(need, (z_now - z_p) / RELEASE_DESCENT_SLOPE - path.length_m)
            if need <= ext_in + 1e-9:
                break
            ext_in = need
        start = aim - (run_in + ext_in) * u
        if not roofs.ramp_clear(start, course, ext_in, z_t, z_p, clr, PASS_MARGIN_M):
            return None
        ramp_in = np.arange(20.0, ext_in, 20.0)
        ramp_out = np.append(np.arange(20.0, ext_out, 20.0), ext_out) if ext_out > 0 \
            else np.zeros(0)
        wp = np.concatenate([
            np.column_stack([xy, np.full(len(xy), z_t)]),
            np.column_stack([start + ramp_in[:, None] * u, z_t + (z_p - z_t) * ramp_in
                             / max(ext_in, 1e-9)]),
            [[*(aim - run_in * u), z_p], [*aim, z_p], [*end, z_p]],
            np.column_stack([end + ramp_out[:, None] * u, z_p + (z_end - z_p) * ramp_out
                             / max(ext_out, 1e-9)])])
        # no leg of zero length (the path follower has no course on one)
        keep = np.ones(len(wp), bool)
        keep[1:] = np.hypot(*np.diff(wp[:, :2], axis=0).T) > 1.0
        wp = wp[keep]
        d = np.arange(window[0], window[1], LOOK_SAMPLE_M)
        if len(d) < 2:
            return None
        pts = aim[None, :] - d[:, None] * u[None, :]
        ok = np.ones(len(d), bool)
        if sensor.uses_road_rule and self.roads is not None and self.target_road[j] >= 0:
            # over the target's road on the pass line, and for a pass across the road's axis
            # TRACK_TOL_M either side of it too (the path follower's error after the turn in)
            side = np.array([u[1], -u[0]])
            k = int(self.target_road[j])
            along = axis is not None and abs(math.sin(math.radians(course - axis))) \
                < math.sin(math.radians(AXIS_TOL_DEG))
            for off in (0.0,) if along else (-TRACK_TOL_M, 0.0, TRACK_TOL_M):
                q = pts + off * side
                ok &= self.roads.road_at(q[:, 0], q[:, 1]) == k
        if sensor.uses_line_of_sight and self.los.n_triangles and ok.any():
            src = np.column_stack([pts, np.full(len(d), z_p)])
            dst = np.tile([*self.txy[j], th], (len(d), 1))
            ok &= np.asarray(self.los.visible_segments(src, dst), bool)
        # a stretch of LOOK_RUN_M running (about a second of flight) where the look can happen
        n_run = int(math.ceil(LOOK_RUN_M / LOOK_SAMPLE_M))
        run = np.convolve(ok.astype(np.int64), np.ones(n_run, np.int64), mode="valid")
        if not len(run) or run.max() < n_run:
            return None
        return z_p, wp

    def _planning_looks(self, a: Agent, j: int) -> tuple[list[tuple[float, float]], int]:
        """``(value, heading_deg)`` of the looks on target j that ``a``'s next pass is planned
        against (its own and those it was told of), and their leading type. Looks too coarse
        to count (value 0) do not block their heading for a later pass and are left out; a
        look whose type estimate
        differs from the leading one (the type of the best agreeing pair) cannot combine with
        the next look of that type, so it keeps its heading blocked but counts 0."""
        keys = [(a.id, k) for k in range(len(a.looks.get(j, [])))]
        vals = list(a.looks.get(j, []))
        for key, x in self.look_store[a.id].get(j, {}).items():
            if key[0] != a.id:
                keys.append(key)
                vals.append(x)
        types = self._look_types(a.id, j, keys)
        _b, _i, _k, lead = idn.best_agreeing_pair([v for v, _h in vals], [h for _v, h in vals],
                                                  types)
        return [(v if ty == lead else 0.0, h) for (v, h), ty in zip(vals, types, strict=True)
                if v > 0], lead

    def _size_estimate(self, j: int, lead: int) -> tuple[float, float]:
        """``(length_m, width_m)`` target j's passes are planned for: MultiUAV2 plans re-looks
        for the estimated type, so the size of ``lead``, the leading type of the looks
        (:meth:`_planning_looks`), when it is another than the true one (a type of the run's
        targets, else of the bundled types file); the target's own size otherwise (no typed
        look yet, or the right type)."""
        if lead == idn.NO_TYPE or lead == int(self.targets.type_number[j]):
            return float(self.targets.length_m[j]), float(self.targets.width_m[j])
        rows = np.flatnonzero(self.targets.type_number == lead)
        if len(rows):
            return float(self.targets.length_m[rows[0]]), float(self.targets.width_m[rows[0]])
        from counter_cli.targets.types import load_target_types

        t = load_target_types().find(lead)
        if t is None:  # (a type number no file knows: the target's own size)
            return float(self.targets.length_m[j]), float(self.targets.width_m[j])
        return float(t.length_m), float(t.width_m)

    def _plan_pass(self, a: Agent) -> bool:
        """Choose the next look heading for the task and route to it; False: no heading left.

        A heading already flown on the target is not flown again: within ``relook_sep_deg`` of
        a usable look (the vehicle's or one its processors hold), or a pass of ``a`` that gave
        no usable look (kept for the target across tasks, ``a.fruitless``)."""
        task = a.task
        j = task.target
        valid_now = sum(1 for v, _h in a.looks.get(j, []) if v > 0)
        if task.tried and valid_now == task.valid_looks:
            # The last pass gave no usable look (too high, hidden, the road rule unmet from
            # that side): its heading is not flown again, as a usable look's is not.
            task.fruitless.append(task.tried.pop())
        task.valid_looks = valid_now
        own, lead = self._planning_looks(a, j)
        vals_all = [x[0] for x in own] + [0.0] * len(task.tried)
        heads = [x[1] for x in own] + task.tried
        h_est = self._heading_estimate(a, j)
        L, W = self._size_estimate(j, lead)  # (the estimated type's, MultiUAV2)
        local = self._local_looks(a)
        axis = None
        if local:
            # every approach: a compass of headings from the street's axis (or the target's
            # estimated heading), with the template's best views; _local_pass keeps those the
            # street and the line of sight allow
            axis, t = self._street(a, j)
            ref = axis if axis is not None else h_est
            cands = lg.heading_grid(ref, HEADING_STEP_DEG, bh.best_view_headings(h_est, L, W))
        else:
            cands = bh.candidate_headings(h_est, L, W, self.road_dir[j])
            t = self._aim_point(a, j)
        if task.kind == "verify":
            cands = np.concatenate([cands, np.mod(cands + 45.0, 360.0)])
        y = self.sim.y[a.row]
        course = float(np.degrees(np.arctan2(y[3], y[4])))
        # A look's value depends on the vehicle's heading, the pass on its course; in wind they
        # differ by the crab. An on-road pass has the road's course (its heading follows); a
        # best view is a heading (its course follows). Looks and candidates are compared as
        # headings; the route is flown on the course.
        views, courses = self._pass_views(a, t, cands)

        def course_of(view: float) -> float:
            return float(courses[int(np.argmin(np.abs(views - view)))])

        plans: dict[float, tuple[float, np.ndarray] | None] = {}

        def usable(view: float) -> bool:
            if not local:
                return self._pass_usable(a, j, course_of(view))
            if view not in plans:
                plans[view] = self._local_pass(a, j, course_of(view), t, y[:2], course, axis,
                                               float(y[2]))
            return plans[view] is not None

        # MultiUAV2 plans re-looks from the estimated pose (and type): here the designation's
        # position and heading estimate refined by the looks the vehicle knows
        # (_full_estimate), and the size of the type the looks estimate (_size_estimate). A
        # heading that gave no usable look is not flown again (task.fruitless).
        h = bh.choose_look_heading(views, vals_all + [0.0] * len(task.fruitless),
                                   heads + task.fruitless, h_est, L, W,
                                   self.m.planning.relook_sep_deg, course, usable=usable)
        if h is None or task.passes >= self.m.planning.max_looks:
            return False
        task.heading_deg = h
        task.tried.append(h)
        task.passes += 1
        pass_course = course_of(h)
        extra: dict[str, Any] = {} if pass_course == h else {"course_deg": round(pass_course, 3)}
        plan = plans.get(h)
        if plan is not None:
            z, wp3 = plan
            extra["alt_m"] = round(z, 3)
        else:
            wp = bh.route_to_pass(y[:2], course, t, pass_course, a.spec.look_in_m,
                                  a.spec.look_out_m, a.spec.turn_radius_m)
            wp3 = np.column_stack([wp, np.full(len(wp), a.alt_m)])
        a.route = Route(wp3)
        self.event("look_pass_planned", a.id, j, heading_deg=round(h, 3), pass_number=task.passes,
                   **extra)
        return True

    def _pass_views(self, a: Agent, aim_xy: np.ndarray,
                    cands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(headings, courses)`` (deg, as arrays) of the candidate passes through ``aim_xy``:
        the wind there at the vehicle's pass altitude makes them differ by the crab (equal in
        still air). On a road the candidates are courses, otherwise headings."""
        cands = np.asarray(cands, float)
        wind_fn = self.sim.wind_fn
        wind = (np.zeros(3) if wind_fn is None
                else np.asarray(wind_fn(self.t, np.array([[*aim_xy, a.alt_m]])), float)[0])
        if not wind[:2].any():
            return cands, cands
        va = a.spec.speed_m_s
        if a.task is not None and self.road_dir[a.task.target] is not None:
            return np.array([bh.crab_heading(c, wind, va) for c in cands]), cands
        return cands, np.array([bh.course_for_heading(h, wind, va) for h in cands])

    def _start_task(self, a: Agent, task: Task) -> None:
        a.task = task
        # the passes of a that gave no usable look on the target stay off for its later tasks
        task.fruitless = a.fruitless.setdefault(task.target, task.fruitless)
        self.event("task_started", a.id, task.target, task=task.kind)
        if task.kind == "attack":
            y = self.sim.y[a.row]
            course = float(np.degrees(np.arctan2(y[3], y[4])))
            t = self._target_estimate(a, task.target)
            path = path_to_standoff(y[:2], course, t, course, 0.0, a.spec.turn_radius_m)
            xy, _ = path.sample(20.0)
            xy = np.concatenate([xy, (t + 200.0 * heading_vector(course))[None, :]])
            a.route = Route(np.column_stack([xy, np.full(len(xy), a.alt_m)]))
            return
        if not self._plan_pass(a):
            self._task_failed(a)

    def _task_failed(self, a: Agent) -> None:
        j = a.task.target
        self.event("look_plan_failed", a.id, j)
        if a.looks.get(j):
            self._report_looks(a, j)  # one more try before giving the target back
        a.task = None
        self._free(a)
        for p in self.agents:
            if p.has("plan"):
                p.assigned.pop(a.row, None)
                p.failed.add((a.row, j))

    def _free(self, a: Agent) -> None:
        """``a`` has no task: a searcher goes back to its pattern; a vehicle whose look passes
        follow the roofs keeps flying the pass it was on, to the route's end (the run-out,
        the climb out and an orbit planned clear of the buildings: an orbit where it is,
        below the roofs of a street canyon, flew MAVs into the towers of San Francisco);
        any other orbits where it is."""
        if a.search_route is not None:
            a.route = Route(a.search_route.copy(), cyclic=True)
            a.route.leg = 1
        elif not (a.route is not None and a.spec.avoid_buildings and self._local_looks(a)):
            a.route = None  # orbit where it is

    def _behaviours(self) -> None:
        for a in self.agents:
            if self.phase[a.row] != FLYING:
                continue
            if a.pending_reports:
                for j, (t0, payload) in list(a.pending_reports.items()):
                    if self.t - t0 >= self.m.planning.report_retry_s:
                        self.send(a, "ground", "identification", payload)
                        a.pending_reports[j] = (self.t, payload)
            task = a.task
            if task is None:
                self._maybe_recover(a)
                continue
            j = task.target
            st = int(self.beliefs.of(a.id)[j])
            needed = self.machine.task_for(st, self._classified_as_target(j))
            if needed != task.kind:
                self.event("task_complete", a.id, j, task=task.kind)
                a.task = None
                # free again somewhere else: the targets it had no pass for are offered again
                for p in self._planners:
                    p.failed = {f for f in p.failed if f[0] != a.row}
                self._free(a)
                continue
            if task.kind == "attack":
                est = self._target_estimate(a, j)
                # far off for certain: skip the exact distance (the test would fail with it)
                if surely_outside(self._bounded_distance_m(a.row, est),
                                  self.m.attack.hit_radius_m):
                    continue
                d = float(np.hypot(*(self.sim.y[a.row, :2] - est)))
                if d <= self.m.attack.hit_radius_m:
                    self._attack(a, j)
                continue
            if a.route is not None and a.route.done:
                if not self._plan_pass(a):
                    self._task_failed(a)

    def _sensor_groups(self) -> list[tuple[Sensor, list[Agent], np.ndarray]]:
        """``(sensor, agents, rows)`` per vehicle type (one sensor each), in team order."""
        groups = getattr(self, "_groups", None)
        if groups is None:
            by_type: dict[str, list[Agent]] = {}
            for a in self.agents:
                by_type.setdefault(a.spec.type, []).append(a)
            groups = [(g[0].sensor, g, np.array([a.row for a in g])) for g in by_type.values()]
            self._groups = groups
        return groups

    def _recovery_point(self) -> np.ndarray:
        rc = self.m.recovery
        return np.asarray(rc.point_m if rc.point_m is not None
                          else self.m.comms.ground_station_enu_m[:2], float)

    def _bounded_distance_m(self, row: int, xy_m: np.ndarray) -> float:
        """An upper bound of ``hypot(vehicle xy - xy_m)`` (m) (:mod:`.trips`)."""
        y = self.sim.y
        return distance_bound_m(float(y[row, 0]), float(y[row, 1]), float(xy_m[0]),
                                float(xy_m[1]))

    def _maybe_recover(self, a: Agent) -> None:
        """Recovery if convenient: a free carried vehicle whose battery holds little more than
        the flight to the recovery point flies there, and lands when it is overhead."""
        rc = self.m.recovery
        if not (rc.enabled and a.spec.carried):
            return
        home = self._home
        if not a.returning and battery_plenty(a.spec.endurance_s, self.t, a.t_launch_s,
                                              self._bounded_distance_m(a.row, home),
                                              a.spec.speed_m_s, rc.reserve_s):
            return  # plenty of battery (the exact test below would say so too)
        xy = self.sim.y[a.row, :2]
        d = float(np.hypot(*(xy - home)))
        if a.returning:
            if d <= rc.radius_m:
                a.t_landed_s = self.t
                self.vehicles.t_landed_s[a.row] = self.t
                self._end(a, LANDED, "recovered")
            return
        left_s = a.spec.endurance_s - (self.t - a.t_launch_s)
        if left_s <= d / a.spec.speed_m_s + rc.reserve_s:
            self._start_recovery(a)

    def _start_recovery(self, a: Agent, reason: str | None = None) -> None:
        """``a`` flies to the recovery point (``building_clearance_m`` above the roofs along
        the way) and lands when overhead (:meth:`_maybe_recover`); ``reason``: why, when it
        was told to (its owner saw no target within its battery), else its reserve."""
        home = self._home
        xy = self.sim.y[a.row, :2]
        d = float(np.hypot(*(xy - home)))
        left_s = a.spec.endurance_s - (self.t - a.t_launch_s)
        a.returning = True
        pts = np.array([xy, home])
        approach_m = 2.0 * a.spec.turn_radius_m
        if d < approach_m:
            # close to the point: a straight run through it from approach_m out, as from
            # afar (it lands when it passes within radius_m; an orbit about the point, of the
            # turn radius, never would)
            u = (home - xy) / d if d > 1e-9 else heading_vector(
                float(np.degrees(np.arctan2(self.sim.y[a.row, 3], self.sim.y[a.row, 4]))))
            pts = np.array([xy, home - approach_m * u, home, home + approach_m * u])
        z = self._route_alt(a, pts)
        a.route = Route(np.column_stack([pts, np.full(len(pts), z)]))
        extra = {} if reason is None else {"reason": reason}
        self.event("recovery_started", a.id, None, distance_m=round(d, 3),
                   battery_left_s=round(left_s, 3), **extra)

    def _classified_as_target(self, j: int) -> bool:
        rep = int(self.reported_type[j])
        return True if rep < 0 else self._is_target_type(rep)

    def _attack(self, a: Agent, j: int) -> None:
        hit = self.rng["attack"].random() < self.m.attack.kill_probability
        self.killed[j] |= hit
        r = self.beliefs.row[a.id]
        self.beliefs.adopt(a.id, j, int(self.beliefs.epoch[r, j]),
                           self.machine.index(self.machine.after("attack")))
        self.event("attacked", a.id, j, killed=bool(hit))
        if hit and self.threats.remove(j):
            self.event("threat_removed", a.id, j)
        self._broadcast_state(a, j)
        a.task = None
        # The munition is spent: it ends with the attack.
        self._end(a, CRASHED, "expended")

    def _verify(self, a: Agent, j: int) -> None:
        truth = bool(self.killed[j])
        wrong = self.rng["bda"].random() < self.m.attack.bda_error_probability
        says_killed = truth != wrong
        if says_killed:
            r = self.beliefs.row[a.id]
            self.beliefs.adopt(a.id, j, int(self.beliefs.epoch[r, j]),
                               self.machine.index(self.machine.after("verify")))
        else:
            self.beliefs.reset(a.id, j, self.machine.index(self.machine.relook_state))
        self.event("verified" if says_killed else "verify_alive", a.id, j, killed=truth)
        self._broadcast_state(a, j)
        self.send(a, "ground", "target_status", {
            "target": self.targets.ids[j], "by": a.id,
            "epoch": int(self.beliefs.epoch[self.beliefs.row[a.id], j]),
            "state": self.machine.states[self.beliefs.of(a.id)[j]]})

    # --- logging --------------------------------------------------------------------------
    def record(self) -> None:
        """Log this step's row (one compiled call into the log's buffers)."""
        if self._turbulence is not None:  # the gusts' step, in the mean wind sampled here
            self._turbulence.step(self.sim.y, self.sim.mean_wind(self.t, self.sim.y[:, :3]))
        airspeed = self.sim.airspeed()
        k = self.log.next_row(self.t)
        b = self.log.buffers
        bufs = self._log_buffers
        if bufs is None or bufs.time is not b["time"]:  # (the buffers grow by doubling)
            bufs = self._log_buffers = LogBuffers.of(b)
        record_row(k, self.t, self.sim.y, airspeed, self.vehicles, self.log_row, bufs)

    def summary(self) -> dict[str, Any]:
        nt = len(self.targets)
        ids = self.targets.ids
        ground = self.beliefs.of("ground")
        counts: dict[str, int] = {}
        for e in self.events:
            counts[e["type"]] = counts.get(e["type"], 0) + 1
        mis = {e["target"] for e in self.events if e["type"] == "misidentified"}
        identified = [j for j in range(nt) if ground[j] >= self.machine.decided]
        carried = [a for a in self.agents if a.spec.carried]
        expendable = carried or self.agents  # MAVs, or every munition in wide-area search
        released = sum(1 for e in self.events if e["type"] == "released")
        spent = {e["vehicle"] for e in self.events if e["type"] == "expended"}
        lost = sum(1 for a in expendable
                   if self.phase[a.row] in (CRASHED, BATTERY_OUT) and a.id not in spent)
        c = self.comms.counts()
        out = {
            "mission": self.m.name,
            "task_order": self.machine.name,
            "assignment": self.m.assignment,
            "sim_time_s": round(self.t, 6),
            "targets": nt,
            "identified": len(identified),
            "fraction_identified": round(len(identified) / nt, 6) if nt else 0.0,
            "misidentified": len(mis),
            "time_to_identify_s": {ids[j]: (None if np.isnan(self.t_reported[j])
                                            else round(float(self.t_reported[j]), 6))
                                   for j in range(nt)},
            "target_states": {ids[j]: self.machine.states[ground[j]] for j in range(nt)},
            "mavs_used": released,
            "vehicles_lost": lost,
            "vehicles_recovered": counts.get("recovered", 0),
            "vehicle_phases": {a.id: PHASES[self.phase[a.row]] for a in self.agents},
            "messages": {"sent": c["sent"], "delivered": c["delivered"], "lost": c["lost"],
                         "no_route": c["no_route"]},
            "events": dict(sorted(counts.items())),
        }
        if self.machine.has_task("attack"):
            out["expended"] = len(spent)  # munitions spent in attacks (not counted as lost)
            out["killed"] = int(self.killed.sum())
            out["verified"] = int((ground >= self.machine.done).sum())
        out["envelope"] = self._envelope()
        if self._turbulence is not None:
            out["turbulence"] = self._turbulence.spec.params()
        if self.wind_grid_box is not None:  # (a run with a CFD grid)
            arr = self.log.arrays()
            out["wind_grid_fraction"] = grid_time_fraction(
                [a.id for a in self.agents], arr["x_m"], arr["y_m"], arr["z_m"],
                arr["phase"] == FLYING, self.wind_grid_box)
        if self.threats.any:  # (only then: runs without keep their summary)
            th = self.threats
            out["threats"] = {
                "threats": len(th.rows), "removed": int((~th.alive).sum()),
                "vehicles_destroyed": counts.get("destroyed", 0),
                "pop_up_targets": int((th.appear_s > 0).sum()),
                "appeared": counts.get("target_appeared", 0)}
        return out

    def _envelope(self) -> dict[str, Any]:
        """Per vehicle: its minimum airspeed over stall and its largest bank while flying
        (:func:`counter_cli.vehicles.envelope.envelope_summary`)."""
        from counter_cli.vehicles.envelope import envelope_summary

        arr = self.log.arrays()
        return envelope_summary([(a.id, a.airframe) for a in self.agents], arr["airspeed_mps"],
                                arr["z_m"], arr["roll_deg"], arr["phase"] == FLYING)
