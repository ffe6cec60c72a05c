"""Pipelines: TOML files listing stages, run make/DVC-style so only stale stages run.

A pipeline file (``schema_version = 1``)::

    name = "demo"
    root = ".."                      # where plain input paths resolve, relative to this file

    [[stage]]
    name = "city"
    command = "city import"          # a command from counter_cli.stages.COMMANDS
    inputs = { source = "assets/city/city.obj" }
    params = { units = "m" }
    outputs = { output = "city.glb" }   # relative to the run's output folder

    [[stage]]
    name = "roads"
    command = "roads group"
    inputs = { city = "@city.output" }  # another stage's output: a dependency edge

Variables make one pipeline file serve many inputs: a top-level ``[vars]`` table gives each
variable a default, ``${name}`` in any input, param or output string is replaced by its value,
and ``counter run PIPELINE --set name=value`` overrides a default (the value is read as a
TOML value when it is one, ``3`` or ``[1, 2]``, else taken as a string). A string that is
exactly ``${name}`` takes the value with its type; an input or param whose value ends up
``""`` or ``[]`` is left out, so a variable can switch an optional input or param off. An
input may also be a list of path strings (several files for one role).

A stage is up to date when its lock entry (``counter.lock.json`` in the output folder) records
the same command, the same sha256 of every input, the same params, the same producer version,
and every output still exists with the recorded sha256. Inputs and outputs may be folders (a
run folder, an OpenFOAM case): they are hashed file by file (``artifacts.sha256_tree``).
Stages run in dependency order; after an upstream stage reruns, a downstream stage reruns
only if the upstream output's bytes changed. A failed stage stops the chain; outputs of
stages that already finished are kept, and the lock is written after every successful stage.
"""

from __future__ import annotations

import graphlib
import json
import os
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import counter_cli
from counter_cli import outputs as output_paths
from counter_cli.artifacts import (
    load_json,
    load_toml,
    sha256_path,
    toml_or_text,
    write_json_atomic,
)
from counter_cli.errors import CounterError, InputError, ParameterError, PipelineError
from counter_cli.stages import COMMANDS, StageCommand

SCHEMA_VERSION = 1
LOCK_NAME = "counter.lock.json"
LOCK_FORMAT = "counter.lock"
_TOP_KEYS = {"schema_version", "name", "description", "root", "stage", "vars"}
_STAGE_KEYS = {"name", "command", "inputs", "params", "outputs", "description"}


@dataclass(frozen=True)
class InputRef:
    """One stage input: a file under the pipeline root, or another stage's output."""

    role: str
    path: str | None = None  # plain path, relative to the pipeline root
    stage: str | None = None  # "@stage.output_role" reference
    output_role: str | None = None
    paths: tuple[str, ...] | None = None  # several plain paths for one role


@dataclass(frozen=True)
class Stage:
    name: str
    command: StageCommand
    inputs: tuple[InputRef, ...]
    params: dict[str, Any]
    outputs: dict[str, str]

    def upstream(self) -> set[str]:
        return {i.stage for i in self.inputs if i.stage is not None}


@dataclass(frozen=True)
class Pipeline:
    path: Path
    name: str
    root: Path
    stages: dict[str, Stage]
    order: tuple[str, ...]


@dataclass
class StageReport:
    name: str
    command: str
    status: str  # "ran", "up to date", "failed", "would run", "skipped"
    reason: str = ""
    seconds: float = 0.0
    summary: dict[str, Any] = field(default_factory=dict)


def _check_relative(value: str, what: str, path: Path) -> str:
    p = PurePosixPath(value)
    if p.is_absolute() or ".." in p.parts or not value:
        raise PipelineError(f"{what} must be a relative path inside the output folder", path)
    return p.as_posix()


_VAR = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """``["name=value", ...]`` (``--set``) -> {name: value}; TOML values typed, else strings."""
    out: dict[str, Any] = {}
    for item in items or []:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name):
            raise ParameterError(f"--set: '{item}' is not name=value")
        out[name] = toml_or_text(text)
    return out


def _substitute(value: Any, variables: Mapping[str, Any], p: Path, where: str) -> Any:
    """``value`` with every ``${name}`` replaced (recursively through lists and tables)."""
    if isinstance(value, str):
        whole = _VAR.fullmatch(value)
        names = [m.group(1) for m in _VAR.finditer(value)]
        for name in names:
            if name not in variables:
                known = ", ".join(sorted(variables)) or "none"
                raise PipelineError(f"{where}: unknown variable '${{{name}}}' (vars: {known})", p)
        if whole:
            return variables[whole.group(1)]
        return _VAR.sub(lambda m: str(variables[m.group(1)]), value)
    if isinstance(value, list):
        return [_substitute(v, variables, p, where) for v in value]
    if isinstance(value, dict):
        return {k: _substitute(v, variables, p, where) for k, v in value.items()}
    return value


