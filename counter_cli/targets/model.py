"""A set of placed targets, struct-of-arrays with a leading target axis."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Optional per-target properties (0: unset): appearance time and threat parameters.
OPTIONAL = ("appear_s", "lethal_radius_m", "kill_probability_per_s")
THREAT_KEYS = OPTIONAL[1:]


def optional_problem(values: dict[str, float]) -> str | None:
    """The first problem of a target's optional properties, or None: ``values`` holds those
    of :data:`OPTIONAL` that were given, already read as numbers (``appear_s`` >= 0 s; a
    threat needs both a lethal radius > 0 m and a kill probability per second in (0, 1]).
    The callers (a targets file, a list file, a placement request) word the error their way
    around this one line."""
    appear = values.get("appear_s")
    if appear is not None and appear < 0.0:
        return f"appear_s must be >= 0 s, found {appear:g}"
    given = [k for k in THREAT_KEYS if k in values]
    if len(given) == 1:
        other = (set(THREAT_KEYS) - set(given)).pop()
        return (f"a threat needs both lethal_radius_m and kill_probability_per_s ({given[0]} "
                f"without {other})")
    if given:
        radius, kill = values["lethal_radius_m"], values["kill_probability_per_s"]
        if not radius > 0.0:
            return f"lethal_radius_m must be > 0 m, found {radius:g}"
        if not 0.0 < kill <= 1.0:
            return f"kill_probability_per_s must be in (0, 1], found {kill:g}"
    return None


def target_ids(n: int) -> tuple[str, ...]:
    """``T01``, ``T02``, ... (more digits when there are 100 or more targets)."""
    width = max(2, len(str(n)))
    return tuple(f"T{i + 1:0{width}d}" for i in range(n))


@dataclass(frozen=True, eq=False)
class TargetSet:
    """Targets on the ground.

    Attributes:
        ids: (n,) "T01"...
        pos_enu_m: (n, 2) float64, x east and y north, metres.
        heading_deg: (n,) compass heading, clockwise from north, [0, 360).
        type_name: (n,) type names.
        type_number: (n,) int64 type numbers.
        length_m, width_m: (n,) float64 rectangle size, metres.
        value: (n,) float64 target value.
        is_target: (n,) bool, False for decoys.
        road: (n,) id of the road or parking lot the target stands on, or None.
        placement: (n,) the mode that placed it ("explicit", "list", "road", "area", ...).
        appear_s: (n,) float64 mission time at which each target appears, s (0: there from the
            start; MultiUAV2's time-based distribution). Not given: all zero.
        lethal_radius_m: (n,) float64 the lethal radius of a target that is a threat, m (0: no
            threat). Not given: all zero.
        kill_probability_per_s: (n,) float64 a threat's probability of destroying a vehicle in
            one second inside its lethal radius, in (0, 1] (0 where no threat). Not given: all
            zero.
    """

    ids: tuple[str, ...]
    pos_enu_m: np.ndarray
    heading_deg: np.ndarray
    type_name: tuple[str, ...]
    type_number: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    value: np.ndarray
    is_target: np.ndarray
    road: tuple[str | None, ...]
    placement: tuple[str, ...]
    appear_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lethal_radius_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    kill_probability_per_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        n = len(self.ids)
        for name in OPTIONAL:
            v = np.asarray(getattr(self, name), dtype=np.float64)
            object.__setattr__(self, name, np.zeros(n) if v.size == 0 and n else v.reshape(n))

    @property
    def is_threat(self) -> np.ndarray:
        """(n,) bool: the targets that are threats (a lethal radius)."""
        return self.lethal_radius_m > 0.0

    def __len__(self) -> int:
        return len(self.ids)

    def records(self) -> list[dict[str, Any]]:
        """One plain dict per target (JSON-ready), for tables and ``--json``."""
        return [
            {
                "id": self.ids[i],
                "x_m": float(self.pos_enu_m[i, 0]),
                "y_m": float(self.pos_enu_m[i, 1]),
                "heading_deg": float(self.heading_deg[i]),
                "type": self.type_name[i],
                "type_number": int(self.type_number[i]),
                "length_m": float(self.length_m[i]),
                "width_m": float(self.width_m[i]),
                "value": float(self.value[i]),
                "is_target": bool(self.is_target[i]),
                "road": self.road[i],
                "placement": self.placement[i],
                # the optional properties only where set (files without them are unchanged)
                **{k: float(getattr(self, k)[i]) for k in OPTIONAL
                   if getattr(self, k)[i] != 0.0},
            }
            for i in range(len(self))
        ]
