"""The quiet-step core's horizon (``Stepping._horizon``) against the rule it implements, step
by step: for each step of the call, in order, the periodic plan (skipped where idle), the
timed work (plan, status, report retry) and the stops for messages (due, the link check,
reports waiting for a planning step or the run's end).

The horizon finds each stop by sorted search on the run's clock; the reference below walks
the steps one at a time with the loop's own float expressions. Both must give the same
``(steps, msg_step, timed_step)``, step times and skipped plans on random situations."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from counter_cli.mission import core as cq
from counter_cli.mission import stepping as sp

DT = 0.1
CAP = 64


def reference(st, entry: int, max_steps: int, t_msg: float, t_defer: float, sent: list):
    """The step-by-step rule: ``((steps, msg_step, timed_step), times, skipped)``."""
    cap = min(max_steps, CAP)
    run_end = cap == max_steps
    in_core = st._core.comms_on
    next_link = math.inf if in_core else st.next_link_s
    next_status = math.inf if in_core else st.next_status_s
    next_plan = st.next_plan_s
    retry, replan = st.m.planning.report_retry_s, st.m.planning.replan_s
    t = st.t
    times, skipped = [], []
    for i in range(cap):
        if i or entry == cq.ENTRY_DYN:
            t = round(t + DT, 9)
        times.append(t)
        if entry == cq.ENTRY_GUIDE and i == 0:
            continue  # Python has taken this step up to its guidance
        plan = t + 1e-9 >= next_plan
        if plan and st._plan_idle:
            skipped.append((i, t))
            next_plan = t + replan
            plan = False
        timed = (plan or t + 1e-9 >= next_status
                 or (bool(sent) and any(t - t0 >= retry for t0 in sent)))
        if (i or entry == cq.ENTRY_DYN) and (
                t_msg <= t + 1e-9 or t + 1e-9 >= next_link
                or (t_defer <= t + 1e-9 and (timed or (run_end and i == cap - 1)))):
            return (i + 1, i, i if timed else -1), times, skipped
        if timed:
            return (i + 1, -1, i), times, skipped
    return (cap, -1, -1), times, skipped


def situation(rng: np.random.Generator, clock: list[float]):
    """A stepping state at a random step of the clock, with random due times."""
    k = int(rng.integers(0, len(clock) - 2))
    t = clock[k]

    def due(p_never: float) -> float:
        if rng.random() < p_never:
            return math.inf
        # on a step time, a hair either side of one, or anywhere (in the past too)
        j = min(len(clock) - 1, k + int(rng.integers(-3, 40)))
        return clock[max(j, 0)] + float(rng.choice([0.0, 5e-10, -5e-10, 2e-9, -2e-9,
                                                    rng.uniform(-0.05, 0.05)]))

    t_msg, t_defer = due(0.5), due(0.5)
    sent = [due(0.0) - 3.0 for _ in range(int(rng.integers(0, 3)))]
    queue = []
    if t_msg < math.inf:
        queue.append((t_msg, 1, SimpleNamespace(id=1, type="designation", dst="x")))
    if t_defer < math.inf:
        queue.append((t_defer, 2, SimpleNamespace(id=2, type="status", dst="x")))
    kinds = {1: sp._MSG_NOW, 2: sp._MSG_DEFER}
    agent = SimpleNamespace(row=0, pending_reports={j: (t0, None) for j, t0 in enumerate(sent)})
    st = SimpleNamespace(
        t=t, dt=DT, next_plan_s=due(0.2), next_status_s=due(0.2), next_link_s=due(0.2),
        _plan_idle=bool(rng.random() < 0.5), _plans_skipped=[], _kind_memo={},
        _t_ahead=np.zeros(CAP), _last_ahead=-1, _agent_by_id={},
        _core=SimpleNamespace(comms_on=bool(rng.random() < 0.5)),
        comms=SimpleNamespace(_queue=queue), agents=[agent], phase=np.array([sp.FLYING]),
        m=SimpleNamespace(planning=SimpleNamespace(
            report_retry_s=3.0, replan_s=float(rng.choice([0.0, 0.1, 0.25, 1.0, 5.0])))),
        _clock=clock, _clock9=[c + 1e-9 for c in clock],
        _clock_at={c: j for j, c in enumerate(clock)})
    st._message_kind = lambda msg: kinds[msg.id]
    st._step_times = lambda from_next, count: sp.Stepping._step_times(st, from_next, count)
    st._next_time = lambda t: sp.Stepping._next_time(st, t)
    entry = int(rng.choice([cq.ENTRY_DYN, cq.ENTRY_SENSE, cq.ENTRY_GUIDE]))
    max_steps = int(rng.integers(1, 2 * CAP))
    max_steps = min(max_steps, len(clock) - 1 - k)
    return st, entry, max(max_steps, 1), t_msg, t_defer, sent


@pytest.mark.parametrize("seed", range(4))
def test_horizon_is_the_step_by_step_rule(seed):
    clock = [0.0]
    for _ in range(400):
        clock.append(round(clock[-1] + DT, 9))
    rng = np.random.default_rng(seed)
    stops = set()
    for _ in range(500):
        st, entry, max_steps, t_msg, t_defer, sent = situation(rng, clock)
        want, times, skipped = reference(st, entry, max_steps, t_msg, t_defer, sent)
        got = sp.Stepping._horizon(st, entry, max_steps)
        assert got == want, (entry, max_steps, t_msg, t_defer, sent, vars(st))
        assert st._t_ahead[:got[0]].tolist() == times[:got[0]]
        assert st._plans_skipped == skipped
        assert st._last_ahead == (min(max_steps, CAP) - 1 if max_steps <= CAP else -1)
        stops.add((got[1] >= 0, got[2] >= 0))
    assert stops == {(False, False), (True, False), (False, True), (True, True)}


def test_off_the_clock_the_times_are_the_loops():
    """Off the run's clock (a time it does not hold) the step times are computed as the loop
    advances its clock."""
    st = SimpleNamespace(t=0.05, dt=DT, _clock=[], _clock9=[], _clock_at={})
    st._next_time = lambda t: sp.Stepping._next_time(st, t)
    times, t9, k = sp.Stepping._step_times(st, True, 5)
    t, want = 0.05, []
    for _ in range(5):
        t = round(t + DT, 9)
        want.append(t)
    assert k == 0 and times == want and t9 == [w + 1e-9 for w in want]
    times, _t9, _k = sp.Stepping._step_times(st, False, 3)
    assert times == [0.05] + want[:2]
