"""The ``mission run`` stage: read the world, fly the mission, write the run folder."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from counter_cli.artifacts import make_header
from counter_cli.errors import InputError, ParameterError
from counter_cli.mission import runfiles as rf
from counter_cli.mission.loop import CONSUMERS, MissionLoop
from counter_cli.mission.mission_file import load_mission, parse_overrides
from counter_cli.outputs import writes


@dataclass(frozen=True)
class MissionWorld:
    """The city a mission flies in, read once: the city with its meshes, its line of sight
    (radio links, building crashes, sensing), the road index (the road rule) and the road
    geometries by index."""

    city: Path
    city_model: Any
    road_index: Any
    road_geoms: list
    los: Any = None


def read_world(city: Path, roads: Path) -> MissionWorld:
    """Read the city (with meshes) and its roads, refusing roads grouped from another city."""
    from counter_cli.city.glb import check_same_city, read_city_glb
    from counter_cli.roads.geojson import read_roads
    from counter_cli.roads.lookup import RoadIndex

    city_model, _ = read_city_glb(city, meshes=True)
    road_list, road_header = read_roads(roads)
    check_same_city(road_header, Path(city), Path(roads), made="grouped from")
    from counter_cli.sensors.los import LineOfSight

    geoms = [r.geometry for r in road_list]
    index = RoadIndex(geoms, [r.id for r in road_list]) if road_list else None
    return MissionWorld(Path(city), city_model, index, geoms, LineOfSight(city_model))


def read_mission_targets(targets: Path, world: MissionWorld):
    """The targets file's target set, refusing one placed in another city or outside it."""
    from counter_cli.city.glb import check_same_city
    from counter_cli.targets.targetfile import read_targets

    tset, theader = read_targets(targets)
    check_same_city(theader, world.city, Path(targets), made="placed in")
    check_targets_inside(tset, world, targets)
    return tset


def check_targets_inside(tset, world: MissionWorld, where: Path) -> None:
    """Refuse a target outside the city's extent (1 m of slack), naming ``where``."""
    x0, y0, x1, y1 = world.city_model.bounds_xy()
    for j in range(len(tset)):
        x, y = tset.pos_enu_m[j]
        if not (x0 - 1 <= x <= x1 + 1 and y0 - 1 <= y <= y1 + 1):
            raise InputError(f"target {tset.ids[j]} at ({x:.1f}, {y:.1f}) is outside the city",
                             where)


def ambient_everywhere(ambient) -> Any:
    """The mission's ``[wind]`` profile as the wind everywhere (a run without a grid): a
    :class:`~counter_cli.wind.field.GridWind` whose grid lies below the ground, so every
    point above it is outside the grid and gets the profile unblended (``blend_m`` 0). Being
    a grid field it keeps the compiled quiet-step core (any other field runs every step in
    Python)."""
    import numpy as np

    from counter_cli.wind.field import GridWind
    from counter_cli.wind.grid import WindGrid

    zeros = np.zeros((2, 2, 2), np.float32)
    buried = WindGrid(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([-2.0, -1.0]),
                      zeros, zeros.copy(), zeros.copy(), np.zeros((2, 2, 2), np.uint8))
    return GridWind(buried, background=ambient.profile, blend_m=0.0)


def wind_field(plan, grid, ambient_wind: bool = False):
    """The run's wind: the CFD ``grid`` (a WindGrid, or None) inside, the mission's ``[wind]``
    profile around it; without a grid still air (None), or with ``ambient_wind`` the profile
    everywhere."""
    if grid is None:
        calm = plan.wind.profile.speed_mps <= 0  # no profile: still air, no field at all
        return ambient_everywhere(plan.wind) if ambient_wind and not calm else None
    from counter_cli.wind.field import GridWind

    return GridWind(grid, background=plan.wind.profile, blend_m=plan.wind.blend_m)


