"""Study files (``counter.study`` TOML): the base mission and world, factors, design, seeds.

::

    format = "counter.study"
    schema_version = 1
    name = "mavs_wind"
    root = ".."                        # where plain paths resolve, relative to this file
    pipeline = "pipelines/demo.toml"   # makes "@stage.output" world files (run into DIR/world)
    seed = 2026                        # the study seed
    seeding = "spawn"                  # "spawn" (SeedSequence) | "multiuav2" (k * 20000 + r)
    replicates = 30                    # runs per cell
    duration_s = 600.0                 # simulated seconds per run (default: the mission's)
    ambient_wind = true                # default; false: still air where a cell has no grid
    metrics = ["fraction_identified", "time_to_first_id_s"]   # default: all

    [world]                            # exactly as a pipeline names a stage's inputs
    mission = "assets/missions/counter.toml"
    city = "@city.output"
    roads = "@roads.output"
    targets = "@targets.output"
    wind = "@wind.output"              # optional

    [set]                              # set in every run's mission (dotted paths)
    vehicle.suav.stowed_count = 6

    [factors]                          # dotted path = levels
    vehicle.mav.count = [1, 2, 4, 6]
    wind.speed_m_s = [0.0, 4.0, 8.0, 12.0]

    [design]
    kind = "factorial"                 # every combination of the levels, or
    # kind = "cells" with cells = [{ "vehicle.mav.count" = 1, "wind.speed_m_s" = 0.0 }, ...]

    [targets]                          # optional: re-place the targets in every run
    seed = "run"                       # the run's seed, or a number (a factor: targets.seed)
    placements = [{ mode = "roads", count = 4, type = "random" }]

A factor path is a mission path (:mod:`counter_cli.mission.paths`), ``world.wind`` /
``world.targets`` / ``world.mission`` (levels are files), or ``targets.<key>`` (into the
``[targets]`` table: ``targets.seed``, ``targets.placements.1.count``). Every problem is an
:class:`~counter_cli.errors.InputError` naming the study file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from counter_cli.artifacts import load_toml
from counter_cli.errors import InputError
from counter_cli.mission import paths as P

FORMAT = "counter.study"
SCHEMA_VERSION = 1
SEEDINGS = ("spawn", "multiuav2")
MULTIUAV2_RUNS = 20000  # MultiUAV2: seed = scenario * 20000 + run
WORLD_ROLES = ("mission", "city", "roads", "targets", "wind")
_TOP = {"format", "schema_version", "name", "description", "root", "pipeline", "seed",
        "seeding", "replicates", "duration_s", "ambient_wind", "metrics", "world", "set",
        "factors", "design", "targets"}
_TARGET_KEYS = {"seed", "placements", "types", "list_file"}


@dataclass(frozen=True)
class Factor:
    """One factor: a dotted path and its levels (in file order)."""

    path: str
    levels: tuple[Any, ...]

    @property
    def namespace(self) -> str:
        """"mission", "world" or "targets": which document the path goes into."""
        head = self.path.split(".", 1)[0]
        return head if head in ("world", "targets") else "mission"


@dataclass(frozen=True)
class Study:
    """A parsed study file (paths as written; :mod:`counter_cli.study.stage` resolves them)."""

    path: Path
    name: str
    description: str
    root: Path
    pipeline: str | None
    seed: int
    seeding: str
    replicates: int
    duration_s: float | None
    ambient_wind: bool
    metrics: tuple[str, ...] | None
    world: dict[str, str]
    settings: dict[str, Any]
    factors: tuple[Factor, ...]
    design: str
    cells: tuple[dict[str, Any], ...] | None  # explicit cells (path -> value), or None
    targets: dict[str, Any] | None

    def fail(self, message: str) -> InputError:
        return InputError(message, self.path)

    def resolve(self, value: str) -> Path:
        """A plain world path (not ``@stage.output``) against the study's root."""
        p = Path(value)
        return p if p.is_absolute() else self.root / p


