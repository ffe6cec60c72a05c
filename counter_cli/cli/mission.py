"""``counter mission``: fly a mission and write its run folder."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from counter_cli.cli import common

app = typer.Typer(
    help="Fly a SUAV/MAV mission (assets/missions/*.toml) over a prepared city and write the "
         "run folder (trajectories, events, messages, summary).\n\n"
         "Example: counter mission run assets/missions/counter.toml --city out/city.glb "
         "--roads out/roads.geojson --wind assets/wind/wind.nc --targets out/targets.geojson "
         "--seed 1 --duration 120 -o out/run",
    no_args_is_help=True,
    rich_markup_mode="rich",
)


@app.callback()
def _group() -> None:
    """Keep ``mission`` a command group even with one command (``counter mission run``)."""


@app.command(
    "run",
    help=(
        "Fly MISSION (a counter.mission TOML) over CITY with ROADS, TARGETS and an optional "
        "WIND grid (without one, the mission's \\[wind] profile alone), and write the run folder "
        "RUN_DIR: trajectories.nc, events.jsonl, messages.jsonl, "
        "summary.json (and recording.rrd when rendering is available). The same --seed gives "
        "byte-identical files. A mission's \\[wind] turbulence adds Dryden gusts (seeded "
        "per vehicle from --seed). The summary gives each vehicle's minimum airspeed over "
        "stall and maximum bank (its envelope).\n\n"
        "Example: counter mission run assets/missions/counter.toml --city out/city.glb "
        "--roads out/roads.geojson --wind assets/wind/wind.nc --targets out/targets.geojson "
        "--seed 1 --duration 120 -o out/run"
    ),
)
def run(
    mission: Path = typer.Argument(..., metavar="MISSION", help="Mission file (TOML)."),
    city: Path = typer.Option(..., "--city", help="City file (.glb, counter.city)."),
    roads: Path = typer.Option(..., "--roads", help="Roads file (GeoJSON, counter.roads)."),
    targets: Path = typer.Option(..., "--targets", help="Targets file (GeoJSON)."),
    wind: Path | None = typer.Option(
        None, "--wind", show_default=False,
        help="Wind grid (NetCDF, counter.wind); the mission's \\[wind] profile blows around it. "
             "Default: no grid, the mission's \\[wind] profile alone (still air when the "
             "mission has none). The run's summary line says which.",
    ),
    output: Path = typer.Option(..., "--output", "-o", metavar="RUN_DIR",
                                help="Run folder to write (replaced when the run completes)."),
    seed: int = typer.Option(0, "--seed", min=0, help="The run's seed."),
    duration_s: float | None = typer.Option(None, "--duration", metavar="S",
                                            help="Simulated seconds (default: the mission's)."),
    no_recording: bool = typer.Option(False, "--no-recording",
                                      help="Do not write recording.rrd."),
    still_air: bool = typer.Option(
        False, "--still-air",
        help="Without --wind, fly in still air rather than in the mission's \\[wind] profile "
             "and its turbulence (how a study's cells with ambient_wind = false fly, so such "
             "a run replays)."),
    set_values: list[str] | None = typer.Option(
        None, "--set", metavar="PATH=VALUE",
        help="Set a mission key over the file's, by the dotted path a study's factors use "
             "(repeatable; recorded in the run): --set vehicle.mav.visibility=line-of-sight "
             "(true line of sight in place of the paper's same-road rule), --set "
             "planning.max_looks=6, --set wind.speed_m_s=0. Values are TOML (6, true, [1, 2]) "
             "or else plain text."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    from counter_cli.mission.mission_file import parse_overrides
    from counter_cli.mission.stage import describe_wind, run_mission

    summary = run_mission(mission=mission, city=city, roads=roads, wind=wind, targets=targets,
                          output=output, seed=seed, duration_s=duration_s,
                          recording=not no_recording, still_air=still_air,
                          overrides=set_values)
    if as_json:
        common.print_json(summary)
        return
    table = Table(title=f"mission {summary['mission']}: {summary['identified']} of "
                        f"{summary['targets']} targets identified in {summary['sim_time_s']:g} s",
                  title_justify="left")
    for name in ("target", "state", "time to identify s"):
        table.add_column(name)
    for tid, state in summary["target_states"].items():
        t = summary["time_to_identify_s"][tid]
        table.add_row(tid, state, "-" if t is None else f"{t:.1f}")
    if not common.quiet():
        common.stdout.print(table)
    msg = summary["messages"]
    common.info(f"vehicles used {summary['mavs_used']}, lost {summary['vehicles_lost']}; "
                f"messages sent {msg['sent']}, lost {msg['lost']}, no route {msg['no_route']}; "
                f"{escape(describe_wind(mission, wind, still_air, parse_overrides(set_values)))} "
                f"-> {output}")
    flown = [(vid, e) for vid, e in summary["envelope"].items()
             if e["min_airspeed_over_stall"] is not None]
    if flown:
        common.info("envelope (min airspeed / stall, max bank / limit): " + "; ".join(
            f"{vid} {e['min_airspeed_over_stall']:.2f}, {e['max_bank_deg']:.1f}/"
            f"{e['bank_limit_deg']:g} deg" for vid, e in flown))
    in_grid = [(vid, f) for vid, f in summary.get("wind_grid_fraction", {}).items()
               if f is not None]
    if in_grid:  # (a run with a CFD grid)
        common.info("flight time inside the CFD wind grid: " + ", ".join(
            f"{vid} {100 * f:.0f} %" for vid, f in in_grid))
    th = summary.get("threats")
    if th is not None:  # (a targets file with pop-up targets or threats)
        common.info(f"threats {th['threats']}: {th['vehicles_destroyed']} vehicles destroyed, "
                    f"{th['removed']} removed by attacks; pop-up targets {th['appeared']} of "
                    f"{th['pop_up_targets']} appeared")


@app.command(
    "export-geojson",
    help=(
        "Write the vehicle tracks of RUN_DIR (a run folder) in WGS84 (EPSG:4326) GeoJSON, one "
        "LineString [lon, lat, height m] per vehicle while it flies, a point every --every-s. "
        "The city (found through the run's header, or --city) must be geo-referenced.\n\n"
        "Example: counter run pipelines/real_city.toml --out out/real_city && "
        "counter mission export-geojson out/real_city/run -o out/tracks.geojson"
    ),
)
def export_geojson(
    run_dir: Path = typer.Argument(..., metavar="RUN_DIR", help="Run folder."),
    output: Path = typer.Option(..., "--output", "-o", help="GeoJSON file to write."),
    city: Path = typer.Option(
        None, "--city", help="The city file (default: the one the run names)."
    ),
    every_s: float = typer.Option(1.0, "--every-s", help="Seconds between track points."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    from counter_cli.targets.export import export_run

    summary = export_run(run=run_dir, output=output, city=city, every_s=every_s)
    if as_json:
        common.print_json(summary)
        return
    common.info(f"{output}: {summary['vehicles']} tracks, {summary['points']} points in "
                f"{summary['crs']}")
