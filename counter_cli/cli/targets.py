"""``counter targets``: place targets in the city, list a targets file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from counter_cli.cli import common
from counter_cli.errors import ParameterError

app = typer.Typer(
    help="Place ground targets (MultiUAV2 types) in the city and list targets files.\n\n"
    "Example: counter targets place out/city.glb out/roads.geojson -o out/targets.geojson "
    "--random roads --count 6 --seed 7",
    no_args_is_help=True,
    rich_markup_mode="rich",
)


def _floats(option: str, text: str, n: int, shape: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n or not all(v == v and abs(v) != float("inf") for v in values):
        raise ParameterError(f"{option} {text!r}: expected {shape} (numbers, comma-separated)")
    return values


def _one_or_per(option: str, values: list[Any], n: int) -> list[Any]:
    """An option given once applies to all ``n`` targets; given n times, one each in order."""
    if len(values) == 1:
        return values * n
    if len(values) == n:
        return values
    raise ParameterError(f"{option} was given {len(values)} times for {n} targets: give it "
                         "once (for all) or once per target")


def build_placements(
    *,
    appear_s: float | None = None,
    appear_every_s: float | None = None,
    threat: str | None = None,
    **options: Any,
) -> list[dict[str, Any]]:
    """Turn the command-line options into placement requests (explicit, road, then random);
    ``appear_s`` and ``threat`` (``R,P``: lethal radius m, kill probability per s) apply to
    every request, ``appear_every_s`` to the random one; ``options`` are
    :func:`_place_requests`'s (the position, type and heading options)."""
    out = _place_requests(**options)
    random = options["random"]
    if appear_every_s is not None and random is None:
        raise ParameterError("--appear-every-s needs --random")
    extra: dict[str, Any] = {}
    if appear_s is not None:
        extra["appear_s"] = appear_s
    if threat is not None:
        radius, kill = _floats("--threat", threat, 2, "R,P: lethal radius m, kill probability "
                               "per s")
        extra.update(lethal_radius_m=radius, kill_probability_per_s=kill)
    for req in out:
        req.update(extra)
        if appear_every_s is not None and req["mode"] == random:
            req["appear_every_s"] = appear_every_s
    return out


def _place_requests(
    *,
    at: list[str],
    heading_deg: list[float],
    type_: list[str],
    road: list[str],
    along_m: list[float],
    against: bool,
    random: str | None,
    count: int,
    box: str | None,
    mean: str | None,
    sigma: str | None,
    rho: float,
    heading: str | None,
    heading_sigma_deg: float | None,
) -> list[dict[str, Any]]:
    """:func:`build_placements` without the appearance and threat options."""
    out: list[dict[str, Any]] = []
    single_type = type_[0] if len(type_) == 1 else None
    if at:
        heads = _one_or_per("--heading-deg", heading_deg or [0.0], len(at))
        kinds = _one_or_per("--type", type_ or [None], len(at))
        for a, h, t in zip(at, heads, kinds, strict=True):
            x, y = _floats("--at", a, 2, "X,Y in metres")
            req: dict[str, Any] = {"mode": "explicit", "x": x, "y": y, "heading_deg": h}
            if t is not None:
                req["type"] = t
            out.append(req)
    if road or along_m:
        if len(road) != len(along_m):
            raise ParameterError(f"--road was given {len(road)} times and --along-m "
                                 f"{len(along_m)} times: give one --along-m per --road")
        if len(type_) > 1:
            raise ParameterError("give --type once when combining --at with --road")
        for r, d in zip(road, along_m, strict=True):
            req = {"mode": "road", "road": r, "along_m": d, "against": against}
            if single_type is not None:
                req["type"] = single_type
            out.append(req)
    elif against:
        raise ParameterError("--against needs --road and --along-m")
    if random is not None:
        req = {"mode": random, "count": count}
        if random == "area" and box is not None:
            req["box"] = _floats("--box", box, 4, "XMIN,YMIN,XMAX,YMAX in metres")
        if random == "normal":
            if mean is None or sigma is None:
                raise ParameterError("--random normal needs --mean X,Y and --sigma SX,SY")
            req["mean"] = _floats("--mean", mean, 2, "X,Y in metres")
            req["sigma"] = _floats("--sigma", sigma, 2, "SX,SY in metres")
            req["rho"] = rho
        elif mean is not None or sigma is not None:
            raise ParameterError("--mean and --sigma belong to --random normal")
        if box is not None and random != "area":
            raise ParameterError("--box belongs to --random area")
        if heading is None and heading_deg and not at:
            heading = "fixed"  # a heading given for random targets alone means "fixed"
        if heading is not None:
            req["heading"] = heading
        if heading in ("fixed", "normal"):
            if len(heading_deg) > 1:
                raise ParameterError("give --heading-deg once with --random")
            req["heading_deg"] = heading_deg[0] if heading_deg else 0.0
        if heading_sigma_deg is not None:
            req["heading_sigma_deg"] = heading_sigma_deg
        if len(type_) > 1:
            raise ParameterError("give --type once with --random")
        if single_type is not None:
            req["type"] = single_type
        out.append(req)
    else:
        for name, given in (("--count", count != 1), ("--box", box), ("--mean", mean),
                            ("--sigma", sigma), ("--heading", heading),
                            ("--heading-sigma-deg", heading_sigma_deg)):
            if given:
                raise ParameterError(f"{name} needs --random")
    return out


