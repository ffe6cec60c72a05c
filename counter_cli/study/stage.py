"""The ``study run`` stage: check the study, plan its runs, fly the missing ones, write tables.

Order of work, so that bad input writes nothing: read the study file, resolve its world,
validate every factor level and every cell as a mission (and its target placements), connect
to the Dask scheduler if one is named; only then is the output folder touched: the world's
pipeline stages (``@stage.output``) run into ``DIR/world``, each cell's mission is written to
``DIR/missions``, and the runs fly, each run's record written to ``DIR/runs`` as it arrives.
At the end ``runs.parquet``, ``cells.csv``, ``summary.json`` and ``figures/`` are made from the
records.

A run's key is the sha256 of everything its result depends on: the producer, the cell's
mission document, the bytes of the files it reads (city, roads, targets or the placement, wind
grid, airframes, aero tables, sensors), the ambient-wind switch, the duration, the metrics and
the seed. A record whose key is still planned is kept; every other planned run flies.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from counter_cli import PRODUCER
from counter_cli.artifacts import (
    load_toml,
    make_header,
    sha256_path,
    write_bytes_atomic,
    write_json_atomic,
)
from counter_cli.errors import CounterError, InputError
from counter_cli.mission import paths as P
from counter_cli.study import design as D
from counter_cli.study import metrics as M
from counter_cli.study import records as R
from counter_cli.study import tables as T
from counter_cli.study.studyfile import WORLD_ROLES, Study, load_study

SUMMARY = "summary.json"
SUMMARY_FORMAT = "counter.study_summary"
SCHEMA_VERSION = 1
MISSIONS = "missions"
KEPT = "kept"
WORLD = "world"


# --- the world ----------------------------------------------------------------------------


@dataclass
class WorldRefs:
    """Where each world role comes from: a plain path, or a stage output of the study's
    pipeline (made into ``DIR/world``)."""

    study: Study
    pipeline: Any  # counter_cli.pipeline.Pipeline or None
    given: dict[str, Path]  # roles the enclosing pipeline stage gives

    def path(self, value: str, out_dir: Path) -> Path:
        if value.startswith("@"):
            stage, _, role = value[1:].partition(".")
            return out_dir / WORLD / self.pipeline.stages[stage].outputs[role or "output"]
        return self.study.resolve(value)


def _check_world_value(study: Study, pipeline, what: str, value: str) -> None:
    if value.startswith("@"):
        stage, _, role = value[1:].partition(".")
        if pipeline is None:
            raise study.fail(f"{what} = {value!r} names a stage output, but the study names "
                             "no pipeline (pipeline = \"...\")")
        if stage not in pipeline.stages:
            raise study.fail(f"{what} = {value!r}: pipeline {pipeline.path} has no stage "
                             f"{stage!r} (stages: {', '.join(pipeline.order)})")
        if (role or "output") not in pipeline.stages[stage].outputs:
            raise study.fail(f"{what} = {value!r}: stage {stage!r} has no output {role!r}")
    elif not study.resolve(value).exists():
        raise study.fail(f"{what}: file {value!r} not found (looked at {study.resolve(value)})")


def _world_refs(study: Study, given: dict[str, Path]) -> WorldRefs:
    pipeline = None
    if study.pipeline is not None:
        from counter_cli.pipeline import load_pipeline

        ppath = study.resolve(study.pipeline)
        if not ppath.is_file():
            raise study.fail(f"pipeline {study.pipeline!r} not found (looked at {ppath})")
        pipeline = load_pipeline(ppath)
    for role, value in study.world.items():
        if role not in given:
            _check_world_value(study, pipeline, f"[world] {role}", value)
    for f in study.factors:
        if f.namespace == "world":
            for v in f.levels:
                _check_world_value(study, pipeline, f"factor {f.path!r} level", v)
    for role, p in given.items():
        if not Path(p).exists():
            raise InputError(f"the study's {role} input not found: {p}", study.path)
    return WorldRefs(study, pipeline, {r: Path(p) for r, p in given.items()})


def _make_world(refs: WorldRefs, values: list[str], out_dir: Path) -> None:
    """Run the pipeline stages the ``@`` values name (and what they need) into DIR/world,
    fresh-or-stale like any pipeline run."""
    from counter_cli.pipeline import run_pipeline

    wanted = {v[1:].partition(".")[0] for v in values if v.startswith("@")}
    if not wanted:
        return
    pipe = refs.pipeline
    need: set[str] = set()
    todo = list(wanted)
    while todo:
        s = todo.pop()
        if s not in need:
            need.add(s)
            todo.extend(pipe.stages[s].upstream())
    for name in pipe.order:
        if name in need:
            run_pipeline(pipe.path, out_dir / WORLD, only=name)


# --- checking the cells -------------------------------------------------------------------


@dataclass
class CellPlan:
    cell: D.Cell
    mission_path: Path  # the mission file the document came from (anchors relative files)
    doc: dict[str, Any]  # the cell's mission document
    world: dict[str, str | None]  # role -> world value (plain path or @ref) for this cell
    targets: dict[str, Any] | None  # the cell's [targets] table, or None
    digest: str = ""  # of everything but the seed
    vehicles_digest: str = ""  # of the vehicle files' bytes
    paths: dict[str, str | None] | None = None  # resolved world paths (str)

    @property
    def resolved(self) -> dict[str, Any]:
        """The resolved world paths (role -> str, None for an absent wind); set by planning."""
        if self.paths is None:
            raise RuntimeError(f"cell {self.cell.index}: world paths used before they resolved")
        return self.paths


def _mission_error(study: Study, where: str, exc: CounterError) -> InputError:
    return study.fail(f"{where}: {exc.message}")


def _apply(study: Study, base: dict[str, Any], values: dict[str, Any], where: str,
           mission_path: Path):
    """``base`` with ``values`` set, parsed as a mission (errors name the study file)."""
    from counter_cli.mission.mission_file import parse_mission

    for path, v in values.items():
        head = path.split(".", 1)[0]
        if head not in _MISSION_KEYS:
            raise study.fail(f"unknown factor path {path!r} (a mission key such as "
                             f"{', '.join(sorted(_MISSION_KEYS)[:4])}..., world.*, or "
                             "targets.*)")
        if P.has_path(base, path):
            old = P.get_path(base, path)
            if not isinstance(old, dict) and P.kind(old) != P.kind(v):
                raise study.fail(f"{where}: {path} = {v!r} is a {P.kind(v)}, the mission's "
                                 f"value {old!r} is a {P.kind(old)}")
    try:
        doc = P.set_paths(base, values)
    except P.PathError as exc:
        bad = next(iter(values))
        for path in values:  # name the path that does not lead anywhere
            try:
                P.set_paths(base, {path: 0})
            except P.PathError:
                bad = path
                break
        raise study.fail(f"{where}: {bad}: the mission {mission_path} {exc}") from exc
    try:
        plan = parse_mission(doc, mission_path)
    except CounterError as exc:
        raise _mission_error(study, where, exc) from exc
    return doc, plan


def _check_placements(study: Study, table: dict[str, Any], where: str) -> None:
    from counter_cli.targets.requests import normalize_placements
    from counter_cli.targets.types import load_target_types

    try:
        types = load_target_types(None if table.get("types") is None
                                  else study.resolve(table["types"]))
        normalize_placements(table["placements"], types)
    except CounterError as exc:
        raise study.fail(f"{where}: [targets]: {exc.message}") from exc
    seed = table.get("seed")
    if seed != "run" and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise study.fail(f"{where}: targets.seed must be 'run' or a non-negative integer")


_MISSION_KEYS = {"name", "description", "task_order", "assignment", "timing", "search",
                 "planning", "identification", "attack", "comms", "recovery", "wind", "vehicle"}


def plan_cells(study: Study, refs: WorldRefs) -> list[CellPlan]:
    """Every cell's mission document, validated: each factor's levels alone first (so an
    error names the factor and level), then each cell's combination."""
    bad = [m for m in (study.metrics or ()) if m not in M.ALL]
    if bad:
        raise study.fail(f"unknown metric {bad[0]!r} (known: {', '.join(M.ALL)})")
    docs: dict[str, tuple[Path, dict[str, Any]]] = {}

    def base_for(value: str) -> tuple[Path, dict[str, Any]]:
        if value not in docs:
            if value.startswith("@"):
                raise study.fail("the mission must be a file, not a stage output")
            mpath = refs.given["mission"] if value == "given" else refs.path(value, Path())
            try:
                docs[value] = (mpath, load_toml(mpath))
            except CounterError as exc:
                raise study.fail(f"mission: {exc}") from exc
        return docs[value]

    base_mission = "given" if "mission" in refs.given else study.world["mission"]
    for path in study.settings:
        if path.split(".", 1)[0] not in _MISSION_KEYS:
            raise study.fail(f"[set]: unknown path {path!r} (mission paths only)")
    mpath, mdoc = base_for(base_mission)
    _apply(study, mdoc, study.settings, "[set]", mpath)
    for f in study.factors:
        if f.namespace != "mission":
            continue
        for v in f.levels:
            _apply(study, mdoc, {**study.settings, f.path: v}, f"factor {f.path!r} level {v!r}",
                   mpath)
    out = []
    for cell in D.cells_of(study):
        m_levels, w_levels, t_levels = cell.split()
        mvalue = w_levels.get("mission", base_mission)
        mpath, mdoc = base_for(mvalue)
        doc, _ = _apply(study, mdoc, {**study.settings, **m_levels},
                        f"cell {cell.index} ({cell.label()})", mpath)
        world = {r: (study.world.get(r) if r not in refs.given else "given")
                 for r in WORLD_ROLES if r != "mission"}
        world.update({r: v for r, v in w_levels.items() if r != "mission"})
        targets = None
        if study.targets is not None:
            try:
                targets = P.set_paths(study.targets, t_levels)
            except P.PathError as exc:
                raise study.fail(f"cell {cell.index}: [targets] {exc}") from exc
            _check_placements(study, targets, f"cell {cell.index} ({cell.label()})")
            world["targets"] = None
        out.append(CellPlan(cell, mpath, doc, world, targets))
    return out


