"""Vehicle behaviours as pure geometry: re-look headings, look passes, routes to fly.

* :func:`best_view_headings` -- the four vehicle headings at which MultiUAV2's single-look
  template peaks for a target (aspect ``theta`` with ``tan theta = L / W``);
* :func:`choose_look_heading` -- among candidate headings (the best views, and for an on-road
  target only the two directions along its road), dropping those within ``relook_sep_deg`` of an
  earlier look, the one whose predicted look raises the combined ATR most (ties: the nearest
  to the vehicle's current course, then the first);
* :func:`crab_heading` / :func:`course_for_heading` -- the wind triangle: the heading held to
  track a course, and the course tracked holding a heading (a look's value depends on the
  vehicle's heading, the pass on its course);
* :func:`look_pass` -- the straight run-in / run-out through the target on a heading;
* :func:`route_to_pass` -- a Dubins path (turn, line, turn) from the vehicle's pose to the
  run-in point on the pass heading, then the pass, as a waypoint list.
"""

from __future__ import annotations

import math

import numpy as np

from counter_cli.frames import angle_diff_deg
from counter_cli.mission.dubins import heading_vector, path_to_standoff
from counter_cli.sensors import atr


def best_view_headings(target_heading_deg: float, length_m: float, width_m: float) -> np.ndarray:
    """(4,) compass headings (deg, [0, 360)) that give the peak single-look value."""
    theta = math.degrees(math.atan2(length_m, width_m))
    # aspect = 90 - (psi_v - psi_t)  ->  psi_v = psi_t + 90 - aspect, for aspect = +-theta,
    # 180 +- theta (|cos|, |sin| are symmetric).
    asp = np.array([theta, -theta, 180.0 - theta, 180.0 + theta])
    return np.mod(target_heading_deg + 90.0 - asp, 360.0)


def predicted_look(heading_deg, target_heading_deg: float, length_m: float,
                   width_m: float) -> np.ndarray:
    """Single-look ATR value a pass on ``heading_deg`` would give (resolution assumed)."""
    return atr.single_look(atr.aspect_rad(heading_deg, target_heading_deg), length_m, width_m)


def combined_with(look_values, look_headings, new_value: float, new_heading: float) -> float:
    """Best-pair combined ATR of earlier looks plus one new look."""
    v = np.append(np.asarray(look_values, float), new_value)
    h = np.append(np.asarray(look_headings, float), new_heading)
    return float(atr.best_pair(v, h)[0])


def candidate_headings(target_heading_deg: float, length_m: float, width_m: float,
                       road_heading_deg: float | None) -> np.ndarray:
    """Best views, or for an on-road target the two directions along the road."""
    if road_heading_deg is not None:
        return np.mod(np.array([road_heading_deg, road_heading_deg + 180.0]), 360.0)
    return best_view_headings(target_heading_deg, length_m, width_m)


def choose_look_heading(candidates: np.ndarray, look_values, look_headings,
                        target_heading_deg: float, length_m: float, width_m: float,
                        relook_sep_deg: float, course_deg: float,
                        usable=None) -> float | None:
    """The candidate that raises the combined ATR most (see the module docstring).

    ``usable(heading) -> bool`` rejects headings whose pass is blocked (buildings). Returns
    None when no candidate is left.
    """
    prior = np.asarray(look_headings, float)
    best, best_key = None, None
    for h in np.asarray(candidates, float):
        if len(prior) and np.min(np.abs(angle_diff_deg(prior, h))) < relook_sep_deg:
            continue
        if usable is not None and not usable(float(h)):
            continue
        gain = combined_with(look_values, look_headings,
                             float(predicted_look(h, target_heading_deg, length_m, width_m)),
                             float(h))
        key = (round(gain, 9), -abs(float(angle_diff_deg(h, course_deg))))
        if best_key is None or key > best_key:
            best, best_key = float(h), key
    return best


def crab_heading(course_deg: float, wind_en_m_s, airspeed_m_s: float) -> float:
    """Compass heading (deg) that tracks ``course_deg`` at ``airspeed_m_s`` in the horizontal
    wind ``(east, north)`` m/s: ``h = c - asin(W_r / V_a)``, ``W_r`` the wind component to the
    right of the track (clipped at +-90 deg when the cross wind exceeds the airspeed)."""
    c = math.radians(course_deg)
    w_right = float(wind_en_m_s[0]) * math.cos(c) - float(wind_en_m_s[1]) * math.sin(c)
    crab = math.asin(min(max(w_right / airspeed_m_s, -1.0), 1.0))
    return float(np.mod(course_deg - math.degrees(crab), 360.0))


def course_for_heading(heading_deg: float, wind_en_m_s, airspeed_m_s: float) -> float:
    """Compass course (deg) of the ground track when holding ``heading_deg`` at
    ``airspeed_m_s`` in the wind ``(east, north)`` m/s (the inverse of :func:`crab_heading`
    while the ground speed is positive)."""
    h = math.radians(heading_deg)
    ge = airspeed_m_s * math.sin(h) + float(wind_en_m_s[0])
    gn = airspeed_m_s * math.cos(h) + float(wind_en_m_s[1])
    return float(np.mod(math.degrees(math.atan2(ge, gn)), 360.0))


def look_pass(target_xy, heading_deg: float, run_in_m: float, run_out_m: float) -> np.ndarray:
    """(2, 2) start and end of the straight pass through the target."""
    u = heading_vector(heading_deg)
    t = np.asarray(target_xy, float)[:2]
    return np.stack([t - run_in_m * u, t + run_out_m * u])


def route_to_pass(pos_xy, course_deg: float, target_xy, heading_deg: float, run_in_m: float,
                  run_out_m: float, radius_m: float, step_m: float = 20.0) -> np.ndarray:
    """Waypoints ``(k, 2)``: the Dubins path to the run-in point, then through the target to
    the run-out point."""
    path = path_to_standoff(pos_xy, course_deg, target_xy, heading_deg, run_in_m, radius_m)
    xy, _ = path.sample(step_m)
    end = look_pass(target_xy, heading_deg, run_in_m, run_out_m)[1]
    return np.concatenate([xy, end[None, :]])