def describe_wind(mission: Path, wind: Path | None, still_air: bool = False,
                  overrides: dict[str, Any] | None = None) -> str:
    """One line on the wind a run of ``mission`` (with ``overrides``, ``--set``) flies in
    (``mission run`` prints it)."""
    if still_air:
        return "wind: still air (--still-air), no --wind grid"
    plan_wind = load_mission(mission, overrides).wind
    p = plan_wind.profile
    turb = plan_wind.turbulence
    gusts = ("" if turb is None else
             f", with Dryden turbulence ({turb.source}: W20 {turb.w20_mps:.3g} m/s, "
             f"sigma_w {turb.sigma_w_mps:.3g} m/s)")
    if p.speed_mps > 0:
        ambient = (f"the mission's [wind] profile ({p.kind}, {p.speed_mps:g} m/s at "
                   f"{p.ref_height_m:g} m from {p.from_deg:g} deg)")
    else:
        ambient = "still air (the mission has no [wind] profile)"
    if wind is not None:
        return f"wind: {wind}, and {ambient} around it{gusts}"
    return f"wind: {ambient}, no --wind grid{gusts}"


def read_team_files(plan) -> dict:
    """Vehicle type -> ``(Vehicle, Sensor)``: the airframe and sensor files ``plan`` names,
    read in the order of its vehicle entries; a vehicle entry's ``visibility`` replaces its
    sensor file's rule."""
    from dataclasses import replace

    from counter_cli.sensors.model import load_sensor
    from counter_cli.vehicles.vehicle_file import load_vehicle

    team = {}
    for v in plan.vehicles:
        sensor = load_sensor(v.sensor)
        if v.visibility is not None:
            sensor = replace(sensor, visibility=v.visibility)
        team[v.type] = (load_vehicle(v.airframe), sensor)
    return team


def build_loop(plan, world: MissionWorld, tset, wind_fn, seed: int,
               duration_s: float | None, trims: dict | None = None, *,
               turbulence: bool = True) -> MissionLoop:
    """The mission loop of ``plan`` in ``world`` with targets ``tset`` (the vehicle and sensor
    files the mission names are read here, at the stage's edge: :func:`read_team_files`).
    ``trims``: a memo of level trims kept across runs of the same vehicle files.
    ``turbulence``: add the mission's ``[wind] turbulence`` when it has one (False: a run in
    still air, ``--still-air``, has none)."""
    loop = MissionLoop(plan, world.city_model, world.road_index, world.road_geoms, None, tset,
                       seed, duration_s, los=world.los, trims=trims,
                       team_files=read_team_files(plan))
    if wind_fn is not None:
        loop.set_wind(wind_fn)
    if turbulence and plan.wind.turbulence is not None:
        from counter_cli.mission.turbulence import attach

        attach(loop, plan.wind.turbulence, seed)
    return loop


def check_run_params(seed: int, duration_s: float | None) -> None:
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"--duration must be a positive number of seconds, got {duration_s}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"--seed must be a non-negative integer, got {seed!r}")


def prepare(mission: Path, city: Path, roads: Path, wind: Path | None, targets: Path,
            seed: int, duration_s: float | None, ambient_wind: bool = False,
            overrides: dict[str, Any] | None = None) -> MissionLoop:
    """Read and check every input and build the loop (nothing is written).

    ``wind`` is the CFD grid, with the mission's [wind] profile around it; without one the
    run is in still air, or with ``ambient_wind`` in the profile alone (what ``run_mission``
    asks for unless told ``still_air``). ``overrides``: mission paths set over the file's
    values (``--set``, :func:`~counter_cli.mission.mission_file.load_mission`).
    """
    check_run_params(seed, duration_s)
    plan = load_mission(mission, overrides)
    world = read_world(city, roads)
    tset = read_mission_targets(targets, world)
    grid = None
    if wind is not None:
        from counter_cli.wind.grid import read_wind

        grid = read_wind(wind)
    # (a run in still air, without a grid or the ambient profile, has no turbulence either)
    return build_loop(plan, world, tset, wind_field(plan, grid, ambient_wind), seed, duration_s,
                      turbulence=ambient_wind or grid is not None)


