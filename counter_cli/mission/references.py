"""The files a mission run reads through its mission file, for pipeline staleness.

A mission names each vehicle type's airframe (a ``counter.vehicle`` file, which names its aero
tables) and sensor (a ``counter.sensor`` file) by relative path. A pipeline's ``mission run``
stage lists only the mission file as an input, so without these an edited airframe, aero table
or sensor would leave the stage "up to date" (:mod:`counter_cli.pipeline` hashes them).
"""

from __future__ import annotations

from pathlib import Path

from counter_cli.artifacts import load_toml
from counter_cli.mission.mission_file import load_mission


def mission_references(inputs: dict[str, Path]) -> dict[str, Path]:
    """``{"mission:<type>.airframe" | ".aero" | ".sensor": path}`` for the stage's ``mission``
    input (raises :class:`~counter_cli.errors.InputError` for a mission that does not load)."""
    mission = load_mission(inputs["mission"])
    refs: dict[str, Path] = {}
    for v in mission.vehicles:
        refs[f"mission:{v.type}.airframe"] = v.airframe
        refs[f"mission:{v.type}.sensor"] = v.sensor
        if v.airframe.exists():
            aero = load_toml(v.airframe).get("aero")
            if isinstance(aero, str):
                refs[f"mission:{v.type}.aero"] = v.airframe.parent / aero
    return refs
