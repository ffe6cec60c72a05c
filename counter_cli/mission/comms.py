"""Communications: messages between vehicles and the ground with latency, range, line of sight
and loss, relayed through the SUAV, all logged.

MultiUAV2 keeps a central message store with an inbox per vehicle; each message carries the
time sent and the time it becomes active, from a per-link delay plus a per-type delay. Here:

* nodes are ``"ground"`` and the vehicle ids; each has a kind (``"ground"`` or its vehicle
  type) and the mission's ``[comms.links]`` gives ``range_m`` and ``latency_s`` per pair of
  kinds (no entry: no direct link);
* a hop is possible when the link exists, the nodes are within range and (with
  ``line_of_sight``) no building blocks the straight line between them;
* when the direct hop is impossible and relaying is on, the message goes through the first
  relay node (a flying vehicle with the ``relay`` role, in id order) that both ends can reach;
* each hop is lost with ``loss_probability``, drawn from the comms generator (one draw per hop,
  in send order, so the draws depend only on the seed and the message sequence);
* the message becomes active at ``t_sent + sum(hop latencies) + type_latency_s[type]``.

Geometry is evaluated at the time of sending (links change slowly against latencies of tenths
of a second). Every message, delivered or not, is a record in :attr:`Comms.log`.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from counter_cli.mission.mission_file import CommsSpec

DELIVERED, LOST, NO_ROUTE = "delivered", "lost", "no_route"


@dataclass
class Message:
    id: int
    type: str
    src: str
    dst: str
    t_sent_s: float
    t_active_s: float | None
    status: str
    via: str | None = None
    payload: dict[str, Any] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        return {"id": self.id, "type": self.type, "src": self.src, "dst": self.dst,
                "via": self.via, "t_sent_s": round(self.t_sent_s, 6),
                "t_active_s": None if self.t_active_s is None else round(self.t_active_s, 6),
                "status": self.status, "payload": self.payload}


class Comms:
    """The message system of one run.

    Args:
        spec: the mission's ``[comms]``.
        kinds: node id -> kind ("ground" or a vehicle type).
        rng: the comms loss generator (this consumer's own).
        los: a :class:`~counter_cli.sensors.los.LineOfSight` for ``line_of_sight`` (optional).

    The loop updates :attr:`positions` (node -> (3,) ENU m), :attr:`relays` (ids of nodes that
    relay now) and :attr:`alive` (nodes that can send and receive) each major step.
    """

    def __init__(self, spec: CommsSpec, kinds: Mapping[str, str], rng: np.random.Generator,
                 los=None) -> None:
        self.spec = spec
        self.kinds = dict(kinds)
        self.rng = rng
        self.los = los if spec.line_of_sight else None
        self.positions: dict[str, np.ndarray] = {"ground": np.asarray(spec.ground_station_enu_m)}
        self.relays: list[str] = []
        self.alive: set[str] = set(self.kinds)
        self.log: list[Message] = []
        self._queue: list[tuple[float, int, Message]] = []
        self._next_id = 1
        self._hops: dict[tuple[str, str], bool] | None = None  # see moved()
        self._links: dict[tuple[str, str], Any] = {}

    def moved(self) -> None:
        """Positions or live nodes changed: forget the hop answers given so far, and keep new
        ones until the next call. Until the first call nothing is kept (every hop_ok looks
        afresh); the mission loop calls it whenever it moves or revives or ends a node."""
        self._hops = {}

    # --- geometry ---------------------------------------------------------------------------
    def hop_ok(self, a: str, b: str) -> bool:
        """Whether a direct hop a -> b is possible now (link, range, line of sight).

        After :meth:`moved`, answers are kept until its next call: a step sends many
        messages over the same few hops."""
        if self._hops is None:
            return self._hop_now(a, b)
        ok = self._hops.get((a, b))
        if ok is None:
            ok = self._hops[(a, b)] = self._hop_now(a, b)
        return ok

    def _hop_now(self, a: str, b: str) -> bool:
        if a not in self.alive or b not in self.alive:
            return False
        link = self._link(a, b)
        if link is None:
            return False
        pa, pb = self.positions[a], self.positions[b]
        d = np.asarray(pa - pb, dtype=np.float64).ravel()
        # np.linalg.norm of a vector is sqrt(d.dot(d)); the same without its overhead
        if math.sqrt(float(d.dot(d))) > link.range_m:
            return False
        if self.los is not None:
            return self.los.segment_visible(pa, pb)
        return True

    def _link(self, a: str, b: str):
        """The link between two nodes' kinds (None: none), looked up once per node pair."""
        key = (a, b)
        if key not in self._links:
            self._links[key] = self.spec.link(self.kinds[a], self.kinds[b])
        return self._links[key]

    def _latency(self, a: str, b: str) -> float:
        link = self._link(a, b)
        return self.spec.default_latency_s if link is None else link.latency_s

    def route(self, src: str, dst: str) -> list[str] | None:
        """Nodes from src to dst (direct or through one relay), or None."""
        if self.hop_ok(src, dst):
            return [src, dst]
        if self.spec.relay:
            for r in self.relays:
                if r not in (src, dst) and self.hop_ok(src, r) and self.hop_ok(r, dst):
                    return [src, r, dst]
        return None

    def connected(self, node: str, other: str = "ground") -> bool:
        return self.route(node, other) is not None

    # --- sending and delivering -----------------------------------------------------------
    def send(self, t_s: float, src: str, dst: str, mtype: str,
             payload: dict[str, Any] | None = None) -> list[Message]:
        """Send one message (``dst = "all"``: one copy to every other live node, in id
        order). Returns the messages created (each also in :attr:`log`)."""
        if dst == "all":
            dsts = sorted(n for n in self.kinds if n != src and n in self.alive)
        else:
            dsts = [dst]
        out = []
        for d in dsts:
            msg = Message(self._next_id, mtype, src, d, float(t_s), None, NO_ROUTE,
                          payload=dict(payload or {}))
            self._next_id += 1
            path = self.route(src, d) if src in self.alive else None
            if path is not None:
                msg.via = path[1] if len(path) == 3 else None
                lost = False
                for _hop in range(len(path) - 1):
                    if self.rng.random() < self.spec.loss_probability:
                        lost = True
                if lost:
                    msg.status = LOST
                else:
                    lat = sum(self._latency(path[k], path[k + 1]) for k in range(len(path) - 1))
                    lat += self.spec.type_latency_s.get(mtype, 0.0)
                    msg.t_active_s = float(t_s) + lat
                    msg.status = DELIVERED
                    heapq.heappush(self._queue, (msg.t_active_s, msg.id, msg))
            self.log.append(msg)
            out.append(msg)
        return out

    def due(self, t_s: float) -> list[Message]:
        """Messages active by ``t_s`` (in activation order), removed from the queue; messages
        to nodes no longer alive are dropped (they stay "delivered" in the log: they arrived)."""
        out = []
        while self._queue and self._queue[0][0] <= t_s + 1e-9:
            _, _, msg = heapq.heappop(self._queue)
            if msg.dst in self.alive:
                out.append(msg)
        return out

    def counts(self) -> dict[str, int]:
        c = {"sent": len(self.log), DELIVERED: 0, LOST: 0, NO_ROUTE: 0}
        for m in self.log:
            c[m.status] += 1
        return c
