"""For the mission tests: the bundled city, grouped into roads, with chosen targets."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def build_world(d: Path, placements: list[dict]) -> Path:
    """``d`` holding ``city.glb``, ``roads.geojson`` (the demo's road rules) and
    ``targets.geojson`` (``placements``, seed 0), made from the bundled city."""
    from counter_cli.city.stage import import_city
    from counter_cli.roads.stage import group_roads
    from counter_cli.targets.stage import place_targets

    import_city(source=ROOT / "assets/city/city.obj", output=d / "city.glb", units="m", up="z")
    group_roads(city=d / "city.glb", output=d / "roads.geojson",
                rules=ROOT / "pipelines/demo_roads.toml")
    place_targets(city=d / "city.glb", roads=d / "roads.geojson", output=d / "targets.geojson",
                  seed=0, placements=placements)
    return d