def _fail(path: Path, msg: str) -> InputError:
    return InputError(msg, path)


def _int(path: Path, doc: dict, key: str, default: int | None, lo: int) -> int:
    v = doc.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(path, f"{key} must be an integer, found {v!r}")
    if v < lo:
        raise _fail(path, f"{key} must be at least {lo}, found {v}")
    return v


def _levels(path: Path, name: str, raw: Any) -> tuple[Any, ...]:
    if not isinstance(raw, list):
        raise _fail(path, f"factor {name!r}: levels must be a list, found {raw!r}")
    if not raw:
        raise _fail(path, f"factor {name!r} has no levels")
    kinds = {P.kind(v) for v in raw}
    if len(kinds) > 1:
        raise _fail(path, f"factor {name!r}: levels mix {' and '.join(sorted(kinds))} values")
    if any(isinstance(v, float) and not math.isfinite(v) for v in raw):
        raise _fail(path, f"factor {name!r}: levels must be finite")
    if any(P.kind(v) in ("list", "table") for v in raw):
        raise _fail(path, f"factor {name!r}: levels must be numbers, strings or true/false")
    dup = [v for k, v in enumerate(raw) if v in raw[:k]]
    if dup:
        raise _fail(path, f"factor {name!r}: level {dup[0]!r} is given twice")
    return tuple(raw)


