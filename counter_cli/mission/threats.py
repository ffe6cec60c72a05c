"""Pop-up targets (MultiUAV2's time-based target distribution) and threats (issue 18 item 7: a
lethal radius and a kill probability per second of exposure; ../shared/reference/multiuav2.md
states no threat model, so this is the one here).

Both come from the targets file (:mod:`counter_cli.targets.targetfile`):

* a target with ``appear_s`` > 0 is not there before that mission time: no sensor sees it (so
  it cannot be designated, looked at or attacked), and its appearance is an event;
* a target with ``lethal_radius_m`` R and ``kill_probability_per_s`` p is a threat: once it
  has appeared and until an attack kills it, every flying vehicle within slant range R of it
  (from the target's position on the ground, z = 0 m ENU) is destroyed in a major step of
  ``dt`` seconds with probability ``1 - (1 - p) ** dt`` -- so that one second of exposure kills
  with probability p, and a vehicle parked in the radius survives ``t`` seconds with
  probability ``(1 - p) ** t`` (a constant hazard rate ``-ln(1 - p)`` per second).

The kill draws come from the run's own threats generator (:func:`threat_generator`,
``SeedSequence(seed, spawn_key=(THREAT_SPAWN_KEY,))``: beside the loop's consumers, children
``0 .. 4`` of ``SeedSequence(seed)``, and the turbulence's streams, so no other draw moves with
it): one uniform per exposed (vehicle, threat) pair per step, vehicles in row order, threats in
target order; a vehicle is destroyed by the first threat whose uniform falls below its step
probability. A run without threats draws nothing and records nothing more, so its files are
those of a run before threats existed.

Stepping: while a target is still to appear, every step is Python's (the compiled sensing
would see it); otherwise the compiled quiet-step core (:mod:`.core`) runs the steps where no
flying vehicle is inside a live threat's radius and stops after the dynamics of one where
one is (:func:`any_exposed`, the same test :meth:`Threats.exposed` makes), so Python draws the
kills of exactly the steps it would have drawn them in taking every step itself.
"""

from __future__ import annotations

import numba
import numpy as np

from counter_cli.mission.arrays import ThreatZones
from counter_cli.targets.model import TargetSet

# spawn_key of the threats' stream, above any consumer index of a mission run (0, 1, ...) and
# beside the turbulence's (wind.dryden.TURBULENCE_SPAWN_KEY = 1000)
THREAT_SPAWN_KEY = 1001


