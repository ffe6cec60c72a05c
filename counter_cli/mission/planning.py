"""The mission loop's planning: the re-plan key, each planner's assignment of free vehicles
to open tasks, and what an assignment does (a task message, or a release from the carrier).
A mixin of :class:`counter_cli.mission.loop.MissionLoop`, working on its state; the solvers
are :mod:`counter_cli.mission.assignment`."""

from __future__ import annotations

import numpy as np

from counter_cli.mission import assignment as asg
from counter_cli.mission import behaviours as bh
from counter_cli.mission.agents import Agent, Task
from counter_cli.mission.dubins import path_to_standoff
from counter_cli.mission.mission_file import VehicleSpec
from counter_cli.mission.runfiles import PHASES

STOWED, FLYING = PHASES.index("stowed"), PHASES.index("flying")


class Planning:
    """Planning methods of the mission loop (see the module docstring)."""

    def _eta(self, pos_xy, course_deg: float, spec: VehicleSpec, j: int, est,
             heading_deg: float, kind: str) -> float:
        if kind == "attack":
            return float(np.hypot(*(np.asarray(est) - pos_xy))) / spec.speed_m_s
        cands = bh.candidate_headings(heading_deg, float(self.targets.length_m[j]),
                                      float(self.targets.width_m[j]), self.road_dir[j])
        best = min(path_to_standoff(pos_xy, course_deg, est, float(h), spec.look_in_m,
                                    spec.turn_radius_m).length_m for h in cands)
        return (best + spec.look_in_m) / spec.speed_m_s

    def _plan_key(self) -> tuple:
        """What the planners' decisions depend on, for event-driven re-planning: their
        beliefs about the targets, every vehicle's phase and whether it has a task, and what
        each planner last heard of the others' tasks."""
        rows = self._planner_rows
        return (self.beliefs.state[rows].tobytes(), self.beliefs.epoch[rows].tobytes(),
                self.phase.tobytes(), tuple([a.task is None for a in self.agents]),
                tuple([x for p in self._planners for x in self._heard_of(p)]),
                tuple([tuple(sorted(p.owns)) for p in self._planners]))

    def _heard_of(self, p: Agent) -> tuple:
        """``(planner id, row, task target, task kind)`` of what ``p`` knows, by row (kept
        while ``p.known`` is unchanged)."""
        known = p.known
        version = getattr(known, "version", None)
        cached = self._heard_cache.get(p.row)
        if version is not None and cached is not None and cached[0] is known \
                and cached[1] == version:
            return cached[2]
        out = tuple([(p.id, r, k[2], k[3]) for r, k in sorted(known.items())])
        if version is not None:
            self._heard_cache[p.row] = (known, version, out)
        return out

    def _plan(self) -> None:
        if self._several_owners:
            self._adopt_orphans()  # the vehicles of a carrier that has ended (ownership.py)
        idle = True
        for p in self.agents:
            if p.has("plan") and self.phase[p.row] == FLYING:
                idle = self._plan_as(p) and idle
        # Every planner found nothing to decide for reasons that hold until its plan key
        # changes (no open task, no candidate, none able to take one; every assignment taken
        # up, so none can time out): until then a periodic plan would be the same no-op (see
        # _horizon).
        self._plan_idle = idle

    def _plan_as(self, p: Agent) -> bool:
        """Plan as ``p``; returns whether it was idle for reasons only a change of its plan
        key can undo (see :meth:`_plan`)."""
        idle = True
        m = self.m
        st = self.beliefs.of(p.id)
        # release assignments the vehicle never took up (a lost task message)
        for row, (j, t0) in list(p.assigned.items()):
            v = self.agents[row]
            known_task = p.known.get(row, (None, None, -1, None))[2]
            gone = self.phase[row] not in (FLYING, STOWED)
            if v is p:
                known_task = -1 if v.task is None else v.task.target
            if gone or (self.t - t0 > m.planning.task_timeout_s and known_task != j):
                p.assigned.pop(row)
            elif known_task != j:
                idle = False  # released once it times out: time alone changes the plan
        run = self._auctions.get(p.id)
        if run is not None:  # its auction's rounds go on over the radio (bidding.py)
            if self._several_owners:  # its vehicles' bids, as frozen, to the other owners
                self._share_bids(p, [(v, None, None) for v in run.vehicles], run.tasks,
                                 run.eta_s)
            self._auction_step(p, run)
            return False
        def still_busy(k) -> bool:  # a reported task the target still needs
            return self._still_busy(k, st)

        tasks = self._open_tasks(p, st)
        if not tasks:
            return idle
        # candidate vehicles as the planner knows them: stowed aboard it, itself, and those
        # airborne it owns or that plan (ownership.py)
        cands = []
        for v in self.agents:
            if v.row in p.assigned:
                continue
            if self.phase[v.row] == STOWED and v.carrier == p.row:
                y = self.sim.y[p.row]
                cands.append((v, y[:2].copy(), float(np.degrees(np.arctan2(y[3], y[4])))))
            elif self.phase[v.row] == FLYING and (v is p or (v.row in p.known
                                                             and self._offered(p, v))):
                if v is p:
                    if v.task is not None:
                        continue
                    y = self.sim.y[v.row]
                    cands.append((v, y[:2].copy(), float(np.degrees(np.arctan2(y[3], y[4])))))
                else:
                    pos, course, _tk, kind = p.known[v.row]
                    if kind == "recover" or still_busy(p.known[v.row]) or (v.has("search") and not
                                                      self.machine.searchers_take_tasks):
                        continue
                    cands.append((v, np.asarray(pos)[:2], float(course)))
        tasks = self._not_abandoned(p, tasks)
        if not tasks or (not cands and not self._several_owners):
            return idle  # (with several owners, one with no vehicle free asks for one below)
        eta = np.full((len(cands), len(tasks)), np.inf)
        for i, (v, pos, course) in enumerate(cands):
            able = False  # v could take one of the tasks (role, a pass left) but for battery
            for k, (j, kind) in enumerate(tasks):
                if kind not in v.spec.roles or (v.row, j) in p.failed:
                    continue
                idle = False  # an ETA: what follows depends on where the vehicles are
                able = True
                est = self._target_estimate(p, j)
                e = self._eta(pos, course, v.spec, j, est, self._heading_estimate(p, j), kind)
                if self._battery_reaches(v, e, est):
                    eta[i, k] = e
            if able and v is not p and self.phase[v.row] == FLYING \
                    and not np.isfinite(eta[i]).any():
                # #18.4: a free vehicle with the battery for none of the detected targets it
                # could take recovers now rather than orbiting until its reserve sends it home
                self.send(p, v.id, "recover", {"reason": "no target within its battery"})
        if self._several_owners:
            # the bids of its own vehicles to the other owners; the tasks another owner's
            # vehicle bids sooner on are left to it; for those none of its own can take it
            # asks for a handover (ownership.py)
            self._share_bids(p, cands, tasks, eta)
            kept, unserved = self._leave_to_others(p, cands, tasks, eta)
            self._ask_handover(p, tasks, unserved)
            if len(kept) < len(tasks) or unserved:
                idle = False  # bids go stale and requests are repeated: time changes it
                tasks = [tasks[k] for k in kept]
                eta = eta[:, kept]
            if not tasks or not cands:
                return idle
        if m.assignment != "auction" and not np.isfinite(eta).any():
            return idle  # no candidate can take any task: both solvers assign nothing
        value = np.array([self._task_value(j, kind) for j, kind in tasks])
        if m.assignment == "optimal":
            assign = asg.optimal(asg.benefits(eta, value, m.planning.value_time_s))
        elif m.assignment == "iterative":
            assign = asg.iterative_freezing(eta, value, m.planning.value_time_s).first
        elif m.assignment == "relative_benefits":
            assign = asg.relative_benefits(asg.benefits(eta, value, m.planning.value_time_s))
        elif m.planning.auction_round_s > 0.0:
            self._auction_start(p, [c[0] for c in cands], tasks, eta, value)
            return False
        else:
            def deliver(i: int, rnd: int) -> bool:
                v = cands[i][0]
                if v is p or self.phase[v.row] == STOWED:
                    return True  # on board: no radio
                return self.comms.send(self.t, v.id, p.id, "bid", {"round": rnd})[0].status \
                    == "delivered"
            res = asg.auction(asg.benefits(eta, value, m.planning.value_time_s),
                              m.planning.auction_eps, deliver,
                              max_rounds=m.planning.auction_max_rounds)
            assign = res.assign
        for i, k in enumerate(assign):
            if k < 0:
                continue
            v, _pos, _course = cands[i]
            j, kind = tasks[k]
            self._assign(p, v, j, kind, float(eta[i, k]))
        return False

    def _still_busy(self, k: tuple, st: np.ndarray) -> bool:
        """Whether a reported task ``k`` (a ``known`` entry) is one the target still needs in
        the belief ``st``."""
        return k[2] >= 0 and self.machine.task_for(
            int(st[k[2]]), self._classified_as_target(k[2])) == k[3]

    def _open_tasks(self, p: Agent, st: np.ndarray) -> list[tuple[int, str]]:
        """``(target, kind)`` of the tasks ``p``'s belief ``st`` shows open: needed, not
        assigned by ``p``, not reported taken by a vehicle it hears of, not abandoned."""
        busy_targets = {j for j, _ in p.assigned.values()}
        busy_targets |= {k[2] for k in p.known.values() if self._still_busy(k, st)}
        tasks = []
        for j in range(len(self.targets)):
            kind = self.machine.task_for(int(st[j]), self._classified_as_target(j))
            if kind is None or j in busy_targets or j in p.abandoned:
                continue
            tasks.append((j, kind))
        return tasks

    def _not_abandoned(self, p: Agent, tasks: list) -> list:
        """The open look tasks of ``p`` some vehicle can still take: a target is abandoned
        only when every vehicle able to look at it (alive, not flying home) has no pass
        heading left on it (its look plan failed, ``p.failed``); it is taken up again when
        such a vehicle is there again (a vehicle's failures, recorded by :meth:`_task_failed`,
        are forgotten when it completes a task). Other tasks pass through."""
        out = []
        able_of: dict[str, list[Agent]] = {}  # task kind -> the vehicles able to take it
        for j, kind in tasks:
            if kind == "attack":
                out.append((j, kind))
                continue
            able = able_of.get(kind)
            if able is None:
                able = able_of[kind] = [v for v in self.agents if kind in v.spec.roles
                                        and not v.returning
                                        and self.phase[v.row] in (FLYING, STOWED)]
            if able and all((v.row, j) in p.failed for v in able):
                if j not in p.exhausted:
                    p.exhausted.add(j)
                    self.event("abandoned", p.id, j, reason="no pass heading left")
                continue
            if j in p.exhausted:
                p.exhausted.discard(j)
                self.event("resumed", p.id, j)
            out.append((j, kind))
        return out

    def _battery_reaches(self, v: Agent, eta_s: float, target_xy) -> bool:
        """Whether ``v`` has the battery to fly to the target (``eta_s``), one more look pass
        and then to the recovery point, with the recovery reserve (a stowed vehicle has its
        whole endurance). Always true without recovery."""
        rc = self.m.recovery
        if not (rc.enabled and v.spec.carried):
            return True
        used = 0.0 if self.phase[v.row] == STOWED else self.t - v.t_launch_s
        left_s = v.spec.endurance_s - used
        home_s = float(np.hypot(*(np.asarray(target_xy, float) - self._home))) / v.spec.speed_m_s
        pass_s = (v.spec.look_in_m + v.spec.look_out_m) / v.spec.speed_m_s
        return left_s >= eta_s + pass_s + home_s + rc.reserve_s

    def _task_value(self, j: int, kind: str) -> float:
        if kind == "attack":
            rep = int(self.reported_type[j])
            rows = np.flatnonzero(self.targets.type_number == rep)
            return float(self.targets.value[rows[0]]) if len(rows) else 1.0
        return 1.0  # before identification the planner does not know the type's value

    def _assign(self, p: Agent, v: Agent, j: int, kind: str, eta_s: float) -> None:
        if v is not p and v.has("plan"):
            return  # redundant central: that vehicle solves the same problem and flies its part
        if v is not p and v.owner != p.row:
            return  # not its own: only the owner tasks a vehicle (ownership.py)
        n_att = p.attempts.get(j, 0) + 1
        if self.m.planning.max_attempts and n_att > self.m.planning.max_attempts:
            p.abandoned.add(j)
            self.event("abandoned", p.id, j)
            return
        p.attempts[j] = n_att
        p.assigned[v.row] = (j, self.t)
        self.event("assigned", v.id, j, task=kind, by=p.id, eta_s=round(eta_s, 3))
        r = self.beliefs.row[p.id]
        if v is p:
            if self.machine.planner_flies_tasks:
                self._start_task(v, Task(j, kind, claim_s=eta_s))
                # claim it at once, so a teammate that chose the same task can yield
                for q in self.agents:
                    if q is not v and q.has("plan") and self.phase[q.row] == FLYING:
                        self.send(v, q.id, "status", self._status_payload(v))
            return
        # The looks the planner holds on the target go with the task, so that the vehicle plans
        # its passes from the headings already seen, not only from its own looks.
        # (with each look's type estimate and measured pose; the estimate sent is the
        # designation's, which the vehicle refines from those looks as the planner did)
        known_looks = [[by, k, *self._look_entries(p.id, j, by, k, val, h)] for (by, k), (val, h)
                       in sorted(self.look_store[p.id].get(j, {}).items()) if by != v.id]
        if self.phase[v.row] == STOWED:
            self._release(v, p)
            self.estimate[v.id][j] = self._prior_estimate(p, j)
            self.beliefs.adopt(v.id, j, int(self.beliefs.epoch[r, j]),
                               int(self.beliefs.state[r, j]))
            self._learn_looks(v, j, known_looks)  # on board: no radio
            self._start_task(v, Task(j, kind))
            return
        est = self._prior_estimate(p, j)
        self.send(p, v.id, "task", {"target": self.targets.ids[j], "kind": kind,
                                    "epoch": int(self.beliefs.epoch[r, j]),
                                    "state": self.machine.states[self.beliefs.state[r, j]],
                                    "estimate": [round(float(x), 3) for x in est],
                                    "looks": known_looks})

    def _learn_looks(self, a: Agent, j: int, looks: list) -> None:
        """Others' looks ``[[by, k, value, heading_deg, type, (x, y, heading)], ...]`` on
        target j, into ``a``'s stores (what :meth:`_plan_pass` reads besides ``a``'s own
        looks), and ``a``'s estimate refined from them."""
        for by, k, *entry in looks:
            self._learn_look(a.id, j, str(by), int(k), entry)
        if looks:
            self._refresh_estimate(a.id, j)

    def _release(self, v: Agent, carrier: Agent) -> None:
        y = self.sim.y[carrier.row].copy()
        y[2] -= 2.0  # dropped just below the carrier
        y[10:13] = 0.0
        self.sim.y[v.row] = y
        self.sim.active[v.row] = True
        self.sim.integ[v.row] = 0.0  # fresh autopilot integrators
        self.phase[v.row] = FLYING
        v.t_launch_s = self.t
        self.vehicles.t_launch_s[v.row] = self.t
        self.prev_pos[v.row] = y[:3]
        self.comms.alive.add(v.id)
        self.comms.moved()
        self.event("released", v.id, None, by=carrier.id, x_m=round(float(y[0]), 3),
                   y_m=round(float(y[1]), 3), z_m=round(float(y[2]), 3))
