"""One study run, in a warm worker process: the world is read once per process and kept.

:func:`run_task` takes a task (a plain dict the driver builds, picklable for a process pool
and for Dask) and returns the run's record. The city with its meshes, the road index, the
targets file, the wind grid and the targets stage's placement world are read on a process's
first run that needs them and kept for its later runs; the compiled kernels stay loaded too,
so a run costs only building its loop and flying it.

A task::

    {"key", "name", "cell", "replicate", "seed", "mission_doc", "mission_path", "city",
     "roads", "targets" (a file, or None with "placement"), "wind" (or None), "placement"
     ({"seed", "placements", "types", "list_file"} or None), "ambient_wind", "duration_s",
     "metrics", "keep" (a run folder to write, or None), "keep_failure" (ditto, on failure),
     "keep_mission" (the cell's mission file, the kept run's input), "vehicles_digest" (of
     the vehicle files' bytes: keys the process's memo of level trims)}

A run that raises is a record with ``status = "failed"`` and the error; only an interrupt or
the process's death escapes.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from counter_cli.errors import CounterError
from counter_cli.study import metrics as M

_lock = threading.Lock()  # Dask may run tasks in threads of one process
_cache: dict[tuple, Any] = {}


def _cached(key: tuple, make):
    with _lock:
        if key not in _cache:
            _cache[key] = make()
        return _cache[key]


def _world(city: str, roads: str):
    from counter_cli.mission.stage import read_world

    return _cached(("world", city, roads), lambda: read_world(Path(city), Path(roads)))


def _targets_file(path: str, world):
    from counter_cli.mission.stage import read_mission_targets

    return _cached(("targets", path, str(world.city)),
                   lambda: read_mission_targets(Path(path), world))


def _grid(path: str):
    from counter_cli.wind.grid import read_wind

    return _cached(("wind", path), lambda: read_wind(path))


def _placed(task: dict[str, Any], world):
    """The targets placed for this run by the targets stage's own code (its placement world,
    types and list read once per process)."""
    from counter_cli.mission.stage import check_targets_inside
    from counter_cli.targets.listfile import read_target_list
    from counter_cli.targets.placement import place_all
    from counter_cli.targets.requests import normalize_placements
    from counter_cli.targets.types import load_target_types
    from counter_cli.targets.world import load_world

    pl = task["placement"]
    types = _cached(("types", pl["types"]), lambda: load_target_types(pl["types"]))
    tworld = _cached(("tworld", task["city"], task["roads"]),
                     lambda: load_world(task["city"], task["roads"]))
    listed = ([] if pl["list_file"] is None else
              _cached(("list", pl["list_file"]), lambda: read_target_list(pl["list_file"], types)))
    requests = normalize_placements(pl["placements"], types)
    tset = place_all(tworld, types, requests, listed=listed, list_path=pl["list_file"],
                     seed=pl["seed"])
    check_targets_inside(tset, world, Path(task["city"]))
    return tset


def write_placed_targets(task: dict[str, Any], output: Path) -> None:
    """Write the run's placed targets as the targets stage writes them (for a kept run)."""
    from counter_cli.targets.stage import place_targets

    pl = task["placement"]
    place_targets(city=task["city"], roads=task["roads"], output=output,
                  list_file=pl["list_file"], types=pl["types"], seed=pl["seed"],
                  placements=pl["placements"])


def _keep(loop, task: dict[str, Any], folder: str, recording: bool) -> None:
    from counter_cli.mission.loop import CONSUMERS
    from counter_cli.mission.stage import write_run

    out = Path(folder)
    targets = task["targets"]
    if targets is None:
        targets = out.parent / f"{out.name}.targets.geojson"
        write_placed_targets(task, targets)
    inputs: dict[str, Any] = {"mission": task["keep_mission"], "city": task["city"],
                              "roads": task["roads"], "targets": targets}
    inputs.update({f"{v.type}_airframe": v.airframe for v in loop.m.vehicles})
    inputs.update({f"{v.type}_sensor": v.sensor for v in loop.m.vehicles})
    if task["wind"] is not None:
        inputs["wind"] = task["wind"]
    params = {"seed": task["seed"], "duration_s": loop.duration_s,
              "rng_consumers": list(CONSUMERS)}
    if not task["ambient_wind"] and task["wind"] is None:  # as `mission run --still-air`
        params["still_air"] = True
    if loop.threats.any:  # as `mission run`: the kill draws' stream
        from counter_cli.mission.threats import THREAT_SPAWN_KEY

        params["threat_spawn_key"] = THREAT_SPAWN_KEY
    write_run(loop, out, inputs, params, recording)


def fly(task: dict[str, Any]):
    """Build and fly the task's loop (raises whatever the run raises)."""
    from counter_cli.mission.mission_file import parse_mission
    from counter_cli.mission.stage import build_loop, check_run_params, wind_field

    check_run_params(task["seed"], task["duration_s"])
    plan = parse_mission(task["mission_doc"], task["mission_path"])
    world = _world(task["city"], task["roads"])
    tset = (_placed(task, world) if task["placement"] is not None
            else _targets_file(task["targets"], world))
    grid = None if task["wind"] is None else _grid(task["wind"])
    # Trims depend on the vehicle files: one memo per digest of their bytes (the driver's).
    trims = _cached(("trims", task["vehicles_digest"]), dict)
    loop = build_loop(plan, world, tset, wind_field(plan, grid, task["ambient_wind"]),
                      task["seed"], task["duration_s"], trims,
                      turbulence=task["ambient_wind"] or grid is not None)
    return loop


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Fly one run; its record ``{"key", "cell", "replicate", "seed", "status", "error",
    "metrics"}`` (metrics NaN on failure)."""
    from counter_cli import progress

    progress.set_enabled(False)  # a worker draws no bars; the driver has one over runs
    wanted = tuple(task["metrics"])
    record = {"key": task["key"], "cell": task["cell"], "replicate": task["replicate"],
              "seed": task["seed"]}
    loop = None
    try:
        loop = fly(task)
        loop.run()
        values = M.collect(loop, wanted)
        if task["keep"] is not None:
            _keep(loop, task, task["keep"], recording=True)
    except Exception as exc:  # noqa: BLE001 - a failed run is a result, recorded as such
        error = str(exc) if isinstance(exc, CounterError) else f"{type(exc).__name__}: {exc}"
        if loop is not None and task["keep_failure"] is not None:
            try:
                _keep(loop, task, task["keep_failure"], recording=True)
            except Exception:  # noqa: BLE001 - the partial run may not be writable
                pass
        return {**record, "status": "failed", "error": error,
                "metrics": M.failed_values(wanted)}
    return {**record, "status": "ok", "error": None, "metrics": values}


def init_worker() -> None:
    """A pool worker: leave Ctrl-C to the driver (it stops the pool), draw no bars."""
    import signal

    from counter_cli import progress

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    progress.set_enabled(False)
