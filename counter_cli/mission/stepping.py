"""How the mission loop takes its major steps: in Python, stage by stage, or many at a time
in the compiled quiet-step core (:mod:`counter_cli.mission.core`).

A major step runs the stages ``S_DYN`` .. ``S_GUIDE`` in order (:meth:`Stepping._finish_step`:
dynamics, ends, messages, sensing, behaviours, status and planning, guidance and the log row).
:meth:`Stepping.run` hands stretches of steps to the core, which stops at the stage where
Python has work; Python runs the step on from there and hands it back where the core can
resume, when :meth:`Stepping._core_ready` says so. ``Stepping`` is the stepping half of
:class:`counter_cli.mission.loop.MissionLoop` (a mixin: it works on the loop's own state).
"""

from __future__ import annotations

import gc
import math
from bisect import bisect_left

import numpy as np

from counter_cli.mission import comms_core as cc
from counter_cli.mission import core as cq
from counter_cli.mission.record import SteadyWindMemo
from counter_cli.mission.runfiles import PHASES
from counter_cli.progress import Ticker
from counter_cli.wind.field import GridWind

FLYING = PHASES.index("flying")

# The stages of a major step (MissionLoop._finish_step), in order.
S_DYN, S_HAZ, S_MSG, S_SENSE, S_SENSE_APPLY, S_BEHAV, S_TIMED, S_GUIDE, S_END = range(9)
_CORE_ENTRY = {S_DYN: cq.ENTRY_DYN, S_SENSE: cq.ENTRY_SENSE, S_GUIDE: cq.ENTRY_GUIDE}
_RET_STAGE = {cq.RET_HAZ: S_HAZ, cq.RET_MSG: S_MSG, cq.RET_SENSE: S_SENSE_APPLY,
              cq.RET_TIMED: S_BEHAV, cq.RET_BEHAV: S_BEHAV}
_CORE_HORIZON = cq.ROUNDS_CAP  # most steps one core call looks ahead
# how a queued message is handled: the compiled status round's codes, so one decision
# (Messaging._status_kind) serves both
_MSG_NOW, _MSG_DEFER, _MSG_NOOP = cc.KIND_NOW, cc.KIND_DEFER, cc.KIND_NOOP