# --- keys and tasks ---------------------------------------------------------------------------


class _Hashes:
    """sha256 of files, each read once per study."""

    def __init__(self) -> None:
        self.memo: dict[str, str] = {}

    def __call__(self, p: str | Path) -> str:
        key = str(Path(p).resolve())
        if key not in self.memo:
            self.memo[key] = sha256_path(p)
        return self.memo[key]


def _references(doc: dict[str, Any], mission_path: Path) -> dict[str, Path]:
    from counter_cli.mission.mission_file import parse_mission

    plan = parse_mission(doc, mission_path)
    refs: dict[str, Path] = {}
    for v in plan.vehicles:
        refs[f"{v.type}.airframe"] = v.airframe
        refs[f"{v.type}.sensor"] = v.sensor
        aero = load_toml(v.airframe).get("aero")
        if isinstance(aero, str):
            refs[f"{v.type}.aero"] = v.airframe.parent / aero
    return refs


def finish_plans(study: Study, refs: WorldRefs, cells: list[CellPlan], out_dir: Path,
                 metrics: tuple[str, ...]) -> None:
    """Resolve each cell's world paths and digest its inputs (files must exist now)."""
    h = _Hashes()
    for cp in cells:
        paths: dict[str, str | None] = {}
        for role, value in cp.world.items():
            if value is None:
                paths[role] = None
            elif value == "given":
                paths[role] = str(refs.given[role])
            else:
                paths[role] = str(refs.path(value, out_dir))
        placement = None
        if cp.targets is not None:
            t = cp.targets
            placement = {"seed": t["seed"], "placements": t["placements"],
                         "types": None if t.get("types") is None
                         else str(study.resolve(t["types"])),
                         "list_file": None if t.get("list_file") is None
                         else str(study.resolve(t["list_file"]))}
        cp.paths = paths
        cp.targets = placement
        files = {r: (None if p is None else h(p)) for r, p in paths.items()}
        if placement is not None:
            files.update({f"placement.{k}": h(placement[k]) for k in ("types", "list_file")
                          if placement[k] is not None})
        vehicles = {f"mission:{k}": h(p)
                    for k, p in sorted(_references(cp.doc, cp.mission_path).items())}
        files.update(vehicles)
        cp.vehicles_digest = D.digest(vehicles)
        cp.digest = D.digest({
            "producer": PRODUCER, "mission": cp.doc, "files": files,
            "placement": None if placement is None else {"seed": placement["seed"],
                                                         "placements": placement["placements"]},
            "ambient_wind": study.ambient_wind, "duration_s": study.duration_s,
            "metrics": list(metrics)})


