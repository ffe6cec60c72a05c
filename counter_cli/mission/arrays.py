"""The named array structures the mission's compiled parts take (numba reads NamedTuples of
arrays as arguments and unpacks them for free).

Each is built once per run (:class:`~counter_cli.mission.loop.MissionLoop` and
:class:`~counter_cli.mission.core.QuietCore`) from arrays the loop updates in place, and
passed to every kernel that needs its part: the hazards (:mod:`.hazards`), sensing
(:mod:`.sensing`), the log row (:mod:`.record`), the radio (:mod:`.comms_core`) and the
quiet-step core that chains them (:mod:`.core`). The fleet's own structures (state, commands,
parameters) are :mod:`counter_cli.vehicles.fused`'s.

Rows are the vehicles in team order (``n``), targets ``m``; ENU metres, seconds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Vehicles(NamedTuple):
    """Per-row mission state the compiled parts read (the loop owns and updates it)."""

    phase: np.ndarray  # (n,) int64 phase codes (runfiles.PHASES)
    flying: np.ndarray  # (n,) bool, phase == flying (refreshed before each core call)
    t_launch_s: np.ndarray  # (n,) launch times
    t_landed_s: np.ndarray  # (n,) landing times (NaN: not landed)
    endurance_s: np.ndarray  # (n,) battery endurance
    speed_m_s: np.ndarray  # (n,) cruise airspeed
    belief: np.ndarray  # (>= n, m) int64 each agent's target states (vehicle rows first)


class Hazards(NamedTuple):
    """What the end-of-dynamics test (:func:`.hazards.after_dynamics`) reads and keeps."""

    carrier: np.ndarray  # (n,) int64 carrier rows of stowed rows (0 for the others)
    prev_pos: np.ndarray  # (n, 3) positions at the end of the last step
    prev_vel: np.ndarray  # (n, 3) velocities at the end of the last step
    why: np.ndarray  # (n,) int64 out: why each row ends (hazards.GROUND/BUILDING/BATTERY, 0)
    seg_org: np.ndarray  # (n, 3) scratch: the flown segments' starts
    seg_end: np.ndarray  # (n, 3) scratch: their ends
    seg_row: np.ndarray  # (n,) int64 scratch: their rows
    seg_out: np.ndarray  # (n,) bool scratch: the test's answers
    stamp: np.ndarray  # (buildings,) int64 the building test's marks (reused call to call)
    stamp_base: np.ndarray  # (1,) int64 the next mark


class Scene(NamedTuple):
    """The city's line-of-sight tables, as :meth:`.sensors.los.LineOfSight.tables` gives
    them (placeholders with ``has_scene`` False when there are no buildings)."""

    has_scene: bool
    tri: np.ndarray  # (t, 3, 3) triangles
    box: np.ndarray  # (b, 6) building boxes
    tstart: np.ndarray  # (b + 1,) each building's first triangle
    grid: np.ndarray  # (5,) the cell grid
    cell_start: np.ndarray
    cell_items: np.ndarray
    cell_top: np.ndarray  # highest roof per cell, m
    tol: float  # m
    embree_min: int  # the batch from which LineOfSight would ask Embree


class ThreatZones(NamedTuple):
    """The threats' lethal domes (:mod:`.threats`): ``k`` of them, in target order."""

    site_enu_m: np.ndarray  # (k, 3) the threats' positions on the ground, m
    radius2_m2: np.ndarray  # (k,) squared lethal radii, m^2
    on: np.ndarray  # (k,) bool, alive and appeared (updated in place)


class LogRow(NamedTuple):
    """What a log row records besides the fleet state and :class:`Vehicles`."""

    footprints: np.ndarray  # (n, 4, 2) footprint corners (NaN: none)
    sensor_on: np.ndarray  # (n,) bool
    target_state: np.ndarray  # (m,) the ground's target states
    target_atr: np.ndarray  # (m,) the best combined ATR value per target
    euler: np.ndarray  # (n, 3) scratch for the attitudes