def _drop_empty(table: Any) -> Any:
    if not isinstance(table, dict):
        return table
    return {k: v for k, v in table.items() if v != "" and v != []}


def load_pipeline(
    path: str | os.PathLike[str], variables: Mapping[str, Any] | None = None
) -> Pipeline:
    """Parse and validate a pipeline file; every problem is a PipelineError naming the file.

    ``variables`` override the file's ``[vars]`` defaults (``--set``); each must be declared.
    """
    p = Path(path)
    doc = load_toml(p)
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION:
        raise PipelineError(
            f"expected counter.pipeline version {SCHEMA_VERSION}, found version {version}", p
        )
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise PipelineError(f"unknown key(s) {', '.join(sorted(unknown))}", p)
    defaults = doc.get("vars", {})
    if not isinstance(defaults, dict):
        raise PipelineError("vars must be a table", p)
    for var in variables or {}:
        if var not in defaults:
            known = ", ".join(sorted(defaults)) or "none"
            raise PipelineError(f"--set: no variable '{var}' in [vars] (vars: {known})", p)
    values = {**defaults, **dict(variables or {})}
    raw_stages = doc.get("stage", [])
    if not isinstance(raw_stages, list) or not raw_stages:
        raise PipelineError("no [[stage]] tables", p)
    root = (p.parent / doc.get("root", ".")).resolve()

    stages: dict[str, Stage] = {}
    produced: dict[str, str] = {}
    for i, raw in enumerate(raw_stages, start=1):
        where = f"stage {i}"
        if not isinstance(raw, dict):
            raise PipelineError(f"{where} is not a table", p)
        name = raw.get("name")
        if not isinstance(name, str) or not name:
            raise PipelineError(f"{where} has no name", p)
        where = f"stage '{name}'"
        if name in stages:
            raise PipelineError(f"duplicate stage name '{name}'", p)
        bad = set(raw) - _STAGE_KEYS
        if bad:
            raise PipelineError(f"{where}: unknown key(s) {', '.join(sorted(bad))}", p)
        cmd_name = raw.get("command")
        command = COMMANDS.get(cmd_name) if isinstance(cmd_name, str) else None
        if command is None:
            known = ", ".join(sorted(COMMANDS))
            raise PipelineError(f"{where}: unknown command '{cmd_name}' (known: {known})", p)
        inputs_raw = _drop_empty(_substitute(raw.get("inputs", {}), values, p, where))
        params = _drop_empty(_substitute(raw.get("params", {}), values, p, where))
        outputs_raw = _substitute(raw.get("outputs", {}), values, p, where)
        for label, table in (("inputs", inputs_raw), ("params", params), ("outputs", outputs_raw)):
            if not isinstance(table, dict):
                raise PipelineError(f"{where}: {label} must be a table", p)

        allowed_inputs = set(command.inputs) | set(command.optional_inputs)
        extra = set(inputs_raw) - allowed_inputs
        if extra:
            raise PipelineError(
                f"{where}: '{cmd_name}' takes no input(s) {', '.join(sorted(extra))} "
                f"(inputs: {', '.join(sorted(allowed_inputs))})",
                p,
            )
        missing = set(command.inputs) - set(inputs_raw)
        if missing:
            raise PipelineError(f"{where}: missing input(s) {', '.join(sorted(missing))}", p)
        if set(outputs_raw) != set(command.outputs):
            raise PipelineError(
                f"{where}: outputs must be exactly {', '.join(command.outputs)}", p
            )
        known_params = command.param_names()
        extra = set(params) - known_params
        if extra:
            raise PipelineError(
                f"{where}: '{cmd_name}' has no param(s) {', '.join(sorted(extra))} "
                f"(params: {', '.join(sorted(known_params))})",
                p,
            )

        refs = []
        for role, value in inputs_raw.items():
            if isinstance(value, list) and value and all(
                isinstance(v, str) and not v.startswith("@") for v in value
            ):
                refs.append(InputRef(role, paths=tuple(value)))
                continue
            if not isinstance(value, str):
                raise PipelineError(
                    f"{where}: input '{role}' must be a path string (or a list of them)", p
                )
            if value.startswith("@"):
                stage_name, _, out_role = value[1:].partition(".")
                refs.append(InputRef(role, stage=stage_name, output_role=out_role or "output"))
            else:
                refs.append(InputRef(role, path=value))
        outputs = {}
        for role, value in outputs_raw.items():
            if not isinstance(value, str):
                raise PipelineError(f"{where}: output '{role}' must be a path string", p)
            rel = _check_relative(value, f"{where}: output '{role}'", p)
            if rel in produced:
                raise PipelineError(
                    f"{where}: output '{rel}' is also written by stage '{produced[rel]}'", p
                )
            produced[rel] = name
            outputs[role] = rel
        stages[name] = Stage(name, command, tuple(refs), dict(params), outputs)

    graph: dict[str, set[str]] = {}
    for st in stages.values():
        for ref in st.inputs:
            if ref.stage is None:
                continue
            if ref.stage not in stages:
                raise PipelineError(
                    f"stage '{st.name}': input '{ref.role}' refers to unknown stage "
                    f"'{ref.stage}'",
                    p,
                )
            if ref.output_role not in stages[ref.stage].outputs:
                raise PipelineError(
                    f"stage '{st.name}': stage '{ref.stage}' has no output '{ref.output_role}'",
                    p,
                )
        graph[st.name] = st.upstream()
    try:
        # static_order is deterministic for a given insertion order: file order breaks ties.
        order = tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        cycle = " -> ".join(exc.args[1])
        raise PipelineError(f"stages form a cycle: {cycle}", p) from exc
    return Pipeline(p, str(doc.get("name", p.stem)), root, stages, order)


