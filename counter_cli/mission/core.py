"""The mission's quiet steps in one compiled call: many major steps at a time.

Most 0.1 s major steps of a mission change nothing a Python decision reads: the vehicles fly
their routes, nothing new comes into view, no message arrives, no plan is due. Those
steps are the same chain of compiled calls every time -- dynamics (:func:`.fused.fly_rows_in`
with the wind grid sampled at the step's start), hazards (:func:`.hazards.after_dynamics`),
sensing (:func:`.sensing._sense_step`), route following (:func:`.route_guidance._follow`) and
the log row (:func:`.record.record_row`) -- so :func:`run_steps` runs them back to back for
as many steps as it may, and returns to Python at the first point where Python has work:

* ``RET_HAZ``: after a step's dynamics, a vehicle ends (crash, battery) or the building test
  needs Embree, or a flying vehicle is inside a live threat's radius (Python draws the kills,
  :mod:`.threats`); nothing of the hazards is committed (Python redoes them);
* ``RET_MSG``: after a step's dynamics and hazards, when messages are due (the caller says at
  which step: ``msg_step``), or the link check is and either is not run here (``io[IO_COMMS]``
  off) or would change a link (:func:`.comms_core.link_check`), or status reports the core
  sent wait for a planning step that has come (see ``MissionLoop._horizon``);
* ``RET_SENSE``: after a step's sensing, when it has designations or looks to handle (or needs
  the numpy path: ``io[IO_TODO] < 0``, the memory untouched);
* ``RET_TIMED``: before a step's behaviours, when the caller's ``timed_step`` has come
  (planning or a report retry is due, or a status round the core does not run), or when a
  due status round is left to Python (:func:`.comms_core.status_round`);
* ``RET_BEHAV``: before a step's behaviours, when a vehicle is close enough to its attack aim
  or recovery point, or its battery low enough, that the behaviour would act;
* ``RET_ROUTE``: after a complete step whose route following ended a route (a finished
  route is what a behaviour acts on); a switched leg only sets ``io[IO_LEGS]``, and the
  caller writes the legs back to the routes after any call that set it;
* ``RET_DONE``: ``max_steps`` steps complete.

With ``[wind] turbulence`` the log row's wind sample first takes the gusts' step
(:func:`.turbulence.step_gusts`, as ``MissionLoop.record`` does) and every sample adds the
gusts (:func:`.turbulence.add_gusts`); the caller reserves the normals of the call's steps.

Each part is the same compiled function the Python step calls, on the same arrays, in the same
order, so a run is bit-identical whichever way its steps are taken (tested against the
step-by-step path). A call may start inside a step (``entry``): at ``ENTRY_SENSE`` after
Python handled the step's messages, at ``ENTRY_GUIDE`` after Python planned.
"""

from __future__ import annotations

import math
import operator

import numba
import numpy as np

from counter_cli.mission import comms_core as cc
from counter_cli.mission.arrays import (
    Links,
    LogBuffers,
    Nodes,
    Outbox,
    Radio,
    Routes,
    Trips,
    WindGrid,
)
from counter_cli.mission.hazards import after_dynamics
from counter_cli.mission.record import record_row
from counter_cli.mission.route_guidance import _follow
from counter_cli.mission.runfiles import PHASES
from counter_cli.mission.sensing import _sense_step
from counter_cli.mission.threats import any_exposed
from counter_cli.mission.trips import battery_plenty, distance_bound_m, surely_outside
from counter_cli.mission.turbulence import add_gusts, no_gusts, step_gusts
from counter_cli.vehicles.dynamics.rigid_body import airspeed_many
from counter_cli.vehicles.fused import (
    FleetCommands,
    FleetParams,
    FleetState,
    fly_rows_in,
    fly_scratch,
)
from counter_cli.wind.field import _interp_point

