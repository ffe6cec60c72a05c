"""The mission loop's messages: the comms update each step, sending, handling what arrives,
and the status round (a mixin of :class:`counter_cli.mission.loop.MissionLoop`, working on its
state; the message system itself is :mod:`counter_cli.mission.comms`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from counter_cli.mission.agents import Agent, Task
from counter_cli.mission.comms import STATUS_CODES
from counter_cli.mission.comms_core import KIND_DEFER, KIND_NOOP, KIND_NOW, ST_DELIVERED
from counter_cli.mission.runfiles import PHASES
from counter_cli.rounding import round_exact

FLYING = PHASES.index("flying")


class Messaging:
    """Message methods of the mission loop (see the module docstring)."""

    def send(self, src: Agent | str, dst: str, mtype: str, payload: dict) -> None:
        sid = src if isinstance(src, str) else src.id
        # no copy of the payload: no caller changes one once sent, nor does _handle
        self.comms.send(self.t, sid, dst, mtype, payload, share_payload=True)

    def _comms_update(self) -> None:
        """The message stage's comms work: the nodes' positions, live nodes and relays of
        this step, then the link check when due."""
        self._comms_nodes_now()
        c = self.comms
        if self.t + 1e-9 >= self.next_link_s:
            self.next_link_s = self.t + 1.0
            for a in self.agents:
                if self.phase[a.row] != FLYING:
                    continue
                up = c.connected(a.id, "ground")
                if self.link_up[a.id] is not None and up != self.link_up[a.id]:
                    self.event("link_restored" if up else "link_lost", a.id)
                self.link_up[a.id] = up

    def _comms_nodes_now(self) -> None:
        """The radio nodes as of the current state: positions, live nodes and relays; the
        kept hop answers forgotten."""
        c = self.comms
        # The nodes' positions are rows of one array, copied from the state once a step.
        np.copyto(self._comms_pos, self.sim.y[:, :3])  # c.positions holds its row views
        key = self.phase.tobytes()
        if key != self._comms_key:  # the live nodes changed with the phases: fresh copies
            nodes = self._comms_nodes.get(key)
            if nodes is None:
                relays = [a.id for a in self.agents
                          if a.has("relay") and self.phase[a.row] == FLYING]
                # A stowed vehicle talks to its carrier by wire: no radio node of its own.
                alive = {"ground"} | {a.id for a in self.agents if self.phase[a.row] == FLYING}
                nodes = self._comms_nodes[key] = (relays, alive)
            # copies: the loop edits the live set as vehicles end or launch (which changes
            # the phases, so the next update copies afresh)
            c.relays = list(nodes[0])
            c.alive = set(nodes[1])
            self._comms_key = key
        c.moved()

    def _target_of(self, tid: str) -> int:
        """Index of target id ``tid`` (``targets.ids.index``, from a table)."""
        j = self._target_row.get(tid)
        return self.targets.ids.index(tid) if j is None else j

    def _agent(self, vid: str) -> Agent | None:
        return self._agent_by_id.get(vid)

    def _adopt(self, who: str, j: int, epoch: int, state: int, est=None) -> bool:
        changed = self.beliefs.adopt(who, j, epoch, state)
        if est is not None and who != "ground" and j not in self.estimate[who]:
            self.estimate[who][j] = np.asarray(est, float)
            if j in self.refined[who]:  # refined from looks alone so far: fuse it in
                self._refresh_estimate(who, j)
        return changed

    def _handle(self, msg) -> None:
        if msg.type == "status":  # (most messages)
            self._on_status(msg)
            return
        dst = msg.dst
        p = msg.payload
        if msg.type in ("designation", "target_status"):
            j = self._target_of(p["target"])
            changed = self._adopt(dst, j, p["epoch"], self.machine.index(p["state"]),
                                  p.get("estimate"))
            if "reported_type" in p and dst != "ground":
                self.reported_type[j] = max(self.reported_type[j], p["reported_type"])
            if dst == "ground" and changed:
                self._operator_learns(j, p)
        elif msg.type == "identification":
            j = self._target_of(p["target"])
            self.send(dst, msg.src, "ack", {"target": p["target"]})
            changed = self._adopt(dst, j, p["epoch"], self.machine.index(p["state"]))
            if changed:
                self._operator_learns(j, p)
        elif msg.type == "ack":
            a = self._agent(dst)
            if a is not None:
                a.pending_reports.pop(self._target_of(p["target"]), None)
        elif msg.type == "atr_look" and dst != "ground":
            j = self._target_of(p["target"])
            # Reports are cumulative (every look of that vehicle on that target so far), so a
            # lost report is made good by the next one.
            for k, entry in enumerate(p["looks"]):
                self._learn_look(dst, j, p["by"], k, entry)
            self._refresh_estimate(dst, j)
            a = self._agent(dst)
            if a is not None and a.has("process"):
                self._process(a, j)
        elif msg.type == "bid":
            self._auction_bid(msg)
        elif msg.type == "bids":
            self._on_bids(msg)
        elif msg.type == "handover_request":
            self._on_handover_request(msg)
        elif msg.type == "handover":
            self._on_handover(msg)
        elif msg.type == "recover":
            a = self._agent(dst)
            # from its owner, when it is free: no detected target is within its battery
            if (a is not None and a.task is None and self.phase[a.row] == FLYING
                    and not a.returning and self.m.recovery.enabled and a.spec.carried
                    and (a.owner < 0 or self.agents[a.owner].id == msg.src)):
                self._start_recovery(a, p["reason"])
        elif msg.type == "task":
            a = self._agent(dst)
            # taken only from its owner (ownership.py): a task its earlier owner sent before a
            # handover is refused
            if (a is not None and a.task is None and self.phase[a.row] == FLYING
                    and not a.returning
                    and (a.owner < 0 or self.agents[a.owner].id == msg.src)):
                j = self._target_of(p["target"])
                if p.get("estimate") is not None:
                    self._adopt(a.id, j, p["epoch"], self.machine.index(p["state"]),
                                p["estimate"])
                self._learn_looks(a, j, p.get("looks", []))
                self._start_task(a, Task(j, p["kind"]))

    def _on_status(self, msg) -> None:
        """A vehicle's status: the receiving planner's picture of it, and a yield when both
        plan and claimed the same task."""
        dst = msg.dst
        if dst == "ground":
            return  # the operator's situational picture: nothing to decide
        p = msg.payload
        agent_by_id = self._agent_by_id  # (_agent inlined: most messages are statuses)
        a = agent_by_id.get(dst)
        src = agent_by_id.get(msg.src)
        if a is not None and src is not None:
            tgt = -1 if p["task"] is None else self._target_of(p["task"])
            # (the payload's position list as it is: the planner reads it as an array,
            # and nothing changes a payload once sent)
            a.known[src.row] = (p["pos"], p["course_deg"], tgt, p.get("kind"))
            # Redundant central planning can give two vehicles the same task; the one
            # with the later claim (ETA, then id) yields.
            mine = a.task
            if (mine is not None and tgt == mine.target and p.get("kind") == mine.kind
                    and a.has("plan") and src.has("plan") and p.get("claim_s") is not None
                    and (p["claim_s"], src.id) < (mine.claim_s, a.id)):
                self.event("task_yielded", a.id, mine.target, task=mine.kind, to=src.id)
                a.task = None
                self._free(a)

    def _operator_learns(self, j: int, p: dict) -> None:
        """The ground's belief advanced: the operator's events."""
        s = p["state"]
        tid = self.targets.ids[j]
        if s == self.machine.decided_state:
            true_type = int(self.targets.type_number[j])
            rep = int(p.get("reported_type", true_type))
            self.t_reported[j] = self.t
            name = s if rep == true_type else "misidentified"
            self.event(name, p.get("by"), j, reported_type=rep, true_type=true_type)
        elif s == "detected":
            self.event("designation_received", p.get("by"), j)
        else:
            self.event(f"{s}_reported", p.get("by"), j, target_id=tid)

    def _broadcast_state(self, a: Agent, j: int, **extra: Any) -> None:
        r = self.beliefs.row[a.id]
        payload = {"target": self.targets.ids[j], "epoch": int(self.beliefs.epoch[r, j]),
                   "state": self.machine.states[self.beliefs.state[r, j]], "by": a.id, **extra}
        est = self.estimate[a.id].get(j)
        if est is not None:
            payload["estimate"] = [round(float(v), 3) for v in est]
        self.send(a, "all", "target_status", payload)

    def _status(self) -> None:
        """Every flying vehicle's status to the flying planners and the ground (one payload
        per vehicle, shared by its copies: nothing changes a payload once sent)."""
        sends = self._status_payloads(self.sim.y)
        if not sends:
            return
        planners = [a.id for a, _p in sends if a.has("plan")]
        send_many = self.comms.send_many
        for a, payload in sends:
            dsts = [pid for pid in planners if pid != a.id]
            dsts.append("ground")  # the operator's situational picture (relayed if need be)
            send_many(self.t, a.id, dsts, "status", payload, share_payload=True)

    def _status_payloads(self, y: np.ndarray) -> list[tuple[Agent, dict[str, Any]]]:
        """The status round's senders (the flying vehicles, in order) and their payloads, from
        the state ``y (n, >= 5)`` (ENU position, east and north velocity)."""
        return self._round_payloads(y[None])[0]

    def _round_payloads(self, y: np.ndarray) -> list[list[tuple[Agent, dict[str, Any]]]]:
        """:meth:`_status_payloads` of each of the rounds' states ``y (rounds, n, >= 5)``
        (the senders and their tasks as now)."""
        phase = self.phase.tolist()
        flying = [a for a in self.agents if phase[a.row] == FLYING]
        if not flying:
            return [[] for _ in range(len(y))]
        y = y[:, [a.row for a in flying]]
        # every round's courses in one call: the same bits as numpy's per-row arctan2 (on
        # contiguous copies, as before: numpy may take another loop for strided inputs)
        courses = np.degrees(np.arctan2(np.ascontiguousarray(y[:, :, 3]),
                                        np.ascontiguousarray(y[:, :, 4])))
        # rounded as _payload_of rounds one value (Python's round, bit for bit)
        pos = round_exact(y[:, :, :3], 3).tolist()
        courses = round_exact(courses, 3).tolist()
        tasks = [self._payload_task(a) for a in flying]  # (the same in every round)
        payload_with = self._payload_with
        return [[(a, payload_with(task, p, c))
                 for a, task, p, c in zip(flying, tasks, pos_k, course_k, strict=True)]
                for pos_k, course_k in zip(pos, courses, strict=True)]

    def _rounds_from_core(self, rounds) -> None:
        """Log the status rounds the quiet-step core ran (``QuietCore.sent``): each message
        with its payload as :meth:`_status` builds it from the round's state, and the route,
        loss and activation time the core decided. (The senders and their tasks are those of
        now: the core returns to Python before any of them changes.)"""
        t_round, y_round, msgs = rounds
        payloads = [{a.row: p for a, p in sends} for sends in self._round_payloads(y_round)]
        nodes = self._core.node_ids
        via_of = [*nodes, None]  # by relay node; -1 (none) picks the last entry
        codes = STATUS_CODES
        self.comms.log_many("status", [
            (t_round[k], nodes[s], nodes[d], payloads[k][s], codes[st], via_of[via],
             t_act if st == ST_DELIVERED else None)
            for k, s, d, via, st, t_act in msgs])

    def _status_kinds(self, out: np.ndarray) -> None:
        """How each status of a round now would be handled (:meth:`_message_kind`), into
        ``out (n, n + 1)`` by sender row and receiver node (the ground last): ``KIND_NOOP``
        but for the flying planners' columns."""
        out.fill(KIND_NOOP)
        phase = self.phase
        for p in self._planners:
            if phase[p.row] != FLYING or self._agent(p.id) is not p:
                continue
            for s in self.agents:
                if s.row == p.row or phase[s.row] != FLYING:
                    continue
                if self._agent(s.id) is not s:
                    out[s.row, p.row] = KIND_NOW  # (a duplicate id: Python decides)
                    continue
                tgt, kind = self._status_task(s)
                out[s.row, p.row] = self._status_kind(p, s, tgt, kind)

    def _status_task(self, a: Agent) -> tuple[int, str | None]:
        """The task target (index, -1: none) and kind a status of ``a`` reports, as its
        receiver reads them from the payload."""
        t = a.task
        if t is None:
            return -1, ("recover" if a.returning else None)
        return self._target_of(self.targets.ids[t.target]), t.kind

    def _status_kind(self, a: Agent, src: Agent, tgt: int, kind: str | None) -> int:
        """How planner ``a`` would handle a status from ``src`` reporting task ``tgt, kind``
        (``KIND_*``): deferred when it only refreshes the position and course ``a`` holds.
        The one decision for a queued status (:meth:`_message_kind`) and for the compiled
        round's table (:meth:`_status_kinds`)."""
        held = a.known.get(src.row)
        if held is None or (a.has("plan") and src.has("plan")):
            return KIND_NOW
        return KIND_DEFER if held[2] == tgt and held[3] == kind else KIND_NOW

    def _status_payload(self, a: Agent) -> dict[str, Any]:
        y = self.sim.y
        r = a.row
        x, yn, z = y[r, :3].tolist()
        return self._payload_of(a, x, yn, z, float(np.degrees(np.arctan2(y[r, 3], y[r, 4]))))

    def _payload_of(self, a: Agent, x: float, y: float, z: float,
                    course_deg: float) -> dict[str, Any]:
        return self._payload_with(self._payload_task(a), [round(x, 3), round(y, 3), round(z, 3)],
                                  round(course_deg, 3))

    def _payload_task(self, a: Agent) -> tuple[str | None, str | None, float | None]:
        """The task part of a status payload of ``a``: ``(task target id, kind, claim s)``."""
        t = a.task
        if t is None:
            return None, ("recover" if a.returning else None), None
        return (self.targets.ids[t.target], t.kind,
                round(t.claim_s, 6) if math.isfinite(t.claim_s) else None)

    @staticmethod
    def _payload_with(task: tuple, pos: list[float], course_deg: float) -> dict[str, Any]:
        """A status payload: position (m, ENU) and course (deg), rounded to 3 decimals by the
        caller, then ``task``."""
        return {"pos": pos, "course_deg": course_deg, "task": task[0], "kind": task[1],
                "claim_s": task[2]}