def threat_generator(seed: int) -> np.random.Generator:
    """The kill draws' generator of a run with ``seed`` (see the module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed),
                                                        spawn_key=(THREAT_SPAWN_KEY,)))


@numba.njit(cache=True, inline="always")
def _inside(y, i, zones, q):
    """Whether row i of the fleet state ``y (n, 13)`` is within threat q's radius (slant
    range: ``dx^2 + dy^2 + dz^2 <= R^2``, summed in that order)."""
    site = zones.site_enu_m
    dx = y[i, 0] - site[q, 0]
    dy = y[i, 1] - site[q, 1]
    dz = y[i, 2] - site[q, 2]
    return dx * dx + dy * dy + dz * dz <= zones.radius2_m2[q]


@numba.njit(cache=True)
def any_exposed(y, flying, zones):
    """Whether some ``flying (n,)`` row of ``y (n, 13)`` is inside a threat that is on."""
    for q in range(zones.on.shape[0]):
        if not zones.on[q]:
            continue
        for i in range(y.shape[0]):
            if flying[i] and _inside(y, i, zones, q):
                return True
    return False


@numba.njit(cache=True)
def exposed_pairs(y, flying, zones, out):
    """``out (n, k)`` bool: flying row i inside threat q, which is on."""
    for i in range(y.shape[0]):
        for q in range(zones.on.shape[0]):
            out[i, q] = flying[i] and zones.on[q] and _inside(y, i, zones, q)


class Threats:
    """The run's pop-up targets and threats.

    Args:
        targets: the targets (truth): ``appear_s``, ``lethal_radius_m`` and
            ``kill_probability_per_s`` per target.
        dt_s: the major step, s.

    Attributes:
        appear_s: (m,) each target's appearance time, s.
        present: (m,) bool, the targets that have appeared (updated by :meth:`appear`).
        rows: (k,) int64 the targets that are threats, in target order.
        site_enu_m: (k, 3) their positions on the ground, ENU m (z = 0).
        radius_m: (k,) lethal radii, m.
        p_step: (k,) the probability of a kill per major step of exposure.
        alive: (k,) bool, threats not yet killed by an attack.
        zones: the :class:`~.arrays.ThreatZones` the compiled tests read (``on``: alive and
            appeared, kept in place).
    """

    def __init__(self, targets: TargetSet, dt_s: float) -> None:
        self.appear_s = np.asarray(targets.appear_s, dtype=np.float64)
        self.present = self.appear_s <= 0.0
        self.rows = np.flatnonzero(targets.is_threat)
        xy = np.asarray(targets.pos_enu_m, dtype=np.float64).reshape(-1, 2)[self.rows]
        self.site_enu_m = np.column_stack([xy, np.zeros(len(self.rows))])
        self.radius_m = np.asarray(targets.lethal_radius_m, dtype=np.float64)[self.rows]
        p_s = np.asarray(targets.kill_probability_per_s, dtype=np.float64)[self.rows]
        # survival over dt is (1 - p)^dt: one second of exposure kills with probability p
        self.p_step = 1.0 - np.power(1.0 - p_s, float(dt_s))
        self.alive = np.ones(len(self.rows), dtype=bool)
        self.zones = ThreatZones(np.ascontiguousarray(self.site_enu_m),
                                 np.ascontiguousarray(self.radius_m ** 2),
                                 self.alive & self.present[self.rows])

    @property
    def any(self) -> bool:
        """Whether the run has pop-up targets or threats at all (else nothing here acts)."""
        return bool(len(self.rows)) or bool((self.appear_s > 0.0).any())

    @property
    def active(self) -> bool:
        """Whether a step needs this module: a target still to appear, or a live threat."""
        return self.pending or bool(self.alive.any())

    @property
    def pending(self) -> bool:
        """Whether a target is still to appear (then every step is Python's)."""
        return not bool(self.present.all())

    def appear(self, t_s: float) -> np.ndarray:
        """The targets (indices, ascending) that appear at time ``t_s``: not yet present and
        due (``t_s + 1e-9 >= appear_s``, the loop's clock test); marks them present."""
        new = np.flatnonzero(~self.present & (t_s + 1e-9 >= self.appear_s))
        if len(new):
            self.present[new] = True
            self.zones.on[:] = self.alive & self.present[self.rows]
        return new

    def exposed(self, pos_enu_m: np.ndarray, flying: np.ndarray) -> np.ndarray:
        """``(n, k)`` bool: flying vehicle i (positions ``(n, >= 3)`` ENU m, ``flying (n,)``)
        is within the lethal radius of threat q, which is alive and has appeared
        (:func:`exposed_pairs`, the compiled core's test)."""
        out = np.zeros((len(pos_enu_m), len(self.rows)), dtype=np.bool_)
        exposed_pairs(np.ascontiguousarray(pos_enu_m, dtype=np.float64),
                      np.ascontiguousarray(flying, dtype=np.bool_), self.zones, out)
        return out

    def kills(self, pos_enu_m: np.ndarray, flying: np.ndarray,
              rng: np.random.Generator) -> list[tuple[int, int]]:
        """This step's kills: ``(vehicle row, target index of the threat)`` per destroyed
        vehicle, rows ascending. Draws one uniform per exposed pair (none when none is)."""
        if not len(self.rows):
            return []
        ex = self.exposed(pos_enu_m, flying)
        rows, qs = np.nonzero(ex)  # row-major: vehicles in row order, threats in order
        if not len(rows):
            return []
        hit = rng.random(len(rows)) < self.p_step[qs]
        out: list[tuple[int, int]] = []
        for r, q in zip(rows[hit].tolist(), qs[hit].tolist(), strict=True):
            if not out or out[-1][0] != r:  # the first threat that hits a vehicle kills it
                out.append((r, int(self.rows[q])))
        return out

    def remove(self, j: int) -> bool:
        """Target ``j`` was killed by an attack: if it is a live threat, it threatens no more.
        Returns whether it was one."""
        q = np.flatnonzero(self.rows == j)
        if not len(q) or not self.alive[q[0]]:
            return False
        self.alive[q[0]] = False
        self.zones.on[q[0]] = False
        return True