STOWED, FLYING = PHASES.index("stowed"), PHASES.index("flying")
ENTRY_DYN, ENTRY_SENSE, ENTRY_GUIDE = 0, 1, 2
RET_DONE, RET_HAZ, RET_MSG, RET_SENSE, RET_TIMED, RET_BEHAV, RET_ROUTE = range(7)
# io (int64) slots: inputs, then what the call did
# inputs: the entry, most steps, the message and timed steps, the first log row, the run's
# last step in this call (-1: beyond it), whether the link check and status round run here
IO_ENTRY, IO_MAX, IO_MSG_STEP, IO_TIMED_STEP, IO_K0, IO_LAST, IO_COMMS = range(7)
# outputs: steps completed, dynamics run, log rows written, the sensing count, the step
# stopped in, whether a route's leg or end changed, status rounds and messages written
IO_STEPS, IO_DYN, IO_RECS, IO_TODO, IO_AT, IO_LEGS, IO_ROUNDS, IO_MSGS = range(7, 15)
IO_U = 15  # in and out: the next unused loss uniform
IO_NSUB = 16  # input: dynamics substeps per major step
N_IO = 17
# fio (float64) slots: the recovery reserve (input), the simulation clock at the first
# dynamics (in) and after the last dynamics run (out); the next link check and status round
# (s, in and out), the status period, the earliest activation of a status the core sent that
# waits for planning (in and out), the loss probability and the status type latency (s), the
# dynamics substep (s, input)
FIO_RESERVE_S, FIO_SIM_T, FIO_NEXT_LINK, FIO_NEXT_STATUS, FIO_STATUS_PERIOD = range(5)
FIO_T_DEFER, FIO_LOSS, FIO_LAT_TYPE, FIO_DT = range(5, 9)
N_FIO = 9
# the status round's buffers: messages and rounds one call may write
MSG_CAP = 4096
ROUNDS_CAP = 256


@numba.njit(cache=True)
def _sample_wind(y, wind):
    """``wind.wind (n, 3)`` at the positions of ``y`` (zero without a grid): the grid field's
    per-point interpolation on a contiguous copy of the positions, as ``GridWind`` does."""
    pos, out = wind.pos, wind.wind
    n = y.shape[0]
    for i in range(n):
        for c in range(3):
            pos[i, c] = y[i, c]
            out[i, c] = 0.0
    if wind.has_grid:
        for i in range(n):
            _interp_point(i, pos, wind.flat, wind.geom, wind.prof, out)


@numba.njit(cache=True)
def _behaviour_trip(t_s, y, vehicles, trips, reserve_s):
    """Whether a flying row's behaviour may act this step: within reach of its point
    (``trips.prox_r >= 0``: an attack aim or the recovery point) or, for a free carried row
    (``trips.rec_on``), short of battery for the flight home: the loop's own tests
    (:mod:`.trips`)."""
    flying, endurance_s, t_launch_s = vehicles.flying, vehicles.endurance_s, vehicles.t_launch_s
    speed_m_s = vehicles.speed_m_s
    prox_xy, prox_r, rec_on, home_xy = trips
    for i in range(y.shape[0]):
        if not flying[i]:
            continue
        if prox_r[i] >= 0.0 and not surely_outside(
                distance_bound_m(y[i, 0], y[i, 1], prox_xy[i, 0], prox_xy[i, 1]), prox_r[i]):
            return True
        if rec_on[i] and not battery_plenty(
                endurance_s[i], t_s, t_launch_s[i],
                distance_bound_m(y[i, 0], y[i, 1], home_xy[0], home_xy[1]), speed_m_s[i],
                reserve_s):
            return True
    return False


