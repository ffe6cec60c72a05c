"""MAV autopilot: cascaded PID loops of the kind flown on small UAVs (successive loop closure).

Per vehicle (gains from the vehicle file's ``[control]``, kind ``pid_cascade``; angles in
radians, so e.g. ``roll_kp`` is radians of aileron per radian of roll error)::

    lateral:       φ_c = clip(φ_ff + kp_χ e_χ + ki_χ ∫e_χ,                  course -> roll
                          ±(bank_limit - BANK_MARGIN))
                   δa  = s_a clip(kp_φ (φ_c - φ) + ki_φ ∫ - kd_φ p)        roll -> aileron
                   δr  = -s_r kr r                                         yaw damper
    longitudinal:  θ_c = θ_trim + clip(kp_h e_h + ki_h ∫e_h, ±pitch_limit)  altitude -> pitch
                   δe  = δe_trim + s_e (kp_θ (θ_c - θ) - kd_θ q)           pitch -> elevator
                   δt  = clip(δt_trim + kp_V e_V + ki_V ∫e_V, 0, 1)         airspeed -> throttle

``e_χ`` is the course error wrapped to ±π; ``φ_ff = atan(V_g χ̇_ff / g)`` the bank of a
coordinated turn at the guidance's feed-forward course rate (orbits); ``s_a, s_e, s_r`` are the
signs of the surfaces' control power (dCl/dδa, dCm/dδe, dCn/dδr at trim), so gains are
magnitudes and the law works with either deflection convention. Every integrator uses
conditional integration (no wind-up while its loop is saturated; the course integral also only
within `COURSE_I_BAND_RAD` of the command); every output is clipped to its
limits. Trim values are the vehicle's trim at its nominal airspeed and altitude.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from counter_cli.frames import G0_M_S2
from counter_cli.vehicles.control.control_common import (
    COURSE_I_BAND_RAD,
    Commands,
    pi_sat_banded,
    pi_sat_scalar,
    roll_pitch_course_scalar,
    wrap_pi_scalar,
)
from counter_cli.vehicles.control.trim import TrimResult
from counter_cli.vehicles.dynamics import rigid_body as rb
from counter_cli.vehicles.dynamics.aircraft import Fleet, control_slopes
from counter_cli.vehicles.dynamics.earth import FlatEarth
from counter_cli.vehicles.vehicle_file import GAINS


def _control_signs(fleet: Fleet, rows: np.ndarray, trims: list[TrimResult]) -> np.ndarray:
    """(m, 3) signs of dCl/dδa, dCm/dδe, dCn/dδr at each row's trim (1 where zero)."""
    y = np.stack([trims[k].state for k in range(len(rows))])
    air = np.empty((len(rows), rb.NAIR))
    rb.air_data_many(y, FlatEarth().params(), rb.wind_params(), np.zeros((len(rows), 3)), air)
    defl = np.stack([trims[k].deflection_rad for k in range(len(rows))])
    sub = Fleet.build(fleet.types, fleet.type_index[rows])
    slopes = control_slopes(sub, air, defl)
    s = np.sign(np.stack([slopes[:, 3, 0], slopes[:, 4, 1], slopes[:, 5, 2]], axis=1))
    return np.where(s == 0, 1.0, s)


# The commanded bank stays this far inside the bank limit. The roll loop is proportional-
# derivative (the bundled MAV's roll_ki is 0: an integrator winds up in each roll reversal and
# overshoots further, 43-45 deg at ki 0.1-0.3), and in a steady turn the flying wing holds
# about 1.5 deg more than its command (41.5 deg on a 40 deg command in course reversals, in
# still air and in 8 m/s of wind; the demo's MAVs reached 42.6 deg). The entries into turns
# add about 1 deg more (40.2 deg in the demo with a 2.5 deg margin); with 3.5 deg the demo and
# 20 seeds stay inside the limit (tests/mission/test_envelope.py).
BANK_MARGIN_RAD = math.radians(3.5)
_G = {k: i for i, k in enumerate(GAINS["pid_cascade"])}
(G_ROLL_KP, G_ROLL_KI, G_ROLL_KD, G_BANK, G_COURSE_KP, G_COURSE_KI, G_PITCH_KP, G_PITCH_KD,
 G_PITCH_LIM, G_ALT_KP, G_ALT_KI, G_SPEED_KP, G_SPEED_KI, G_YAW_KR) = (
    _G[k] for k in GAINS["pid_cascade"])  # fmt: skip
# Per-row constants: trim pitch, trim elevator, trim throttle, control-power signs (3).
C_THETA, C_DE, C_THR, C_SA, C_SE, C_SR = range(6)
# Integrator state: course, roll, altitude, airspeed.
I_COURSE, I_ROLL, I_ALT, I_SPEED = range(4)


