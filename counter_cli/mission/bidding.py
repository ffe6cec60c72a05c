"""Auction rounds over the radio: a planner's Jacobi auction whose bids are messages with the
comms' latency and loss, so that a round can span mission steps.

With ``assignment = "auction"`` and ``[planning] auction_round_s > 0`` a planner that has open
tasks and candidates freezes the problem (the candidates, the tasks, their ETAs and benefits)
and opens round 1 of :class:`~counter_cli.mission.assignment.AuctionRounds`. Each round every
candidate holding nothing sends its bid as a ``bid`` message to the planner (a vehicle stowed
aboard it, or the planner itself, bids by wire: at once). A bid counts when it becomes active
no later than the round's deadline, ``auction_round_s`` after the round opened; the round is
closed at the first planning step at or after the deadline (planning runs every ``replan_s``
and on events), the bids not received are lost, and the next round opens. When every
candidate holds a task or its "continue searching" option, or after ``auction_max_rounds``
rounds, the auction closes (``auction_closed`` event) and the planner makes the assignments
that still stand (the vehicle still free as far as the planner knows, the target still
needing that task, and, with several owners, no other owner's vehicle reported on it or
bidding sooner on it:
the planner's own vehicles' frozen bids go to the other owners at each of its planning
steps while the rounds go on, :mod:`.ownership`). With ``auction_round_s = 0`` (the
default) the whole auction runs inside one planning step, as before
(:meth:`.planning.Planning._plan_as`).

A mixin of :class:`counter_cli.mission.loop.MissionLoop`, working on its state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from counter_cli.mission import assignment as asg
from counter_cli.mission.agents import Agent
from counter_cli.mission.ownership import leave_to_other
from counter_cli.mission.runfiles import PHASES

STOWED, FLYING = PHASES.index("stowed"), PHASES.index("flying")


@dataclass
class AuctionRun:
    """One planner's auction in progress.

    Attributes:
        number: the planner's auction count (1, 2, ...), carried by its bids.
        rounds: the auction itself.
        vehicles: the candidates, in the benefit matrix's row order.
        tasks: ``(target, kind)`` per column.
        eta_s: (n, m) the frozen times of arrival, s.
        deadline_s: when the open round's bids must have arrived by, s.
    """

    number: int
    rounds: asg.AuctionRounds
    vehicles: list[Agent]
    tasks: list[tuple[int, str]]
    eta_s: np.ndarray
    deadline_s: float = 0.0
    row_of: dict[str, int] = field(default_factory=dict)


class Bidding:
    """Auction rounds over the radio (see the module docstring)."""

    def _auction_start(self: Any, p: Agent, vehicles: list[Agent], tasks: list[tuple[int, str]],
                       eta_s: np.ndarray, value: np.ndarray) -> None:
        """Freeze the problem and open round 1."""
        pl = self.m.planning
        rounds = asg.AuctionRounds(asg.benefits(eta_s, value, pl.value_time_s), pl.auction_eps,
                                   max_rounds=pl.auction_max_rounds)
        number = self._auction_count.get(p.id, 0) + 1
        self._auction_count[p.id] = number
        run = AuctionRun(number, rounds, vehicles, tasks, np.array(eta_s, float),
                         row_of={v.id: i for i, v in enumerate(vehicles)})
        self._auctions[p.id] = run
        self._auction_open_round(p, run)

    def _auction_open_round(self: Any, p: Agent, run: AuctionRun) -> None:
        run.deadline_s = self.t + self.m.planning.auction_round_s
        for i, col, bid in run.rounds.bids():
            v = run.vehicles[i]
            if v is p or self.phase[v.row] == STOWED:
                run.rounds.receive(i, col, bid)  # on board: no radio
                continue
            self.send(v, p.id, "bid", {"auction": run.number, "round": run.rounds.rounds,
                                       "column": col, "bid": bid})

    def _auction_bid(self: Any, msg) -> None:
        """A ``bid`` message arrived at its planner: into the open round when it is this
        round's and active by its deadline."""
        run = self._auctions.get(msg.dst)
        p = msg.payload
        if run is None or p.get("auction") != run.number or p.get("round") != run.rounds.rounds:
            return  # an earlier auction's or round's: too late
        if msg.t_active_s > run.deadline_s + 1e-9:
            return
        i = run.row_of.get(msg.src)
        if i is not None:
            run.rounds.receive(i, int(p["column"]), float(p["bid"]))

    def _auction_step(self: Any, p: Agent, run: AuctionRun) -> None:
        """A planning step of ``p`` during its auction: close the round once its deadline has
        passed, then open the next or close the auction and assign."""
        if self.t + 1e-9 < run.deadline_s:
            return
        run.rounds.close()
        if not run.rounds.done:
            self._auction_open_round(p, run)
            return
        del self._auctions[p.id]
        res = run.rounds.result()
        self.event("auction_closed", p.id, rounds=res.rounds, bids_sent=res.bids_sent,
                   bids_lost=res.bids_lost, converged=res.converged)
        st = self.beliefs.of(p.id)
        # with several owners, a target another owner's vehicle reported taking meanwhile
        taken = ({kn[2] for row, kn in p.known.items() if row not in p.owns
                  and self._still_busy(kn, st)} if self._several_owners else set())
        for i, k in enumerate(res.assign.tolist()):
            if k < 0:
                continue
            v = run.vehicles[i]
            j, kind = run.tasks[k]
            if self.phase[v.row] not in (FLYING, STOWED) or v.row in p.assigned \
                    or j in p.abandoned:
                continue
            if v is p and v.task is not None:
                continue
            if v is not p and self.phase[v.row] == FLYING and \
                    p.known.get(v.row, (None, None, -1, None))[2] >= 0:
                continue  # it reported a task meanwhile
            if self.machine.task_for(int(st[j]), self._classified_as_target(j)) != kind:
                continue
            if self._several_owners and (j in taken or leave_to_other(
                    (float(run.eta_s[i, k]), v.id), self._others_bids(p, j))):
                continue  # another owner's vehicle took it or bid sooner meanwhile
            self._assign(p, v, j, kind, float(run.eta_s[i, k]))