@numba.njit(cache=True)
def run_steps(io, fio, t_step, state, cmd, params, wind, gusts, vehicles, hazards, scene, sense,
              trips, routes, row, buffers, radio, zones):
    """Run up to ``io[IO_MAX]`` major steps (see the module docstring for where it stops).

    Args:
        io, fio: the call's integer and float slots (``IO_*``, ``FIO_*``): inputs, outputs.
        t_step: ``t_step[i]`` is the mission time at the end of step i of this call (the
            loop's rounded clock); the simulation clock at the first dynamics is
            ``fio[FIO_SIM_T]``, each step's dynamics ``io[IO_NSUB]`` substeps of
            ``fio[FIO_DT]`` s.
        state, cmd, params: the fleet (:class:`~counter_cli.vehicles.fused.FleetState`,
            ``FleetCommands``, ``FleetParams``).
        wind: the :class:`~.arrays.WindGrid`. gusts: the :class:`~.turbulence.Gusts`
            (turbulence added to each wind sample; stepped at each log row, with at least
            ``io[IO_MAX]`` steps of normals ahead). vehicles: the :class:`~.arrays.Vehicles`.
        hazards, scene: the :class:`~.arrays.Hazards` and :class:`~.arrays.Scene`.
        sense: the :class:`~.sensing.SenseTables`. trips: the :class:`~.arrays.Trips`.
        routes: the :class:`~.arrays.Routes`.
        row, buffers: the :class:`~.arrays.LogRow` and :class:`~.arrays.LogBuffers`.
        radio: the :class:`~.arrays.Radio` (link check and status rounds).
        zones: the :class:`~.arrays.ThreatZones` (none: a run without threats).

    Returns the ``RET_*`` code; ``io`` gets the steps completed, dynamics run, log rows
    written (from row ``io[IO_K0]``), the sensing count and the step index stopped in.
    """
    entry = io[IO_ENTRY]
    msg_step = io[IO_MSG_STEP]
    timed_step = io[IO_TIMED_STEP]
    k0 = io[IO_K0]
    nsub = io[IO_NSUB]
    dt = fio[FIO_DT]
    reserve_s = fio[FIO_RESERVE_S]
    io[IO_STEPS] = 0
    io[IO_DYN] = 0
    io[IO_RECS] = 0
    io[IO_TODO] = 0
    io[IO_LEGS] = 0
    io[IO_ROUNDS] = 0
    io[IO_MSGS] = 0
    comms_on = io[IO_COMMS] != 0
    last_step = io[IO_LAST]
    y = state.y
    alt_c, course_c, rate_ff = cmd.alt_m, cmd.course_rad, cmd.course_rate_rad_s
    flying = vehicles.flying
    nodes, links, outbox = radio.nodes, radio.links, radio.outbox
    n = y.shape[0]
    sim_t = fio[FIO_SIM_T]
    have_wind = False
    npos_at = -1  # the step whose node positions npos holds (and memo's hop answers)
    # the dynamics' scratch, once for all the steps of the call
    fly = fly_scratch(params.gains.shape[1], params.consts.shape[1], state.integ.shape[1],
                      params.meta.shape[0])
    for i in range(io[IO_MAX]):
        io[IO_AT] = i
        t = t_step[i]
        if entry <= ENTRY_DYN:
            if not have_wind:
                _sample_wind(y, wind)
                add_gusts(gusts, wind.wind)
            fly_rows_in(0, n, nsub, sim_t, dt, True, state, cmd, params, wind.wind, fly)
            sim_t += nsub * dt  # (as Simulation.advance keeps its clock)
            fio[FIO_SIM_T] = sim_t
            io[IO_DYN] += 1
            have_wind = False
            if zones.on.shape[0] > 0 and any_exposed(y, flying, zones):
                return RET_HAZ  # (before the ends: Python takes the step on from them)
            if after_dynamics(y, state.crashed, t, vehicles, hazards, scene) != 0:
                return RET_HAZ
            if i == msg_step:
                return RET_MSG
            if comms_on:
                # status reports sent here that wait for a planning step (or the run's end)
                if fio[FIO_T_DEFER] <= t + 1e-9 and (i == timed_step or i == last_step):
                    return RET_MSG
                if t + 1e-9 >= fio[FIO_NEXT_LINK]:
                    if npos_at != i:
                        cc.node_positions(y, links.npos, links.memo)
                        npos_at = i
                    if not cc.link_check(flying, nodes, links, scene):
                        return RET_MSG
                    fio[FIO_NEXT_LINK] = t + 1.0
        if entry <= ENTRY_SENSE:
            todo = _sense_step(y, flying, vehicles.belief, sense)
            if todo != 0:
                io[IO_TODO] = todo
                return RET_SENSE
            if i == timed_step:
                return RET_TIMED
            if _behaviour_trip(t, y, vehicles, trips, reserve_s):
                return RET_BEHAV
            if comms_on and t + 1e-9 >= fio[FIO_NEXT_STATUS]:
                k = io[IO_ROUNDS]
                if k >= outbox.r_t.shape[0]:
                    return RET_TIMED
                if npos_at != i:  # (the link check's answers hold: the nodes are still)
                    cc.node_positions(y, links.npos, links.memo)
                    npos_at = i
                nm, used, t_def = cc.status_round(
                    t, y, flying, nodes, links, scene, radio.u, io[IO_U], fio[FIO_LOSS],
                    fio[FIO_LAT_TYPE], outbox, io[IO_MSGS], k, fio[FIO_T_DEFER])
                if nm < 0:
                    return RET_TIMED
                io[IO_MSGS] += nm
                io[IO_U] += used
                io[IO_ROUNDS] = k + 1
                fio[FIO_T_DEFER] = t_def
                fio[FIO_NEXT_STATUS] = t + fio[FIO_STATUS_PERIOD]
        # guidance: the loop's defaults for rows not flying, then the routes
        for r in range(n):
            alt_c[r] = routes.alt_default[r]
            course_c[r] = math.atan2(y[r, 3], y[r, 4])
            rate_ff[r] = 0.0
        done = routes.done
        n_done = 0
        for r in range(n):
            n_done += done[r]
        ended = False
        if _follow(y, routes.wp, routes.wp_start, routes.leg, routes.cyclic, done, flying,
                   routes.gains, alt_c, course_c, rate_ff):
            io[IO_LEGS] = 1  # the caller copies the legs into the routes
            for r in range(n):
                n_done -= done[r]
            ended = n_done != 0  # (done flags only ever turn on)
        # the log row, with the airspeed in the wind the next step's dynamics also use
        _sample_wind(y, wind)
        if gusts.on:  # the turbulence's step, in the mean wind just sampled
            step_gusts(gusts, y, wind.wind)
            add_gusts(gusts, wind.wind)
        have_wind = True
        airspeed_many(y, params.earth, params.wind_p, wind.wind, wind.airspeed)
        k = k0 + io[IO_RECS]
        buffers.time[k] = t
        record_row(k, t, y, wind.airspeed, vehicles, row, buffers)
        io[IO_RECS] += 1
        io[IO_STEPS] += 1
        entry = ENTRY_DYN
        if ended:
            return RET_ROUTE
    return RET_DONE


