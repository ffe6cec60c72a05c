"""How the demo team does on real cities: the fraction of 8 on-road targets identified in 600 s.

Run from the repository root: ``python benchmarks/measure_real_cities.py [--seeds N]
[--city NAME ...]``. Not part of ``make bench`` (it flies a mission per city and seed, minutes
each); it measures where the mission stands, it asserts nothing.

For each development city (../shared/reference/cities; a district of about 1 km2 cut with
--bbox where the extract is larger) it imports the city, groups its roads, places 8 random
on-road targets (seed k) and flies assets/missions/counter.toml (seed k) for 600 s, for
k = 1..N, as pipelines/real_city.toml does: with the MAVs' visibility rule set to
``--visibility`` (default ``line-of-sight``, the pipeline's; ``both`` is the bundled camera's
same-road rule with line of sight, results under NAME@both). Salt Lake City's layer has no
streets, so no on-road target can be placed there: its 8 targets are placed on open ground
(placement mode ``area``). Writes out/bench/real_cities.json: per city the import counts, the
tallest roof and each seed's result (identified, looks, failed look plans, MAVs lost, the
median and highest look-pass altitude).
``--low-mav`` flies the what-if in which the MAVs' ``avoid_buildings`` is off (they fly at
their 70 m without looking at the roofs). ``--demo`` instead flies the bundled demo world
(pipelines/demo.toml: city, roads, CFD wind, its 12 targets) with mission seeds 1..N, the
yardstick that a change for real cities must not make worse; it goes under "demo".
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import OUT_DIR, ROOT  # noqa: E402

REF = ROOT.parent / "shared" / "reference" / "cities"
MISSION = ROOT / "assets" / "missions" / "counter.toml"

# name -> (source, import options)
CITIES: dict[str, tuple[Path, dict]] = {
    "moscow_ostankino": (ROOT / "assets/city/osm/ostankino.osm.gz",
                         {"bbox": "37.600,55.815,37.616,55.824"}),
    "san_francisco_downtown": (REF / "san_francisco_downtown_osm/sf-downtown.osm.pbf",
                               {"bbox": "-122.4040,37.7880,-122.3920,37.7970"}),
    "manhattan_west_village": (REF / "manhattan_west_village_osm/nyc.osm.pbf", {}),
    "zug": (REF / "zug_cea_shp/zone.shp",
            {"height_attr": "height_ag", "layers": [REF / "zug_cea_shp/surroundings.shp"],
             "roads": REF / "zug_cea_shp/streets.shp"}),
    "salt_lake_city": (REF / "salt_lake_city_downtown_shp/slc_cut.shp",
                       {"crs": "EPSG:26912", "height_attr": "MEANHEIGHT"}),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--city", action="append", choices=sorted(CITIES))
    ap.add_argument("--mission", type=Path, default=MISSION,
                    help="another mission file (a what-if); results go under NAME@STEM")
    ap.add_argument("--low-mav", action="store_true",
                    help="what-if: counter.toml with the MAVs' avoid_buildings = false (they "
                         "stay at 70 m whatever the roofs); NAME@counter_low_mav")
    ap.add_argument("--visibility", default="line-of-sight",
                    choices=["footprint", "road-rule", "line-of-sight", "both"],
                    help="the MAVs' visibility rule (the mission's vehicle.mav.visibility)")
    ap.add_argument("--demo", action="store_true",
                    help="fly the bundled demo world with mission seeds 1..N instead")
    args = ap.parse_args()
    overrides = {"vehicle.mav.visibility": args.visibility}
    vis_tag = "" if args.visibility == "line-of-sight" else f"@{args.visibility}"
    if args.demo:
        measure_demo(args.seeds, None if args.visibility == "both" else overrides)
        return
    mission = args.mission.resolve()
    if args.low_mav:
        text = MISSION.read_text().replace('"../', f'"{MISSION.parent.parent}/')
        assert text.count("avoid_buildings = true") == 1  # the MAV's line
        mission = Path(tempfile.mkdtemp()) / "counter_low_mav.toml"
        mission.write_text(text.replace("avoid_buildings = true", "avoid_buildings = false"))
    tag = ("" if mission == MISSION else f"@{mission.stem}") + vis_tag

    from counter_cli.city.glb import read_city_glb
    from counter_cli.city.stage import import_city
    from counter_cli.mission.stage import run_mission
    from counter_cli.roads.stage import group_roads
    from counter_cli.targets.stage import place_targets

    out_path = OUT_DIR / "real_cities.json"
    results: dict = json.loads(out_path.read_text()) if out_path.exists() else {}
    for name in args.city or list(CITIES):
        source, opts = CITIES[name]
        if not source.exists():
            print(f"{name}: skipped ({source} not found)")
            continue
        with tempfile.TemporaryDirectory() as tmp:
            t = Path(tmp)
            summary = import_city(source=source, output=t / "city.glb", **opts)
            city, _ = read_city_glb(t / "city.glb", meshes=False)
            roof = max(b.roof_m for b in city.buildings)
            entry = {"source": str(source.relative_to(ROOT.parent)) if source.is_relative_to(
                ROOT.parent) else str(source), "options": {k: str(v) for k, v in opts.items()},
                "counts": summary["counts"], "max_roof_m": roof, "runs": []}
            mode = "roads"
            if summary["counts"]["ground"]["road"] == 0:
                entry["note"] = ("no road pieces: on-road targets cannot be placed; targets on "
                                 "open ground (placement mode area)")
                mode = "area"
                print(f"{name}: {entry['note']}")
                if args.visibility in ("road-rule", "both"):
                    entry["note"] += f"; not flown: visibility {args.visibility} needs roads"
                    results[name + tag] = entry
                    continue
            group_roads(city=t / "city.glb", output=t / "roads.geojson")
            for seed in range(1, args.seeds + 1):
                place_targets(city=t / "city.glb", roads=t / "roads.geojson",
                              output=t / "targets.geojson", seed=seed,
                              placements=[{"mode": mode, "count": 8, "type": "random"}])
                t0 = time.perf_counter()
                s = run_mission(mission=mission, city=t / "city.glb", roads=t / "roads.geojson",
                                targets=t / "targets.geojson", output=t / f"run{seed}",
                                seed=seed, recording=False, overrides=overrides)
                wall = time.perf_counter() - t0
                run = {"seed": seed, "wall_s": round(wall, 1),
                       **run_record(s, t / f"run{seed}"),
                       "designated": s.get("events", {}).get("designated", 0)}
                entry["runs"].append(run)
                print(f"{name} seed {seed}: {s['identified']}/{s['targets']} identified, "
                      f"{run['looks']} looks, {run['look_plan_failed']} look plans failed, "
                      f"{run['vehicles_lost']} vehicles lost, look passes at "
                      f"{run['look_alt_median_m']} m (median), {run['look_alt_max_m']} m "
                      f"(highest), {wall:.0f} s wall", flush=True)
            entry.update(totals(entry["runs"]))
            results[name + tag] = entry
        OUT_DIR.mkdir(parents=True, exist_ok=True)
        out_path.write_text(json.dumps(results, indent=2, ensure_ascii=False) + "\n")
    print(json.dumps({k: v.get("mean_fraction") for k, v in results.items()}, indent=1))


def run_record(s: dict, run_dir: Path) -> dict:
    """One run's numbers: identified, looks, failed look plans, MAVs lost, and the MAVs'
    look-pass altitudes (m, from the events' ``look_pass_planned``: median and highest)."""
    from counter_cli.mission import runfiles as rf

    ev = s.get("events", {})
    events = rf.read_jsonl(run_dir / rf.EVENTS, rf.EVENTS_FORMAT)[0]
    alts = sorted(e["alt_m"] for e in events if e["type"] == "look_pass_planned"
                  and "alt_m" in e)
    return {"identified": s["identified"], "targets": s["targets"],
            "fraction": s["fraction_identified"], "looks": ev.get("look", 0),
            "look_plan_failed": ev.get("look_plan_failed", 0),
            "abandoned": ev.get("abandoned", 0), "vehicles_lost": s.get("vehicles_lost", 0),
            "look_alt_median_m": alts[len(alts) // 2] if alts else None,
            "look_alt_max_m": alts[-1] if alts else None}


def totals(runs: list[dict]) -> dict:
    """The mean fraction identified and the sums over the seeds."""
    fr = [r["fraction"] for r in runs]
    return {"mean_fraction": sum(fr) / len(fr),
            "identified_per_seed": [r["identified"] for r in runs],
            **{k: sum(r[k] for r in runs) for k in ("looks", "look_plan_failed",
                                                      "vehicles_lost")}}


def measure_demo(seeds: int, overrides: dict | None) -> None:
    """The bundled demo world (its pipeline's stages up to the mission), mission seeds 1..N,
    with the bundled camera's rule (``overrides`` None: "demo") or another ("demo@RULE")."""
    from counter_cli.mission.stage import run_mission
    from counter_cli.pipeline import run_pipeline

    out_path = OUT_DIR / "real_cities.json"
    results: dict = json.loads(out_path.read_text()) if out_path.exists() else {}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        for stage in ("city", "roads", "wind", "targets"):
            run_pipeline(ROOT / "pipelines" / "demo.toml", t, only=stage)
        entry: dict = {"runs": []}
        for seed in range(1, seeds + 1):
            s = run_mission(mission=MISSION, city=t / "city.glb", roads=t / "roads.geojson",
                            wind=t / "wind.nc", targets=t / "targets.geojson",
                            output=t / f"run{seed}", seed=seed, recording=False,
                            overrides=overrides)
            entry["runs"].append({"seed": seed, **run_record(s, t / f"run{seed}")})
            print(f"demo seed {seed}: {s['identified']}/{s['targets']} identified", flush=True)
        entry.update(totals(entry["runs"]))
        name = "demo" if overrides is None else \
            f"demo@{overrides['vehicle.mav.visibility']}"
        results[name] = entry
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(results, indent=2, ensure_ascii=False) + "\n")
    print(f"{name}: mean {entry['mean_fraction']:.3f}")


if __name__ == "__main__":
    main()