def load_study(path: str | os.PathLike[str]) -> Study:
    """Read a study file and check its own shape (the mission check is
    :func:`counter_cli.study.design.plan_cells`)."""
    p = Path(path)
    doc = load_toml(p)
    if doc.get("format") != FORMAT:
        raise _fail(p, f"expected format {FORMAT!r}, found {doc.get('format')!r}")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise _fail(p, f"expected {FORMAT} version {SCHEMA_VERSION}, found version "
                       f"{doc.get('schema_version')!r}")
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise _fail(p, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(_TOP))})")
    name = doc.get("name", p.stem)
    if not isinstance(name, str) or not name:
        raise _fail(p, "name must be a non-empty string")
    root = (p.parent / str(doc.get("root", "."))).resolve()
    pipeline = doc.get("pipeline")
    if pipeline is not None and not isinstance(pipeline, str):
        raise _fail(p, "pipeline must be a path")
    seeding = doc.get("seeding", "spawn")
    if seeding not in SEEDINGS:
        raise _fail(p, f"seeding must be one of {', '.join(SEEDINGS)}, found {seeding!r}")
    replicates = _int(p, doc, "replicates", 1, lo=1)
    if seeding == "multiuav2" and replicates >= MULTIUAV2_RUNS:
        raise _fail(p, f"seeding 'multiuav2' allows fewer than {MULTIUAV2_RUNS} replicates")
    duration = doc.get("duration_s")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, int | float)
                                 or not math.isfinite(duration) or duration <= 0):
        raise _fail(p, f"duration_s must be a positive number of seconds, found {duration!r}")
    ambient = doc.get("ambient_wind", True)
    if not isinstance(ambient, bool):
        raise _fail(p, "ambient_wind must be true or false")
    metrics = doc.get("metrics")
    if metrics is not None:
        if (not isinstance(metrics, list) or not metrics
                or not all(isinstance(m, str) for m in metrics)):
            raise _fail(p, "metrics must be a non-empty list of metric names")
        metrics = tuple(metrics)

    world = doc.get("world")
    if not isinstance(world, dict):
        raise _fail(p, "missing [world] (mission, city, roads, targets and optional wind)")
    bad = sorted(set(world) - set(WORLD_ROLES))
    if bad:
        raise _fail(p, f"[world]: unknown key {bad[0]!r} (known: {', '.join(WORLD_ROLES)})")
    for role, value in world.items():
        if not isinstance(value, str) or not value:
            raise _fail(p, f"[world]: {role} must be a path or '@stage.output'")
    targets = doc.get("targets")
    if targets is not None:
        if not isinstance(targets, dict):
            raise _fail(p, "[targets] must be a table")
        bad = sorted(set(targets) - _TARGET_KEYS)
        if bad:
            raise _fail(p, f"[targets]: unknown key {bad[0]!r} (known: "
                           f"{', '.join(sorted(_TARGET_KEYS))})")
        if not isinstance(targets.get("placements"), list) or not targets["placements"]:
            raise _fail(p, "[targets]: placements must be a non-empty list of placement tables")
        seed = targets.get("seed", "run")
        if seed != "run" and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise _fail(p, f"[targets]: seed must be 'run' or a non-negative integer, "
                           f"found {seed!r}")
        targets = {"seed": seed, **{k: v for k, v in targets.items() if k != "seed"}}
    missing = [r for r in ("mission", "city", "roads") if r not in world]
    if targets is None and "targets" not in world:
        missing.append("targets")
    if missing:
        raise _fail(p, f"[world]: missing {', '.join(missing)}")

    settings_raw = doc.get("set", {})
    if not isinstance(settings_raw, dict):
        raise _fail(p, "[set] must be a table of path = value")
    settings = P.flatten(settings_raw)
    factors_raw = doc.get("factors", {})
    if not isinstance(factors_raw, dict):
        raise _fail(p, "[factors] must be a table of path = [levels]")
    factors = tuple(Factor(k, _levels(p, k, v)) for k, v in P.flatten(factors_raw).items())

    design_doc = doc.get("design", {})
    if not isinstance(design_doc, dict):
        raise _fail(p, "[design] must be a table")
    bad = sorted(set(design_doc) - {"kind", "cells"})
    if bad:
        raise _fail(p, f"[design]: unknown key {bad[0]!r} (known: cells, kind)")
    kind = design_doc.get("kind", "factorial")
    if kind not in ("factorial", "cells"):
        raise _fail(p, f"[design]: kind must be 'factorial' or 'cells', found {kind!r}")
    cells = None
    if kind == "cells":
        raw = design_doc.get("cells")
        if not isinstance(raw, list) or not raw or not all(isinstance(c, dict) for c in raw):
            raise _fail(p, "[design]: cells must be a non-empty list of tables (path = value)")
        cells = tuple(P.flatten(c) for c in raw)
        names = list(cells[0])
        for k, c in enumerate(cells):
            if sorted(c) != sorted(names):
                raise _fail(p, f"[design]: cell {k + 1} sets {', '.join(sorted(c))}, cell 1 "
                               f"sets {', '.join(sorted(names))} (every cell sets the same)")
        if factors:
            raise _fail(p, "[design]: kind 'cells' lists the cells itself; leave [factors] out")
        factors = tuple(Factor(n, _levels(p, n, list(dict.fromkeys(c[n] for c in cells))))
                        for n in names)
    elif "cells" in design_doc:
        raise _fail(p, "[design]: cells are for kind = 'cells'")
    for f in factors:
        if f.namespace == "world" and f.path not in ("world.wind", "world.targets",
                                                     "world.mission"):
            raise _fail(p, f"unknown factor path {f.path!r} (world factors: world.mission, "
                           "world.targets, world.wind)")
        if f.namespace == "world" and not all(isinstance(v, str) for v in f.levels):
            raise _fail(p, f"factor {f.path!r}: levels must be file paths")
        if f.namespace == "targets" and targets is None:
            raise _fail(p, f"factor {f.path!r} needs a [targets] table (targets placed per run)")
    return Study(path=p, name=name, description=str(doc.get("description", "")), root=root,
                 pipeline=pipeline, seed=_int(p, doc, "seed", 0, lo=0), seeding=seeding,
                 replicates=replicates, duration_s=None if duration is None else float(duration),
                 ambient_wind=ambient, metrics=metrics, world=dict(world), settings=settings,
                 factors=factors, design=kind, cells=cells, targets=targets)