def write_run(loop: MissionLoop, output: Path, inputs: dict[str, Path], params: dict,
              recording: bool) -> dict[str, Any]:
    """Write the run folder atomically; returns the summary."""
    summary = loop.summary()
    with rf.RunFolder(output) as tmp:
        def header(fmt: str, name: str) -> dict[str, Any]:
            return make_header(fmt, rf.SCHEMA_VERSION, tmp / name, inputs, params)

        rf.write_trajectories(tmp / rf.TRAJECTORIES, loop.log,
                              header(rf.TRAJECTORIES_FORMAT, rf.TRAJECTORIES))
        rf.write_jsonl(tmp / rf.EVENTS, header(rf.EVENTS_FORMAT, rf.EVENTS), loop.events)
        rf.write_jsonl(tmp / rf.MESSAGES, header(rf.MESSAGES_FORMAT, rf.MESSAGES),
                       [m.record() for m in loop.comms.log])
        rf.write_summary(tmp / rf.SUMMARY, header(rf.SUMMARY_FORMAT, rf.SUMMARY), summary)
        if recording:
            try:
                from counter_cli.render.recording import write_recording
            except ImportError:
                write_recording = None
            if write_recording is not None:
                # the loop's city, read with its meshes for line of sight: not read again
                write_recording(tmp, city=inputs["city"], roads=inputs["roads"],
                                targets=inputs["targets"], wind=inputs.get("wind"),
                                city_model=loop.city)
    return summary


@writes(folders=("output",))
def run_mission(*, mission: Path, city: Path, roads: Path, wind: Path | None = None,
                targets: Path, output: Path, seed: int = 0, duration_s: float | None = None,
                recording: bool = True, still_air: bool = False,
                overrides: dict[str, Any] | list[str] | None = None) -> dict[str, Any]:
    """Fly a mission and write its run folder ``output`` (see counter_cli.mission.runfiles).

    Args:
        mission: the mission file (``counter.mission`` TOML).
        city, roads, targets: the world (``counter.city`` .glb, ``counter.roads``,
            ``counter.targets`` GeoJSON placed in that city).
        wind: a ``counter.wind`` grid, with the mission's [wind] profile around it (None:
            the profile alone; still air when the mission has none).
        output: the run folder (replaced atomically when the run is complete).
        seed: the run's seed (each random consumer gets its own generator from it).
        duration_s: simulated seconds (default: the mission's ``timing.duration_s``).
        recording: also write recording.rrd when the render package provides it.
        still_air: without ``wind``, fly in still air rather than in the mission's
            ``[wind]`` profile (``--still-air``; recorded in the run's params).
        overrides: mission keys set over the file's, by the dotted paths of a study's factors:
            ``{"vehicle.mav.visibility": "line-of-sight"}`` (a pipeline's table), or
            ``PATH=VALUE`` items (``--set``); recorded in the run's params as ``set``, so the
            run replays.

    Returns:
        A JSON-ready summary (the run's summary.json plus ``output``).
    """
    mission, city, roads, targets, output = (Path(p) for p in (mission, city, roads, targets,
                                                                output))
    wind = None if wind is None else Path(wind)
    if still_air and wind is not None:
        raise ParameterError("--still-air: a run with a --wind grid is not in still air "
                             "(drop one of them)")
    values = parse_overrides(overrides)
    loop = prepare(mission, city, roads, wind, targets, seed, duration_s,
                   ambient_wind=not still_air, overrides=values)
    loop.run()
    inputs: dict[str, str | os.PathLike[str]] = {"mission": mission, "city": city,
                                                 "roads": roads, "targets": targets}
    inputs.update({f"{v.type}_airframe": v.airframe for v in loop.m.vehicles})
    inputs.update({f"{v.type}_sensor": v.sensor for v in loop.m.vehicles})
    if wind is not None:
        inputs["wind"] = wind
    params = {"seed": seed, "duration_s": loop.duration_s, "rng_consumers": list(CONSUMERS)}
    if still_air:  # (only then: the other runs' params are unchanged)
        params["still_air"] = True
    if values:  # (likewise)
        params["set"] = values
    if loop.threats.any:  # (likewise) the kill draws' stream, beside the consumers
        from counter_cli.mission.threats import THREAT_SPAWN_KEY

        params["threat_spawn_key"] = THREAT_SPAWN_KEY
    summary = write_run(loop, output, inputs, params, recording)
    return {"output": str(output), **summary}