@numba.njit(cache=True, _nrt=False)
def mav_law(y, air, alt_c, course_c, speed_c, rate_ff, g, c, lo, hi, integ, dt, defl):
    """One vehicle's cascaded PID (module docstring): surface commands into ``defl (3,)``,
    integrators ``integ (4,)`` advanced in place; returns the throttle command."""
    roll, pitch, course, vg = roll_pitch_course_scalar(y)
    p, q, r = y[10], y[11], y[12]
    # Course -> roll, with the coordinated-turn bank of the feed-forward course rate.
    bank = g[G_BANK] - BANK_MARGIN_RAD
    phi_ff = vg * rate_ff / G0_M_S2
    if phi_ff != 0.0:  # (atan(±0) is ±0: a straight leg needs no call)
        phi_ff = math.atan(phi_ff)
    e_chi = wrap_pi_scalar(course_c - course)
    phi_c, integ[I_COURSE] = pi_sat_banded(e_chi, integ[I_COURSE], g[G_COURSE_KP],
                                           g[G_COURSE_KI], -bank, bank, dt, phi_ff,
                                           COURSE_I_BAND_RAD)  # fmt: skip
    # Roll -> aileron, limits in the surface's own sign convention (the D term inside them).
    sa = c[C_SA]
    lo_a = min(lo[0] * sa, hi[0] * sa)
    hi_a = max(lo[0] * sa, hi[0] * sa)
    kd_p = g[G_ROLL_KD] * p
    ua, integ[I_ROLL] = pi_sat_scalar(phi_c - roll, integ[I_ROLL], g[G_ROLL_KP],
                                      g[G_ROLL_KI], lo_a + kd_p, hi_a + kd_p, dt, 0.0)  # fmt: skip
    defl[0] = sa * (ua - kd_p)
    defl[2] = -c[C_SR] * g[G_YAW_KR] * r
    # Altitude -> pitch -> elevator.
    lim = g[G_PITCH_LIM]
    dtheta, integ[I_ALT] = pi_sat_scalar(alt_c - air[rb.AIR_ALT], integ[I_ALT], g[G_ALT_KP],
                                         g[G_ALT_KI], -lim, lim, dt, 0.0)  # fmt: skip
    theta_c = c[C_THETA] + dtheta
    defl[1] = c[C_DE] + c[C_SE] * (g[G_PITCH_KP] * (theta_c - pitch) - g[G_PITCH_KD] * q)
    for j in range(3):
        defl[j] = min(max(defl[j], lo[j]), hi[j])
    # Airspeed -> throttle.
    thr, integ[I_SPEED] = pi_sat_scalar(speed_c - air[rb.AIR_VT], integ[I_SPEED], g[G_SPEED_KP],
                                        g[G_SPEED_KI], 0.0, 1.0, dt, c[C_THR])  # fmt: skip
    return thr


@numba.njit(cache=True)
def _mav_many(y, air, alt_c, course_c, speed_c, rate_ff, gains, consts, lo, hi, integ, dt,
              defl, thr):  # fmt: skip
    for i in range(y.shape[0]):
        thr[i] = mav_law(y[i], air[i], alt_c[i], course_c[i], speed_c[i], rate_ff[i], gains[i],
                         consts[i], lo[i], hi[i], integ[i], dt, defl[i])  # fmt: skip


class MavAutopilot:
    """Cascaded PID autopilot for the fleet rows ``rows`` (all of kind ``pid_cascade``).

    Args:
        fleet: the fleet.
        rows: ``(m,)`` the rows this autopilot flies.
        trims: one :class:`TrimResult` per row (feed-forward values).

    Per-row gains, constants and integrator states are arrays; :meth:`update` is one compiled
    loop over the rows (:func:`mav_law`).
    """

    def __init__(self, fleet: Fleet, rows: np.ndarray, trims: list[TrimResult]) -> None:
        self.rows = np.asarray(rows, dtype=np.intp)
        m = len(self.rows)
        types = [fleet.types[fleet.type_index[r]] for r in self.rows]
        gains = np.array([[v.gains[k] for k in GAINS["pid_cascade"]] for v in types],
                         dtype=float).reshape(m, len(GAINS["pid_cascade"]))  # fmt: skip
        gains[:, [G_BANK, G_PITCH_LIM]] = np.radians(gains[:, [G_BANK, G_PITCH_LIM]])
        self.gains = np.ascontiguousarray(gains)
        self.lo = np.ascontiguousarray(fleet.act_min_rad[self.rows])
        self.hi = np.ascontiguousarray(fleet.act_max_rad[self.rows])
        sign = _control_signs(fleet, self.rows, trims) if m else np.ones((0, 3))
        self.consts = np.ascontiguousarray(np.column_stack([
            [t.pitch_rad for t in trims], [t.deflection_rad[1] for t in trims],
            [t.throttle for t in trims], sign,
        ]).reshape(m, 6))  # fmt: skip
        self.integ = np.zeros((m, 4))

    def update(self, t: float, y: np.ndarray, air: np.ndarray, cmd: Commands,
               dt: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Surface commands ``(m, 3)`` rad and throttle ``(m,)`` for this autopilot's rows
        (``y``, ``air``, ``cmd`` already restricted to them)."""
        m = len(self.rows)
        defl = np.empty((m, 3))
        thr = np.empty(m)
        ff = np.zeros(m) if cmd.course_rate_rad_s is None else cmd.course_rate_rad_s
        f64 = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
        _mav_many(f64(y), f64(air), f64(cmd.alt_m), f64(cmd.course_rad), f64(cmd.airspeed_m_s),
                  f64(ff), self.gains, self.consts, self.lo, self.hi, self.integ, float(dt),
                  defl, thr)  # fmt: skip
        return defl, thr
