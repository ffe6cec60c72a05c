"""The targets file: a GeoJSON FeatureCollection of Points in local ENU metres.

Layout (format ``counter.targets``, schema 1)::

    {"type": "FeatureCollection",
     "counter": {header},
     "features": [
       {"type": "Feature", "id": "T01",
        "geometry": {"type": "Point", "coordinates": [x_m, y_m]},
        "properties": {"id": "T01", "type": "tank", "type_number": 2, "length_m": 9.144,
                       "width_m": 3.048, "value": 8.0, "is_target": true, "heading_deg": 90.0,
                       "road": "road-003", "placement": "road"}}, ...]}

Optional properties (absent: 0, and written only where not 0):

* ``appear_s`` (s, >= 0): the mission time at which the target appears (MultiUAV2's
  time-based distribution); before it, no sensor sees it.
* ``lethal_radius_m`` (m, > 0) with ``kill_probability_per_s`` (in (0, 1]): the target is a
  threat, which destroys a flying vehicle within ``lethal_radius_m`` (slant range from the
  target on the ground) with that probability per second of exposure
  (:mod:`counter_cli.mission.threats`). The two come together.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from counter_cli.artifacts import HEADER_KEY, check_header, load_json, write_json_atomic
from counter_cli.errors import InputError
from counter_cli.geometry_checks import check_number
from counter_cli.targets.model import OPTIONAL, TargetSet, optional_problem

FORMAT = "counter.targets"
SCHEMA_VERSION = 1

_PROPS = ("id", "type", "type_number", "length_m", "width_m", "value", "is_target",
          "heading_deg", "road", "placement")


def to_geojson(targets: TargetSet, header: dict[str, Any]) -> dict[str, Any]:
    """The targets file as a JSON-ready dict."""
    features = []
    for rec in targets.records():
        props = {k: rec[k] for k in (*_PROPS, *OPTIONAL) if k in rec}
        features.append({
            "type": "Feature",
            "id": rec["id"],
            "geometry": {"type": "Point", "coordinates": [rec["x_m"], rec["y_m"]]},
            "properties": props,
        })
    return {"type": "FeatureCollection", HEADER_KEY: header, "features": features}


def write_targets(path: str | os.PathLike[str], targets: TargetSet, header: dict[str, Any]) -> None:
    """Write ``targets`` atomically, canonical JSON (byte-identical for identical input)."""
    write_json_atomic(path, to_geojson(targets, header))


def _num(p: Path, where: str, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{where}: {key} must be a finite number, found {v!r}", p)
    return float(v)


def read_targets(path: str | os.PathLike[str]) -> tuple[TargetSet, dict[str, Any]]:
    """Read a targets file. Returns ``(targets, header)``.

    Raises:
        InputError: naming the file, for a wrong header (FormatError) or a malformed feature.
    """
    p = Path(path)
    doc = load_json(p)
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise InputError("not a GeoJSON FeatureCollection", p)
    header = check_header(doc.get(HEADER_KEY), FORMAT, SCHEMA_VERSION, p)
    feats = doc.get("features")
    if not isinstance(feats, list):
        raise InputError("FeatureCollection has no 'features' list", p)
    cols: dict[str, list[Any]] = {k: [] for k in (*_PROPS, *OPTIONAL, "x", "y")}
    for i, f in enumerate(feats):
        where = f"feature {i + 1}"
        try:
            geom, props = f["geometry"], f["properties"]
            if geom["type"] != "Point":
                raise InputError(f"{where}: geometry must be a Point", p)
            x, y = geom["coordinates"][:2]
            missing = [k for k in _PROPS if k not in props]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{where} is malformed ({exc})", p) from exc
        if missing:
            raise InputError(f"{where}: missing property {missing[0]!r}", p)
        cols["x"].append(check_number(x, f"{where}: x", p))
        cols["y"].append(check_number(y, f"{where}: y", p))
        for k in ("length_m", "width_m", "value", "heading_deg"):
            cols[k].append(_num(p, where, k, props[k]))
        tn = props["type_number"]
        if isinstance(tn, bool) or not isinstance(tn, int):
            raise InputError(f"{where}: type_number must be an integer, found {tn!r}", p)
        if not isinstance(props["is_target"], bool):
            raise InputError(f"{where}: is_target must be true or false", p)
        if props["road"] is not None and not isinstance(props["road"], str):
            raise InputError(f"{where}: road must be a string or null", p)
        for k in ("id", "type", "type_number", "is_target", "road", "placement"):
            cols[k].append(props[k])
        for k, v in zip(OPTIONAL, check_optional(p, where, props), strict=True):
            cols[k].append(v)
    n = len(feats)
    targets = TargetSet(
        ids=tuple(str(v) for v in cols["id"]),
        pos_enu_m=np.column_stack([cols["x"], cols["y"]]).reshape(n, 2).astype(np.float64),
        heading_deg=np.asarray(cols["heading_deg"], dtype=np.float64),
        type_name=tuple(str(v) for v in cols["type"]),
        type_number=np.asarray(cols["type_number"], dtype=np.int64),
        length_m=np.asarray(cols["length_m"], dtype=np.float64),
        width_m=np.asarray(cols["width_m"], dtype=np.float64),
        value=np.asarray(cols["value"], dtype=np.float64),
        is_target=np.asarray(cols["is_target"], dtype=bool),
        road=tuple(cols["road"]),
        placement=tuple(str(v) for v in cols["placement"]),
        **{k: np.asarray(cols[k], dtype=np.float64) for k in OPTIONAL},
    )
    return targets, header


def check_optional(p: Path, where: str, props: dict[str, Any]) -> tuple[float, float, float]:
    """A target's ``(appear_s, lethal_radius_m, kill_probability_per_s)`` (0 when absent),
    from its properties (a targets file's feature, a list file's target).

    Raises:
        InputError: a value out of range, or one threat property without the other.
    """
    values = {k: _num(p, where, k, props[k]) for k in OPTIONAL if k in props}
    problem = optional_problem(values)
    if problem is not None:
        raise InputError(f"{where}: {problem}", p)
    return (values.get("appear_s", 0.0), values.get("lethal_radius_m", 0.0),
            values.get("kill_probability_per_s", 0.0))
