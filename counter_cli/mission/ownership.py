"""Who may task a vehicle, and how several carriers share their MAVs (issue #18.3).

**The rule.** Every vehicle has one owner, the planner that alone may task it: a carried
vehicle is owned by its carrier (when the carrier plans), a planner by itself (redundant
central planning: it solves the team's problem and flies its own part), any other vehicle by
the first planner of the team. A planner offers tasks only to the vehicles it owns (stowed
aboard it, or airborne and known to it as its own) and to the planners (which fly their own
part); a vehicle takes a ``task`` message only from its owner. With one planner (the bundled
missions) it owns every vehicle and nothing changes.

**Bids between owners** (only when the vehicles that do not plan have several owners, e.g.
two SUAVs carrying three MAVs each). Each planning step, a planner sends every free vehicle
it owns's bids -- its time of arrival, s, on every open task the owner knows -- to each other
flying planner, as one ``bids`` message per vehicle ``{vehicle, owner, bids: [[target,
eta_s], ...]}`` through the mission's comms (latency, loss; from the vehicle itself when it
is airborne, from its carrier when it is stowed aboard). A planner keeps the latest bids of
each vehicle it does not own. When it plans, an open task is left to another owner
(:func:`leave_to_other`) when a fresh bid (sent at most ``BID_FRESH_REPLANS`` re-plan periods
ago) of a vehicle of another owner, not known to be busy, arrives sooner than every free
vehicle of its own: by more than ``BID_TIE_S``, or within it when its id sorts first. Both
planners apply the same rule to the same bids, so each task goes to one owner once the bids
have arrived; so that they have,
a planner assigns a task to its own vehicles only once they have bid on it for ``replan_s``
without a break (the others' bids of their next planning step have come by then; a task
first bid on now waits one planning period). Auction rounds over the radio (bidding.py) need
no such wait: the rounds take that long, the planner's frozen bids go out at each of its
planning steps meanwhile, and the assignments are checked against the others' bids when the
auction closes.

**Handover.** A planner with an open task that none of its own vehicles can take (each is
busy, has no pass left on it, or has not the battery) and that no other owner's bid claims
asks the other flying planners for one (``handover_request {target, kind, estimate, owns}``,
``owns`` the vehicles it knows it owns; again every ``task_timeout_s`` while it lasts) when
the statuses it holds show an airborne vehicle of another owner free. A
planner that receives it hands over (:func:`handover_choice`) its airborne vehicle nearest
the target's estimate that is free in its picture, able to take the task, and not needed for
any open task of its own: the vehicle's owner becomes the asking planner at once (a
``handover`` event: ``vehicle``, ``target``, ``by``, ``to``), and a ``handover`` message
``{vehicle, target}`` tells the asking planner, which plans the vehicle once it arrives. A
request whose ``owns`` lacks a vehicle the giver handed to the asker makes it send that
``handover`` message again (a lost one is made good). A vehicle stowed aboard a carrier is not
handed over. When a carrier ends (crashed, landed, out of fuel), its airborne vehicles go to
the first flying planner (:meth:`Ownership._adopt_orphans`).

A mixin of :class:`counter_cli.mission.loop.MissionLoop`, working on its state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from counter_cli.mission.agents import Agent
from counter_cli.mission.runfiles import PHASES

STOWED, FLYING = PHASES.index("stowed"), PHASES.index("flying")
BID_FRESH_REPLANS = 2.5  # a heard bid counts for this many re-plan periods after it was sent
BID_TIE_S = 3.0  # s: bids of two owners this close in time of arrival are a tie (leave_to_other)


def leave_to_other(own: tuple[float, str] | None, others: list[tuple[float, str]],
                   tie_s: float = BID_TIE_S) -> bool:
    """Whether a planner leaves a task to another owner. ``own``: ``(eta_s, vehicle id)`` of
    the planner's best free vehicle for the task (None: none of its own can take it);
    ``others``: the fresh bids ``(eta_s, vehicle id)`` of other owners' free vehicles on it,
    of which the best (smallest) is compared. It is left when that bid is sooner by more than
    ``tie_s``, or within ``tie_s`` when its vehicle's id sorts before the planner's own. (The
    ETAs drift as the vehicles fly between one planner's bids and the other's, by up to about
    1.5 s per second for a MAV aboard a carrier flying away: within the tie the ids decide, so
    two planners holding each other's bids of a moment ago leave a task to the same one.)"""
    if not others:
        return False
    if own is None:
        return True
    eta_o, id_o = min(others)
    eta_p, id_p = own
    if abs(eta_o - eta_p) <= tie_s:
        return id_o < id_p
    return eta_o < eta_p


def handover_choice(free: list[tuple[str, float, bool]]) -> str | None:
    """The vehicle a planner hands over when asked, or None: among its airborne free
    vehicles ``(id, distance_m to the target's estimate, needed)`` -- ``needed``: it can take
    an open task of the planner's own -- the nearest one not needed (ties: the smaller id)."""
    spare = [(d, vid) for vid, d, needed in free if not needed]
    return min(spare)[1] if spare else None


class Ownership:
    """Ownership, bids between owners and handover (see the module docstring)."""

    def _build_ownership(self: Any) -> None:
        """Every vehicle's first owner (after the team and its planners)."""
        planners = self._planners
        first = planners[0].row if planners else -1
        for a in self.agents:
            if a.has("plan"):
                a.owner = a.row
            elif a.carrier >= 0 and self.agents[a.carrier].has("plan"):
                a.owner = a.carrier
            else:
                a.owner = first
        for p in planners:
            p.owns = {a.row for a in self.agents if a.owner == p.row and a is not p}
        owners = {a.owner for a in self.agents if not a.has("plan") and a.owner >= 0}
        self._several_owners = len(owners) > 1

    # --- the public seams -----------------------------------------------------------------
    def owner_of(self: Any, vehicle_id: str) -> str | None:
        """The id of the planner that owns vehicle ``vehicle_id`` now (None: no planner)."""
        a = self._agent(vehicle_id)
        if a is None:
            raise KeyError(vehicle_id)
        return None if a.owner < 0 else self.agents[a.owner].id

    def owned_by(self: Any, planner_id: str) -> list[str]:
        """The vehicles planner ``planner_id`` knows it owns (besides itself), in team order."""
        p = self._agent(planner_id)
        if p is None:
            raise KeyError(planner_id)
        return [a.id for a in self.agents if a.row in p.owns]

    def may_task(self: Any, planner_id: str, vehicle_id: str) -> bool:
        """Whether ``planner_id`` may task ``vehicle_id``: it is the vehicle's owner."""
        return self.owner_of(vehicle_id) == planner_id

    # --- planning -------------------------------------------------------------------------
    def _offered(self: Any, p: Agent, v: Agent) -> bool:
        """Whether planner ``p`` offers tasks to airborne vehicle ``v`` (besides itself): one
        it knows it owns, or a planner (which flies its own part)."""
        return v.row in p.owns or v.has("plan")

    def _share_bids(self: Any, p: Agent, cands: list, tasks: list, eta: np.ndarray) -> None:
        """Send the bids of ``p``'s own free candidates on its open tasks to the other flying
        planners (``eta (len(cands), len(tasks))``, s; inf: no bid)."""
        if not self._several_owners:
            return
        dsts = [q.id for q in self._planners if q is not p and self.phase[q.row] == FLYING]
        if not dsts:
            return
        ids = self.targets.ids
        for i, (v, _pos, _course) in enumerate(cands):
            if v is p or v.row not in p.owns:
                continue
            bids = [[ids[j], round(float(eta[i, k]), 3)] for k, (j, _kind) in enumerate(tasks)
                    if np.isfinite(eta[i, k])]
            src = p.id if self.phase[v.row] == STOWED else v.id  # stowed: by its carrier
            self.comms.send_many(self.t, src, dsts, "bids",
                                 {"vehicle": v.id, "owner": p.id, "bids": bids},
                                 share_payload=True)

    def _on_bids(self: Any, msg) -> None:
        """A ``bids`` message at a planner: the latest bids of a vehicle it does not own."""
        q = self._agent(msg.dst)
        pl = msg.payload
        v = self._agent(pl["vehicle"])
        if q is None or v is None or v.row in q.owns or v is q:
            return
        held = q.bids_heard.get(v.row)
        if held is not None and held[0] > msg.t_sent_s:
            return  # an older message than the one held
        q.bids_heard[v.row] = (msg.t_sent_s, str(pl["owner"]),
                               {self._target_of(t): float(e) for t, e in pl["bids"]})

    def _others_bids(self: Any, p: Agent, j: int) -> list[tuple[float, str]]:
        """The fresh bids ``(eta_s, vehicle id)`` on target j that ``p`` holds from vehicles of
        other owners that are free as far as it knows."""
        fresh_s = BID_FRESH_REPLANS * self.m.planning.replan_s
        out = []
        for row, (t_sent, owner, bids) in p.bids_heard.items():
            if row in p.owns or self.t - t_sent > fresh_s or j not in bids:
                continue
            k = p.known.get(row)
            if k is not None and (k[2] >= 0 or k[3] == "recover"):
                continue  # its status says it is busy (or flying home) since
            if owner == p.id:
                continue
            out.append((bids[j], self.agents[row].id))
        return out

    def _leave_to_others(self: Any, p: Agent, cands: list, tasks: list,
                         eta: np.ndarray) -> tuple[list[int], list[int]]:
        """``(kept, unserved)``: the column indices of ``p``'s tasks it solves for
        now (not left to another owner's sooner bid, and bid on by its own vehicles for at
        least ``replan_s``: the others' bids have had a planning period to arrive), those
        among them none of its own vehicles can take (it asks for a handover)."""
        kept, unserved = [], []
        pl = self.m.planning
        # (an auction over the radio is that wait itself: its rounds last a planning period
        # or more, and it checks the others' bids when it closes, bidding.py)
        rounds = self.m.assignment == "auction" and pl.auction_round_s > 0.0
        wait_s = 0.0 if rounds else pl.replan_s
        own_rows = [i for i, c in enumerate(cands) if c[0].row in p.owns or c[0] is p]
        bid_on = set()
        for k, (j, _kind) in enumerate(tasks):
            best = None
            for i in own_rows:
                if np.isfinite(eta[i, k]):
                    cand = (float(eta[i, k]), cands[i][0].id)
                    best = cand if best is None or cand < best else best
            if best is not None:
                bid_on.add(j)
                t0, t_last = p.bids_out.get(j, (self.t, self.t))
                if self.t - t_last > BID_FRESH_REPLANS * pl.replan_s:
                    t0 = self.t  # (a break in its planning: announced afresh)
                p.bids_out[j] = (t0, self.t)
            if leave_to_other(best, self._others_bids(p, j)):
                continue
            if best is not None and self.t - t0 < wait_s - 1e-9:
                continue  # announced: assigned once the others' bids could have come
            kept.append(k)
            if best is None:
                unserved.append(k)
        for j in [j for j in p.bids_out if j not in bid_on]:
            del p.bids_out[j]  # no bid of its own on it any more: announced afresh next time
        return kept, unserved

    def _ask_handover(self: Any, p: Agent, tasks: list, unserved: list[int]) -> None:
        """Ask the other flying planners for a vehicle for each unserved task of ``p`` (again
        after ``task_timeout_s``), when the statuses it holds show an airborne vehicle of
        another owner free."""
        dsts = [q.id for q in self._planners if q is not p and self.phase[q.row] == FLYING]
        if not dsts or not unserved:
            return
        # only when its picture shows another owner's airborne vehicle free (the one kind a
        # planner hands over)
        if not any(row not in p.owns and not self.agents[row].has("plan")
                   and self.phase[row] == FLYING and k[2] < 0 and k[3] != "recover"
                   for row, k in p.known.items()):
            return
        for k in unserved:
            j, kind = tasks[k]
            t0 = p.handover_asked.get(j)
            if t0 is not None and self.t - t0 < self.m.planning.task_timeout_s:
                continue
            p.handover_asked[j] = self.t
            est = self._target_estimate(p, j)
            self.comms.send_many(self.t, p.id, dsts, "handover_request",
                                 {"target": self.targets.ids[j], "kind": kind,
                                  "estimate": [round(float(x), 3) for x in est],
                                  "owns": self.owned_by(p.id)},
                                 share_payload=True)

    def _on_handover_request(self: Any, msg) -> None:
        """A planner asked ``msg.dst`` for a vehicle: hand over the spare one nearest the
        target (:func:`handover_choice`), and again what it handed the asker before."""
        q = self._agent(msg.dst)
        p = self._agent(msg.src)
        if q is None or p is None or not q.has("plan") or self.phase[q.row] != FLYING:
            return
        pl = msg.payload
        j = self._target_of(pl["target"])
        kind = str(pl["kind"])
        owns = set(pl.get("owns", []))
        for row, to in sorted(q.handed.items()):
            v = self.agents[row]
            if to == p.row and v.owner == p.row and v.id not in owns:  # (its message lost)
                self.send(q, p.id, "handover", {"vehicle": v.id, "target": pl["target"]})
        open_tasks = self._open_tasks(q, self.beliefs.of(q.id))
        est = np.asarray(pl["estimate"], float)
        free = []
        for row in sorted(q.owns):
            v = self.agents[row]
            k = q.known.get(row)
            if self.phase[row] != FLYING or k is None or k[2] >= 0 or k[3] == "recover" \
                    or row in q.assigned or kind not in v.spec.roles or (row, j) in q.failed:
                continue
            needed = any(kd in v.spec.roles and (row, jj) not in q.failed
                         for jj, kd in open_tasks)
            free.append((v.id, float(np.hypot(*(np.asarray(k[0], float)[:2] - est))), needed))
        vid = handover_choice(free)
        if vid is None:
            return
        v = self._agent(vid)
        v.owner = p.row
        q.owns.discard(v.row)
        q.assigned.pop(v.row, None)
        q.handed[v.row] = p.row
        self.event("handover", v.id, j, by=q.id, to=p.id)
        self.send(q, p.id, "handover", {"vehicle": v.id, "target": pl["target"]})

    def _adopt_orphans(self: Any) -> None:
        """The airborne vehicles of a planner that has ended (crashed, landed, out of fuel) go
        to the first flying planner, with a ``handover`` event (``reason``: "owner ended"):
        the loss of a carrier is noticed, not negotiated, so no message."""
        alive = [q for q in self._planners if self.phase[q.row] == FLYING]
        if not alive:
            return
        for p in self._planners:
            if self.phase[p.row] == FLYING:
                continue
            # a vehicle it handed over whose handover message the receiver never got: its
            # owner is the receiver, who does not know it and cannot task it
            for row, to in sorted(p.handed.items()):
                v = self.agents[row]
                r = self.agents[to]
                if v.owner == to and row not in r.owns and self.phase[to] == FLYING:
                    r.owns.add(row)
                    self.event("handover", v.id, None, by=p.id, to=r.id,
                               reason="owner ended")
            if not p.owns:
                continue
            for row in sorted(p.owns):
                v = self.agents[row]
                if self.phase[row] != FLYING:
                    continue
                q = alive[0]
                v.owner = q.row
                p.owns.discard(row)
                q.owns.add(row)
                q.bids_heard.pop(row, None)
                self.event("handover", v.id, None, by=p.id, to=q.id, reason="owner ended")

    def _on_handover(self: Any, msg) -> None:
        """A ``handover`` arrived: the receiver plans the vehicle from now on (if it still
        owns it)."""
        p = self._agent(msg.dst)
        v = self._agent(msg.payload["vehicle"])
        if p is None or v is None or v.owner != p.row or v.row in p.owns:
            return
        p.owns.add(v.row)
        p.bids_heard.pop(v.row, None)
