"""A set of placed targets, struct-of-arrays with a leading target axis."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Optional per-target properties (0: unset): appearance time and threat parameters.
OPTIONAL = ("appear_s", "lethal_radius_m", "kill_probability_per_s")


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