def run_name(cell: int, replicate: int) -> str:
    return f"c{cell:03d}-r{replicate:04d}"


def run_key(cp: CellPlan, seed: int) -> str:
    return D.digest({"cell": cp.digest, "seed": seed})[:32]


def make_task(study: Study, cp: CellPlan, replicate: int, seed: int, key: str,
              metrics: tuple[str, ...], out_dir: Path, keep: bool,
              keep_failures: bool) -> dict[str, Any]:
    name = run_name(cp.cell.index, replicate)
    placement = None
    if cp.targets is not None:
        placement = dict(cp.targets)
        if placement["seed"] == "run":
            placement["seed"] = seed
    return {
        "key": key, "name": name, "cell": cp.cell.index, "replicate": replicate, "seed": seed,
        "mission_doc": cp.doc, "mission_path": str(cp.mission_path),
        "city": cp.resolved["city"], "roads": cp.resolved["roads"],
        "targets": cp.resolved["targets"], "wind": cp.resolved.get("wind"), "placement": placement,
        "ambient_wind": study.ambient_wind, "duration_s": study.duration_s,
        "metrics": list(metrics),
        "keep": str(out_dir / KEPT / name) if keep else None,
        "keep_failure": str(out_dir / KEPT / name) if keep_failures else None,
        "keep_mission": str(out_dir / MISSIONS / f"cell-{cp.cell.index:03d}.toml"),
        "vehicles_digest": cp.vehicles_digest,
    }