class Stepping:
    """The stepping methods of :class:`~counter_cli.mission.loop.MissionLoop` (see the
    module docstring)."""

    def run(self) -> None:
        """Fly the mission: ``duration_s`` of major steps, or until every target is done.

        Quiet stretches of steps run in the compiled core (:mod:`counter_cli.mission.core`),
        which hands each step back to Python at the stage where Python has work; both give
        the same bits (see :meth:`_steps`)."""
        # The loop makes no reference cycles (its records are trees: tested), so the cyclic
        # collector would only walk the growing message log over and over (about 5% of the
        # demo's run): off for the run, and back as it was afterwards.
        collecting = gc.isenabled()
        gc.disable()
        try:
            self._run()
        finally:
            if collecting:
                gc.enable()

    def _run(self) -> None:
        n_steps = int(round(self.duration_s / self.dt))
        self.log.reserve(n_steps + 1)
        times = [self.t]
        for _ in range(n_steps):
            times.append(self._next_time(times[-1]))
        self._clock = times
        self._clock9 = [t + 1e-9 for t in times]
        self._clock_at = {t: k for k, t in enumerate(times)}
        self.record()
        left = n_steps
        with Ticker("mission (sim steps)", n_steps) as bar:
            while left > 0:
                done, finished = self._steps(left)
                left -= done
                bar.advance(done)
                if finished:
                    self.event("mission_complete")
                    break

    def _steps(self, max_steps: int) -> tuple[int, bool]:
        """Take at least one and at most ``max_steps`` major steps; returns how many were
        completed and whether the mission is finished (then the last of them ended it).

        The stages of a step are those of :meth:`_finish_step`. The compiled core takes the
        dynamics, hazards, sensing, route following and log row of every step it can and
        stops where Python has work (a message, a sensing result, a due plan, a
        behaviour about to act, an ending vehicle); Python then runs the step on from that
        stage and hands it back at the next point the core can resume from (after the
        messages: sensing; after planning: guidance) when :meth:`_core_ready` says so."""
        done = 0
        stage = S_DYN
        # (while a target is still to appear, every step is Python's: the compiled sensing
        # would see it; the core stops where a vehicle is inside a live threat, see .threats)
        core = None if self.threats.pending else self._core
        while True:
            if core is not None and stage in _CORE_ENTRY and self._core_ready(stage == S_SENSE):
                entry = _CORE_ENTRY[stage]
                n, msg_step, timed_step = self._horizon(entry, max_steps - done)
                ret = core.call(entry, n, msg_step, timed_step, self._t_ahead, self.sim.t,
                                self._last_ahead)
                self._after_core(ret)
                done += int(core.io[cq.IO_STEPS])
                if ret == cq.RET_DONE or ret == cq.RET_ROUTE:
                    return done, False
                stage = _RET_STAGE[ret]
                todo = int(core.io[cq.IO_TODO])
                # (the core ran the dynamics, and so the message stage, of the step it stopped
                # in: unless it started in that step past them)
                core_msgs = bool(core.io[cq.IO_DYN])
            else:
                todo = 0
                core_msgs = False
            stage = self._finish_step(stage, hand_back=core is not None, todo=todo,
                                      core_msgs=core_msgs)
            if stage == S_END:
                return done + 1, self.finished()
            if self.finished():  # the step ends in Python, and the run with it
                self._finish_step(stage)
                return done + 1, True

    def _horizon(self, entry: int, max_steps: int) -> tuple[int, int, int]:
        """How far the core may go from here: ``(steps, msg_step, timed_step)``, the step
        times in ``_t_ahead``. Step i of the call ends at ``_t_ahead[i]`` (step 0 is the
        current one when the call starts inside it); the core stops after the dynamics of the
        first step with messages to handle (``msg_step``), before the behaviours of the first
        with a plan or report retry due (``timed_step``); -1: none. ``max_steps``: the steps
        left in the run. The link check and the status round are stops too unless the core
        runs them itself (``QuietCore.comms_on``: then it stops only where they need Python).

        Messages whose handling changes nothing (:meth:`_message_kind`) do not stop the core;
        those that only refresh a planner's picture of a teammate's position wait for the
        next step that plans (or the run's last), where they are handled first, in order:
        nothing reads that picture in between. A periodic plan that would be idle
        (:meth:`_plan`) is no stop either: its step is noted in ``_plans_skipped`` and
        :meth:`_after_core` moves ``next_plan_s`` on as planning would have."""
        ahead = self._t_ahead
        cap = min(max_steps, len(ahead))
        run_end = cap == max_steps
        t_msg = t_defer = math.inf
        kinds = self._kind_memo
        if len(kinds) > 4096:  # delivered messages' entries: forget them now and then
            kinds.clear()
        for t_act, _id, msg in self.comms._queue:
            if t_act < t_msg:
                # a status to a vehicle is classified by what its receiver holds (known's
                # version); every other answer stays
                dst = self._agent_by_id.get(msg.dst) if msg.type == "status" else None
                version = -1 if dst is None else getattr(dst.known, "version", None)
                memo = kinds.get(msg.id)
                if memo is not None and version is not None and memo[0] == version:
                    kind = memo[1]
                else:
                    kind = self._message_kind(msg)
                    kinds[msg.id] = (version, kind)
                if kind == _MSG_NOW:
                    t_msg = t_act
                elif kind == _MSG_DEFER and t_act < t_defer:
                    t_defer = t_act
        retry = self.m.planning.report_retry_s
        sent = [t0 for a in self.agents if a.pending_reports and self.phase[a.row] == FLYING
                for t0, _p in a.pending_reports.values()]
        # The step times, and the first step of each kind of stop, by sorted search: the
        # clock only grows, and each test below is the loop's own float expression per step
        # (t + 1e-9 >= due, t - t0 >= retry).
        first = 0 if entry == cq.ENTRY_DYN else 1  # (the core starts past this step's msgs)
        i_timed0 = 1 if entry == cq.ENTRY_GUIDE else 0  # (Python has planned this step)
        times, t9, k0 = self._step_times(entry == cq.ENTRY_DYN, cap)
        hi = k0 + cap
        in_core = self._core.comms_on  # the core's own link check and status round
        i_msg = max(bisect_left(t9, t_msg, k0, hi) - k0, first)
        if not in_core:
            i_msg = min(i_msg, max(bisect_left(t9, self.next_link_s, k0, hi) - k0, first))
        i_timed = cap
        if not in_core:
            i_timed = max(bisect_left(t9, self.next_status_s, k0, hi) - k0, i_timed0)
        if sent:  # a retry when t - t0 >= retry for any t0: for the earliest t0 first
            t0 = min(sent)
            i = bisect_left(times, retry, k0, hi, key=lambda t: t - t0) - k0
            i_timed = min(i_timed, max(i, i_timed0))
        # Periodic plans: an idle one is skipped where it falls due (and the next counted
        # from there, as planning would), any other is a timed stop.
        skipped = self._plans_skipped
        skipped.clear()
        next_plan = self.next_plan_s
        replan = self.m.planning.replan_s
        i = i_timed0 - 1
        while True:  # (each step checks once: the next check is from the next step on)
            i = max(bisect_left(t9, next_plan, k0, hi) - k0, i + 1)
            if i > min(i_msg, i_timed, cap - 1):  # (the core stops before that step)
                break
            if not self._plan_idle:
                i_timed = i
                break
            skipped.append((i, times[k0 + i]))
            next_plan = times[k0 + i] + replan
        stop = min(i_msg, i_timed)
        # Reports waiting for a planning step: handled at the first timed step, or the run's
        # last step in this call.
        last = cap - 1
        if t_defer < math.inf and stop > last and run_end and last >= first \
                and t9[k0 + last] >= t_defer:
            stop = i_msg = last
        elif stop < cap and stop == i_timed and stop >= first and t9[k0 + stop] >= t_defer:
            i_msg = stop
        self._last_ahead = last if run_end else -1
        n = min(stop + 1, cap)
        ahead[:n] = times[k0:k0 + n]
        if stop >= cap:
            return cap, -1, -1
        return n, stop if i_msg == stop else -1, stop if i_timed == stop else -1

    def _next_time(self, t: float) -> float:
        """The loop's clock one major step on from ``t`` (rounded to the nanosecond, so the
        step times stay exact decimals)."""
        return round(t + self.dt, 9)

    def _step_times(self, from_next: bool, count: int) -> tuple[list[float], list[float], int]:
        """``(times, times + 1e-9, k)``: ``times[k:k + count]`` are the ``count`` step times
        from the current step's (``from_next``: the next step's) on, as the loop's clock gives
        them (:meth:`_next_time` each step; the run's are kept in ``_clock``)."""
        k = self._clock_at.get(self.t)
        if k is None or k + from_next + count > len(self._clock):  # off the run's clock
            t = self.t
            out = [t] if not from_next else []
            while len(out) < count:
                t = self._next_time(t)
                out.append(t)
            return out, [t + 1e-9 for t in out], 0
        return self._clock, self._clock9, k + from_next

    def _message_kind(self, msg) -> int:
        """How :meth:`_handle` would treat ``msg``: ``_MSG_NOOP`` (a status to the ground, or
        to a node that is gone: nothing happens), ``_MSG_DEFER`` (a status to a planner that
        only refreshes the sender's position and course in its picture: the sender is known
        to it with the same task, and neither plans, so nobody yields) or ``_MSG_NOW``."""
        if msg.type != "status":
            return _MSG_NOW
        if msg.dst == "ground" or msg.dst not in self.comms.alive:
            return _MSG_NOOP
        a = self._agent(msg.dst)
        src = self._agent(msg.src)
        if a is None or src is None:
            return _MSG_NOOP
        p = msg.payload
        tgt = -1 if p["task"] is None else self._target_of(p["task"])
        return self._status_kind(a, src, tgt, p.get("kind"))

    def _timed_due(self) -> bool:
        """Whether this step's behaviours or planning have time-driven work (a status, a plan
        or a report retry due)."""
        t = self.t
        if t + 1e-9 >= self.next_status_s or t + 1e-9 >= self.next_plan_s:
            return True
        retry = self.m.planning.report_retry_s
        return any(t - t0 >= retry for a in self.agents
                   if a.pending_reports and self.phase[a.row] == FLYING
                   for t0, _p in a.pending_reports.values())

    def _after_core(self, ret: int) -> None:
        """The loop's clocks, log, messages and routes after a core call."""
        core = self._core
        io = core.io.tolist()
        self.t = float(self._t_ahead[io[cq.IO_AT]])
        if io[cq.IO_DYN]:
            self.sim.t = float(core.fio[cq.FIO_SIM_T])
            if ret == cq.RET_SENSE or ret == cq.RET_TIMED or ret == cq.RET_BEHAV:
                # Python goes on past this step's message stage, which the core ran: the
                # radio nodes as that stage leaves them, for whatever Python sends now
                self._comms_nodes_now()
        if core.comms_on:
            fio = core.fio
            self.next_link_s = float(fio[cq.FIO_NEXT_LINK])
            self.next_status_s = float(fio[cq.FIO_NEXT_STATUS])
            self.comms.used_to(io[cq.IO_U])
            if io[cq.IO_ROUNDS]:
                self._rounds_from_core(core.sent())
        self.log.commit(io[cq.IO_RECS])
        at = io[cq.IO_AT]
        for i, t in self._plans_skipped:  # periodic plans the core's steps passed, idle
            # (the step the core stopped in plans in Python, unless it got past planning)
            if i < at or ret == cq.RET_DONE or ret == cq.RET_ROUTE:
                self.next_plan_s = t + self.m.planning.replan_s
        if io[cq.IO_LEGS]:
            self._team_guidance.write_back(self._core_routes)

    def _core_ready(self, after_messages: bool) -> bool:
        """Whether the core may take over here: no plan is called for by what changed, every
        flying vehicle has a route, its task still needed and not waiting on a finished
        route. Fills the core's behaviour trips (attack aims, recovery points and battery
        tests) and packs the routes for its guidance.

        The plan key is compared only ``after_messages`` (handled this step, before its
        planning stage): at the other entries the step's planning stage has just settled it
        (planned or found it unchanged), and neither guidance, the log nor the core's steps
        change it."""
        if (after_messages or self._planned_on is None) and \
                self._plan_key() != self._planned_on:
            return False
        core = self._core
        prox_r = core.prox_r
        prox_r.fill(-1.0)
        core.rec_on.fill(False)
        routes = self._core_routes
        rc = self.m.recovery
        for a in self.agents:
            r = a.row
            if self.phase[r] != FLYING:
                routes[r] = None
                continue
            if a.route is None:
                return False
            routes[r] = a.route
            task = a.task
            if task is None:
                if rc.enabled and a.spec.carried:
                    if a.returning:
                        core.prox_xy[r] = self._home
                        prox_r[r] = rc.radius_m
                    else:
                        core.rec_on[r] = True
                continue
            j = task.target
            st = int(self.beliefs.of(a.id)[j])
            if self.machine.task_for(st, self._classified_as_target(j)) != task.kind:
                return False
            if task.kind == "attack":
                core.prox_xy[r] = self._target_estimate(a, j)
                prox_r[r] = self.m.attack.hit_radius_m
            elif a.route.done:
                return False
        self._team_guidance.prepare(routes)
        return True

    def _build_core(self) -> None:
        """The compiled quiet-step core, when this run qualifies: compiled sensing and the
        compiled dynamics, in still air or a steady grid wind (any other wind field: every
        step in Python)."""
        self._core = None
        self._core_routes: list = [None] * len(self.agents)
        self._t_ahead = np.zeros(_CORE_HORIZON)
        self._last_ahead = -1  # the run's last step among them (-1: beyond)
        # the run's step times (run() sets them), plus 1e-9, and their indices
        self._clock: list[float] = []
        self._clock9: list[float] = []
        self._clock_at: dict[float, int] = {}
        self._plans_skipped: list[tuple[int, float]] = []  # (step, time) of idle plans
        self._kind_memo: dict[int, tuple[int, int]] = {}  # message id -> (version, kind)
        wind = self.sim.wind_fn
        if isinstance(wind, SteadyWindMemo):
            wind = wind.wind_fn
        if self._sensing is None or not self.sim.compiled:
            return
        if wind is not None and type(wind) is not GridWind:
            return
        self._core = cq.QuietCore(self, wind)

    def step(self) -> None:
        """One major step, all in Python (the reference the core reproduces)."""
        self._finish_step(S_DYN)

    def _finish_step(self, stage: int, hand_back: bool = False, todo: int = 0,
                     core_msgs: bool = False) -> int:
        """Run the current step from ``stage`` (``S_*``) on; with ``hand_back``, stop at the
        first point the core can resume from (returns ``S_SENSE`` after the messages,
        ``S_GUIDE`` after planning), else finish the step (returns ``S_END``). ``todo``: the
        sensing result the core handed over at ``S_SENSE_APPLY`` (< 0: the numpy path);
        ``core_msgs``: the core ran this step's message stage (else Python did, or does)."""
        if stage <= S_DYN:
            self.sim.advance(self.commands, self.substeps)
            self.t = self._next_time(self.t)
        if stage <= S_HAZ:
            self._after_dynamics()
            if self.threats.active:
                self._threat_step()
        if stage <= S_MSG:
            self._comms_update()
            for msg in self.comms.due(self.t):
                self._handle(msg)
            # the core takes the sensing on unless planning is due this step anyway (then
            # Python goes on: cheaper than a round trip)
            if hand_back and not self._timed_due():
                return S_SENSE
        elif stage <= S_BEHAV and core_msgs:
            # The core took this step past its message stage: only messages that wait for
            # a planning step can be due (see _horizon), and this step may plan on an event.
            # Handled now, in order, as the message stage would have. (Not when Python ran
            # this step's message stage: what its handling sent, due at once with no latency,
            # is the next step's.)
            for msg in self.comms.due(self.t):
                self._handle(msg)
        if stage <= S_SENSE:
            self._sense()
        elif stage == S_SENSE_APPLY:
            if todo < 0:
                self._sense_groups()
            else:
                self._sense_apply()
        if stage <= S_BEHAV:
            self._behaviours()
        if stage <= S_TIMED:
            if self.t + 1e-9 >= self.next_status_s:
                self._status()
                self.next_status_s = self.t + self.m.planning.status_period_s
            # Re-plan on events (what a planner knows changed) and at least every replan_s.
            # (the key only when the period has not already called for a plan)
            if self.t + 1e-9 >= self.next_plan_s or self._plan_key() != self._planned_on:
                self._plan()
                self.next_plan_s = self.t + self.m.planning.replan_s
                self._planned_on = self._plan_key()
            if hand_back:
                return S_GUIDE
        self.commands = self._guidance()
        self.record()
        return S_END