def empty_grid() -> tuple:
    """The wind-grid arguments of still air (``has_grid`` False)."""
    return (False, np.zeros(6, np.float32), np.zeros(10), np.zeros(8))


class QuietCore:
    """:func:`run_steps` bound to one mission loop: its named structures are gathered once,
    and again only when one of the arrays they hold was replaced.

    Args:
        loop: the :class:`~counter_cli.mission.loop.MissionLoop` (built, compiled sensing on,
            the wind None or a steady grid field: see :meth:`supports`).
        grid: the wind's :class:`~counter_cli.wind.field.GridWind`, or None for still air.
    """

    def __init__(self, loop, grid) -> None:
        sim = loop.sim
        n = sim.fleet.n
        self.loop = loop
        self.io = np.zeros(N_IO, dtype=np.int64)
        self.fio = np.zeros(N_FIO)
        self.fio[FIO_RESERVE_S] = loop.m.recovery.reserve_s
        self.io[IO_NSUB] = loop.substeps
        self.fio[FIO_DT] = sim.dt
        self._build_comms(loop)
        wind_args = empty_grid() if grid is None else (True, grid._vel, grid._geom, grid._prof)
        self._wind = WindGrid(*wind_args, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n))
        self._no_gusts = no_gusts()
        # behaviour trips (filled by the loop's readiness check)
        self.trips = Trips(np.zeros((n, 2)), np.full(n, -1.0), np.zeros(n, dtype=np.bool_),
                           np.ascontiguousarray(loop._home, dtype=np.float64))
        self.prox_xy, self.prox_r, self.rec_on = self.trips[:3]
        self._held: tuple | None = None
        self._args: tuple = ()

    def _build_comms(self, loop) -> None:
        """The link check and status round's tables (:mod:`.comms_core`), and whether the
        core runs them (:attr:`comms_on`): the links' line of sight must be the compiled test
        (not Embree), the agents in row order."""
        comms = loop.comms
        agents = loop.agents
        n = len(agents)
        los = comms.los
        los_on = los is not None and los.n_triangles > 0
        self.comms_on = (all(a.row == k for k, a in enumerate(agents))
                         and not (los_on and loop.scene.embree_min <= 1))  # (Embree for one
        self.node_ids = [a.id for a in agents] + ["ground"]          # segment)
        link_ok, lo2, hi2, lat = comms.node_tables(self.node_ids)
        npos = np.zeros((n + 1, 3))
        npos[n] = np.asarray(comms.positions["ground"], dtype=np.float64)
        self.alive = np.zeros(n + 1, dtype=np.bool_)
        self.nodes = Nodes(np.arange(n, dtype=np.int64),
                           np.array([a.has("plan") for a in agents], dtype=np.bool_),
                           np.zeros((n, n + 1), dtype=np.int64), np.zeros(n, dtype=np.int64))
        self.kinds, self.link_state = self.nodes.kinds, self.nodes.link_state
        self._relay_rows = [a.row for a in agents if a.has("relay")]
        self._nodes_key: bytes | None = None
        self.links = Links(np.zeros(0, dtype=np.int64), comms.spec.relay,
                           np.full((n + 1, n + 1), -1, dtype=np.int64), npos, self.alive,
                           link_ok, lo2, hi2, lat, los_on,
                           comms.delay_table(self.node_ids))
        self.outbox = Outbox(*(np.zeros(MSG_CAP, dtype=np.int64) for _ in range(3)),
                             np.zeros(MSG_CAP, dtype=np.int64), np.zeros(MSG_CAP),
                             np.zeros(MSG_CAP, dtype=np.int64), np.zeros(ROUNDS_CAP),
                             np.zeros((ROUNDS_CAP, n, cc.Y_COLS)))
        spec = comms.spec
        self.fio[FIO_LOSS] = spec.loss_probability
        self.fio[FIO_LAT_TYPE] = spec.type_latency_s.get("status", 0.0)
        self.fio[FIO_STATUS_PERIOD] = loop.m.planning.status_period_s
        # uniforms one call may need at most, were every round's every message relayed
        self._u_need = 2 * n * (n + 1) * 32
        self._u_block = comms.uniforms(0)[0]  # (the current block; refilled per call when used)

    def _comms_inputs(self) -> None:
        """The link check and status round's inputs of this call: the live nodes and relays
        (as the loop's comms update derives them from the phases), the last link states, how
        each status would be handled, the clocks and the loss uniforms."""
        lp = self.loop
        key = lp.phase.tobytes()
        if key != self._nodes_key:
            flying = lp.phase == FLYING
            self.alive[:-1] = flying
            self.alive[-1] = True
            relays = np.array([r for r in self._relay_rows if flying[r]], dtype=np.int64)
            self.links = self.links._replace(relays=relays)
            self._nodes_key = key
        for a in lp.agents:
            up = lp.link_up[a.id]
            self.link_state[a.row] = -1 if up is None else int(up)
        lp._status_kinds(self.kinds)
        fio = self.fio
        fio[FIO_NEXT_LINK] = lp.next_link_s
        fio[FIO_NEXT_STATUS] = lp.next_status_s
        fio[FIO_T_DEFER] = math.inf
        self._u_block, self.io[IO_U] = lp.comms.uniforms(self._u_need)

    def call(self, entry: int, max_steps: int, msg_step: int, timed_step: int,
             t_step: np.ndarray, sim_t0: float, last_step: int = -1) -> int:
        """One :func:`run_steps` call on the loop's current arrays; returns its code (the
        counts are in :attr:`io`). ``last_step``: the run's last step in this call, or -1."""
        lp = self.loop
        io = self.io
        io[IO_ENTRY] = entry
        io[IO_MAX] = max_steps
        io[IO_MSG_STEP] = msg_step
        io[IO_TIMED_STEP] = timed_step
        io[IO_LAST] = last_step
        io[IO_COMMS] = self.comms_on
        io[IO_K0] = lp.log.reserve(max_steps)
        self.fio[FIO_SIM_T] = sim_t0
        if self.comms_on:
            self._comms_inputs()
        turb = lp._turbulence
        if turb is not None:
            turb.reserve(max_steps)
        args = self._arguments()
        np.equal(lp.phase, FLYING, out=args[5].flying)
        return run_steps(self.io, self.fio, t_step, *args)

    def sent(self) -> tuple[list[float], np.ndarray, list[tuple[int, int, int, int, int, float]]]:
        """The status rounds of the last call: their times ``(rounds,)`` s, their states
        ``(rounds, n, Y_COLS)`` (a view of the buffer, valid until the next call) and all
        their messages in send order, as ``(round, sender row, receiver node, relay node or -1,
        status code (comms_core ``ST_*``), t_active_s)``."""
        k = int(self.io[IO_ROUNDS])
        m = int(self.io[IO_MSGS])
        ob = self.outbox
        # (the columns as lists, zipped: one C loop, no Python work per message)
        msgs = list(zip(ob.m_round[:m].tolist(), ob.m_src[:m].tolist(), ob.m_dst[:m].tolist(),
                        ob.m_via[:m].tolist(), ob.m_status[:m].tolist(),
                        ob.m_tact[:m].tolist(), strict=True))
        return ob.r_t[:k].tolist(), ob.r_y[:k], msgs

    def _arguments(self) -> tuple:
        """The arguments after ``t_step``, gathered again only when one of the loop's arrays
        they hold was replaced (the loop and the simulation update them in place)."""
        lp = self.loop
        sim = lp.sim
        forces = sim.forces
        tg = lp._team_guidance
        b = lp.log.buffers
        gusts = self._no_gusts if lp._turbulence is None else lp._turbulence.gusts
        held = (sim.y, forces.deflection_rad, forces.thrust_N, sim.surface_cmd,
                sim.throttle_cmd, sim.integ, sim.crashed, sim.crash_time_s, sim.active,
                lp.commands, lp.vehicles, lp.hazards, lp.scene, lp.log_row, tg.packed()[0],
                tg._legs, b["time"], self._u_block, self.links, gusts.normals,
                lp.threats.zones)
        if self._held is not None and all(map(operator.is_, held, self._held)):
            return self._args
        cmd = lp.commands
        wp, wp_start = tg.packed()
        leg, cyclic, done = tg.leg_arrays()
        self._held = held
        state = FleetState(sim.y, forces.deflection_rad, forces.thrust_N, sim.surface_cmd,
                           sim.throttle_cmd, sim.integ, sim.crashed, sim.crash_time_s,
                           sim.active)
        fleet = sim._fleet_args()
        params = FleetParams(sim.kind, *fleet)
        self._args = (
            state,
            FleetCommands(cmd.alt_m, cmd.course_rad, cmd.airspeed_m_s, cmd.sideslip_rad,
                          cmd.course_rate_rad_s),
            params, self._wind, gusts, lp.vehicles, lp.hazards, lp.scene, lp._sensing.tables,
            self.trips, Routes(wp, wp_start, leg, cyclic, done, tg.gains, lp._alt_default),
            lp.log_row, LogBuffers.of(b),
            Radio(self.nodes, self.links, self.outbox, self._u_block), lp.threats.zones)
        return self._args