# --- the lock file ----------------------------------------------------------------------------


def _read_lock(out_dir: Path) -> dict[str, Any]:
    path = out_dir / LOCK_NAME
    if not path.exists():
        return {}
    doc = load_json(path)
    if not isinstance(doc, dict) or doc.get("format") != LOCK_FORMAT:
        raise InputError(f"not a counter lock file (expected format {LOCK_FORMAT})", path)
    return dict(doc.get("stages", {}))


def _write_lock(out_dir: Path, pipeline: Pipeline, stages: Mapping[str, Any]) -> None:
    ordered = {n: stages[n] for n in pipeline.order if n in stages}
    doc = {"format": LOCK_FORMAT, "schema_version": 1, "pipeline": pipeline.name,
           "stages": ordered}
    write_json_atomic(out_dir / LOCK_NAME, doc)


def _params_key(params: Mapping[str, Any]) -> str:
    return json.dumps(params, sort_keys=True, separators=(",", ":"))


# --- running ----------------------------------------------------------------------------------


class _Runner:
    def __init__(self, pipeline: Pipeline, out_dir: Path) -> None:
        self.pipeline = pipeline
        self.out_dir = out_dir

    def input_path(self, stage: Stage, ref: InputRef) -> Any:
        """The input's Path (a list of Paths for a list input)."""
        if ref.paths is not None:
            return [self.pipeline.root / q for q in ref.paths]
        if ref.stage is not None and ref.output_role is not None:  # set together
            return self.out_dir / self.pipeline.stages[ref.stage].outputs[ref.output_role]
        return self.pipeline.root / ref.path  # type: ignore[operator]

    def output_paths(self, stage: Stage) -> dict[str, Path]:
        return {role: self.out_dir / rel for role, rel in stage.outputs.items()}

    def fingerprint(self, stage: Stage) -> dict[str, Any]:
        """What the lock records about a stage's inputs (raises if an input is missing)."""
        inputs = {}
        for ref in stage.inputs:
            found = self.input_path(stage, ref)
            for path in found if isinstance(found, list) else [found]:
                if not path.exists():
                    hint = f"; run stage '{ref.stage}' first" if ref.stage else ""
                    raise PipelineError(
                        f"stage '{stage.name}': input '{ref.role}' not found: {path}{hint}",
                        self.pipeline.path,
                    )
            if isinstance(found, list):
                inputs[ref.role] = ",".join(sha256_path(q) for q in found)
            else:
                inputs[ref.role] = sha256_path(found)
        # Files read through the inputs (a mission's airframes, aero tables, sensors) count as
        # inputs too, keyed "role:label". One that cannot be read or found makes the stage
        # stale, and running it reports the problem in the stage's own words.
        paths = {ref.role: self.input_path(stage, ref) for ref in stage.inputs}
        try:
            refs = stage.command.referenced(paths)
        except CounterError as exc:
            inputs["references"] = f"unreadable: {exc}"
        else:
            for label, path in sorted(refs.items()):
                inputs[label] = sha256_path(path) if Path(path).exists() else "missing"
        return {
            "command": stage.command.name,
            "producer": counter_cli.PRODUCER,
            "inputs": inputs,
            "params": _params_key(stage.params),
        }

    def stale_reason(self, stage: Stage, entry: Mapping[str, Any] | None) -> str | None:
        """Why ``stage`` must run, or None when it is up to date."""
        if not entry:
            return "never run here"
        now = self.fingerprint(stage)
        if entry.get("command") != now["command"]:
            return "command changed"
        if entry.get("producer") != now["producer"]:
            return f"producer changed ({entry.get('producer')} -> {now['producer']})"
        old_inputs = entry.get("inputs", {})
        for role, digest in now["inputs"].items():
            if old_inputs.get(role) != digest:
                return f"input '{role}' changed"
        if set(old_inputs) != set(now["inputs"]):
            return "inputs changed"
        if entry.get("params") != now["params"]:
            return "params changed"
        recorded = entry.get("outputs", {})
        for role, path in self.output_paths(stage).items():
            if not path.exists():
                return f"output '{stage.outputs[role]}' missing"
            if recorded.get(role) != sha256_path(path):
                return f"output '{stage.outputs[role]}' modified"
        return None

    def run_stage(self, stage: Stage) -> dict[str, Any]:
        kwargs: dict[str, Any] = {r.role: self.input_path(stage, r) for r in stage.inputs}
        kwargs.update(self.output_paths(stage))
        kwargs.update(stage.params)
        result = stage.command.load()(**kwargs)
        return dict(result or {})


