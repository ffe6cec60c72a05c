"""Dotted paths into a mission document: where a study's factors and settings apply.

A path names one value of the parsed mission TOML: ``assignment``, ``wind.speed_m_s``,
``comms.links.ground-suav.range_m``. In the ``[[vehicle]]`` list the vehicle's ``type`` is the
step (``vehicle.mav.count``); in any other list a number from 1 is
(``placements.3.count``). Setting a path copies the document; tables on the way are made when
missing, so a key the file leaves at its default can be a factor too (the mission's own
validation then judges the key and the value).
"""

from __future__ import annotations

import copy
from typing import Any


class PathError(ValueError):
    """A path that does not lead anywhere in the document (the message says where it stops)."""


def flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}, "c.d": 2}`` -> ``{"a.b": 1, "c.d": 2}``: TOML's dotted keys
    (``vehicle.mav.count = [...]``) and quoted ones (``"vehicle.mav.count" = [...]``) alike.
    Non-table values (numbers, strings, lists) are the leaves."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def _step(node: Any, part: str, where: str, create: bool) -> Any:
    if isinstance(node, dict):
        if part not in node:
            if not create:
                raise PathError(f"{where} has no key {part!r}")
            node[part] = {}
        return node[part]
    if isinstance(node, list):
        if node and all(isinstance(v, dict) and "type" in v for v in node) and not part.isdigit():
            found = [v for v in node if v.get("type") == part]
            if not found:
                types = ", ".join(str(v["type"]) for v in node)
                raise PathError(f"{where} has no entry of type {part!r} (types: {types})")
            return found[0]
        if not part.isdigit() or not 1 <= int(part) <= len(node):
            raise PathError(f"{where} is a list of {len(node)}: {part!r} is not a number "
                            f"from 1 to {len(node)}")
        return node[int(part) - 1]
    raise PathError(f"{where} is a value ({node!r}), not a table")


def get_path(doc: dict[str, Any], path: str) -> Any:
    """The value at ``path`` (:class:`PathError` when it is missing)."""
    node: Any = doc
    parts = path.split(".")
    for k, part in enumerate(parts):
        node = _step(node, part, ".".join(parts[:k]) or "the document", create=False)
    return node


def has_path(doc: dict[str, Any], path: str) -> bool:
    try:
        get_path(doc, path)
    except PathError:
        return False
    return True


def set_paths(doc: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of ``doc`` with each ``path: value`` of ``values`` set, in order."""
    out = copy.deepcopy(doc)
    for path, value in values.items():
        parts = path.split(".")
        node: Any = out
        for k, part in enumerate(parts[:-1]):
            node = _step(node, part, ".".join(parts[:k]) or "the document", create=True)
        last = parts[-1]
        where = ".".join(parts[:-1]) or "the document"
        if isinstance(node, dict):
            node[last] = copy.deepcopy(value)
        elif isinstance(node, list) and last.isdigit() and 1 <= int(last) <= len(node):
            node[int(last) - 1] = copy.deepcopy(value)
        else:
            raise PathError(f"{where} is not a table: cannot set {last!r}")
    return out


def kind(value: Any) -> str:
    """The TOML kind of a value, for comparing a level with the value it replaces."""
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "list"
    if isinstance(value, dict):
        return "table"
    return type(value).__name__