class LogBuffers(NamedTuple):
    """The trajectory log's preallocated buffers (:attr:`.runfiles.TrajectoryLog.buffers`,
    the same names): ``(capacity, n)``, ``(capacity, n, 4, 2)`` for the footprints,
    ``(capacity, m)`` for the targets, ``(capacity,)`` for the time."""

    time: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    heading_deg: np.ndarray
    airspeed_mps: np.ndarray
    battery_frac: np.ndarray
    phase: np.ndarray
    sensor_on: np.ndarray
    footprint_xy_m: np.ndarray
    target_state: np.ndarray
    target_atr: np.ndarray

    @classmethod
    def of(cls, buffers: dict[str, np.ndarray]) -> LogBuffers:
        return cls(*(buffers[k] for k in cls._fields))


class Trips(NamedTuple):
    """Where a flying row's behaviour would act (filled by the loop before a core call)."""

    prox_xy: np.ndarray  # (n, 2) the attack aim or recovery point
    prox_r: np.ndarray  # (n,) its radius, m (< 0: none)
    rec_on: np.ndarray  # (n,) bool, the battery test of a free carried row applies
    home_xy: np.ndarray  # (2,) the recovery point


class Routes(NamedTuple):
    """The team's routes packed for :func:`.route_guidance._follow`, and the default
    altitudes of rows without one."""

    wp: np.ndarray  # (k, 3) every route's waypoints
    wp_start: np.ndarray  # (n + 1,) each row's first waypoint
    leg: np.ndarray  # (n,) int64 the leg flown
    cyclic: np.ndarray  # (n,) int64 0/1
    done: np.ndarray  # (n,) int64 0/1
    gains: np.ndarray  # (n, 4) route_guidance.G_* gains
    alt_default: np.ndarray  # (n,) m


class WindGrid(NamedTuple):
    """A steady wind grid (``GridWind``'s arrays; ``has_grid`` False: still air) and the
    scratch its per-step sample uses."""

    has_grid: bool
    flat: np.ndarray
    geom: np.ndarray
    prof: np.ndarray
    pos: np.ndarray  # (n, 3) scratch: a contiguous copy of the positions
    wind: np.ndarray  # (n, 3) the sample, m/s
    airspeed: np.ndarray  # (n,) the log row's airspeed, m/s


class Nodes(NamedTuple):
    """The status round's per-row tables (rows are also the radio nodes; the ground is node
    ``n``)."""

    agent_rows: np.ndarray  # (n,) int64 the vehicles' rows in agent order
    plans: np.ndarray  # (n,) bool, the row plans (receives statuses)
    kinds: np.ndarray  # (n, n + 1) int64 how each (sender, receiver) status is handled
    link_state: np.ndarray  # (n,) int64 the last link check's answer (1 up, 0 down, -1)


class Links(NamedTuple):
    """The radio's hop tables (:meth:`.comms.Comms.node_tables`) and node state."""

    relays: np.ndarray  # (r,) int64 the flying relays' nodes, in order
    relay_on: bool  # whether relaying is on
    memo: np.ndarray  # (n + 1, n + 1) int64 kept hop answers (-1: not asked)
    npos: np.ndarray  # (n + 1, 3) the nodes' positions
    alive: np.ndarray  # (n + 1,) bool
    link_ok: np.ndarray  # (n + 1, n + 1) bool, a link between the nodes' kinds
    lo2: np.ndarray  # (n + 1, n + 1) squared range below which a hop is certain, m^2
    hi2: np.ndarray  # (n + 1, n + 1) squared range beyond which it is impossible, m^2
    lat: np.ndarray  # (n + 1, n + 1) latency, s
    los_on: bool  # whether links need the line of sight
    delay: np.ndarray  # (n + 1, n + 1) the delay matrix's entry per (sender, receiver), s


class Outbox(NamedTuple):
    """The status rounds' output buffers: per message (send order) and per round."""

    m_src: np.ndarray  # (cap,) int64 sender row
    m_dst: np.ndarray  # (cap,) int64 receiver node
    m_via: np.ndarray  # (cap,) int64 relay node or -1
    m_status: np.ndarray  # (cap,) int64 comms_core.ST_*
    m_tact: np.ndarray  # (cap,) activation time, s
    m_round: np.ndarray  # (cap,) int64 the message's round
    r_t: np.ndarray  # (rounds,) the rounds' times, s
    r_y: np.ndarray  # (rounds, n, comms_core.Y_COLS) the states the payloads are built from


class Radio(NamedTuple):
    """Everything the core's link check and status round take."""

    nodes: Nodes
    links: Links
    outbox: Outbox
    u: np.ndarray  # the comms generator's block of loss uniforms