def run_pipeline(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    force: bool = False,
    dry_run: bool = False,
    only: str | None = None,
    on_stage: Callable[[StageReport], None] | None = None,
    variables: Mapping[str, Any] | None = None,
) -> list[StageReport]:
    """Run the stale stages of a pipeline into ``out_dir``; returns one report per stage.

    ``variables`` override the pipeline's ``[vars]`` (``--set name=value``).

    On a failed stage the exception propagates after the reports so far have been passed to
    ``on_stage`` and the lock has been saved; it carries the reports as ``exc.reports``.
    """
    pipeline = load_pipeline(path, variables)
    if only is not None and only not in pipeline.stages:
        raise PipelineError(
            f"--only: no stage '{only}' (stages: {', '.join(pipeline.order)})", pipeline.path
        )
    out = Path(out_dir)
    if not dry_run:
        output_paths.claim_folder(out)
    lock = _read_lock(out)
    runner = _Runner(pipeline, out)
    reports: list[StageReport] = []
    pending: set[str] = set()  # stages that would run in a dry run

    def emit(report: StageReport) -> None:
        reports.append(report)
        if on_stage is not None:
            on_stage(report)

    for name in pipeline.order:
        stage = pipeline.stages[name]
        cmd = stage.command.name
        if only is not None and name != only:
            continue
        if dry_run and stage.upstream() & pending:
            upstream = sorted(stage.upstream() & pending)
            emit(StageReport(name, cmd, "would run", f"after upstream '{upstream[0]}' runs"))
            pending.add(name)
            continue
        reason = "forced" if force else runner.stale_reason(stage, lock.get(name))
        if reason is None:
            emit(StageReport(name, cmd, "up to date", summary=lock[name].get("summary", {})))
            continue
        if dry_run:
            emit(StageReport(name, cmd, "would run", reason))
            pending.add(name)
            continue
        fingerprint = runner.fingerprint(stage)
        started = time.perf_counter()
        try:
            summary = runner.run_stage(stage)
        except CounterError as exc:
            emit(StageReport(name, cmd, "failed", str(exc), time.perf_counter() - started))
            exc.reports = reports  # type: ignore[attr-defined]
            raise PipelineError(f"stage '{name}' failed: {exc}", pipeline.path) from exc
        except Exception as exc:
            emit(StageReport(name, cmd, "failed", f"internal error: {exc}",
                             time.perf_counter() - started))
            exc.reports = reports  # type: ignore[attr-defined]
            raise
        seconds = time.perf_counter() - started
        outputs = {}
        for role, out_path in runner.output_paths(stage).items():
            if not out_path.exists():
                raise PipelineError(
                    f"stage '{name}' finished without writing its output '{out_path}'",
                    pipeline.path,
                )
            outputs[role] = sha256_path(out_path)
        lock[name] = {**fingerprint, "outputs": outputs, "summary": summary}
        _write_lock(out, pipeline, lock)
        emit(StageReport(name, cmd, "ran", reason, seconds, summary))
    return reports