def parse_keep(spec: str | None, study: Study):
    """``--keep-runs``: "all", or "CELL:REPLICATE" items ("3:0,3:1", "3:*"); None: none."""
    if spec is None:
        return lambda c, r: False
    if spec.strip() == "all":
        return lambda c, r: True
    chosen: set[tuple[int, int | None]] = set()
    for item in spec.split(","):
        c, sep, r = item.strip().partition(":")
        try:
            chosen.add((int(c), None if r in ("*", "") else int(r)))
        except ValueError:
            raise InputError(f"--keep-runs: {item!r} is not CELL:REPLICATE (numbers, or "
                             "CELL:* for every replicate of a cell), nor 'all'",
                             study.path) from None
    return lambda c, r: (c, r) in chosen or (c, None) in chosen


# --- the replay files --------------------------------------------------------------------------


def _cell_mission_text(cp: CellPlan, folder: Path) -> str:
    """The cell's mission as a file in ``folder``: vehicle files made relative to it."""
    from counter_cli.study import tomlw

    doc = P.set_paths(cp.doc, {})
    for v in doc.get("vehicle", []):
        for key in ("airframe", "sensor"):
            if isinstance(v.get(key), str):
                src = Path(v[key])
                src = src if src.is_absolute() else cp.mission_path.parent / src
                v[key] = Path(os.path.relpath(src.resolve(), folder.resolve())).as_posix()
    return tomlw.dumps(doc)


