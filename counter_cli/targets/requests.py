"""Placement requests: validate the tables a user or pipeline gives and fill in defaults.

One request is one table, e.g. ``{mode = "parking", count = 3, heading = "uniform"}``. The
normalized form (every key present, type as a name or "random") is what placement consumes and
what the targets file records in its header params.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from counter_cli.errors import ParameterError
from counter_cli.targets.model import OPTIONAL, THREAT_KEYS, optional_problem
from counter_cli.targets.types import TargetTypes

RANDOM_MODES = ("area", "roads", "parking", "normal")
MODES = ("explicit", "road", *RANDOM_MODES)
HEADINGS = ("fixed", "uniform", "normal")
RANDOM_TYPE = "random"

_HEADING_KEYS = ("heading", "heading_deg", "heading_sigma_deg")
# Optional on every mode (written to the normalized request only when given): when the targets
# appear, s (MultiUAV2's time-based distribution: a random request's k-th target appears at
# appear_s + k * appear_every_s), and the threat they are (both keys, or neither).
_TIME_KEYS = ("appear_s",)
_COMMON = (*_TIME_KEYS, *THREAT_KEYS)
_KEYS: dict[str, tuple[str, ...]] = {
    "explicit": ("x", "y", "heading_deg", "type"),
    "road": ("road", "along_m", "against", "type"),
    "area": ("count", "box", "type", *_HEADING_KEYS),
    "roads": ("count", "type", *_HEADING_KEYS),
    "parking": ("count", "type", *_HEADING_KEYS),
    "normal": ("count", "mean", "sigma", "rho", "type", *_HEADING_KEYS),
}
_REQUIRED: dict[str, tuple[str, ...]] = {
    "explicit": ("x", "y"),
    "road": ("road", "along_m"),
    "area": (),
    "roads": (),
    "parking": (),
    "normal": ("mean", "sigma"),
}


class _Checker:
    def __init__(self, i: int, mode: str) -> None:
        self.where = f"placement {i + 1} (mode {mode!r})"

    def fail(self, message: str) -> ParameterError:
        return ParameterError(f"{self.where}: {message}")

    def number(self, key: str, v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(f"{key} must be a finite number, found {v!r}")
        return float(v)

    def numbers(self, key: str, v: Any, n: int) -> list[float]:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise self.fail(f"{key} must be a list of {n} numbers, found {v!r}")
        return [self.number(key, x) for x in v]


def _type_name(c: _Checker, v: Any, types: TargetTypes) -> str:
    if v is None:
        return types.default.name
    if isinstance(v, str) and v.strip().casefold() == RANDOM_TYPE:
        return RANDOM_TYPE
    found = types.find(v)
    if found is None:
        known = ", ".join(f"{t.number} {t.name!r}" for t in types)
        raise c.fail(f"unknown target type {v!r} (known: {known}, or 'random')")
    return found.name


def _heading(c: _Checker, raw: Mapping[str, Any], default: str) -> dict[str, Any]:
    kind = raw.get("heading", default)
    if kind not in HEADINGS:
        raise c.fail(f"heading must be one of {', '.join(HEADINGS)}, found {kind!r}")
    out: dict[str, Any] = {"heading": kind}
    out["heading_deg"] = c.number("heading_deg", raw.get("heading_deg", 0.0))
    sigma = raw.get("heading_sigma_deg")
    if kind == "normal":
        if sigma is None:
            raise c.fail("heading = 'normal' needs heading_sigma_deg")
        sigma = c.number("heading_sigma_deg", sigma)
        if sigma <= 0:
            raise c.fail(f"heading_sigma_deg must be > 0, found {sigma}")
    elif sigma is not None:
        sigma = c.number("heading_sigma_deg", sigma)
    out["heading_sigma_deg"] = sigma
    return out


def normalize_request(i: int, raw: Any, types: TargetTypes) -> dict[str, Any]:
    """Validate request ``i`` (0-based) and return it with every key filled in (the optional
    appearance and threat keys only when given).

    Raises:
        ParameterError: for an unknown mode or key, a missing key or a bad value.
    """
    out = _normalize_mode(i, raw, types)
    c = _Checker(i, out["mode"])
    for key in ("appear_s", "appear_every_s"):
        if key in raw:
            out[key] = c.number(key, raw[key])
    if out.get("appear_every_s", 0.0) < 0.0:  # (appear_s: optional_problem, below)
        raise c.fail(f"appear_every_s must be >= 0 s, found {out['appear_every_s']:g}")
    if "appear_every_s" in out and "appear_s" not in out:
        out["appear_s"] = 0.0
    for key in THREAT_KEYS:
        if key in raw:
            out[key] = c.number(key, raw[key])
    problem = optional_problem({k: out[k] for k in OPTIONAL if k in raw})
    if problem is not None:
        raise c.fail(problem)
    return out


def _normalize_mode(i: int, raw: Any, types: TargetTypes) -> dict[str, Any]:
    """:func:`normalize_request` of the mode's own keys."""
    if not isinstance(raw, Mapping):
        raise ParameterError(f"placement {i + 1}: must be a table, found {raw!r}")
    mode = raw.get("mode")
    if mode not in MODES:
        raise ParameterError(
            f"placement {i + 1}: unknown mode {mode!r} (modes: {', '.join(MODES)})"
        )
    c = _Checker(i, mode)
    allowed = (*_KEYS[mode], *_COMMON, *(() if mode in ("explicit", "road")
                                         else ("appear_every_s",)))
    unknown = sorted(set(raw) - set(allowed) - {"mode"})
    if unknown:
        raise c.fail(f"unknown key {unknown[0]!r} (allowed: mode, {', '.join(allowed)})")
    missing = [k for k in _REQUIRED[mode] if k not in raw]
    if missing:
        raise c.fail(f"missing key {missing[0]!r}")
    out: dict[str, Any] = {"mode": mode}
    if mode == "explicit":
        out["x"] = c.number("x", raw["x"])
        out["y"] = c.number("y", raw["y"])
        out["heading_deg"] = c.number("heading_deg", raw.get("heading_deg", 0.0))
        out["type"] = _type_name(c, raw.get("type"), types)
        if out["type"] == RANDOM_TYPE:
            raise c.fail("an explicit target needs a definite type, not 'random'")
        return out
    if mode == "road":
        road = raw["road"]
        if not isinstance(road, (str, int)) or isinstance(road, bool) or str(road) == "":
            raise c.fail(f"road must be a road id or name, found {road!r}")
        out["road"] = str(road)
        out["along_m"] = c.number("along_m", raw["along_m"])
        if out["along_m"] < 0:
            raise c.fail(f"along_m must be >= 0, found {out['along_m']}")
        against = raw.get("against", False)
        if not isinstance(against, bool):
            raise c.fail(f"against must be true or false, found {against!r}")
        out["against"] = against
        out["type"] = _type_name(c, raw.get("type"), types)
        if out["type"] == RANDOM_TYPE:
            raise c.fail("a road target needs a definite type, not 'random'")
        return out
    count = raw.get("count", 1)
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise c.fail(f"count must be a positive integer, found {count!r}")
    out["count"] = count
    if mode == "area":
        box = raw.get("box")
        if box is not None:
            box = c.numbers("box", box, 4)
            if not (box[0] < box[2] and box[1] < box[3]):
                raise c.fail(f"box must be [xmin, ymin, xmax, ymax] with min < max, found {box}")
        out["box"] = box
    if mode == "normal":
        out["mean"] = c.numbers("mean", raw["mean"], 2)
        out["sigma"] = c.numbers("sigma", raw["sigma"], 2)
        if min(out["sigma"]) <= 0:
            raise c.fail(f"sigma must be > 0, found {out['sigma']}")
        out["rho"] = c.number("rho", raw.get("rho", 0.0))
        if not -1.0 < out["rho"] < 1.0:
            raise c.fail(f"rho (correlation) must be in (-1, 1), found {out['rho']}")
    out["type"] = _type_name(c, raw.get("type"), types)
    out.update(_heading(c, raw, "uniform"))
    return out


def normalize_placements(
    placements: Sequence[Any] | None, types: TargetTypes
) -> list[dict[str, Any]]:
    """Validate every request; None means no requests."""
    if placements is None:
        return []
    if isinstance(placements, (str, bytes, Mapping)) or not isinstance(placements, Sequence):
        raise ParameterError(f"placements must be a list of tables, found {placements!r}")
    return [normalize_request(i, raw, types) for i, raw in enumerate(placements)]
