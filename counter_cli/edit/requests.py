"""Validation of the editor's request bodies (hand-written schema checks).

Every body is a JSON object; each function takes the decoded object and returns typed values,
or raises :class:`RequestError` with a message the page shows. Sizes are bounded here (number
of edits and targets) on top of the server's byte limit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from counter_cli.roads.rules import KINDS, Edit, parse_edit
from counter_cli.targets.model import OPTIONAL

MAX_EDITS = 10_000
MAX_TARGETS = 10_000
MAX_TEXT = 200  # characters in a type name or road id


class RequestError(ValueError):
    """A request body the editor cannot use (HTTP 400)."""


@dataclass(frozen=True)
class TargetSpec:
    """One target as the page holds it.

    Attributes:
        type: target type name.
        x_m, y_m: position, ENU metres.
        heading_deg: compass heading, degrees.
        road: for a target snapped to a road: its id, the distance along its centreline
            (metres) and whether it faces against the centreline's direction; else None.
        extra: the optional properties the page keeps as the targets file had them
            (``appear_s``, ``lethal_radius_m``, ``kill_probability_per_s``; the placement
            checks them when the targets are saved).
    """

    type: str
    x_m: float
    y_m: float
    heading_deg: float
    road: tuple[str, float, bool] | None = None
    extra: tuple[tuple[str, float], ...] = ()


def _object(body: Any, keys: set[str], required: set[str], where: str) -> Mapping[str, Any]:
    if not isinstance(body, Mapping):
        raise RequestError(f"{where}: expected a JSON object")
    unknown = sorted(set(body) - keys)
    if unknown:
        expected = ", ".join(sorted(keys))
        raise RequestError(f"{where}: unknown key {unknown[0]!r} (expected {expected})")
    missing = sorted(required - set(body))
    if missing:
        raise RequestError(f"{where}: missing key {missing[0]!r}")
    return body


def number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RequestError(f"{where} must be a finite number, found {value!r}")
    return float(value)


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value or len(value) > MAX_TEXT:
        raise RequestError(f"{where} must be a non-empty string of at most {MAX_TEXT} characters")
    return value


def edits(value: Any, path: Any) -> list[Edit]:
    """A list of road edits, each ``{"op": KIND, ...the rules file's keys}``, checked by the
    rules file's own parser (:func:`~counter_cli.roads.rules.parse_edit`)."""
    if not isinstance(value, list):
        raise RequestError("edits must be a list")
    if len(value) > MAX_EDITS:
        raise RequestError(f"at most {MAX_EDITS} edits per session, found {len(value)}")
    out = []
    for k, raw in enumerate(value, start=1):
        if not isinstance(raw, Mapping) or raw.get("op") not in KINDS:
            raise RequestError(f"edit {k}: expected an object with 'op' one of {', '.join(KINDS)}")
        table = {key: v for key, v in raw.items() if key != "op"}
        out.append(parse_edit(raw["op"], table, f"edit {k} ({raw['op']})", path))
    return out


def roads_body(body: Any, path: Any) -> list[Edit]:
    """``{"edits": [...]}``."""
    obj = _object(body, {"edits"}, {"edits"}, "request")
    return edits(obj["edits"], path)


def point_body(body: Any, path: Any) -> tuple[float, float, list[Edit]]:
    """``{"x": m, "y": m, "edits": [...]}`` (the edits give the roads the point is checked on)."""
    obj = _object(body, {"x", "y", "edits"}, {"x", "y", "edits"}, "request")
    return number(obj["x"], "x"), number(obj["y"], "y"), edits(obj["edits"], path)


def _target(raw: Any, k: int) -> TargetSpec:
    where = f"target {k}"
    obj = _object(raw, {"type", "x", "y", "heading_deg", "road", *OPTIONAL},
                  {"type", "x", "y", "heading_deg"}, where)
    road = obj.get("road")
    snapped = None
    if road is not None:
        r = _object(road, {"id", "along_m", "against"}, {"id", "along_m", "against"},
                    f"{where} road")
        along = number(r["along_m"], f"{where} road along_m")
        if along < 0:
            raise RequestError(f"{where} road along_m must be >= 0, found {along}")
        if not isinstance(r["against"], bool):
            raise RequestError(f"{where} road against must be true or false")
        snapped = (_text(r["id"], f"{where} road id"), along, r["against"])
    return TargetSpec(
        type=_text(obj["type"], f"{where} type"),
        x_m=number(obj["x"], f"{where} x"),
        y_m=number(obj["y"], f"{where} y"),
        heading_deg=number(obj["heading_deg"], f"{where} heading_deg"),
        road=snapped,
        extra=tuple((k, number(obj[k], f"{where} {k}")) for k in OPTIONAL if k in obj),
    )


@dataclass(frozen=True)
class SaveRequest:
    edits: list[Edit]
    targets: list[TargetSpec] | None  # None: leave the targets file alone


def save_body(body: Any, path: Any) -> SaveRequest:
    """``{"edits": [...], "targets": [...] or null}``."""
    obj = _object(body, {"edits", "targets"}, {"edits", "targets"}, "request")
    targets = obj["targets"]
    if targets is not None:
        if not isinstance(targets, list):
            raise RequestError("targets must be a list or null")
        if len(targets) > MAX_TARGETS:
            raise RequestError(f"at most {MAX_TARGETS} targets, found {len(targets)}")
        targets = [_target(t, k) for k, t in enumerate(targets, start=1)]
    return SaveRequest(edits=edits(obj["edits"], path), targets=targets)
