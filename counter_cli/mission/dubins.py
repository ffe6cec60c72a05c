"""Dubins paths: the shortest planar path of bounded curvature between two poses.

MultiUAV2 routes a vehicle to a standoff point on a required ingress heading with "turn circle,
tangent line, turn circle" paths. Dubins (1957) showed the shortest path with turn radius ``r``
is one of six words: CSC (LSL, RSR, LSR, RSL) or CCC (RLR, LRL), L/R a turn of radius r to the
left/right and S a straight line. We use the normalised closed forms of Shkel & Lumelsky
(2001): with the goal moved to ``(d, 0)`` (d = distance / r) and headings ``alpha``, ``beta``
measured from the start-goal line, each word gives its three segment lengths ``(t, p, q)``
(angles for turns, a length for S, all in units of r) or is infeasible.

Poses at the edges are compass headings in degrees (clockwise from north) and ENU metres;
inside, the usual math angle ``theta = pi/2 - heading`` (counter-clockwise from east).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
TWO_PI = 2.0 * math.pi


def _mod2pi(a: float) -> float:
    return a - TWO_PI * math.floor(a / TWO_PI)


def math_angle(heading_deg: float) -> float:
    """Compass heading (deg, clockwise from north) -> math angle (rad, ccw from east)."""
    return math.pi / 2.0 - math.radians(heading_deg)


def compass_deg(theta_rad: np.ndarray | float) -> np.ndarray:
    """Math angle -> compass heading in [0, 360) degrees."""
    return np.mod(90.0 - np.degrees(theta_rad), 360.0)


def _word(word: str, a: float, b: float, d: float, sa: float, sb: float, ca: float,
          cb: float, cab: float) -> tuple[float, float, float] | None:
    """Normalised segment lengths ``(t, p, q)`` of one word, or None when infeasible
    (``sa, sb, ca, cb, cab``: the sines and cosines of ``a``, ``b`` and ``a - b``, which the
    six words share)."""
    if word == "LSL":
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
        if p2 < 0:
            return None
        tmp = math.atan2(cb - ca, d + sa - sb)
        return _mod2pi(-a + tmp), math.sqrt(p2), _mod2pi(b - tmp)
    if word == "RSR":
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
        if p2 < 0:
            return None
        tmp = math.atan2(ca - cb, d - sa + sb)
        return _mod2pi(a - tmp), math.sqrt(p2), _mod2pi(-b + tmp)
    if word == "LSR":
        p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
        if p2 < 0:
            return None
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        return _mod2pi(-a + tmp), p, _mod2pi(-_mod2pi(b) + tmp)
    if word == "RSL":
        p2 = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
        if p2 < 0:
            return None
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        return _mod2pi(a - tmp), p, _mod2pi(b - tmp)
    if word == "RLR":
        tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        if abs(tmp) > 1.0:
            return None
        p = _mod2pi(TWO_PI - math.acos(tmp))
        t = _mod2pi(a - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
        return t, p, _mod2pi(a - b - t + p)
    if word == "LRL":
        tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
        if abs(tmp) > 1.0:
            return None
        p = _mod2pi(TWO_PI - math.acos(tmp))
        t = _mod2pi(-a - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
        return t, p, _mod2pi(_mod2pi(b) - a - t + p)
    raise ValueError(f"unknown Dubins word {word!r}")


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins path.

    Attributes:
        start_xy: (2,) ENU metres; start_theta: math angle (rad).
        word: e.g. "LSR"; seg_m: the three segment lengths in metres.
        radius_m: turn radius.
    """

    start_xy: tuple[float, float]
    start_theta: float
    word: str
    seg_m: tuple[float, float, float]
    radius_m: float

    @property
    def length_m(self) -> float:
        return float(sum(self.seg_m))

    def pose_at(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(k, 2)`` and math angles ``(k,)`` at arc lengths ``s_m (k,)``."""
        s = np.clip(np.atleast_1d(np.asarray(s_m, float)), 0.0, self.length_m)
        x = np.full(s.shape, self.start_xy[0])
        y = np.full(s.shape, self.start_xy[1])
        th = np.full(s.shape, self.start_theta)
        r = self.radius_m
        done = np.zeros_like(s)
        for kind, seg in zip(self.word, self.seg_m, strict=True):
            ds = np.clip(s - done, 0.0, seg)  # distance travelled within this segment
            if kind == "S":
                x, y = x + ds * np.cos(th), y + ds * np.sin(th)
            else:
                sgn = 1.0 if kind == "L" else -1.0  # left = counter-clockwise
                dth = sgn * ds / r
                x = x + sgn * r * (np.sin(th + dth) - np.sin(th))
                y = y - sgn * r * (np.cos(th + dth) - np.cos(th))
                th = th + dth
            done = done + seg
        return np.column_stack([x, y]), th

    def sample(self, step_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Points ``(k, 2)`` every ``step_m`` (and the end) with compass headings ``(k,)``."""
        n = max(2, int(math.ceil(self.length_m / step_m)) + 1)
        xy, th = self.pose_at(np.linspace(0.0, self.length_m, n))
        return xy, compass_deg(th)


def _segments(start_xy, start_heading_deg: float, end_xy, end_heading_deg: float,
              radius_m: float) -> tuple[tuple[float, float], float, list]:
    """``(start (x, y), start math angle, [(word, segment lengths m) of every feasible
    word]`` from one pose to another (compass headings, ENU metres)."""
    if not radius_m > 0:
        raise ValueError("turn radius must be positive")
    x0, y0 = float(start_xy[0]), float(start_xy[1])
    dx, dy = float(end_xy[0]) - x0, float(end_xy[1]) - y0
    t0, t1 = math_angle(start_heading_deg), math_angle(end_heading_deg)
    d = math.hypot(dx, dy) / radius_m
    phi = math.atan2(dy, dx) if d > 0 else 0.0
    a, b = _mod2pi(t0 - phi), _mod2pi(t1 - phi)
    trig = (math.sin(a), math.sin(b), math.cos(a), math.cos(b), math.cos(a - b))
    out = []
    for w in WORDS:
        seg = _word(w, a, b, d, *trig)
        if seg is not None:
            out.append((w, tuple(radius_m * v for v in seg)))
    return (x0, y0), t0, out


def dubins_paths(start_xy, start_heading_deg: float, end_xy, end_heading_deg: float,
                 radius_m: float) -> list[DubinsPath]:
    """Every feasible word from one pose to another (compass headings, ENU metres)."""
    start, t0, segs = _segments(start_xy, start_heading_deg, end_xy, end_heading_deg,
                                radius_m)
    return [DubinsPath(start, t0, w, seg, radius_m) for w, seg in segs]


def shortest_path(start_xy, start_heading_deg: float, end_xy, end_heading_deg: float,
                  radius_m: float) -> DubinsPath:
    """The shortest Dubins path (ties broken by word order)."""
    start, t0, segs = _segments(start_xy, start_heading_deg, end_xy, end_heading_deg,
                                radius_m)
    # (the length as DubinsPath.length_m sums it; min keeps the first of equal keys)
    w, seg = min(segs, key=lambda ws: float(sum(ws[1])))
    return DubinsPath(start, t0, w, seg, radius_m)


def heading_vector(heading_deg: float) -> np.ndarray:
    """Unit (east, north) vector of a compass heading."""
    h = math.radians(heading_deg)
    return np.array([math.sin(h), math.cos(h)])


def standoff_point(target_xy, ingress_heading_deg: float, standoff_m: float) -> np.ndarray:
    """The point ``standoff_m`` before the target on a run-in along ``ingress_heading_deg``."""
    return np.asarray(target_xy, float)[:2] - standoff_m * heading_vector(ingress_heading_deg)


def path_to_standoff(start_xy, start_heading_deg: float, target_xy, ingress_heading_deg: float,
                     standoff_m: float, radius_m: float) -> DubinsPath:
    """Shortest path to the standoff point of a target, arriving on the ingress heading."""
    end = standoff_point(target_xy, ingress_heading_deg, standoff_m)
    return shortest_path(start_xy, start_heading_deg, end, ingress_heading_deg, radius_m)