@app.command(
    "place",
    help=(
        "Place targets in CITY (a counter.city .glb) using ROADS (counter.roads GeoJSON) and "
        "write a targets GeoJSON. Combine any of: explicit points (--at, repeatable), road "
        "positions (--road/--along-m, repeatable), one random distribution (--random), a list "
        "file (--list, TOML or CSV). Targets inside a building or outside the city are "
        "refused; random draws are redrawn. Each random request has its own generator from "
        "--seed.\n\n"
        "Example: counter targets place out/city.glb out/roads.geojson -o out/targets.geojson "
        "--road road-003 --along-m 120 --type tank --random parking --count 3 --seed 7"
    ),
)
def place(
    city: Path = typer.Argument(..., metavar="CITY", help="City file (.glb, counter.city)."),
    roads: Path = typer.Argument(..., metavar="ROADS", help="Roads file (GeoJSON, counter.roads)."),
    output: Path = typer.Option(..., "--output", "-o", help="Targets file to write (GeoJSON)."),
    at: list[str] = typer.Option([], "--at", metavar="X,Y",
                                 help="An explicit target at X,Y metres (repeatable)."),
    heading_deg: list[float] = typer.Option(
        [], "--heading-deg", metavar="H",
        help="Compass heading, degrees: of --at targets (once for all, or once per --at), "
             "or of --random targets with --heading fixed (value; implied when there is no "
             "--at) or normal (mean)."),
    type_: list[str] = typer.Option(
        [], "--type", metavar="T",
        help="Target type name or number (once for all, or once per --at); "
             "'random' for --random. Default: the first type."),
    road: list[str] = typer.Option([], "--road", metavar="ID",
                                   help="Road id or name for a road target (repeatable)."),
    along_m: list[float] = typer.Option(
        [], "--along-m", metavar="D",
        help="Distance along the road's centreline from its west (or south) end, metres."),
    against: bool = typer.Option(False, "--against",
                                 help="Road targets face against the road direction."),
    random: str | None = typer.Option(
        None, "--random", metavar="area|roads|parking|normal",
        help="Random placement: uniform in an area, on roads, in parking lots, or normal."),
    count: int = typer.Option(1, "--count", "-n", min=1, help="Number of random targets."),
    box: str | None = typer.Option(None, "--box", metavar="XMIN,YMIN,XMAX,YMAX",
                                   help="Area for --random area (default: the city bounds)."),
    mean: str | None = typer.Option(None, "--mean", metavar="X,Y",
                                    help="Mean of --random normal, metres."),
    sigma: str | None = typer.Option(None, "--sigma", metavar="SX,SY",
                                     help="Standard deviations of --random normal, metres."),
    rho: float = typer.Option(0.0, "--rho", help="Correlation of --random normal, in (-1, 1)."),
    heading: str | None = typer.Option(
        None, "--heading", metavar="fixed|uniform|normal",
        help="Heading distribution of random targets (default uniform)."),
    heading_sigma_deg: float | None = typer.Option(
        None, "--heading-sigma-deg", metavar="S",
        help="Standard deviation of --heading normal, degrees."),
    list_file: Path | None = typer.Option(None, "--list", metavar="FILE",
                                          help="Target list: .toml (target tables) or .csv "
                                               "(x,y,heading_deg,type)."),
    types: Path | None = typer.Option(None, "--types", metavar="FILE",
                                      help="Target types file (default: MultiUAV2's five)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed for the random placements."),
    appear_s: float | None = typer.Option(
        None, "--appear-s", metavar="T",
        help="Mission time at which the placed targets appear, s (MultiUAV2's time-based "
             "distribution; before it no sensor sees them). Default: there from the start."),
    appear_every_s: float | None = typer.Option(
        None, "--appear-every-s", metavar="D",
        help="With --random: its k-th target appears at --appear-s + k D seconds."),
    threat: str | None = typer.Option(
        None, "--threat", metavar="R,P",
        help="The placed targets are threats: lethal radius R m, probability P in (0, 1] of "
             "destroying a vehicle per second inside it."),
) -> None:
    from counter_cli.targets.requests import RANDOM_MODES
    from counter_cli.targets.stage import place_targets

    if random is not None and random not in RANDOM_MODES:
        raise ParameterError(f"--random {random!r}: choose one of {', '.join(RANDOM_MODES)}")
    placements = build_placements(
        at=at, heading_deg=heading_deg, type_=type_, road=road, along_m=along_m,
        against=against, random=random, count=count, box=box, mean=mean, sigma=sigma, rho=rho,
        heading=heading, heading_sigma_deg=heading_sigma_deg, appear_s=appear_s,
        appear_every_s=appear_every_s, threat=threat,
    )
    if not placements and list_file is None:
        raise ParameterError("nothing to place: give --at, --road, --random or --list")
    if not placements and (appear_s is not None or threat is not None):
        raise ParameterError("--appear-s/--threat apply to --at, --road and --random targets; "
                             "give a --list file's targets appear_s, lethal_radius_m and "
                             "kill_probability_per_s in the file")
    summary = place_targets(
        city=city, roads=roads, output=output, list_file=list_file, types=types, seed=seed,
        placements=placements,
    )
    common.info(f"placed {summary['targets']} targets ({summary['on_road']} on roads, "
                f"{summary['decoys']} decoys) -> {output}")