def _replay(study: Study, cp: CellPlan, seed: int, out_dir: Path, targets: str | None) -> str:
    """The command that replays a run, from the study folder."""
    def rel(p: str) -> str:
        return Path(os.path.relpath(Path(p).resolve(), out_dir.resolve())).as_posix()

    args = ["counter mission run", f"{MISSIONS}/cell-{cp.cell.index:03d}.toml",
            "--city", rel(cp.resolved["city"]), "--roads", rel(cp.resolved["roads"]),
            "--targets", rel(targets or cp.resolved["targets"])]
    if cp.resolved.get("wind") is not None:
        args += ["--wind", rel(cp.resolved["wind"])]
    elif not study.ambient_wind:
        args.append("--still-air")
    if study.duration_s is not None:
        args += ["--duration", f"{study.duration_s:g}"]
    args += ["--seed", str(seed), "-o", "replay"]
    return " ".join(args)


# --- progress ----------------------------------------------------------------------------------


class _Bar:
    """The rich bar over runs (done/total, runs/s, elapsed, ETA); nothing when disabled."""

    def __init__(self, total: int, done: int) -> None:
        from counter_cli import progress

        self.progress = None
        if not progress.enabled() or total == 0:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TaskProgressColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.progress = Progress(
            TextColumn("study"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
            TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"),
            TimeRemainingColumn(), console=progress.stderr_console, transient=True)
        self.progress.start()
        self.task = self.progress.add_task("runs", total=total, completed=done, rate="")
        self.t0 = time.monotonic()
        self.ran = 0

    def advance(self, failed: bool) -> None:
        if self.progress is None:
            return
        self.ran += 1
        rate = self.ran / max(time.monotonic() - self.t0, 1e-9)
        self.progress.update(self.task, advance=1, rate=f"{rate:.2f} runs/s")

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


# --- the stage ---------------------------------------------------------------------------------


def run_study(*, study: Path, output: Path, mission: Path | None = None,
              city: Path | None = None, roads: Path | None = None,
              targets: Path | None = None, wind: Path | None = None,
              executor: str = "local", workers: int | None = None,
              scheduler: str | None = None, keep_runs: str | None = None,
              keep_failures: bool = False, retry_failed: bool = False) -> dict[str, Any]:
    """Run a study into the folder ``output`` (resuming whatever is already recorded there).

    Args:
        study: the study file (``counter.study`` TOML).
        output: the study folder: runs.parquet, cells.csv, summary.json, figures/, runs/
            (one record per run), missions/ (each cell's mission), world/ (the world's
            pipeline stages), kept/ (kept run folders).
        mission, city, roads, targets, wind: world files given by an enclosing pipeline
            stage, in place of the study's ``[world]`` values.
        executor: "local" (a process pool) or "dask".
        workers: processes (default: one per core; with a named scheduler, its workers).
        scheduler: a Dask scheduler address ("tcp://HOST:PORT"); none: a LocalCluster.
        keep_runs: runs whose full folders (with recordings) to keep in kept/: "all" or
            "CELL:REPLICATE,..." ("CELL:*" for every replicate of a cell).
        keep_failures: keep the folders of failed runs too.
        retry_failed: fly again the runs recorded as failed (they are kept otherwise).

    Returns:
        ``{"output", "runs", "ok", "failed", "flown", "reused", "cells"}``.
    """
    from counter_cli.study.executors import make_executor

    st = load_study(study)
    out = Path(output)
    given = {r: Path(p) for r, p in (("mission", mission), ("city", city), ("roads", roads),
                                     ("targets", targets), ("wind", wind)) if p is not None}
    refs = _world_refs(st, given)
    cells = plan_cells(st, refs)
    keep = parse_keep(keep_runs, st)
    metrics = st.metrics or M.ALL
    runner = make_executor(executor, workers, scheduler, str(st.path))
    if executor == "dask" and scheduler is not None:
        runner.connect()  # an absent scheduler is bad input: found before anything is written
    try:
        values = [v for cp in cells for v in cp.world.values() if v not in (None, "given")]
        _make_world(refs, values, out)
        finish_plans(st, refs, cells, out, metrics)
        return _fly(st, cells, out, runner, metrics, keep, keep_failures, retry_failed)
    finally:
        runner.close()


def _fly(st: Study, cells: list[CellPlan], out: Path, runner, metrics, keep, keep_failures,
         retry_failed) -> dict[str, Any]:
    runs_dir = out / R.FOLDER
    runs_dir.mkdir(parents=True, exist_ok=True)
    missions_dir = out / MISSIONS
    missions_dir.mkdir(exist_ok=True)
    for cp in cells:
        path = missions_dir / f"cell-{cp.cell.index:03d}.toml"
        text = _cell_mission_text(cp, missions_dir)
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            write_bytes_atomic(path, text.encode("utf-8"))
    for p in missions_dir.glob("cell-*.toml"):
        if p.stem not in {f"cell-{cp.cell.index:03d}" for cp in cells}:
            os.unlink(p)

    # The plan: (cell plan, replicate, seed, key); a record is reused when its key is planned.
    present = R.finished_keys(runs_dir)
    plan: list[tuple[CellPlan, int, int, str]] = []
    todo: list[int] = []
    for cp in cells:
        for r in range(st.replicates):
            seed = D.run_seed(st, cp.cell, r)
            key = run_key(cp, seed)
            k = len(plan)
            plan.append((cp, r, seed, key))
            again = key not in present
            if not again:
                rec = R.read_record(R.record_path(runs_dir, key))
                again = rec is None or (retry_failed and rec["status"] == "failed")
                if rec is not None and not again and keep(cp.cell.index, r) \
                        and rec["status"] == "ok":
                    again = not (out / KEPT / run_name(cp.cell.index, r)).is_dir()
            if again:
                todo.append(k)

    def tasks():
        for k in todo:
            cp, r, seed, key = plan[k]
            yield make_task(st, cp, r, seed, key, metrics, out, keep(cp.cell.index, r),
                            keep_failures)

    bar = _Bar(len(plan), len(plan) - len(todo))
    flown = 0
    try:
        for record in runner.run(tasks()):
            R.write_record(runs_dir, record)
            flown += 1
            bar.advance(record["status"] != "ok")
    finally:
        bar.close()
    R.prune(runs_dir, {key for *_, key in plan})
    return write_results(st, cells, plan, out, metrics, flown)


def _header(st: Study, out_file: Path, cells: list[CellPlan], metrics) -> dict[str, Any]:
    inputs: dict[str, Any] = {"study": st.path}
    first = cells[0]
    inputs["mission"] = first.mission_path
    for role, p in first.resolved.items():
        if p is not None:
            inputs[role] = p
    params = {"name": st.name, "seed": st.seed, "seeding": st.seeding,
              "replicates": st.replicates, "duration_s": st.duration_s,
              "ambient_wind": st.ambient_wind, "design": st.design,
              "set": st.settings, "factors": {f.path: list(f.levels) for f in st.factors},
              "metrics": list(metrics)}
    return make_header(SUMMARY_FORMAT, SCHEMA_VERSION, out_file, inputs, params)


def write_results(st: Study, cells: list[CellPlan], plan, out: Path, metrics,
                  flown: int) -> dict[str, Any]:
    """runs.parquet, cells.csv, summary.json and figures/ from the records of ``plan``."""
    from counter_cli.study import figures as F

    runs_dir = out / R.FOLDER
    factors = [f.path for f in st.factors]
    columns = T.RunColumns(factors, [m for m in M.SCALARS if m in metrics])
    failures = []
    for cp, r, seed, key in plan:  # one record at a time: only the columns are kept
        rec = R.read_record(R.record_path(runs_dir, key))
        if rec is None:
            raise InputError(f"run {run_name(cp.cell.index, r)} has no record (was the study "
                             "interrupted? run it again to finish it)", runs_dir)
        columns.add(cp.cell.index, cp.cell.levels, r, seed, rec["status"], rec["error"],
                    rec["metrics"])
        if rec["status"] != "ok":
            failures.append((cp, r, seed, rec["error"]))
    names = columns.metric_names
    base = _header(st, out / SUMMARY, cells, metrics)

    def header(fmt: str, name: str) -> dict[str, Any]:
        return {**base, "format": fmt, "inputs": _header(st, out / name, cells, metrics)["inputs"]}

    table = columns.table(header(T.RUNS_FORMAT, T.RUNS))
    del columns
    changed = T.write_runs(out / T.RUNS, table)
    cell_stats = T.cell_rows(table, factors)
    T.write_cells(out / T.CELLS, T.cells_csv(cell_stats, factors,
                                             header(T.CELLS_FORMAT, T.CELLS)))
    levels = {f.path: list(f.levels) for f in st.factors}
    figures = out / F.FOLDER
    drawn = {p.name for p in figures.glob("*.png")} if figures.is_dir() else set()
    if changed or drawn != set(F.figure_names(factors, F.plotted(table, factors))):
        F.draw(table, factors, levels, figures, header("counter.study_figure", "figures/x"))
    failed = []
    for cp, r, seed, error in failures:
        targets = None
        if cp.targets is not None:
            from counter_cli.study.worker import write_placed_targets

            tpath = out / "failed" / f"{run_name(cp.cell.index, r)}.targets.geojson"
            task = make_task(st, cp, r, seed, "", metrics, out, False, False)
            try:
                write_placed_targets(task, tpath)
                targets = str(tpath)
            except CounterError:
                targets = None  # the placement itself failed: the error says so
        failed.append({"cell": cp.cell.index, "replicate": r, "seed": seed, "error": error,
                       "replay": _replay(st, cp, seed, out, targets)})
    summary = {**base, "study": st.name, "runs": len(plan), "ok": len(plan) - len(failed),
               "failed": len(failed), "cells": len(cells), "factors": factors,
               "metrics": names, "failed_runs": failed}
    write_json_atomic(out / SUMMARY, summary)
    return {"output": str(out), "runs": len(plan), "ok": len(plan) - len(failed),
            "failed": len(failed), "flown": flown, "reused": len(plan) - flown,
            "cells": len(cells)}


def plot_study(*, study_dir: Path) -> list[Path]:
    """Redraw ``study_dir/figures`` from its runs.parquet (``counter study plot``)."""
    import json

    from counter_cli.study import figures as F

    d = Path(study_dir)
    table = T.read_runs(d / T.RUNS)
    header = json.loads(table.schema.metadata[T.HEADER_KEY])
    factors = list(header["params"]["factors"])
    levels = {f: list(v) for f, v in header["params"]["factors"].items()}
    return F.draw(table, factors, levels, d / F.FOLDER,
                  {**header, "format": "counter.study_figure"})


def study_references(inputs: dict[str, Path]) -> dict[str, Path]:
    """The files a ``study run`` stage reads through its study file (for staleness): the
    mission and the plain world files it names, the vehicle files, the world's pipeline."""
    st = load_study(inputs["study"])
    refs: dict[str, Path] = {}
    for role, value in st.world.items():
        if role not in inputs and not value.startswith("@"):
            refs[f"study:{role}"] = st.resolve(value)
    for f in st.factors:
        if f.namespace == "world":
            for k, v in enumerate(f.levels):
                if not v.startswith("@"):
                    refs[f"study:{f.path}.{k + 1}"] = st.resolve(v)
    if st.pipeline is not None:
        refs["study:pipeline"] = st.resolve(st.pipeline)
    mission = inputs.get("mission") or st.resolve(st.world["mission"])
    try:
        for ref, p in _references(load_toml(mission), Path(mission)).items():
            refs[f"study:{ref}"] = p
    except (CounterError, OSError):
        pass
    return refs
