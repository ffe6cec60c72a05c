"""Target list files: predefined targets in TOML or CSV.

TOML::

    [[target]]
    x = 12.0            # metres east
    y = -40.0           # metres north
    heading_deg = 90.0  # compass, optional (default 0)
    type = "tank"       # name or number, optional (default: the first type)
    appear_s = 120.0    # optional: appears at this mission time, s (default 0)
    lethal_radius_m = 150.0         # optional, with kill_probability_per_s: a threat
    kill_probability_per_s = 0.05

CSV: a header row naming the columns ``x,y[,heading_deg][,type][,appear_s]
[,lethal_radius_m,kill_probability_per_s]`` (any order), one target a row; blank lines and
lines starting with ``#`` are skipped (an empty optional cell: unset).
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from counter_cli.artifacts import load_toml, read_text
from counter_cli.errors import InputError
from counter_cli.targets.types import TargetType, TargetTypes

LIST_FORMAT = "counter.target_list"
_KEYS = ("x", "y", "heading_deg", "type", "appear_s", "lethal_radius_m",
         "kill_probability_per_s")


@dataclass(frozen=True)
class ListedTarget:
    """One predefined target.

    Attributes:
        x_m, y_m: position, ENU metres.
        heading_deg: compass heading, degrees.
        type: its type.
        where: how to name it in messages ("target 3", "target 3 (line 4)").
        extra: ``(appear_s, lethal_radius_m, kill_probability_per_s)``, 0 where unset.
    """

    x_m: float
    y_m: float
    heading_deg: float
    type: TargetType
    where: str
    extra: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _number(p: Path, where: str, key: str, v: Any) -> float:
    if isinstance(v, str):
        try:
            v = float(v.strip())
        except ValueError:
            raise InputError(f"{where}: {key} must be a number, found {v!r}", p) from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{where}: {key} must be a finite number, found {v!r}", p)
    return float(v)


def _target(p: Path, where: str, raw: dict[str, Any], types: TargetTypes) -> ListedTarget:
    unknown = sorted(set(raw) - set(_KEYS))
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(_KEYS)})", p)
    for key in ("x", "y"):
        if key not in raw or raw[key] in ("", None):
            raise InputError(f"{where}: missing {key}", p)
    heading = raw.get("heading_deg")
    type_key = raw.get("type")
    ttype = types.default if type_key in (None, "") else types.resolve(type_key, where, p)
    from counter_cli.targets.targetfile import check_optional

    given = {k: _number(p, where, k, raw[k]) for k in _KEYS[4:] if raw.get(k) not in (None, "")}
    return ListedTarget(
        extra=check_optional(p, where, given),
        x_m=_number(p, where, "x", raw["x"]),
        y_m=_number(p, where, "y", raw["y"]),
        heading_deg=0.0 if heading in (None, "") else _number(p, where, "heading_deg", heading),
        type=ttype,
        where=where,
    )


def _read_toml(p: Path, types: TargetTypes) -> list[ListedTarget]:
    doc = load_toml(p)
    unknown = sorted(set(doc) - {"target", "schema_version", "format"})
    if unknown:
        raise InputError(f"unknown top-level key {unknown[0]!r} (expected [[target]] tables)", p)
    if doc.get("format", LIST_FORMAT) != LIST_FORMAT:
        raise InputError(f"expected format {LIST_FORMAT!r}, found {doc.get('format')!r}", p)
    if doc.get("schema_version", 1) != 1:
        raise InputError(f"expected {LIST_FORMAT} version 1, found {doc['schema_version']!r}", p)
    raw = doc.get("target", [])
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise InputError("'target' must be an array of tables ([[target]])", p)
    return [_target(p, f"target {i + 1}", t, types) for i, t in enumerate(raw)]


def _read_csv(p: Path, types: TargetTypes) -> list[ListedTarget]:
    text = read_text(p)
    header: list[str] | None = None
    out: list[ListedTarget] = []
    for line_no, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip().lower() for c in row]
            unknown = [c for c in header if c not in _KEYS]
            if unknown:
                raise InputError(
                    f"line {line_no}: unknown column {unknown[0]!r} "
                    f"(columns: {', '.join(_KEYS)})", p
                )
            if "x" not in header or "y" not in header:
                raise InputError(f"line {line_no}: the header must name columns x and y", p)
            if len(set(header)) != len(header):
                raise InputError(f"line {line_no}: a column is named twice", p)
            continue
        where = f"target {len(out) + 1} (line {line_no})"
        if len(row) != len(header):
            raise InputError(f"{where}: {len(row)} cells, the header has {len(header)}", p)
        out.append(_target(p, where, dict(zip(header, (c.strip() for c in row), strict=True)),
                           types))
    if header is None:
        raise InputError("empty CSV: expected a header row x,y,heading_deg,type", p)
    return out


def read_target_list(path: str | os.PathLike[str], types: TargetTypes) -> list[ListedTarget]:
    """Read a TOML or CSV target list (chosen by extension).

    Raises:
        InputError: naming the file, for a bad extension, syntax, key, value or type.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".toml":
        return _read_toml(p, types)
    if suffix == ".csv":
        return _read_csv(p, types)
    raise InputError(f"a target list must be .toml or .csv, found '{suffix or '(none)'}'", p)