@app.command(
    "list",
    help=(
        "Print the targets of a targets file as a table (or JSON with --json).\n\n"
        "Example: counter targets list out/targets.geojson"
    ),
)
def list_(
    targets_file: Path = typer.Argument(..., metavar="TARGETS", help="Targets file (GeoJSON)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON records instead."),
) -> None:
    from counter_cli.targets.targetfile import read_targets

    targets, _ = read_targets(targets_file)
    records = targets.records()
    if as_json:
        common.print_json(records)
        return
    table = Table(title=f"{len(records)} targets in {targets_file}", title_justify="left")
    # (the pop-up and threat columns only when some target has them)
    pop = any("appear_s" in r for r in records)
    threat = any("lethal_radius_m" in r for r in records)
    for name, justify in (("id", "left"), ("type", "left"), ("x m", "right"), ("y m", "right"),
                          ("heading deg", "right"), ("road", "left"), ("value", "right"),
                          *((("appears s", "right"),) if pop else ()),
                          *((("threat R m, P/s", "right"),) if threat else ())):
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for r in records:
        kind = r["type"] if r["is_target"] else f"{r['type']} (decoy)"
        heading = f"{r['heading_deg']:.1f}"
        heading = "0.0" if heading == "360.0" else heading  # 359.96 is (nearly) north
        extra = [f"{r.get('appear_s', 0.0):g}"] if pop else []
        if threat:
            extra.append(f"{r['lethal_radius_m']:g}, {r['kill_probability_per_s']:g}"
                         if "lethal_radius_m" in r else "-")
        table.add_row(r["id"], kind, f"{r['x_m']:.2f}", f"{r['y_m']:.2f}", heading,
                      r["road"] or "-", f"{r['value']:g}", *extra)
    common.stdout.print(table)


@app.command(
    "export",
    help=(
        "Write the targets of TARGETS in WGS84 (EPSG:4326) GeoJSON, for QGIS or a web map. "
        "The city they were placed in (found through the targets file's header, or --city) "
        "must be geo-referenced: an OpenStreetMap or GIS import, or CityJSON with a CRS.\n\n"
        "Example: counter run pipelines/real_city.toml --out out/real_city && "
        "counter targets export out/real_city/targets.geojson -o out/targets_wgs84.geojson"
    ),
)
def export(
    targets_file: Path = typer.Argument(..., metavar="TARGETS", help="Targets file (GeoJSON)."),
    output: Path = typer.Option(..., "--output", "-o", help="GeoJSON file to write."),
    city: Path = typer.Option(
        None, "--city", help="The city file (default: the one the targets file names)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    from counter_cli.targets.export import export_targets

    summary = export_targets(targets=targets_file, output=output, city=city)
    if as_json:
        common.print_json(summary)
        return
    common.info(f"{output}: {summary['targets']} targets in {summary['crs']}")
